# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Output-error identification of the arm's physical parameters from recorded torques and sensors (pure).

The shared model (:class:`~flexarm_sim.core.model.FlexArmModel`, the RK4 the filter uses) is
driven by the recorded torques (zero-order hold, as applied over [t_{k-1}, t_k)) and its outputs
y = C v (eq. 13: strain y1, y2, potentiometer θ1, θ2) are fitted to the recorded ones by
weighted nonlinear least squares (scipy ``least_squares``, trust-region reflective, a sparse
finite-difference Jacobian):

* **Segments (multiple shooting without continuity).** The record is cut into segments of
  ``segment_s`` (default 0.5 s), each simulated from a state of its own that is fitted with the
  parameters. A rigid-body model driven open loop drifts quadratically with any error in its
  inertia (and with the disturbances a real arm has); short segments keep each simulation near
  the data while the parameters are shared by all of them. A segment's state only acts on its
  own residuals: the Jacobian is the parameters' dense columns plus one block per segment, and
  a Jacobian costs (parameters + state size) batched simulations of all segments at once.
* **Parameters in logarithms.** z_i = ln(p_i / p_i,0): positive by construction, steps relative.
* **Weights: the sensor noise, measured.** Each channel's residual is divided by its noise
  standard deviation, estimated from the data alone by the second difference of the record
  (σ² ≈ var(Δ²y) / 6 for white noise on a signal smooth at the sample rate: the arm's modes
  are far below 1/dt), so strain and angles weigh what they can tell.
* **Frequency weighting for a model with fewer modes than the arm.** A model of N modes per link
  is least accurate in its highest pair of modes (the truncation of the assumed-modes expansion);
  strain, a curvature, carries those modes strongly, and a plain fit trades the first modes'
  frequencies for them (measured: N = 2 fitted to an N = 6 arm matched its third and fourth
  frequencies to 0.1 % and missed the first two by 1.3-1.5 %). The output errors are split by a
  zero-phase 4th-order Butterworth low-pass at the geometric mean of the nominal model's
  coupled frequencies f_{2N-2} and f_{2N-1} (1-based: between its highest pair and the one
  below; 16.8 Hz for N = 2) and the band above counts ``high_band_weight`` (0.1) times: Ljung's
  frequency weighting (System Identification, 2nd ed., sec. 14.4). Down-weighted, not removed:
  removing it leaves the segments' higher-mode states free and the fit falls apart (tried).
  Same arm, weighted: first two frequencies within 0.0 % and 1.0 %. For N = 1 and where the
  corner is above 0.4 / dt there is none.
* **95 % intervals.** From the Gauss-Newton covariance s² (JᵀJ)⁻¹ at the solution (its block of
  the physical parameters, the segments' states marginalised), s² the weighted residual
  variance, inflated by the residuals' correlation time (1 + 2 Σ ρ_k over the lags where the
  autocorrelation is positive: what the model does not explain is not white). Reported on p,
  not on ln p.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import ArmParams, load_params

__all__ = [
    "DEFAULT_KEYS",
    "IdentificationResult",
    "OutputErrorProblem",
    "Record",
    "identify",
    "noise_std",
]

#: What ``flexarm identify`` fits unless told: E, the tip masses, the hub inertias, c_D.
DEFAULT_KEYS = (
    "youngs_modulus",
    "tip_mass1",
    "tip_mass2",
    "hub_inertia1",
    "hub_inertia2",
    "kelvin_voigt_damping",
)
#: The fit keeps each parameter within a factor of this of its nominal value.
LOG_BOUND = 10.0
#: An estimate whose 95 % interval spans more than this factor is reported as not identifiable.
UNIDENTIFIABLE_SPAN = 2.0
#: Frequency weighting of the output errors above the corner (module docstring).
HIGH_BAND_WEIGHT = 0.1
#: Keys that are not physical parameters of the motion (sampling, noise, model size, limits).
NOT_FITTABLE = {
    "dt",
    "n_modes",
    "process_noise_intensity",
    "observation_noise",
    "collision_impulse",
    "yield_stress",
}


@dataclass(frozen=True)
class Record:
    """One collision-free record: ``y`` (K+1, 4) outputs, ``torque`` (K+1, 2) applied over [t_{k-1}, t_k)."""

    name: str
    y: NDArray[np.float64]
    torque: NDArray[np.float64]


def noise_std(y: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-channel white-noise standard deviation of ``y`` (K, C) from its second difference (robust).

    var(y_{k+1} - 2 y_k + y_{k-1}) = 6 σ² for white noise; the median absolute deviation (×1.4826)
    keeps a few large accelerations from counting as noise.
    """
    d2 = np.diff(np.asarray(y, dtype=float), n=2, axis=0)
    mad = np.median(np.abs(d2 - np.median(d2, axis=0)), axis=0) * 1.4826
    return mad / math.sqrt(6.0)


@dataclass
class IdentificationResult:
    """What a fit found (SI units of ``arm_params.yaml``)."""

    keys: tuple[str, ...]
    nominal: dict[str, float]
    estimate: dict[str, float]
    ci95: dict[str, tuple[float, float]]  # of the fitted value (also where not identifiable)
    #: False: its interval spans more than UNIDENTIFIABLE_SPAN or it is at a bound (kept nominal)
    identifiable: dict[str, bool]
    params: ArmParams  # the identified parameter set (nominal for the keys not fitted)
    n_modes: int
    noise_std: NDArray[np.float64]  # (4,) measured sensor noise per channel
    residual_rms: NDArray[np.float64]  # (4,) at the solution, per channel
    residual_rms_nominal: NDArray[np.float64]  # (4,) with the nominal parameters (states fitted)
    frequencies_nominal_hz: NDArray[np.float64]
    frequencies_hz: NDArray[np.float64]
    correlation_inflation: float
    band_hz: float | None  # corner of the frequency weighting (None: none)
    segments: int
    samples: int
    nfev: int
    wall_s: float
    success: bool
    message: str
    examples: list[dict[str, Any]] = field(default_factory=list)  # measured / simulated, a few segments


class OutputErrorProblem:
    """Residuals of the segmented output-error fit (module docstring) for ``keys`` of ``base``."""

    def __init__(
        self,
        base: ArmParams,
        keys: Sequence[str],
        records: Sequence[Record],
        n_modes: int | None = None,
        segment_s: float = 0.5,
        substeps: int | None = None,
        band_hz: float | str | None = "auto",
        high_band_weight: float = HIGH_BAND_WEIGHT,
    ) -> None:
        bad = [k for k in keys if k not in base.as_dict() or k in NOT_FITTABLE]
        if bad:
            raise ValueError(f"params: {', '.join(bad)} not fittable (arm_params.yaml keys of the motion)")
        if not records:
            raise ValueError("records: none given")
        self.base = base
        self.keys = tuple(keys)
        self.n_modes = int(base.n_modes if n_modes is None else n_modes)
        self.dt = float(base.dt)
        self.p0 = np.array([float(base.as_dict()[k]) for k in self.keys])
        if np.any(self.p0 <= 0):
            raise ValueError(
                "params: the nominal value of every fitted key must be > 0 (fitted in logarithms)"
            )
        self.S = max(10, int(round(segment_s / self.dt)))  # steps per segment
        y0, f0, names = [], [], []
        for rec in records:
            n = len(rec.y)
            for k0 in range(0, n - self.S, self.S):
                y0.append(rec.y[k0 : k0 + self.S + 1])
                f0.append(rec.torque[k0 + 1 : k0 + self.S + 1])  # the torque of step k0+s -> k0+s+1
                names.append((rec.name, k0))
        if not y0:
            raise ValueError(f"records: shorter than one segment ({self.S * self.dt:.3f} s)")
        self.Y = np.stack(y0)  # (B, S+1, 4)
        self.F = np.stack(f0)  # (B, S, 2)
        self.where = names
        self.B = len(y0)
        self.sigma = noise_std(np.concatenate([r.y for r in records]))
        self.sigma = np.where(self.sigma > 0, self.sigma, 1.0)
        self.nominal_model = self.model(np.zeros(len(self.keys)))
        self.n_x = self.nominal_model.n_state
        self.substeps = int(substeps or self.nominal_model.stable_substeps(self.dt))
        self.band_hz = self._band(band_hz)
        self.high_band_weight = float(high_band_weight)
        if not 0.0 < self.high_band_weight <= 1.0:
            raise ValueError(f"high_band_weight: must be in (0, 1], got {high_band_weight!r}")
        self._sos = None
        if self.band_hz is not None and self.high_band_weight < 1.0:
            from scipy.signal import butter

            self._sos = butter(4, self.band_hz, btype="low", fs=1.0 / self.dt, output="sos")

        self.nfev = 0
        self.best = math.inf
        self.progress: Callable[[str], None] | None = None
        self._t0 = time.monotonic()

    def _band(self, band_hz: float | str | None) -> float | None:
        """The frequency weighting's corner (Hz), None for none (``auto``: see the module docstring)."""
        if band_hz is None or band_hz == "none" or band_hz == 0:
            return None
        if band_hz == "auto":
            if self.n_modes < 2:
                return None
            f = np.sort(self.nominal_model.natural_frequencies())
            fc = float(math.sqrt(f[2 * self.n_modes - 3] * f[2 * self.n_modes - 2]))
        else:
            fc = float(band_hz)
        return fc if 0.0 < fc < 0.4 / self.dt else None

    # ------------------------------------------------------------------ model and simulation
    def params_for(self, z_phys: NDArray[np.float64]) -> ArmParams:
        """The parameter set with p_i = p_i,0 exp(z_i) for the fitted keys."""
        ov = {k: float(p * math.exp(z)) for k, p, z in zip(self.keys, self.p0, z_phys, strict=True)}
        d = self.base.as_dict() | ov | {"n_modes": self.n_modes}
        return load_params(None, overrides=d)

    def model(self, z_phys: NDArray[np.float64]) -> FlexArmModel:
        """The shared model with the parameters of ``z_phys``."""
        return FlexArmModel(self.params_for(z_phys), n_modes=self.n_modes)

    def simulate(self, model: FlexArmModel, X0: NDArray[np.float64]) -> NDArray[np.float64]:
        """Outputs (B, S+1, 4) of every segment from its state X0 (B, n_x) under the recorded torques."""
        X = np.array(X0, dtype=float)
        out = np.empty((self.B, self.S + 1, 4))
        out[:, 0] = model.observe(X)
        for s in range(self.S):
            X = model.step(X, self.F[:, s], substeps=self.substeps)
            out[:, s + 1] = model.observe(X)
        return out

    def initial_states(self, model: FlexArmModel) -> NDArray[np.float64]:
        """Each segment's first state from its data: θ and strain at k0, their rates by a local quadratic."""
        n_fit = min(self.S, 12)
        tt = np.arange(n_fit) * self.dt
        A = np.stack([np.ones(n_fit), tt, tt**2], axis=1)
        coef = np.linalg.lstsq(A, self.Y[:, :n_fit].transpose(1, 0, 2).reshape(n_fit, -1), rcond=None)[0]
        val = coef[0].reshape(self.B, 4)
        rate = coef[1].reshape(self.B, 4)
        C = model.terms.C
        Cu = C[:2, model.idx_u]  # strain = Cu u (eq. 6)
        Cdu_pinv = np.linalg.pinv(Cu)
        X0 = np.zeros((self.B, self.n_x))
        X0[:, model.idx_theta] = val[:, 2:]
        X0[:, model.idx_dtheta] = rate[:, 2:]
        X0[:, model.idx_u] = val[:, :2] @ Cdu_pinv.T
        X0[:, model.idx_du] = rate[:, :2] @ Cdu_pinv.T
        return X0

    # ------------------------------------------------------------------ least squares
    def split(self, z: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(ln(p / p0) of the keys, the segments' first states (B, n_x)) of the unknowns ``z``."""
        p = len(self.keys)
        return z[:p], z[p:].reshape(self.B, self.n_x)

    def residuals(self, z: NDArray[np.float64]) -> NDArray[np.float64]:
        """Weighted output errors (Y_sim - Y) / σ, by segment, sample and channel."""
        zp, X0 = self.split(z)
        self.nfev += 1
        with np.errstate(all="ignore"):
            r = (self.simulate(self.model(zp), X0) - self.Y) / self.sigma
            r = np.where(np.isfinite(r), r, 1e6)  # a diverged trial step: large, finite
            if self._sos is not None:  # frequency weighting: the band above band_hz counts w times
                from scipy.signal import sosfiltfilt

                low = sosfiltfilt(self._sos, r, axis=1)
                r = low + self.high_band_weight * (r - low)
        r = r.reshape(-1)
        self.best = min(self.best, float(np.sqrt(np.mean(r**2))))
        if self.progress is not None and self.nfev % 50 == 0:
            self.progress(
                f"identify: {self.nfev} model evaluations, {time.monotonic() - self._t0:.0f} s, "
                f"best weighted residual RMS {self.best:.3f} (1 = the sensor noise)"
            )
        return r

    def sparsity(self) -> Any:
        """The Jacobian's pattern: dense parameter columns, one block of columns per segment."""
        from scipy.sparse import lil_matrix

        p, m_seg = len(self.keys), (self.S + 1) * 4
        J = lil_matrix((self.B * m_seg, p + self.B * self.n_x), dtype=np.int8)
        J[:, :p] = 1
        for b in range(self.B):
            J[b * m_seg : (b + 1) * m_seg, p + b * self.n_x : p + (b + 1) * self.n_x] = 1
        return J.tocsr()


def _fit(prob: OutputErrorProblem, z0: NDArray[np.float64], free_params: bool, max_nfev: int) -> Any:
    from scipy.optimize import least_squares

    p = len(prob.keys)
    if free_params:  # ln(p / p0) within ±ln(LOG_BOUND): a parameter the data cannot see stops there
        lo = np.concatenate([np.full(p, -math.log(LOG_BOUND)), np.full(len(z0) - p, -np.inf)])
        return least_squares(
            prob.residuals, z0, jac_sparsity=prob.sparsity(), x_scale="jac", method="trf",
            bounds=(lo, -lo), max_nfev=max_nfev, xtol=1e-10, ftol=1e-10, tr_solver="lsmr",
        )  # fmt: skip

    # the segments' states alone, the parameters held (a good start; the nominal residual)
    def res_states(zs: NDArray[np.float64]) -> NDArray[np.float64]:
        return prob.residuals(np.concatenate([z0[:p], zs]))

    from scipy.sparse import csr_matrix

    sp = csr_matrix(prob.sparsity()[:, p:])
    r = least_squares(
        res_states, z0[p:], jac_sparsity=sp, x_scale="jac", method="trf", max_nfev=max_nfev, tr_solver="lsmr"
    )
    r.x = np.concatenate([z0[:p], r.x])
    return r


def _correlation_inflation(r: NDArray[np.float64], B: int, max_lag: int = 200) -> float:
    """1 + 2 Σ ρ_k of the residuals (per segment and channel, averaged) over the lags where ρ > 0."""
    R = r.reshape(B, -1, 4)
    R = R - R.mean(axis=1, keepdims=True)
    var = np.mean(R**2)
    if var <= 0:
        return 1.0
    tau = 1.0
    for k in range(1, min(max_lag, R.shape[1] - 1)):
        rho = float(np.mean(R[:, k:] * R[:, :-k]) / var)
        if rho <= 0.0:
            break
        tau += 2.0 * rho
    return tau


def identify(
    base: ArmParams,
    records: Sequence[Record],
    keys: Sequence[str] = DEFAULT_KEYS,
    n_modes: int | None = None,
    segment_s: float = 0.5,
    max_nfev: int = 60,
    progress: Callable[[str], None] | None = None,
    band_hz: float | str | None = "auto",
    high_band_weight: float = HIGH_BAND_WEIGHT,
) -> IdentificationResult:
    """Fit ``keys`` of ``base`` to ``records`` (module docstring); ``n_modes``: the model's N (base's)."""
    t0 = time.monotonic()
    prob = OutputErrorProblem(
        base, keys, records, n_modes=n_modes, segment_s=segment_s, band_hz=band_hz,
        high_band_weight=high_band_weight,
    )  # fmt: skip
    prob.progress = progress
    p = len(prob.keys)
    X0 = prob.initial_states(prob.nominal_model)
    z0 = np.concatenate([np.zeros(p), X0.reshape(-1)])
    if progress:
        progress(
            f"identify: {prob.B} segments of {prob.S * prob.dt:.2f} s, N = {prob.n_modes}, "
            f"{p} parameters + {prob.B * prob.n_x} segment states, RK4 x {prob.substeps} per sample"
            + (
                f", output errors above {prob.band_hz:.1f} Hz weighted x{prob.high_band_weight:g}"
                if prob._sos is not None
                else ""
            )
        )
    start = _fit(prob, z0, free_params=False, max_nfev=max_nfev)
    y_nom = prob.simulate(prob.nominal_model, start.x[p:].reshape(prob.B, prob.n_x))
    res = _fit(prob, start.x, free_params=True, max_nfev=max_nfev)
    m, n = res.fun.size, res.x.size
    s2 = float(res.fun @ res.fun) / max(1, m - n)
    tau = _correlation_inflation(res.fun, prob.B)
    J = res.jac
    JtJ = (J.T @ J).toarray() if hasattr(J, "toarray") else J.T @ J
    try:
        cov = np.linalg.pinv(JtJ)[:p, :p] * s2 * tau
    except np.linalg.LinAlgError:
        cov = np.full((p, p), np.nan)
    zp = res.x[:p].copy()
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    at_bound = np.abs(zp) >= math.log(LOG_BOUND) * (1 - 1e-6)
    seen = ~at_bound & np.isfinite(sd) & (np.exp(2 * 1.96 * sd) <= UNIDENTIFIABLE_SPAN)
    fitted = zp.copy()
    zp[~seen] = 0.0  # a parameter the data does not determine keeps its nominal value
    est = prob.p0 * np.exp(zp)
    ci = {
        k: (float(e * math.exp(-1.96 * s)), float(e * math.exp(1.96 * s)))
        for k, e, s in zip(prob.keys, prob.p0 * np.exp(fitted), sd, strict=True)
    }
    ident = prob.params_for(zp)
    model = FlexArmModel(ident, n_modes=prob.n_modes)
    y_sim = prob.simulate(model, res.x[p:].reshape(prob.B, prob.n_x))
    pick = sorted({0, prob.B // 2, prob.B - 1})
    examples = [
        {
            "record": prob.where[b][0],
            "k0": int(prob.where[b][1]),
            "measured": prob.Y[b],
            "simulated": y_sim[b],
        }
        for b in pick
    ]
    return IdentificationResult(
        keys=prob.keys,
        nominal={k: float(v) for k, v in zip(prob.keys, prob.p0, strict=True)},
        estimate={k: float(v) for k, v in zip(prob.keys, est, strict=True)},
        ci95=ci,
        identifiable={k: bool(v) for k, v in zip(prob.keys, seen, strict=True)},
        params=ident,
        n_modes=prob.n_modes,
        noise_std=prob.sigma,
        residual_rms=np.sqrt(np.mean((y_sim - prob.Y) ** 2, axis=(0, 1))),  # unfiltered
        residual_rms_nominal=np.sqrt(np.mean((y_nom - prob.Y) ** 2, axis=(0, 1))),
        frequencies_nominal_hz=prob.nominal_model.natural_frequencies(),
        frequencies_hz=model.natural_frequencies(),
        correlation_inflation=tau,
        band_hz=prob.band_hz if prob._sos is not None else None,
        segments=prob.B,
        samples=prob.B * (prob.S + 1),
        nfev=prob.nfev,
        wall_s=time.monotonic() - t0,
        success=bool(res.success),
        message=str(res.message),
        examples=examples,
    )


def parameter_overrides(result: IdentificationResult) -> Mapping[str, float]:
    """The identified values as ``arm_params.yaml`` overrides."""
    return dict(result.estimate)
