# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Parameters of the ``ukf`` node: defaults from ``config/ukf.yaml``, validation naming the key.

Free of ROS so that the checks are tested without a graph. ``build_estimator``
turns validated settings into the model, the filter and the detectors.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from flexarm_sim.core.parameter_table import ParameterTable
from flexarm_sim.core.params import ParameterError as _FlexarmParameterError
from flexarm_sim.core.params import flatten_parameters

from .detectors import CollisionMonitor, nis_threshold
from .estimator import CollisionEstimator
from .isolation import ImpactIsolator
from .momentum import MomentumError, MomentumObserver, RigidArm
from .onset import OnsetTracker
from .parameters import EVENT_COV_DEFAULTS, P0_UNITS, UKF_PARAMETERS
from .ukf import FlexArmUKF

#: The package's default parameter file (source tree; installed as share/flexarm_estimator/config).
DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "config" / "ukf.yaml"

#: Blocks of the initial covariance P0 (diagonal, per state group of eq. 11).
P0_KEYS = tuple(P0_UNITS)
EVENT_COV_KEYS = tuple(EVENT_COV_DEFAULTS)


class ParameterError(_FlexarmParameterError):
    """A bad ``ukf`` parameter; ``key`` names it (flexarm_sim's ParameterError)."""

    def __init__(self, key: str, message: str) -> None:
        ValueError.__init__(self, f"parameter '{key}': {message}")
        self.key = key
        self.message = message


#: The ukf node's declared parameters (type, default, unit, rule, description: parameters.py).
TABLE = ParameterTable("ukf", UKF_PARAMETERS, ParameterError)


def config_path() -> Path:
    """Path of ``ukf.yaml``: the installed share directory if there is one, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory

        p = Path(get_package_share_directory("flexarm_estimator")) / "config" / "ukf.yaml"
        if p.is_file():
            return p
    except Exception:  # noqa: BLE001 - no ament index: use the source tree
        pass
    return DEFAULT_CONFIG


def load_defaults(path: Path | str | None = None) -> dict[str, Any]:
    """Flat (dotted) defaults of the ``ukf`` node: the table's, or a parameter file's (``/**/ukf``)."""
    if path is None:
        return TABLE.defaults()
    p = Path(path)
    doc = yaml.safe_load(p.read_text())
    try:
        params = doc["/**/ukf"]["ros__parameters"]
    except (KeyError, TypeError) as exc:
        raise ParameterError("ros__parameters", f"{p} has no '/**/ukf: ros__parameters' block") from exc
    return flatten_parameters(params)


@dataclass(frozen=True)
class UkfSettings:
    """Validated parameters of the ``ukf`` node (SI units)."""

    modes: int
    dt: float
    arm_params_file: str
    kappa: int
    update_points: str
    process_noise_intensity: float
    process_noise_states: str
    observation_noise: float
    strain_model_error: float
    strain_model_error_after_event: float
    initial_theta1: float
    initial_theta2: float
    initial_state: tuple[float, ...]
    initial_covariance: dict[str, float]
    detector: str
    paper_threshold: float
    nis_false_alarm_probability: float
    nis_threshold: float
    strain_nis_threshold: float
    momentum_observer: bool
    momentum_threshold: float
    momentum_gain: float
    momentum_velocity_bandwidth: float
    momentum_scale: tuple[float, ...]
    momentum_link2_ratio: float
    rearm_time: float
    isolation: bool
    isolation_window: float
    event_covariance: dict[str, float]
    reopen_while_detected: bool
    reopen_quiet_time: float
    reopen_factor: float
    onset_search: float
    onset_lookback: float
    contact_onset_time: float
    max_gap: int
    log_throttle_period: float

    @property
    def n_state(self) -> int:
        """4N + 4 (eq. 11)."""
        return 4 * self.modes + 4


def parse_settings(values: dict[str, Any]) -> UkfSettings:
    """Validate a flat parameter dict (missing keys take the table's defaults); ParameterError names the key.

    Each value is checked by its entry of :data:`TABLE` (type, range, choices; unknown keys
    refused), then the rules across keys below.
    """
    v = TABLE.validate(values)
    modes = v["modes"]
    n = 4 * modes + 4
    if n + v["kappa"] <= 0:
        raise ParameterError("kappa", f"4N + 4 + kappa must be positive, got {n} + {v['kappa']}")
    init = v["initial_state"]
    if init and len(init) != n:
        raise ParameterError(
            "initial_state", f"expected {n} values (4N + 4 with N = {modes}) or [], got {len(init)}"
        )
    scale = v["momentum_scale"]
    if len(scale) != 2 or not all(x > 0.0 for x in scale):
        raise ParameterError(
            "momentum_scale", f"two positive values (N m), theta1 and theta2; got {list(scale)}"
        )
    if v["momentum_velocity_bandwidth"] >= 0.5 / v["dt"]:
        raise ParameterError(
            "momentum_velocity_bandwidth", f"must be below the Nyquist frequency {0.5 / v['dt']:g} Hz"
        )
    afile = v["arm_params_file"]
    if afile and not Path(afile).is_file():
        raise ParameterError("arm_params_file", f"no such file: {afile}")
    blocks = {"initial_covariance": P0_KEYS, "event_covariance": EVENT_COV_KEYS}
    flat = {k: x for k, x in v.items() if "." not in k}
    for group, keys in blocks.items():
        flat[group] = {k: v[f"{group}.{k}"] for k in keys}
    return UkfSettings(**flat)


def initial_covariance(s: UkfSettings) -> np.ndarray:
    """P0: diagonal with one variance per state group, in the order of eq. (11)."""
    N = s.modes
    c = s.initial_covariance
    diag = np.concatenate(
        [
            np.full(2 * N, c["modal_velocity"]),
            np.full(2 * N, c["modal_displacement"]),
            np.full(2, c["joint_rate"]),
            np.full(2, c["joint_angle"]),
        ]
    )
    return np.diag(diag)


def initial_state(s: UkfSettings) -> np.ndarray:
    """v̂0: ``initial_state`` if given, else at rest at (θ1, θ2) = (initial_theta1, initial_theta2)."""
    if s.initial_state:
        return np.array(s.initial_state, dtype=float)
    v = np.zeros(s.n_state)
    v[-2:] = (s.initial_theta1, s.initial_theta2)
    return v


def build_model(s: UkfSettings) -> Any:
    """The collision-free model of flexarm_sim (eq. 14) with the node's N and Δt."""
    from flexarm_sim.core.factory import build_model as build_arm_model

    try:
        return build_arm_model(s.arm_params_file, dt=s.dt, n_modes=s.modes)
    except _FlexarmParameterError as exc:
        key = {"dt": "dt", "n_modes": "modes"}.get(exc.key, "arm_params_file")
        raise ParameterError(key, str(exc)) from exc


def process_noise_covariance(s: UkfSettings, model: Any) -> np.ndarray:
    """Q_d of eq. (26): W Δt on every state (``all``, G = I) or on the rate states only (``rates``).

    ``all`` is the paper's W = 1e-5 I_{4N+4} read as the filter's tuning (design.md); the paper's
    r(k) > 1e-7 (eq. 36) needs it. ``rates`` is the physical noise of eq. (12), γ a set of modal and
    shaft forces that change velocities only, which is also the plant's default: the filter is
    then consistent (NIS mean ≈ 4, χ²₄ as the NIS threshold assumes; with ``all`` ≈ 1.2) and far
    more sensitive to a contact force, and it keeps a closed loop on its estimate stable on a plant
    with more modes and perturbed parameters than the filter (design.md, "filter process noise").
    """
    n = int(model.n_state)
    q = np.full(n, s.process_noise_intensity * float(model.dt))
    if s.process_noise_states == "rates":
        N2 = 2 * int(model.n_modes)
        q[N2 : 2 * N2] = 0.0  # u_ik
        q[-2:] = 0.0  # theta_i
    return np.diag(q)


def observation_covariance(s: UkfSettings, after_event: bool = False) -> np.ndarray:
    """V of eq. (29): v I_4 (E = I), plus ``strain_model_error`` on the two strain channels.

    ``after_event``: with ``strain_model_error_after_event`` instead (from the first collision
    event on, see ``CollisionEstimator``), never less than ``strain_model_error``: an impact adds
    ringing modes to the free motion's model error, it takes none away (a calibration that raises
    ``strain_model_error`` above a scenario's after-event value once made V drop at the event, and
    the estimate during a contact on a richer plant follow the strain too closely: an N = 6 truth's
    link-2 contact ran into the range stop at 30 %; with the floor the hold stays within 9 mm).

    Beyond the paper. A filter of N modes per link leaves out the higher modes of a real beam
    (eq. 8 truncated), and those show most in the root strain (their curvature there grows
    with the mode number), far less in the joint angles. Treated as white measurement error
    of the strain channels (the standard allowance for unmodelled dynamics, e.g. Simon,
    *Optimal State Estimation*, 2006, §7.5 / Maybeck vol. 1, §6.6 "tuning for model
    inadequacy") it keeps the NIS consistent and the closed loop on the estimate steady on a
    plant with more modes and other parameters than the filter. ``flexarm campaign
    --calibrate`` measures it from collision-free runs of the truth model by covariance
    matching (Mehra 1972) and writes it with the thresholds.
    """
    V = s.observation_noise * np.eye(4)
    extra = (
        max(s.strain_model_error_after_event, s.strain_model_error) if after_event else s.strain_model_error
    )
    V[0, 0] += extra
    V[1, 1] += extra
    return V


def build_estimator(s: UkfSettings, model: Any = None) -> CollisionEstimator:
    """Model, UKF (eqs. 18-33) and detectors; Q_d and V as the two functions above build them."""
    model = build_model(s) if model is None else model
    Q = process_noise_covariance(s, model)
    V = observation_covariance(s)
    ukf = FlexArmUKF(
        model,
        kappa=s.kappa,
        v0=initial_state(s),
        P0=initial_covariance(s),
        Q=Q,
        V=V,
        update_points=s.update_points,
    )
    monitor = CollisionMonitor(
        method=s.detector,
        paper_threshold=s.paper_threshold,
        nis_false_alarm_probability=s.nis_false_alarm_probability,
        rearm_time=s.rearm_time,
        dt=float(model.dt),
        momentum_threshold=s.momentum_threshold,
        strain_nis_threshold=s.strain_nis_threshold if s.strain_nis_threshold > 0.0 else None,
    )
    if s.nis_threshold > 0.0:
        monitor.nis.threshold = s.nis_threshold
    window = round(s.isolation_window / float(model.dt))
    isolator = ImpactIsolator(model, window=window, V=V) if s.isolation else None
    momentum = None
    if s.momentum_observer or s.detector == "momentum":
        try:
            momentum = MomentumObserver(
                RigidArm.from_model(model),
                float(model.dt),
                gain=s.momentum_gain,
                velocity_bandwidth=s.momentum_velocity_bandwidth,
                scale=tuple(s.momentum_scale),
                link2_ratio=s.momentum_link2_ratio,
            )
        except MomentumError as exc:
            raise ParameterError(str(exc).split(":")[0], str(exc)) from exc
    N = int(model.n_modes)
    ec = s.event_covariance
    event_cov = np.r_[
        np.full(2 * N, ec["modal_velocity"]), np.zeros(2 * N), np.full(2, ec["joint_rate"]), 0.0, 0.0
    ]
    return CollisionEstimator(
        ukf,
        monitor,
        max_gap=s.max_gap,
        isolator=isolator,
        event_covariance=event_cov,
        reopen_while_detected=s.reopen_while_detected,
        reopen_quiet=max(1, round(s.reopen_quiet_time / float(model.dt))),
        reopen_factor=s.reopen_factor,
        event_observation_covariance=(
            observation_covariance(s, after_event=True)
            if s.strain_model_error_after_event > s.strain_model_error
            else None
        ),
        momentum=momentum,
        onset=(
            OnsetTracker(
                max(4, round(s.onset_search / float(model.dt))),
                max(4, round(max(s.onset_lookback, s.onset_search) / float(model.dt))),
            )
            if s.onset_search > 0.0
            else None
        ),
        contact_onset_s=s.contact_onset_time,
    )


__all__ = [
    "TABLE",
    "ParameterError",
    "UkfSettings",
    "build_estimator",
    "build_model",
    "initial_covariance",
    "initial_state",
    "load_defaults",
    "nis_threshold",
    "observation_covariance",
    "parse_settings",
]
