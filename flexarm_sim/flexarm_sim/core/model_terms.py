# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Constant terms of the assumed-modes model (:class:`~flexarm_sim.core.model.FlexArmModel`).

What the equations of motion (eqs. 1-4 projected on the modes, 6-8, 13, 49) need that does not
depend on the state, derived once per (parameters, N): the moments int 1, x, x^2, phi, x phi,
phi phi^T of each link with its tip mass, the modal mass, stiffness and damping blocks, the
Woodbury factors of the modal block's inverse, and the scalar terms of M(q) and h(q, dq) written
once (:func:`scalar_terms`), evaluated on numpy arrays by the model and on ``Poly`` variables for
the generated kernels (:func:`kernel_terms`, :func:`modal_kernel`). The model keeps them as
``model.terms``; the contact solver reads the same blocks from there.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ._poly import Poly, PolyKernel
from .modes import ModeSet
from .params import ArmParams

__all__ = ["N_BASE", "ModelTerms", "build_terms", "kernel_terms", "modal_kernel", "scalar_terms"]

# Indices of the scalar base quantities (rows of the base array).
B_C, B_S, B_U1, B_DU1, B_S2, B_DS2, B_W1, B_W2, B_QD1, B_QD2, B_QA1, B_QA2, B_G1, B_G2 = range(14)
N_BASE = 14
# Outputs of the compiled block kernel (``kernel_terms``); adj(S) rows are (s22, -s12, s11).
K_PN0, K_X1, K_H1, K_H2, K_AL1, K_AL2, K_OW1, K_OW2, K_ADJ = range(9)


def scalar_terms(x: Sequence, k: SimpleNamespace) -> tuple:
    """Scalar parts of M(q) and of the velocity-product terms h(q, dq), written once.

    x = (c, s, U1, dU1, S2, dS2, w1, w2, qd1, qd2, qa1, qa2, ...) with c, s = cos, sin(th2 - th1),
    U1 = u1(l1), S2 = int u2 dm over link 2 (beam + m2), w_i = dth_i, qd_i = u_i^T M_i du_i,
    qa_i = u_i^T M_i u_i (M_i the modal mass matrix of link i with its tip mass). Works on numpy
    arrays (values) and on ``Poly`` variables (for the compiled kernel).
    Returns (Pn0, X1, h1, h2, M11, M12, M22, al1, al2).
    """
    c, s, U1, dU1, S2, dS2, w1, w2, qd1, qd2, qa1, qa2 = x[:12]
    # Velocity-product acceleration of O2 in frame 1 (e1, n1), eq. (2) bracket.
    Ae0 = -w1 * (k.L1 * w1 + 2.0 * dU1)
    An0 = -U1 * w1 * w1
    # Link 2 (beam 2 + m2) velocity-product terms of int r'' dm, projected on n1 / e1.
    G = k.m1_2 * w2 * w2 + 2.0 * dS2 * w2
    H = S2 * w2 * w2
    Pn0 = k.m0_2 * An0 - s * G - c * H
    Pe0 = k.m0_2 * Ae0 - c * G + s * H
    X1 = c * An0 - s * Ae0  # O2 acceleration on n2
    X2 = s * An0 + c * Ae0  # O2 acceleration on e2
    h1 = 2.0 * w1 * qd1 + k.L1 * Pn0 - U1 * Pe0  # eq. (3), velocity terms
    h2 = k.m1_2 * X1 - S2 * X2 + 2.0 * w2 * qd2  # eq. (4), velocity terms
    al1 = k.L1 * c + U1 * s  # coupling theta1 <-> u2 (eq. 2: L1 cos + u1(l1) sin)
    al2 = k.m1_2 * c - S2 * s  # coupling theta2 <-> u1(l1)
    M11 = k.J_th1 + qa1 + k.m0_2 * U1 * U1
    M12 = k.m1_2 * al1 + S2 * (U1 * c - k.L1 * s)
    M22 = k.J_th2 + qa2
    return (Pn0, X1, h1, h2, M11, M12, M22, al1, al2)


def kernel_terms(x: Sequence, k: SimpleNamespace) -> list:
    """Outputs of the fast kernel: the terms of ``scalar_terms`` plus the 2x2 Schur complement.

    S = M_tt - M_ta Maa^-1 M_at with Maa^-1 = D0^-1 + g1 R1 + g2 R2 and the columns of M_at
    col1 = C10 + al1 S, col2 = C20 + al2 E; k.gam[m][p][q] = C_p^T R_m C_q for C in (C10, C20, S, E).
    Returns (Pn0, X1, h1, h2, al1, al2, w1^2, w2^2, s22, -s12, s11); the last three are adj(S).
    """
    Pn0, X1, h1, h2, M11, M12, M22, al1, al2 = scalar_terms(x, k)
    w1, w2, g1, g2 = x[B_W1], x[B_W2], x[B_G1], x[B_G2]
    cols = (((0, 1.0), (2, al1)), ((1, 1.0), (3, al2)))

    def quad(i: int, j: int):  # col_i^T Maa^-1 col_j
        tot = 0.0
        for m, gm in enumerate((1.0, g1, g2)):
            part = 0.0
            for p, cp in cols[i]:
                for q, cq in cols[j]:
                    part = part + (cp * cq) * k.gam[m][p][q]
            tot = tot + gm * part
        return tot

    s11 = M11 - quad(0, 0)
    s12 = M12 - quad(0, 1)
    s22 = M22 - quad(1, 1)
    return [Pn0, X1, h1, h2, al1, al2, w1 * w1, w2 * w2, s22, -s12, s11]


@dataclass(frozen=True, eq=False)
class ModelTerms:
    """The state-independent terms of one model (N modes per link); arrays in SI units."""

    #: scalars: L1, L2, m0_2, m1_2 (int 1, x dm of link 2), J_th1, J_th2 (rotational inertias),
    #: gam (the Woodbury quadratic forms)
    k: SimpleNamespace
    e1: NDArray[np.float64]  # phi_1(l1): u_1(l1) = e1 . u_1 (eq. 8 at the beam end)
    e2: NDArray[np.float64]  # phi_2(l2)
    s2f: NDArray[np.float64]  # int phi_2 dm over link 2 (beam 2 + m2)
    E: NDArray[np.float64]  # u_1(l1) direction in the modal block, (2N,)
    Sv: NDArray[np.float64]  # int u_2 dm direction in the modal block, (2N,)
    C10: NDArray[np.float64]  # theta1 column of M_at, constant part, (2N,)
    C20: NDArray[np.float64]  # theta2 column of M_at, constant part, (2N,)
    D0: NDArray[np.float64]  # modal block of M at c = cos(th2 - th1) = 0, (2N, 2N)
    K: NDArray[np.float64]  # modal stiffness blockdiag(EI_i Psi_i) (eq. 49), (2N, 2N)
    Dmp: NDArray[np.float64]  # Kelvin-Voigt damping blockdiag(c_D I_i Psi_i), (2N, 2N)
    sig: float  # sig_e sig_s of the Woodbury denominator Delta = 1 - c^2 sig
    Rst: NDArray[np.float64]  # (D0^-1, R1, R2) stacked, (3 * 2N, 2N): Maa^-1 = D0^-1 + g1 R1 + g2 R2
    Cv: NDArray[np.float64]  # (C10, C20, Sv, E) stacked, (4, 2N)
    phase: NDArray[np.float64]  # (0, pi/2) column: cos and sin of th2 - th1 from one call
    CvT: NDArray[np.float64]  # Cv transposed, contiguous
    SE: NDArray[np.float64]  # (Sv, E): the directions scaled by alpha1, alpha2, (2, 2N)
    C0: NDArray[np.float64]  # (C10, C20), (2, 2N)
    #: linear functionals of v into the base rows (U1, dU1, S2, dS2, w1, w2), (14, n_state)
    linT: NDArray[np.float64]
    Mblk: NDArray[np.float64]  # blockdiag(int phi_i phi_i^T dm), (2N, 2N)
    sum4T: NDArray[np.float64]  # sums of aM * [du; u] into (qd1, qd2, qa1, qa2), (4, 4N)
    dkT: NDArray[np.float64]  # D du + K u as one matrix on v, (2N, n_state)
    E2T: NDArray[np.float64]  # (E, Sv) columns: e1 Pn0 on u1, s2f X1 on u2, (2N, 2)
    rep: NDArray[np.float64]  # w_i^2 onto the modes of link i, (2N, 2)
    Qf: NDArray[np.float64]  # f @ Qf = (tau1 - tau2, tau2), eqs. (3)-(4)
    C: NDArray[np.float64]  # observation matrix C of eq. (13), (4, n_state), read-only


def build_terms(params: ArmParams, modes: tuple[ModeSet, ModeSet], n_modes: int) -> ModelTerms:
    """The terms of the model of ``params`` with the mode sets ``modes`` (N = ``n_modes`` per link)."""
    p, N = params, int(n_modes)
    m1s, m2s = modes
    l1, l2, L1, L2 = p.link_length1, p.link_length2, p.rigid_length1, p.rigid_length2
    rs1, rs2 = p.mass_per_length1, p.mass_per_length2
    e1, e2 = m1s.tip, m2s.tip
    k = SimpleNamespace(L1=L1, L2=L2)
    # Link-2 family (beam 2 + m2 at x = L2): int 1, x, x^2 dm.
    k.m0_2 = rs2 * l2 + p.tip_mass2
    k.m1_2 = rs2 * l2**2 / 2.0 + p.tip_mass2 * L2
    m2_2 = rs2 * l2**3 / 3.0 + p.tip_mass2 * L2**2
    s2f = rs2 * m2s.integral + p.tip_mass2 * e2  # int phi dm
    w2f = rs2 * m2s.moment + p.tip_mass2 * L2 * e2  # int x phi dm
    M2f = rs2 * m2s.gram + p.tip_mass2 * np.outer(e2, e2)  # int phi phi^T dm
    # Link-1 family (beam 1 + m1 at x = L1).
    m2_1 = rs1 * l1**3 / 3.0 + p.tip_mass1 * L1**2
    w1f = rs1 * m1s.moment + p.tip_mass1 * L1 * e1
    M1f = rs1 * m1s.gram + p.tip_mass1 * np.outer(e1, e1)
    # Rotational inertias: J1, J3 turn with theta1, J2, J4 with theta2.
    k.J_th1 = p.hub_inertia1 + p.tip_inertia1 + m2_1 + k.m0_2 * L1**2
    k.J_th2 = p.hub_inertia2 + p.tip_inertia2 + m2_2
    Z = np.zeros(N)
    E = np.concatenate([e1, Z])  # u1(l1) direction in the modal block
    Sv = np.concatenate([Z, s2f])  # int u2 dm direction
    C10 = np.concatenate([w1f + k.m0_2 * L1 * e1, Z])  # theta1 column, constant part
    C20 = np.concatenate([Z, w2f])  # theta2 column, constant part
    A1 = M1f + k.m0_2 * np.outer(e1, e1)
    D0 = scipy.linalg.block_diag(A1, M2f)  # modal block of M at c = 0
    # Stiffness K_i = EI_i Psi_i (eq. 49) and Kelvin-Voigt damping D_i = c_D I_i Psi_i.
    K = scipy.linalg.block_diag(p.flexural_rigidity1 * m1s.psi, p.flexural_rigidity2 * m2s.psi)
    Dmp = p.kelvin_voigt_damping * scipy.linalg.block_diag(
        p.second_moment1 * m1s.psi, p.second_moment2 * m2s.psi
    )
    # Fast path: Maa(c) = D0 + c (E S^T + S E^T); Woodbury: Maa^-1 = D0^-1 + g1 R1 + g2 R2,
    # g1 = -c / Delta, g2 = -c^2 / Delta, Delta = 1 - c^2 sig_e sig_s.
    D0i = np.linalg.inv(D0)
    D0i = 0.5 * (D0i + D0i.T)
    U = np.stack([E, Sv], axis=1)
    W = np.stack([Sv, E], axis=1)
    P, Qm = D0i @ U, W.T @ D0i
    Gm = W.T @ D0i @ U
    adjG = np.array([[Gm[1, 1], -Gm[0, 1]], [-Gm[1, 0], Gm[0, 0]]])
    sig = -np.linalg.det(Gm)  # = sig_e sig_s (trace G = 0)
    R = (D0i, P @ Qm, P @ adjG @ Qm)
    Rst = np.concatenate(R, axis=0)  # (3 * 2N, 2N)
    cols = (C10, C20, Sv, E)
    k.gam = [[[float(cp @ Rm @ cq) for cq in cols] for cp in cols] for Rm in R]
    Cv = np.stack(cols)  # (4, 2N)
    phase = np.array([[0.0], [math.pi / 2]])
    CvT = np.ascontiguousarray(Cv.T)
    SE = np.stack([Sv, E])  # (2, 2N): directions scaled by alpha1, alpha2
    C0 = np.stack([C10, C20])
    n = 4 * N + 4
    # Linear functionals of v: U1, dU1, S2, dS2, w1, w2 into the base rows.
    lin = np.zeros((n, N_BASE))
    lin[2 * N : 3 * N, B_U1] = e1
    lin[0:N, B_DU1] = e1
    lin[3 * N : 4 * N, B_S2] = s2f
    lin[N : 2 * N, B_DS2] = s2f
    lin[4 * N, B_W1] = 1.0
    lin[4 * N + 1, B_W2] = 1.0
    linT = np.ascontiguousarray(lin.T)
    Mblk = scipy.linalg.block_diag(M1f, M2f)
    sum4T = np.zeros((4, 4 * N))  # sum4T @ (aM * [du; u]) = [qd1, qd2, qa1, qa2]
    for j in range(4):
        sum4T[j, j * N : (j + 1) * N] = 1.0
    dkT = np.zeros((2 * N, n))  # dkT @ v = D du + K u
    dkT[:, 0 : 2 * N] = Dmp
    dkT[:, 2 * N : 4 * N] = K
    E2T = np.ascontiguousarray(np.stack([E, Sv]).T)  # e1 Pn0 on u1, s2f X1 on u2
    rep = np.kron(np.eye(2), np.ones((N, 1)))  # (2N, 2): w_i^2 onto the modes of link i
    Qf = np.array([[1.0, 0.0], [-1.0, 1.0]])  # f @ Qf = (tau1 - tau2, tau2), eqs. (3)-(4)
    # Observation matrix C of eq. (13): piezo (eq. 6) and potentiometers (eq. 7).
    C = np.zeros((4, n))
    C[0, 2 * N : 3 * N] = p.sensor_gain1 * m1s.slope_difference(p.sensor_position, p.sensor_length)
    C[1, 3 * N : 4 * N] = p.sensor_gain2 * m2s.slope_difference(p.sensor_position, p.sensor_length)
    C[2, 4 * N + 2] = p.sensor_gain3
    C[3, 4 * N + 3] = p.sensor_gain4
    C.setflags(write=False)
    return ModelTerms(
        k=k,
        e1=e1,
        e2=e2,
        s2f=s2f,
        E=E,
        Sv=Sv,
        C10=C10,
        C20=C20,
        D0=D0,
        K=K,
        Dmp=Dmp,
        sig=sig,
        Rst=Rst,
        Cv=Cv,
        phase=phase,
        CvT=CvT,
        SE=SE,
        C0=C0,
        linT=linT,
        Mblk=Mblk,
        sum4T=sum4T,
        dkT=dkT,
        E2T=E2T,
        rep=rep,
        Qf=Qf,
        C=C,
    )


def modal_kernel(t: ModelTerms, n_modes: int) -> PolyKernel:
    """Kernel of (r_a, r_t, al1, al2, adj S) in the variables (du, u, dth, c, s, g1, g2, Qf)."""
    N = int(n_modes)
    N2, n = 2 * N, 4 * N + 4
    X = [Poly.var(i) for i in range(n + 4)]
    du, u, (w1, w2) = X[:N2], X[N2 : 2 * N2], X[2 * N2 : 2 * N2 + 2]
    c, s, g1, g2, t1, t2 = X[n - 2 :]

    def dot(vec: NDArray, ps: list) -> Poly | float:
        out: Poly | float = 0.0
        for a, p in zip(vec, ps, strict=True):
            if a != 0.0:
                out = out + float(a) * p
        return out

    aM = [dot(t.Mblk[i], u) for i in range(N2)]
    qd = [sum((aM[i] * du[i] for i in r), 0.0) for r in (range(N), range(N, N2))]
    qa = [sum((aM[i] * u[i] for i in r), 0.0) for r in (range(N), range(N, N2))]
    x = [c, s, dot(t.e1, u[:N]), dot(t.e1, du[:N]), dot(t.s2f, u[N:]), dot(t.s2f, du[N:])]
    x += [w1, w2, qd[0], qd[1], qa[0], qa[1], g1, g2]
    Pn0, X1, h1, h2, al1, al2, ow1, ow2, a22, a12, a11 = kernel_terms(x, t.k)
    dk = t.dkT
    r_a = [
        aM[i] * (ow1 if i < N else ow2)
        - float(t.E[i]) * Pn0
        - float(t.Sv[i]) * X1
        - dot(dk[i, : 2 * N2], du + u)
        for i in range(N2)
    ]
    return PolyKernel([*r_a, t1 - h1, t2 - h2, al1, al2, a22, a12, a11], n + 4)
