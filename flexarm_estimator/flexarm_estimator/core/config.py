# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Parameters of the ``ukf`` node: defaults from ``config/ukf.yaml``, validation naming the key.

Free of ROS so that the checks are tested without a graph. ``build_estimator``
turns validated settings into the model, the filter and the detectors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from flexarm_sim.core.params import ParameterError as _FlexarmParameterError
from flexarm_sim.core.params import flatten_parameters
from flexarm_sim.core.simulation import PROCESS_NOISE_STATES

from .detectors import METHODS, CollisionMonitor, nis_threshold
from .estimator import CollisionEstimator
from .isolation import ImpactIsolator
from .ukf import UPDATE_POINTS, FlexArmUKF

#: The package's default parameter file (source tree; installed as share/flexarm_estimator/config).
DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "config" / "ukf.yaml"

#: Blocks of the initial covariance P0 (diagonal, per state group of eq. 11).
P0_KEYS = ("modal_velocity", "modal_displacement", "joint_rate", "joint_angle")
EVENT_COV_KEYS = ("modal_velocity", "joint_rate")


class ParameterError(_FlexarmParameterError):
    """A bad ``ukf`` parameter; ``key`` names it (flexarm_sim's ParameterError)."""

    def __init__(self, key: str, message: str) -> None:
        ValueError.__init__(self, f"parameter '{key}': {message}")
        self.key = key
        self.message = message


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
    """Flat (dotted) defaults of the ``ukf`` node from its parameter file (``/**/ukf: ros__parameters``)."""
    p = Path(path) if path is not None else config_path()
    doc = yaml.safe_load(p.read_text())
    try:
        params = doc["/**/ukf"]["ros__parameters"]
    except (KeyError, TypeError) as exc:
        raise ParameterError("ros__parameters", f"{p} has no '/**/ukf: ros__parameters' block") from exc
    return flatten_parameters(params)


def _number(key: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise ParameterError(key, f"expected a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ParameterError(key, f"must be finite, got {v}")
    return v


def _positive(key: str, v: Any) -> float:
    v = _number(key, v)
    if v <= 0.0:
        raise ParameterError(key, f"must be positive, got {v}")
    return v


def _at_least_one(key: str, v: Any) -> float:
    x = _number(key, v)
    if x < 1.0:
        raise ParameterError(key, f"must be >= 1, got {v!r}")
    return x


def _integer(key: str, v: Any, minimum: int | None = None) -> int:
    if isinstance(v, bool) or not isinstance(v, int | float) or int(v) != v:
        raise ParameterError(key, f"expected an integer, got {v!r}")
    v = int(v)
    if minimum is not None and v < minimum:
        raise ParameterError(key, f"must be at least {minimum}, got {v}")
    return v


def _nonnegative(key: str, v: Any) -> float:
    x = _number(key, v)
    if x < 0.0:
        raise ParameterError(key, f"must be >= 0, got {v!r}")
    return x


def _boolean(key: str, v: Any) -> bool:
    if not isinstance(v, bool):
        raise ParameterError(key, f"expected true or false, got {v!r}")
    return v


def _choice(key: str, v: Any, choices: tuple[str, ...]) -> str:
    if v not in choices:
        raise ParameterError(key, f"expected one of {', '.join(choices)}, got {v!r}")
    return str(v)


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
    rearm_time: float
    isolation: bool
    isolation_window: float
    event_covariance: dict[str, float]
    reopen_while_detected: bool
    reopen_quiet_time: float
    reopen_factor: float
    max_gap: int
    log_throttle_period: float

    @property
    def n_state(self) -> int:
        """4N + 4 (eq. 11)."""
        return 4 * self.modes + 4


def parse_settings(values: dict[str, Any]) -> UkfSettings:
    """Validate a flat parameter dict (defaults merged with overrides); ParameterError names the key."""
    known = (
        {f"initial_covariance.{k}" for k in P0_KEYS}
        | {f"event_covariance.{k}" for k in EVENT_COV_KEYS}
        | {f for f in UkfSettings.__dataclass_fields__ if f not in ("initial_covariance", "event_covariance")}
    )
    for key in values:
        if key not in known:
            raise ParameterError(key, "unknown parameter")
    for key in known:
        if key not in values:
            raise ParameterError(key, "missing (no default in ukf.yaml)")
    v = values
    modes = _integer("modes", v["modes"], 1)
    n = 4 * modes + 4
    kappa = _integer("kappa", v["kappa"])
    if n + kappa <= 0:
        raise ParameterError("kappa", f"4N + 4 + kappa must be positive, got {n} + {kappa}")
    W = _number("process_noise_intensity", v["process_noise_intensity"])
    if W < 0.0:
        raise ParameterError("process_noise_intensity", f"must be >= 0, got {W}")
    init = v["initial_state"]
    if not isinstance(init, list | tuple):
        raise ParameterError("initial_state", f"expected a list of {n} numbers or [], got {init!r}")
    init = tuple(_number("initial_state", x) for x in init)
    if init and len(init) != n:
        raise ParameterError(
            "initial_state", f"expected {n} values (4N + 4 with N = {modes}) or [], got {len(init)}"
        )
    afile = v["arm_params_file"]
    if not isinstance(afile, str):
        raise ParameterError("arm_params_file", f"expected a path or '', got {afile!r}")
    if afile and not Path(afile).is_file():
        raise ParameterError("arm_params_file", f"no such file: {afile}")
    p_fa = _number("nis_false_alarm_probability", v["nis_false_alarm_probability"])
    if not 0.0 < p_fa < 1.0:
        raise ParameterError("nis_false_alarm_probability", f"must be in (0, 1), got {p_fa}")
    nis_thr = _number("nis_threshold", v["nis_threshold"])
    if nis_thr < 0.0:
        raise ParameterError(
            "nis_threshold", f"must be > 0 (or 0: from the false-alarm probability), got {nis_thr}"
        )
    return UkfSettings(
        modes=modes,
        dt=_positive("dt", v["dt"]),
        arm_params_file=afile,
        kappa=kappa,
        update_points=_choice("update_points", v["update_points"], UPDATE_POINTS),
        process_noise_intensity=W,
        process_noise_states=_choice("process_noise_states", v["process_noise_states"], PROCESS_NOISE_STATES),
        observation_noise=_positive("observation_noise", v["observation_noise"]),
        strain_model_error=_nonnegative("strain_model_error", v["strain_model_error"]),
        strain_model_error_after_event=_nonnegative(
            "strain_model_error_after_event", v["strain_model_error_after_event"]
        ),
        initial_theta1=_number("initial_theta1", v["initial_theta1"]),
        initial_theta2=_number("initial_theta2", v["initial_theta2"]),
        initial_state=init,
        initial_covariance={
            k: _positive(f"initial_covariance.{k}", v[f"initial_covariance.{k}"]) for k in P0_KEYS
        },
        detector=_choice("detector", v["detector"], METHODS),
        paper_threshold=_positive("paper_threshold", v["paper_threshold"]),
        nis_false_alarm_probability=p_fa,
        nis_threshold=nis_thr,
        rearm_time=_positive("rearm_time", v["rearm_time"]),
        isolation=_boolean("isolation", v["isolation"]),
        isolation_window=_nonnegative("isolation_window", v["isolation_window"]),
        event_covariance={
            k: _nonnegative(f"event_covariance.{k}", v[f"event_covariance.{k}"]) for k in EVENT_COV_KEYS
        },
        reopen_while_detected=_boolean("reopen_while_detected", v["reopen_while_detected"]),
        reopen_quiet_time=_positive("reopen_quiet_time", v["reopen_quiet_time"]),
        reopen_factor=_at_least_one("reopen_factor", v["reopen_factor"]),
        max_gap=_integer("max_gap", v["max_gap"], 1),
        log_throttle_period=_positive("log_throttle_period", v["log_throttle_period"]),
    )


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
    event on, see ``CollisionEstimator``).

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
    extra = s.strain_model_error_after_event if after_event else s.strain_model_error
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
    )
    if s.nis_threshold > 0.0:
        monitor.nis.threshold = s.nis_threshold
    window = round(s.isolation_window / float(model.dt))
    isolator = ImpactIsolator(model, window=window, V=V) if s.isolation else None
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
            if s.strain_model_error_after_event != s.strain_model_error
            else None
        ),
    )


__all__ = [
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
