# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Compiled (numba) UKF predict and update of ``FlexArmUKF`` (eqs. 18-33).

The same arithmetic as the Python/filterpy path of ``ukf.py``, in compiled calls:

* :func:`predict`: lower Cholesky factor of (n + κ) P (eq. 20), the 2n+1 sigma points in
  filterpy's order (eqs. 18, 20, 22), all of them through flexarm_sim's RK4 kernel
  (``_fast.rk4_batch``, eq. 24) inside the same compiled call, weighted mean (25),
  covariance (26) plus Q_d, symmetrised.
* :func:`update`: eqs. (27)-(33) ("redraw": the closed form for linear C; "propagated": the sums
  over X_i(k|k−1)), Cholesky of P_yy, gain, v̂(k|k), P(k|k) symmetrised, NIS, μ (34), r (36).
* :func:`step`: both in one call (``FlexArmUKF.step``).

The kernels never change their inputs: they write into the output arrays given and return a
status code, so the caller keeps the previous estimate when a result is not finite (roll-back)
and repairs P in Python (eigenvalue clipping, ``FlexArmUKF._repair``) when the Cholesky factor
fails.

Compiled with ``cache=True`` on first use (``ukf_compiled`` warms them up when the first filter
is built). numba's cache of these kernels does not notice a change of flexarm_sim's ``_fast.py``
(its RK4 kernel is compiled into them), so ``ukf_compiled`` checks the compiled predict against
``model.step`` once per process and N and, on a mismatch, compiles them again (:func:`recompile`,
which rewrites the cache). Python glue: ``ukf_compiled.py``.
"""

from __future__ import annotations

import math

import numpy as np
from flexarm_sim.core._fast import rk4_batch
from numba import njit
from numpy.typing import NDArray

__all__ = ["CHOLESKY_FAILED", "NOT_FINITE", "OK", "predict", "recompile", "step", "update"]

#: Status codes of the kernels.
OK, CHOLESKY_FAILED, NOT_FINITE = 0, 1, 2


# ------------------------------------------------------------------ small dense helpers
@njit(cache=True, fastmath=False)
def _cholesky(A: NDArray, scale: float, L: NDArray) -> bool:
    """Lower L with L Lᵀ = scale · A from the lower triangle of A (as LAPACK dpotrf); False if not PD."""
    n = A.shape[0]
    for j in range(n):
        s = scale * A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:  # also NaN
            return False
        d = math.sqrt(s)
        L[j, j] = d
        inv = 1.0 / d  # as LAPACK's dpotf2: scaled by the reciprocal
        for i in range(j + 1, n):
            t = scale * A[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t * inv
        for i in range(j):
            L[i, j] = 0.0
    return True


# ------------------------------------------------------------------ predict, eqs. (18)-(26)
@njit(cache=True, fastmath=False)
def predict(
    x: NDArray,
    P: NDArray,
    Q: NDArray,
    Wm: NDArray,
    Wc: NDArray,
    scale: float,
    tau1: float,
    tau2: float,
    h: float,
    Pc: NDArray,
    nt: tuple,
    sig_f: NDArray,
    xo: NDArray,
    Po: NDArray,
) -> int:
    """Time update with torques (tau1, tau2) held over one RK4 step h (eqs. 18-26).

    Writes X_i(k+1|k) into sig_f, v̂(k+1|k) into xo, P(k+1|k) into Po; returns the status:
    CHOLESKY_FAILED (nothing written) when (n + κ) P has no Cholesky factor, NOT_FINITE
    when the result is not finite. Pc, nt: ``model_kernel``.
    """
    n = x.shape[0]
    ns = 2 * n + 1
    L = np.empty((n, n))
    if not _cholesky(P, scale, L):  # eq. (20): L Lᵀ = (n + κ) P
        return CHOLESKY_FAILED
    sig = np.empty((ns, n))
    for j in range(n):  # eqs. (18), (22): X_0 = v̂, X_i = v̂ ± column i of L (filterpy's rows of Lᵀ)
        sig[0, j] = x[j]
    for i in range(n):
        for j in range(n):
            sig[1 + i, j] = x[j] + L[j, i]
            sig[1 + n + i, j] = x[j] - L[j, i]
    F = np.empty((1, 2))
    F[0, 0] = tau1
    F[0, 1] = tau2
    rk4_batch(sig, F, Pc, nt, h, 1, sig_f)  # eq. (24), all 2n+1 points in one call
    for j in range(n):
        xo[j] = 0.0
        for c in range(n):
            Po[j, c] = 0.0
    for i in range(ns):  # eq. (25): v̂(k+1|k) = Σ W_i X_i(k+1|k)
        w = Wm[i]
        for j in range(n):
            xo[j] += w * sig_f[i, j]
    for i in range(ns):  # eq. (26): Σ W_i d_i d_iᵀ (lower triangle), d_i = X_i(k+1|k) − v̂(k+1|k)
        w = Wc[i]
        for j in range(n):
            sig[i, j] = sig_f[i, j] - xo[j]  # sig is free now: d_i
        for r in range(n):
            a = w * sig[i, r]
            for c in range(r + 1):
                Po[r, c] += a * sig[i, c]
    total = 0.0  # finite when sum(v̂) + sum(P) is (the Python path's test)
    for r in range(n):  # + Q_d, symmetrised (P + Pᵀ) / 2
        total += xo[r]
        for c in range(r + 1):
            a = Po[r, c]
            v = 0.5 * ((a + Q[r, c]) + (a + Q[c, r]))
            Po[r, c] = v
            Po[c, r] = v
            total += v if c == r else 2.0 * v
    return OK if math.isfinite(total) else NOT_FINITE


# ------------------------------------------------------------------ update, eqs. (27)-(36)
@njit(cache=True, fastmath=False)
def update(
    x: NDArray,
    P: NDArray,
    C: NDArray,
    V: NDArray,
    Wm: NDArray,
    Wc: NDArray,
    y: NDArray,
    sig: NDArray,
    propagated: bool,
    xo: NDArray,
    Po: NDArray,
    yp: NDArray,
    nu: NDArray,
    S: NDArray,
    K: NDArray,
    mu: NDArray,
) -> tuple:
    """Measurement update of (v̂(k|k−1) = x, P(k|k−1) = P) with y(k) (eqs. 27-36).

    propagated=False: ŷ = C v̂, P_yy = C P Cᵀ + V, P_vy = P Cᵀ (redraw, exact for linear C);
    True: the sums (27)-(30) over the rows of sig = X_i(k|k−1).
    Writes v̂(k|k) into xo, P(k|k) into Po, ŷ(k|k−1) into yp, ν into nu, P_yy into S, the gain
    K (n, m) into K, μ (34) into mu; returns (status, NIS, r): CHOLESKY_FAILED when P_yy is not
    positive definite, NOT_FINITE when v̂, P or NIS is not finite.
    """
    n = x.shape[0]
    m = C.shape[0]
    Pxy = np.empty((n, m))
    if not propagated:
        for i in range(n):  # eq. (30): P_vy = P Cᵀ
            for k in range(m):
                a = 0.0
                for j in range(n):
                    a += P[i, j] * C[k, j]
                Pxy[i, k] = a
        for k in range(m):  # eqs. (27)-(28): ŷ = C v̂
            a = 0.0
            for j in range(n):
                a += C[k, j] * x[j]
            yp[k] = a
        for k in range(m):  # eq. (29): P_yy = C P_vy + V
            for q in range(m):
                a = 0.0
                for j in range(n):
                    a += C[k, j] * Pxy[j, q]
                S[k, q] = a + V[k, q]
    else:
        ns = sig.shape[0]
        Ys = np.empty((ns, m))
        for i in range(ns):  # eq. (27): Y_i = C X_i
            for k in range(m):
                a = 0.0
                for j in range(n):
                    a += C[k, j] * sig[i, j]
                Ys[i, k] = a
        for k in range(m):  # eq. (28)
            a = 0.0
            for i in range(ns):
                a += Wm[i] * Ys[i, k]
            yp[k] = a
        for i in range(ns):  # W_i (Y_i − ŷ)
            for k in range(m):
                Ys[i, k] -= yp[k]
        for k in range(m):  # eq. (29)
            for q in range(m):
                a = 0.0
                for i in range(ns):
                    a += Wc[i] * Ys[i, k] * Ys[i, q]
                S[k, q] = a + V[k, q]
        for j in range(n):  # eq. (30)
            for k in range(m):
                a = 0.0
                for i in range(ns):
                    a += Wc[i] * (sig[i, j] - x[j]) * Ys[i, k]
                Pxy[j, k] = a
    for k in range(m):  # symmetrised P_yy
        for q in range(k):
            v = 0.5 * (S[k, q] + S[q, k])
            S[k, q] = v
            S[q, k] = v
    Ls = np.empty((m, m))
    if not _cholesky(S, 1.0, Ls):
        return CHOLESKY_FAILED, 0.0, 0.0
    for i in range(n):  # eq. (33): K = P_vy P_yy⁻¹, row i = (Ls Lsᵀ)⁻¹ (row i of P_vy)
        for k in range(m):
            a = Pxy[i, k]
            for q in range(k):
                a -= Ls[k, q] * K[i, q]
            K[i, k] = a / Ls[k, k]
        for k in range(m - 1, -1, -1):
            a = K[i, k]
            for q in range(k + 1, m):
                a -= Ls[q, k] * K[i, q]
            K[i, k] = a / Ls[k, k]
    for k in range(m):
        nu[k] = y[k] - yp[k]
    total = 0.0  # finite when sum(v̂) + sum(P) + NIS is (the Python path's test)
    for i in range(n):  # eq. (31): v̂(k|k) = v̂(k|k−1) + K ν
        a = x[i]
        for k in range(m):
            a += K[i, k] * nu[k]
        xo[i] = a
        total += a
    for i in range(n):  # eq. (32): P − K P_yy Kᵀ = P − P_vy Kᵀ, symmetrised
        for j in range(i + 1):
            a = P[i, j]
            b = P[j, i]
            for k in range(m):
                a -= Pxy[i, k] * K[j, k]
                b -= Pxy[j, k] * K[i, k]
            v = 0.5 * (a + b)
            Po[i, j] = v
            Po[j, i] = v
            total += v if i == j else 2.0 * v
    nis = 0.0  # νᵀ P_yy⁻¹ ν = |Ls⁻¹ ν|²
    for k in range(m):
        a = nu[k]
        for q in range(k):
            a -= Ls[k, q] * mu[q]
        a /= Ls[k, k]
        mu[k] = a  # scratch until eq. (34)
        nis += a * a
    if not math.isfinite(total + nis):
        return NOT_FINITE, nis, 0.0
    r = 0.0
    for k in range(m):  # eq. (34): μ = y − C v̂(k|k); eq. (36): r = μᵀμ
        a = y[k]
        for j in range(n):
            a -= C[k, j] * xo[j]
        mu[k] = a
        r += a * a
    return OK, nis, r


# ------------------------------------------------------------------ predict + update of one sample
@njit(cache=True, fastmath=False)
def step(
    x: NDArray,
    P: NDArray,
    Q: NDArray,
    V: NDArray,
    C: NDArray,
    Wm: NDArray,
    Wc: NDArray,
    scale: float,
    tau1: float,
    tau2: float,
    h: float,
    Pc: NDArray,
    nt: tuple,
    y: NDArray,
    propagated: bool,
    sig_f: NDArray,
    xp: NDArray,
    Pp: NDArray,
    xo: NDArray,
    Po: NDArray,
    yp: NDArray,
    nu: NDArray,
    S: NDArray,
    K: NDArray,
    mu: NDArray,
) -> tuple:
    """:func:`predict` into (sig_f, xp, Pp), then, if it succeeded, :func:`update` of (xp, Pp) with y.

    Returns (predict status, update status (−1: not run), NIS, r).
    """
    sp = predict(x, P, Q, Wm, Wc, scale, tau1, tau2, h, Pc, nt, sig_f, xp, Pp)
    if sp != OK:
        return sp, -1, 0.0, 0.0
    su, nis, r = update(xp, Pp, C, V, Wm, Wc, y, sig_f, propagated, xo, Po, yp, nu, S, K, mu)
    return sp, su, nis, r


def recompile() -> None:
    """Compile predict, update and step again, ignoring and then rewriting numba's on-disk cache."""
    for kernel in (predict, update, step):  # step last: it calls the other two
        kernel.recompile()
