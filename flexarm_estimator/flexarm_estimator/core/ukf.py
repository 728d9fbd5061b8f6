# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Unscented Kalman filter of Sawada et al., section 3 (eqs. 18-33), with batched propagation.

The filter estimates the state v of eq. (11) of the collision-free model (14)
from y(k) = C v(k) + η(k) (eqs. 13, 16). The machinery is filterpy's
(``JulierSigmaPoints`` weights W_i of eqs. 19, 21, 23, and the update of
``UnscentedKalmanFilter``), with one change for speed: all 2n+1 sigma points
are propagated in ONE vectorised ``model.step`` call (eq. 24) instead of one
``fx`` call per point. ``test_ukf_equivalence.py`` shows that the results equal
stock filterpy's to rounding.

Decisions (see ``docs/design.md`` and the package README section of the report):

* κ (eq. 19) defaults to 0. With n = 4N + 4 = 12 the textbook choice
  κ = 3 − n gives W0 = −3: eq. (26) is then a difference of outer products and
  P(k+1|k) can lose definiteness. Any κ ≥ 0 keeps every weight ≥ 0, so (26) is a
  sum of positive semidefinite terms plus Q_d and P(k+1|k) is positive
  definite by construction. Among those, κ = 0 is closest to the Gaussian
  fourth-moment match n + κ = 3 (the per-axis kurtosis error is n + κ − 3), and
  it is the third-degree spherical cubature rule (Arasaratnam & Haykin 2009).
* Eqs. (27)-(30) are evaluated, as filterpy does, on sigma points redrawn from
  (v̂(k+1|k), P(k+1|k)) ("redraw"). Read literally, the paper uses the
  propagated points X_i(k+1|k) ("propagated"), which leaves the process noise
  G W Gᵀ of (26) out of P_yy and P_vy; the filter is then overconfident (its NIS
  is too large). Both are available.
* Q_d = G W Gᵀ Δt with G = I (design.md) comes from ``model.process_noise_cov()``,
  V from ``model.observation_noise_cov()``.
* P is symmetrised after every predict and update. When the Cholesky factor of
  (n + κ) P fails (P not numerically positive definite), P is repaired by
  eigenvalue clipping: P ← U diag(max(λ_i, λ_floor)) Uᵀ with
  λ_floor = max(``min_eigenvalue``, 1e-12 · max λ_i); repairs are counted.
* A predict or update whose result is not finite is rolled back (the previous
  estimate is kept) and counted in ``numerical_failures``; the filter never
  holds NaN.
* ``implementation="compiled"`` (the default where it applies: a flexarm_sim
  ``FlexArmModel`` with its numba kernels) runs predict and update as compiled
  calls (``ukf_compiled.py``: sigma points, Cholesky, RK4 of all points, moments,
  gain, all in numba), with the same arithmetic and the same semantics (repair,
  roll-back, counters, ``UpdateResult``); ``"python"`` is the numpy/filterpy path.
  ``test_ukf_compiled.py`` compares both with stock filterpy.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from filterpy.kalman import JulierSigmaPoints
from scipy.linalg import lapack

#: Default κ of eq. (19) (see the module docstring for why 0).
DEFAULT_KAPPA = 0

#: Where eqs. (27)-(30) take their sigma points from.
UPDATE_POINTS = ("redraw", "propagated")

_F64 = np.dtype(np.float64)

#: ``FlexArmUKF(implementation=...)``: "auto" = "compiled" where it applies, else "python".
IMPLEMENTATIONS = ("auto", "compiled", "python")


class FilterModel(Protocol):
    """What the filter needs of ``flexarm_sim.core.model.FlexArmModel``."""

    n_state: int
    dt: float
    C: np.ndarray

    def step(self, v: np.ndarray, f: np.ndarray, dt: float | None = None) -> np.ndarray:
        """One RK4 step of the collision-free model, batched over leading axes of v."""
        ...

    def process_noise_cov(self, dt: float | None = None) -> np.ndarray:
        """Q_d = G W Gᵀ Δt."""
        ...

    def observation_noise_cov(self) -> np.ndarray:
        """V of eq. (29)."""
        ...


class FilterError(ValueError):
    """A bad argument of the filter (size, finiteness, κ)."""


@dataclass(slots=True)  # not frozen: 4x cheaper to build, once per sample
class UpdateResult:
    """What one measurement update (eqs. 27-33) produced at sample k.

    Attributes
    ----------
    k : sample index of y(k).
    x : a-posteriori estimate v̂(k|k), eq. (31).
    P : a-posteriori covariance P(k|k), eq. (32).
    x_prior : v̂(k|k−1) (eq. 25), or v̂0 at the first sample.
    y_pred : predicted observation ŷ(k|k−1), eq. (28).
    innovation : ν = y(k) − ŷ(k|k−1).
    S : innovation covariance P_yy(k|k−1), eq. (29).
    gain : Kalman gain K(k), eq. (33), shape (n, m).
    residual : the paper's μ(k) = y(k) − C v̂(k|k), eq. (34).
    r : the paper's collision detection function r(k) = μᵀμ, eq. (36).
    nis : normalised innovation squared νᵀ P_yy⁻¹ ν (χ²_m when collision-free).
    predicted : False for the first sample (update only from v̂0, P0).

    """

    k: int
    x: np.ndarray
    P: np.ndarray
    x_prior: np.ndarray
    y_pred: np.ndarray
    innovation: np.ndarray
    S: np.ndarray
    gain: np.ndarray
    residual: np.ndarray
    r: float
    nis: float
    predicted: bool


def _as_vector(value: Any, size: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (size,):
        raise FilterError(f"{name}: expected {size} values, got shape {np.shape(value)}")
    if not np.all(np.isfinite(arr)):
        raise FilterError(f"{name}: values must be finite, got {arr}")
    return arr


def _fast_vector(value: Any, size: int, name: str) -> np.ndarray:
    """``_as_vector`` for the per-sample inputs (cheap finiteness test; an overflowing sum: the full one)."""
    if type(value) is np.ndarray and value.dtype is _F64 and value.shape == (size,):
        if math.isfinite(sum(value.tolist())):
            return value
    return _as_vector(value, size, name)


def _as_matrix(value: Any, size: int, name: str, *, require_pd: bool = True) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(size)
    elif arr.ndim == 1:
        if arr.shape != (size,):
            raise FilterError(f"{name}: expected a diagonal of {size} values, got {arr.shape}")
        arr = np.diag(arr)
    if arr.shape != (size, size):
        raise FilterError(f"{name}: expected shape ({size}, {size}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise FilterError(f"{name}: entries must be finite")
    arr = 0.5 * (arr + arr.T)
    if require_pd and lapack.dpotrf(arr, lower=1)[1] != 0:
        raise FilterError(f"{name}: must be symmetric positive definite")
    return arr


@functools.cache
def _compiled_module() -> Any:
    """``ukf_compiled`` (imported once per process), or None where numba cannot be imported."""
    try:
        from . import ukf_compiled
    except Exception as exc:  # ImportError, or numba refusing this numpy
        warnings.warn(f"flexarm_estimator: compiled UKF unavailable ({exc}); using numpy", stacklevel=4)
        return None
    return ukf_compiled


def _compiled_path(ukf: FlexArmUKF) -> Any:
    """``ukf_compiled.CompiledPath`` for this filter, or None where it does not apply."""
    mod = _compiled_module()
    return None if mod is None else mod.CompiledPath.create(ukf)


class FlexArmUKF:
    """UKF of eqs. (18)-(33) for the collision-free flexible-arm model (14).

    Parameters
    ----------
    model : a ``FlexArmModel`` (``n_state``, ``dt``, ``C``, batched ``step``).
    kappa : integer κ of eqs. (19)-(23); n + κ must be positive.
    v0 : initial estimate v̂0 (default: zeros).
    P0 : initial covariance: (n, n) matrix, diagonal (n,) or scalar (default 1e-6 I).
    Q : process noise covariance Q_d per sample of eq. (26) (default ``model.process_noise_cov()``).
    V : observation noise covariance of eq. (29) (default ``model.observation_noise_cov()``).
    update_points : ``"redraw"`` (filterpy, default) or ``"propagated"`` (paper read literally).
    min_eigenvalue : absolute eigenvalue floor of the covariance repair (units of state²).
    implementation : ``"auto"`` (default: compiled where it applies), ``"compiled"`` (numba
        kernels of ``ukf_compiled``; FilterError where they do not apply: not a flexarm_sim
        ``FlexArmModel``, numba unavailable or disabled by FLEXARM_SIM_NO_NUMBA) or ``"python"``
        (numpy/filterpy). The attribute ``implementation`` says which one runs.

    """

    def __init__(
        self,
        model: FilterModel,
        kappa: int = DEFAULT_KAPPA,
        v0: Any = None,
        P0: Any = None,
        Q: Any = None,
        V: Any = None,
        *,
        update_points: str = "redraw",
        min_eigenvalue: float = 1e-15,
        implementation: str = "auto",
    ) -> None:
        self.model = model
        n = int(model.n_state)
        self.n = n
        C = np.asarray(model.C, dtype=float)
        if C.ndim != 2 or C.shape[1] != n:
            raise FilterError(f"model.C: expected shape (m, {n}), got {C.shape}")
        self.C = C
        self.m = C.shape[0]
        if isinstance(kappa, bool) or int(kappa) != kappa:
            raise FilterError(f"kappa: must be an integer (eq. 19), got {kappa!r}")
        kappa = int(kappa)
        if n + kappa <= 0:
            raise FilterError(f"kappa: n + kappa must be positive, got n={n}, kappa={kappa}")
        self.kappa = kappa
        if update_points not in UPDATE_POINTS:
            raise FilterError(f"update_points: expected one of {UPDATE_POINTS}, got {update_points!r}")
        self.update_points = update_points
        if not (np.isfinite(min_eigenvalue) and min_eigenvalue > 0.0):
            raise FilterError(f"min_eigenvalue: must be positive, got {min_eigenvalue}")
        self.min_eigenvalue = float(min_eigenvalue)
        # Weights W_i of eqs. (19), (21), (23): filterpy's Julier points.
        self.points = JulierSigmaPoints(n, kappa=kappa)
        self.Wm = np.asarray(self.points.Wm, dtype=float)
        self.Wc = np.asarray(self.points.Wc, dtype=float)
        self._Wc_col = self.Wc[:, None]
        self._scale = float(n + kappa)
        self.Q = _as_matrix(model.process_noise_cov() if Q is None else Q, n, "Q", require_pd=False)
        self.V = _as_matrix(model.observation_noise_cov() if V is None else V, self.m, "V")
        self.v0 = np.zeros(n) if v0 is None else _as_vector(v0, n, "v0")
        self.P0 = 1e-6 * np.eye(n) if P0 is None else _as_matrix(P0, n, "P0")
        self.covariance_repairs = 0
        self.numerical_failures = 0
        if implementation not in IMPLEMENTATIONS:
            raise FilterError(f"implementation: expected one of {IMPLEMENTATIONS}, got {implementation!r}")
        self._fast = None if implementation == "python" else _compiled_path(self)
        if implementation == "compiled" and self._fast is None:
            raise FilterError(
                "implementation: the compiled UKF does not apply to this model (see the docstring)"
            )
        self.implementation = "python" if self._fast is None else "compiled"
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self, v0: Any = None, P0: Any = None) -> None:
        """Re-initialise v̂ and P (to v0, P0 if given, else the constructor's); next step is update-only."""
        if v0 is not None:
            self.v0 = _as_vector(v0, self.n, "v0")
        if P0 is not None:
            self.P0 = _as_matrix(P0, self.n, "P0")
        self.x = self.v0.copy()
        self.P = self.P0.copy()
        self.k = -1  # index of the sample the estimate refers to; -1 = before the first sample
        self._sigmas_f: np.ndarray | None = None  # X_i(k+1|k) of the last predict
        self._has_prior = False

    @property
    def initialized(self) -> bool:
        """True once the first sample was processed."""
        return self.k >= 0

    # ---------------------------------------------------------- sigma points
    def _factor(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Lower Cholesky factor L of (n + κ) P (L Lᵀ = (n + κ) P, eq. 20) and the P it factors.

        If P is not numerically positive definite it is repaired first (a new array).
        """
        L, info = lapack.dpotrf(self._scale * P, lower=1, clean=1)
        if info != 0:
            P = self._repair(P)
            L, info = lapack.dpotrf(self._scale * P, lower=1, clean=1)
            if info != 0:  # pragma: no cover - clipping guarantees definiteness
                raise np.linalg.LinAlgError("covariance repair failed")
        return L, P

    def _repair(self, P: np.ndarray) -> np.ndarray:
        """Eigenvalue clipping of a symmetric P to the floor λ_floor (counted)."""
        self.covariance_repairs += 1
        w, U = np.linalg.eigh(0.5 * (P + P.T))
        floor = max(self.min_eigenvalue, 1e-12 * float(np.max(np.abs(w))))
        w = np.maximum(w, floor)
        Pr = (U * w) @ U.T
        return 0.5 * (Pr + Pr.T)

    def _sigma_points(self, x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        L, P = self._factor(P)
        n = self.n
        sig = np.empty((2 * n + 1, n))
        sig[0] = x
        Lt = L.T  # row i = column i of L
        np.add(x, Lt, out=sig[1 : n + 1])
        np.subtract(x, Lt, out=sig[n + 1 :])
        return sig, P

    def sigma_points(self, x: Any, P: Any) -> np.ndarray:
        """Sigma points X_i (rows, 2n+1 of them, filterpy's order) of eqs. (18), (20), (22).

        A P that is not numerically positive definite is repaired (eigenvalue
        clipping, counted in ``covariance_repairs``) before it is factored.
        """
        x = _as_vector(x, self.n, "x")
        P = _as_matrix(P, self.n, "P", require_pd=False)
        return self._sigma_points(x, P)[0]

    # --------------------------------------------------------------- predict
    def predict(self, f: Any, dt: float | None = None) -> None:
        """Time update k → k+1 with the torque f(k) (N·m) applied over the interval (eqs. 18-26).

        All 2n+1 sigma points go through ONE batched ``model.step`` call (eq. 24).
        """
        if self.k < 0:
            raise RuntimeError("predict() before the first sample: k = 0 is update-only")
        f = _fast_vector(f, 2, "f")
        if self._fast is not None:
            return self._fast.predict(self, f, dt)  # the same, compiled (ukf_compiled.py)
        sig, self.P = self._sigma_points(self.x, self.P)  # eqs. (18), (20), (22)
        sig_f = self.model.step(sig, f) if dt is None else self.model.step(sig, f, dt)  # eq. (24)
        x = self.Wm @ sig_f  # eq. (25)
        d = sig_f - x
        P = (d.T * self.Wc) @ d + self.Q  # eq. (26)
        P += P.T
        P *= 0.5
        if not math.isfinite(float(x.sum()) + float(P.sum())):
            self.numerical_failures += 1
            raise FloatingPointError("UKF predict produced non-finite values; estimate kept")
        self.x, self.P = x, P
        self._sigmas_f = sig_f
        self._has_prior = True
        self.k += 1

    # ---------------------------------------------------------------- update
    def update(self, y: Any) -> UpdateResult:
        """Measurement update with y(k) (eqs. 27-33) and the paper's residual (34)-(36).

        With ``update_points="redraw"`` the sums (27)-(30) over sigma points redrawn
        from (v̂(k|k−1), P(k|k−1)) are evaluated in closed form, which is exact
        because C is linear: ŷ = C v̂, P_yy = C P Cᵀ + V, P_vy = P Cᵀ (the test
        compares with filterpy's sums). ``"propagated"`` sums over X_i(k|k−1).
        """
        y = _fast_vector(y, self.m, "y")
        first = self.k < 0
        if not first and not self._has_prior:
            raise RuntimeError("update() twice for the same sample: call predict() first")
        if self._fast is not None:
            return self._fast.update(self, y, first)  # the same, compiled (ukf_compiled.py)
        x_prior, P_prior = self.x, self.P
        C = self.C
        if self.update_points == "redraw" or first:
            Pxy = P_prior @ C.T  # eq. (30), exact for linear C
            y_pred = C @ x_prior  # eqs. (27)-(28)
            S = C @ Pxy + self.V  # eq. (29)
        else:
            sig = self._sigmas_f  # paper read literally: X_i(k|k−1)
            Ys = sig @ C.T  # eq. (27)
            y_pred = self.Wm @ Ys  # eq. (28)
            WdY = (Ys - y_pred) * self._Wc_col
            S = (Ys - y_pred).T @ WdY + self.V  # eq. (29)
            Pxy = (sig - x_prior).T @ WdY  # eq. (30)
        S = 0.5 * (S + S.T)
        cS, info = lapack.dpotrf(S, lower=1)
        if info != 0:
            self.numerical_failures += 1
            raise FloatingPointError("P_yy is not positive definite; estimate kept")
        KT = lapack.dpotrs(cS, Pxy.T, lower=1)[0]  # Kᵀ = P_yy⁻¹ P_vyᵀ, eq. (33)
        nu = y - y_pred
        x = x_prior + nu @ KT  # eq. (31)
        P = P_prior - Pxy @ KT  # eq. (32): K P_yy Kᵀ = P_vy Kᵀ
        P += P.T
        P *= 0.5
        nis = float(nu @ lapack.dpotrs(cS, nu, lower=1)[0])
        if not math.isfinite(float(x.sum()) + float(P.sum()) + nis):
            self.numerical_failures += 1
            raise FloatingPointError("UKF update produced non-finite values; estimate kept")
        if first:
            self.k = 0
        self.x, self.P = x, P
        self._has_prior = False
        mu = y - C @ x  # eq. (34)
        return UpdateResult(
            k=self.k,
            x=x,
            P=P,
            x_prior=x_prior,
            y_pred=y_pred,
            innovation=nu,
            S=S,
            gain=KT.T,
            residual=mu,
            r=float(mu @ mu),  # eq. (36)
            nis=nis,
            predicted=not first,
        )

    def step(self, y: Any, f: Any = None) -> UpdateResult:
        """Process sample k: predict k−1 → k with the applied torque f(k−1), then update with y(k).

        The first call is update-only from v̂0, P0 (f is ignored).
        """
        if self.initialized:
            if f is None:
                raise FilterError("f: the torque applied over [t_{k-1}, t_k) is required after k = 0")
            if self._fast is not None:  # predict + update in one compiled call
                f = _fast_vector(f, 2, "f")
                try:
                    y = _fast_vector(y, self.m, "y")
                except FilterError:
                    self._fast.predict(self, f, None)  # as predict(f); update(y) would
                    raise
                return self._fast.step(self, y, f)
            self.predict(f)
        return self.update(y)
