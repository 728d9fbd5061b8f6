# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Compiled (numba) fast path of ``FlexArmModel.rhs`` and ``FlexArmModel.step`` for real float64 states.

Per state the kernel assembles the mass matrix M(q) and the velocity/elastic terms h(q, dq)
from the model's precomputed constants (the same formulas as ``model_terms.scalar_terms`` and
``FlexArmModel._dense``), solves M ddq = Q f - h (eqs. 1-4) by an LDL^T factorisation
(M is symmetric positive definite) and, for ``step``, runs the classical RK4 stages and
sub-steps (eqs. 15-17, proper RK4) inside ONE compiled call: no Python between stages.

Constants travel in one packed float64 vector (see :func:`pack_constants`) so that a call
from Python dispatches on few arguments. All loops run over the N modes: any N works; N is
passed as the length of a tuple, so each N gets its own machine code with the small loops
unrolled (about 2x faster than a run-time N for N = 2).
Compiled with ``cache=True`` (machine code in ``__pycache__`` beside this file) on first use.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

__all__ = ["pack_constants", "rhs_batch", "rk4_batch"]

# Scalar slots at the head of the packed constants.
_L1, _M0_2, _M1_2, _J_TH1, _J_TH2 = range(5)
_N_SCALARS = 5


def pack_constants(
    scalars: tuple[float, float, float, float, float],
    e1: NDArray[np.float64],
    s2f: NDArray[np.float64],
    D0: NDArray[np.float64],
    C10: NDArray[np.float64],
    C20: NDArray[np.float64],
    Mblk: NDArray[np.float64],
    Dmp: NDArray[np.float64],
    K: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Pack the model constants into the flat vector the kernels read.

    scalars = (L1, m0_2, m1_2, J_th1, J_th2); e1 = phi_1(l1) (N,), s2f = int phi_2 dm (N,);
    D0 = modal block of M at cos(th2 - th1) = 0, C10 / C20 = constant parts of the theta columns,
    Mblk = blockdiag of the modal mass matrices, Dmp / K = damping / stiffness, all (2N, 2N) or (2N,).
    """
    N = e1.shape[0]
    N2 = 2 * N
    parts = [np.asarray(scalars, dtype=np.float64), e1, s2f, C10, C20, D0, Mblk, Dmp, K]
    sizes = [_N_SCALARS, N, N, N2, N2, N2 * N2, N2 * N2, N2 * N2, N2 * N2]
    for a, sz in zip(parts, sizes, strict=True):
        if np.size(a) != sz:
            raise ValueError(f"pack_constants: expected {sz} values, got shape {np.shape(a)}")
    return np.ascontiguousarray(np.concatenate([np.ravel(np.asarray(a, dtype=np.float64)) for a in parts]))


@njit(cache=True, fastmath=False)
def _views(P: NDArray, N: int) -> tuple:
    """Views of the packed constants (layout of :func:`pack_constants`)."""
    N2 = 2 * N
    o = _N_SCALARS
    e1 = P[o : o + N]
    o += N
    s2f = P[o : o + N]
    o += N
    C10 = P[o : o + N2]
    o += N2
    C20 = P[o : o + N2]
    o += N2
    D0 = P[o : o + N2 * N2].reshape((N2, N2))
    o += N2 * N2
    Mb = P[o : o + N2 * N2].reshape((N2, N2))
    o += N2 * N2
    Dm = P[o : o + N2 * N2].reshape((N2, N2))
    o += N2 * N2
    Kk = P[o : o + N2 * N2].reshape((N2, N2))
    return e1, s2f, C10, C20, D0, Mb, Dm, Kk


@njit(cache=True, fastmath=False)
def _scratch(N: int) -> tuple:
    """Scratch of :func:`_rhs_one` for N modes, views of one zeroed buffer: (M, r, dd, dinv, tmp, aM)."""
    nq = 2 * N + 2
    buf = np.zeros(nq * nq + 4 * nq + 2 * N)
    o = nq * nq
    M = buf[:o].reshape((nq, nq))
    return (
        M,
        buf[o : o + nq],
        buf[o + nq : o + 2 * nq],
        buf[o + 2 * nq : o + 3 * nq],
        buf[o + 3 * nq : o + 4 * nq],
        buf[o + 4 * nq :],
    )


@njit(cache=True, fastmath=False)
def _rhs_one(
    v: NDArray,
    tq1: float,
    tq2: float,
    nt: tuple,
    P: NDArray,
    e1: NDArray,
    s2f: NDArray,
    C10: NDArray,
    C20: NDArray,
    D0: NDArray,
    Mb: NDArray,
    Dm: NDArray,
    Kk: NDArray,
    S: tuple,
    out: NDArray,
) -> None:
    """dv/dt of one state v (eq. 12) into out; tq1, tq2 = generalized forces on theta1, theta2.

    N is a compile-time constant (from the tuple's length), so the small loops unroll.
    S = (M (n_q, n_q), r, dd, dinv, tmp (n_q,), aM (2N,)) is scratch.
    """
    M, r, dd, dinv, tmp, aM = S
    N = len(nt)
    N2 = 2 * N
    nq = N2 + 2
    L1 = P[_L1]
    m0_2 = P[_M0_2]
    m1_2 = P[_M1_2]
    w1 = v[2 * N2]
    w2 = v[2 * N2 + 1]
    d = v[2 * N2 + 3] - v[2 * N2 + 2]
    c = np.cos(d)
    s = np.sin(d)
    # Base quantities: U1 = u1(l1), dU1, S2 = int u2 dm, dS2 (eq. 8),
    # qd_i = u_i^T M_i du_i, qa_i = u_i^T M_i u_i.
    U1 = 0.0
    dU1 = 0.0
    S2 = 0.0
    dS2 = 0.0
    for i in range(N):
        U1 += e1[i] * v[N2 + i]
        dU1 += e1[i] * v[i]
        S2 += s2f[i] * v[N2 + N + i]
        dS2 += s2f[i] * v[N + i]
    qd1 = 0.0
    qd2 = 0.0
    qa1 = 0.0
    qa2 = 0.0
    for i in range(N2):
        acc = 0.0
        for j in range(N2):
            acc += Mb[i, j] * v[N2 + j]
        aM[i] = acc
        if i < N:
            qd1 += acc * v[i]
            qa1 += acc * v[N2 + i]
        else:
            qd2 += acc * v[i]
            qa2 += acc * v[N2 + i]
    # Velocity-product acceleration of O2 in frame 1 (eq. 2 bracket) and link-2 terms
    # (``model_terms.scalar_terms``).
    Ae0 = -w1 * (L1 * w1 + 2.0 * dU1)
    An0 = -U1 * w1 * w1
    G = m1_2 * w2 * w2 + 2.0 * dS2 * w2
    H = S2 * w2 * w2
    Pn0 = m0_2 * An0 - s * G - c * H
    Pe0 = m0_2 * Ae0 - c * G + s * H
    X1 = c * An0 - s * Ae0
    X2 = s * An0 + c * Ae0
    h1 = 2.0 * w1 * qd1 + L1 * Pn0 - U1 * Pe0  # eq. (3), velocity terms
    h2 = m1_2 * X1 - S2 * X2 + 2.0 * w2 * qd2  # eq. (4), velocity terms
    al1 = L1 * c + U1 * s  # theta1 <-> u2 coupling (eq. 2: L1 cos + u1(l1) sin)
    al2 = m1_2 * c - S2 * s  # theta2 <-> u1(l1) coupling
    M11 = P[_J_TH1] + qa1 + m0_2 * U1 * U1
    M12 = m1_2 * al1 + S2 * (U1 * c - L1 * s)
    M22 = P[_J_TH2] + qa2
    # Lower triangle of M(q) (eqs. 1-4): modal block D0 + c (E S^T + S E^T), theta columns
    # C10 + al1 S, C20 + al2 E (E = [e1; 0], S = [0; s2f]), joint block (M11, M12, M22).
    for i in range(N2):
        for j in range(i + 1):
            M[i, j] = D0[i, j]
    for i in range(N):
        for j in range(N):
            M[N + i, j] += c * s2f[i] * e1[j]
    for j in range(N2):
        M[N2, j] = C10[j]
        M[N2 + 1, j] = C20[j]
    for j in range(N):
        M[N2, N + j] += al1 * s2f[j]
        M[N2 + 1, j] += al2 * e1[j]
    M[N2, N2] = M11
    M[N2 + 1, N2] = M12
    M[N2 + 1, N2 + 1] = M22
    # r = Q f - h: modal part w_i^2 M_i u_i - e1 Pn0 - s2f X1 - D du - K u (eqs. 1-2 projected).
    for i in range(N2):
        acc = 0.0
        for j in range(N2):
            acc += Dm[i, j] * v[j] + Kk[i, j] * v[N2 + j]
        wsq = w1 * w1 if i < N else w2 * w2
        ri = wsq * aM[i] - acc
        if i < N:
            ri -= e1[i] * Pn0
        else:
            ri -= s2f[i - N] * X1
        r[i] = ri
    r[N2] = tq1 - h1  # eq. (3): tau1 - tau2 - h
    r[N2 + 1] = tq2 - h2  # eq. (4): tau2 - h
    # M = L D L^T in place (M SPD, no pivoting needed): strict lower triangle of M <- L (unit
    # diagonal), dd <- D, dinv <- 1 / D; then L z = r, D y = z, L^T ddq = y, all in r.
    for j in range(nq):
        dj = M[j, j]
        for k in range(j):
            tk = M[j, k] * dd[k]
            tmp[k] = tk
            dj -= M[j, k] * tk
        dd[j] = dj
        inv = 1.0 / dj
        dinv[j] = inv
        for i in range(j + 1, nq):
            a = M[i, j]
            for k in range(j):
                a -= M[i, k] * tmp[k]
            M[i, j] = a * inv
    for i in range(nq):
        a = r[i]
        for k in range(i):
            a -= M[i, k] * r[k]
        r[i] = a
    for i in range(nq):
        r[i] *= dinv[i]
    for i in range(nq - 1, -1, -1):
        a = r[i]
        for k in range(i + 1, nq):
            a -= M[k, i] * r[k]
        r[i] = a
    # dv = [ddu, du, ddtheta, dtheta] in eq. (11) order.
    for i in range(N2):
        out[i] = r[i]
        out[N2 + i] = v[i]
    out[2 * N2] = r[N2]
    out[2 * N2 + 1] = r[N2 + 1]
    out[2 * N2 + 2] = w1
    out[2 * N2 + 3] = w2


@njit(cache=True, fastmath=False)
def rhs_batch(V: NDArray, F: NDArray, P: NDArray, nt: tuple, out: NDArray) -> None:
    """Right-hand side of eq. (12) for each row of V (B, 4N+4) into out (B, 4N+4).

    F : motor torques (tau1, tau2), (B, 2) or (1, 2) (one row for all); the generalized forces
    are (tau1 - tau2, tau2) (eqs. 3-4). P : packed constants (:func:`pack_constants`);
    nt : any tuple of length N (the number of modes becomes a compile-time constant).
    """
    N = len(nt)
    e1, s2f, C10, C20, D0, Mb, Dm, Kk = _views(P, N)
    S = _scratch(N)
    one = F.shape[0] == 1
    for b in range(V.shape[0]):
        fb = 0 if one else b
        tau1 = F[fb, 0]
        tau2 = F[fb, 1]
        _rhs_one(V[b], tau1 - tau2, tau2, nt, P, e1, s2f, C10, C20, D0, Mb, Dm, Kk, S, out[b])


@njit(cache=True, fastmath=False)
def rk4_batch(V: NDArray, F: NDArray, P: NDArray, nt: tuple, h: float, substeps: int, out: NDArray) -> None:
    """``substeps`` classical RK4 steps of size h (s) of eq. (12) for each row of V into out (eqs. 15-17).

    Torques F (B, 2) or (1, 2) are held over the step (zero-order hold). Every stage
    re-evaluates the nonlinear right-hand side: v + h/6 (k1 + 2 k2 + 2 k3 + k4).
    P, nt as in :func:`rhs_batch`.
    """
    N = len(nt)
    n = 4 * N + 4
    e1, s2f, C10, C20, D0, Mb, Dm, Kk = _views(P, N)
    S = _scratch(N)
    st = np.empty((6, n))  # the four stage derivatives, the state and the stage argument
    k1, k2, k3, k4, x, xt = st[0], st[1], st[2], st[3], st[4], st[5]
    hh = 0.5 * h
    w0 = h / 6.0
    w1 = h / 3.0
    one = F.shape[0] == 1
    for b in range(V.shape[0]):
        fb = 0 if one else b
        tau1 = F[fb, 0]
        tau2 = F[fb, 1]
        tq1 = tau1 - tau2
        for i in range(n):
            x[i] = V[b, i]
        for _ in range(substeps):
            _rhs_one(x, tq1, tau2, nt, P, e1, s2f, C10, C20, D0, Mb, Dm, Kk, S, k1)
            for i in range(n):
                xt[i] = x[i] + hh * k1[i]
            _rhs_one(xt, tq1, tau2, nt, P, e1, s2f, C10, C20, D0, Mb, Dm, Kk, S, k2)
            for i in range(n):
                xt[i] = x[i] + hh * k2[i]
            _rhs_one(xt, tq1, tau2, nt, P, e1, s2f, C10, C20, D0, Mb, Dm, Kk, S, k3)
            for i in range(n):
                xt[i] = x[i] + h * k3[i]
            _rhs_one(xt, tq1, tau2, nt, P, e1, s2f, C10, C20, D0, Mb, Dm, Kk, S, k4)
            for i in range(n):
                x[i] = x[i] + (w0 * k1[i] + w1 * k2[i] + w1 * k3[i] + w0 * k4[i])
        for i in range(n):
            out[b, i] = x[i]
