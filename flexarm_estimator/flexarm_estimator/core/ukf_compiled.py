# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The compiled path of ``FlexArmUKF`` (``implementation="compiled"``): glue to ``ukf_kernels``.

``FlexArmUKF.predict`` / ``update`` / ``step`` validate their inputs and hand them to a
:class:`CompiledPath`, which runs the numba kernels (eqs. 18-36 in one or two compiled calls)
and keeps the semantics of the Python path: the eigenvalue-clipping repair of P
(``FlexArmUKF._repair``, counted) when the Cholesky factor of (n + κ) P fails, the roll-back of a
non-finite predict or update (counted in ``numerical_failures``), ``UpdateResult`` with new
arrays at every sample, and ``x``, ``P``, ``Q``, ``V`` read from the filter at every call (the
estimator assigns ``P`` and ``V``).

The kernels are compiled with numba's ``cache=True``; the first filter of a process (per N)
loads or compiles them (:func:`ensure_ready`) and checks the compiled RK4 of the sigma points
against ``model.step`` (a stale cache after a change of flexarm_sim's ``_fast.py`` is compiled
again and rewritten).
"""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import ukf_kernels as _k
from .ukf import UpdateResult

__all__ = ["CompiledPath", "compile_seconds", "ensure_ready", "model_kernel"]

_F64 = np.dtype(np.float64)
_NAMES = ("x", "P", "Q", "V", "C", "Wm", "Wc")
#: The kernels in use: (predict, update, step) of ``ukf_kernels``.
_KERNELS: list = [_k.predict, _k.update, _k.step]
#: N (modes) whose kernels are compiled and checked in this process -> seconds it took.
_READY: dict[int, float] = {}


def model_kernel(model: Any) -> tuple[NDArray[np.float64], tuple] | None:
    """(packed constants, N tag) of a flexarm_sim ``FlexArmModel`` for ``_fast.rk4_batch``, or None.

    None where the compiled UKF does not apply: not a ``FlexArmModel`` (or its ``step``
    replaced), numba unavailable or disabled (``FLEXARM_SIM_NO_NUMBA``).
    """
    from flexarm_sim.core.model import FlexArmModel

    if not isinstance(model, FlexArmModel) or "step" in vars(model):
        return None
    if type(model).step is not FlexArmModel.step:  # a subclass with its own step
        return None
    return model.compiled_constants()


def compile_seconds(n_modes: int) -> float | None:
    """Seconds the first filter with ``n_modes`` spent compiling/loading and checking the kernels."""
    return _READY.get(int(n_modes))


def _valid(a: Any, shape: tuple, name: str) -> NDArray:
    """The array a as a C-contiguous, writeable float64 array of this shape (a itself when it is one)."""
    if not (type(a) is np.ndarray and a.dtype is _F64 and a.flags.carray):
        a = np.array(a, dtype=float, order="C")
    if a.shape != shape:
        from .ukf import FilterError

        raise FilterError(f"{name}: expected shape {shape}, got {a.shape}")
    return a


def _check(kern: list, ukf: Any, Pc: NDArray, nt: tuple) -> float:
    """Largest relative difference of the compiled X_i(k+1|k) (predict and step) from ``model.step``."""
    n, model = ukf.n, ukf.model
    x = 0.05 * np.sin(np.arange(1.0, n + 1.0))  # a fixed state off the rest pose, spread 1e-3
    P = 1e-6 * np.eye(n)
    shapes = ((n, n), (ukf.m, ukf.m), (ukf.m, n), (2 * n + 1,), (2 * n + 1,))
    cur = (ukf.Q, ukf.V, ukf.C, ukf.Wm, ukf.Wc)
    Q, V, C, Wm, Wc = (_valid(a, sh, nm) for a, sh, nm in zip(cur, shapes, _NAMES[2:], strict=True))
    sig = np.empty((2 * n + 1, n))
    L = np.linalg.cholesky(ukf._scale * P)
    sig[0] = x
    sig[1 : n + 1] = x + L.T
    sig[n + 1 :] = x - L.T
    ref = model.step(sig, np.array([0.3, -0.1]))
    worst = 0.0
    for use_step in (False, True):  # the argument types of CompiledPath's calls: those get compiled
        sf = np.empty_like(sig)
        xp, Pp = np.empty(n), np.empty((n, n))
        args = (Wm, Wc, ukf._scale, np.float64(0.3), np.float64(-0.1), float(model.dt), Pc, nt)
        if use_step:
            m = ukf.m
            y = C @ x
            outs = (np.empty(n), np.empty((n, n)), np.empty(m), np.empty(m), np.empty((m, m)))
            outs += (np.empty((n, m)), np.empty(m))
            kern[2](x, P, Q, V, C, *args, y, True, sf, xp, Pp, *outs)
            kern[1](xp, Pp, C, V, Wm, Wc, y, sf, False, *outs)
        else:
            kern[0](x, P, Q, *args, sf, xp, Pp)
        worst = max(worst, float(np.max(np.abs(sf - ref)) / np.max(np.abs(ref))))
    return worst


def ensure_ready(ukf: Any, Pc: NDArray, nt: tuple) -> bool:
    """Compile or load the kernels for this N once per process and check them against ``model.step``."""
    N = len(nt)
    if N in _READY:
        return True
    t0 = time.perf_counter()
    if _check(_KERNELS, ukf, Pc, nt) > 1e-9:
        warnings.warn(
            "flexarm_estimator: the cached compiled UKF disagrees with model.step (stale numba cache "
            "after a change of flexarm_sim); compiling it again",
            stacklevel=3,
        )
        _k.recompile()
        _KERNELS[:] = [_k.predict, _k.update, _k.step]
        if _check(_KERNELS, ukf, Pc, nt) > 1e-9:  # pragma: no cover - would be a bug of the kernels
            warnings.warn(
                "flexarm_estimator: compiled UKF disagrees with model.step; using numpy", stacklevel=3
            )
            return False
    _READY[N] = time.perf_counter() - t0
    return True


class CompiledPath:
    """Runs predict / update / step of one ``FlexArmUKF`` through the compiled kernels.

    The filter's x, P, Q, V, C, Wm, Wc are read at every call (the estimator assigns P and V) and
    passed as they are when they are C-contiguous, writeable float64 arrays of the right shape;
    others are copied (a read-only one's copy, e.g. of ``model.C``, is kept while the attribute
    holds it).
    """

    def __init__(self, ukf: Any, Pc: NDArray, nt: tuple) -> None:
        n, m = ukf.n, ukf.m
        self.Pc, self.nt = Pc, nt
        self.kern = _KERNELS  # the shared list: a recompile reaches every filter
        self._sf = (np.empty((2 * n + 1, n)), np.empty((2 * n + 1, n)))  # X_i(k+1|k), double-buffered
        self._Pp = np.empty((n, n))  # P(k|k−1) of step(): kept only when its update fails
        self._shapes = ((n,), (n, n), (n, n), (m, m), (m, n), (2 * n + 1,), (2 * n + 1,))
        self._n, self._m, self._nn, self._mm, self._nm = n, m, (n, n), (m, m), (n, m)
        self._xP: tuple = (None, None)  # the x, P the filter got from us (valid as they are)
        self._src: tuple = (None,) * 5  # the filter's Q, V, C, Wm, Wc last validated
        self._use: tuple = ()  # and the arrays the kernels get for them

    @classmethod
    def create(cls, ukf: Any) -> CompiledPath | None:
        """The compiled path for this filter, or None where it does not apply."""
        mk = model_kernel(ukf.model)
        if mk is None or not ensure_ready(ukf, *mk):
            return None
        return cls(ukf, *mk)

    def _arrays(self, ukf: Any) -> tuple:
        """(x, P, Q, V, C, Wm, Wc) for the kernels."""
        x, P = ukf.x, ukf.P
        if x is not self._xP[0] or P is not self._xP[1]:
            x = _valid(x, self._shapes[0], "x")
            P = _valid(P, self._shapes[1], "P")
        cur = (ukf.Q, ukf.V, ukf.C, ukf.Wm, ukf.Wc)
        src = self._src
        if (
            cur[0] is src[0]
            and cur[1] is src[1]
            and cur[2] is src[2]
            and cur[3] is src[3]
            and cur[4] is src[4]
        ):
            return (x, P, *self._use)
        use = tuple(_valid(a, sh, nm) for a, sh, nm in zip(cur, self._shapes[2:], _NAMES[2:], strict=True))
        if all(
            a is b or (type(a) is np.ndarray and not a.flags.writeable) for a, b in zip(cur, use, strict=True)
        ):
            self._src, self._use = cur, use
        return (x, P, *use)

    def _sigma_buffer(self, ukf: Any) -> NDArray:
        """The X_i(k+1|k) buffer the last successful predict did not write."""
        a, b = self._sf
        return b if ukf._sigmas_f is a else a

    def _predict_failed(self, st: int) -> None:
        if st == _k.CHOLESKY_FAILED:  # pragma: no cover - clipping guarantees definiteness
            raise np.linalg.LinAlgError("covariance repair failed")
        raise FloatingPointError("UKF predict produced non-finite values; estimate kept")

    def _update_failed(self, ukf: Any, su: int) -> None:
        ukf.numerical_failures += 1
        if su == _k.CHOLESKY_FAILED:
            raise FloatingPointError("P_yy is not positive definite; estimate kept")
        raise FloatingPointError("UKF update produced non-finite values; estimate kept")

    # ------------------------------------------------------------------ predict, eqs. (18)-(26)
    def predict(self, ukf: Any, f: NDArray, dt: float | None) -> None:
        """``FlexArmUKF.predict`` with a validated torque f (eqs. 18-26)."""
        x, P, Q, V, C, Wm, Wc = self._arrays(ukf)
        h = float(ukf.model.dt if dt is None else dt)
        sf = self._sigma_buffer(ukf)
        xo, Po = np.empty(self._n), np.empty(self._nn)
        args = (Wm, Wc, ukf._scale, f[0], f[1], h, self.Pc, self.nt, sf, xo, Po)
        st = self.kern[0](x, P, Q, *args)
        if st == _k.CHOLESKY_FAILED:  # P not numerically positive definite: repair (counted), eq. (20)
            P = ukf.P = ukf._repair(P)
            st = self.kern[0](x, P, Q, *args)
        if st != _k.OK:
            if st == _k.NOT_FINITE:
                ukf.numerical_failures += 1
            self._predict_failed(st)
        ukf.x, ukf.P, ukf._sigmas_f = xo, Po, sf
        ukf._has_prior = True
        ukf.k += 1
        self._xP = (xo, Po)

    # ------------------------------------------------------------------ update, eqs. (27)-(36)
    def update(self, ukf: Any, y: NDArray, first: bool) -> UpdateResult:
        """``FlexArmUKF.update`` with a validated y (eqs. 27-36)."""
        x, P, Q, V, C, Wm, Wc = self._arrays(ukf)
        if not y.flags.carray:
            y = np.array(y)
        propagated = ukf.update_points == "propagated" and not first
        sig = ukf._sigmas_f if propagated else self._sf[0]
        n, m = self._n, self._m
        xo, Po, yp, nu, mu = np.empty(n), np.empty(self._nn), np.empty(m), np.empty(m), np.empty(m)
        S, K = np.empty(self._mm), np.empty(self._nm)
        su, nis, r = self.kern[1](x, P, C, V, Wm, Wc, y, sig, propagated, xo, Po, yp, nu, S, K, mu)
        if su != _k.OK:
            self._update_failed(ukf, su)
        if first:
            ukf.k = 0
        ukf.x, ukf.P = xo, Po
        ukf._has_prior = False
        self._xP = (xo, Po)
        return UpdateResult(ukf.k, xo, Po, x, yp, nu, S, K, mu, r, nis, not first)

    # ------------------------------------------------------------------ one sample
    def step(self, ukf: Any, y: NDArray, f: NDArray) -> UpdateResult:
        """Predict with f, then update with y (both validated), in one compiled call (eqs. 18-36)."""
        x, P, Q, V, C, Wm, Wc = self._arrays(ukf)
        if not y.flags.carray:
            y = np.array(y)
        a, b = self._sf
        sf = b if ukf._sigmas_f is a else a
        n, m = self._n, self._m
        xp, Pp, xo, Po = np.empty(n), self._Pp, np.empty(n), np.empty(self._nn)
        yp, nu, mu, S, K = np.empty(m), np.empty(m), np.empty(m), np.empty(self._mm), np.empty(self._nm)
        args = (Wm, Wc, ukf._scale, f[0], f[1], float(ukf.model.dt), self.Pc, self.nt, y)
        propagated = ukf.update_points == "propagated"
        kern = self.kern[2]
        sp, su, nis, r = kern(x, P, Q, V, C, *args, propagated, sf, xp, Pp, xo, Po, yp, nu, S, K, mu)
        if sp == _k.CHOLESKY_FAILED:  # repair P (counted) and run the sample again, eq. (20)
            P = ukf.P = ukf._repair(P)
            sp, su, nis, r = kern(x, P, Q, V, C, *args, propagated, sf, xp, Pp, xo, Po, yp, nu, S, K, mu)
        if sp != _k.OK:
            if sp == _k.NOT_FINITE:
                ukf.numerical_failures += 1
            self._predict_failed(sp)
        ukf._sigmas_f = sf
        ukf.k += 1
        if su != _k.OK:  # the predict stands (as predict(f); update(y) would leave it)
            ukf.x, ukf.P = xp, Pp.copy()
            ukf._has_prior = True
            self._xP = (xp, ukf.P)
            self._update_failed(ukf, su)
        ukf.x, ukf.P = xo, Po
        ukf._has_prior = False
        self._xP = (xo, Po)
        return UpdateResult(ukf.k, xo, Po, xp, yp, nu, S, K, mu, r, nis, True)
