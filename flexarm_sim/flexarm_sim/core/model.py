# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Assumed-modes model of the simplified two-link flexible arm (Fig. 2, eqs. 1-13).

numpy throughout; ``rhs`` and ``step`` of real float64 states without ``external`` forces run
the compiled numba kernels of ``_fast`` (same equations, LDL^T solve, fused RK4), falling back
to numpy for complex input (complex-step derivatives), ``external`` forces, or when numba is
unavailable or disabled (environment variable FLEXARM_SIM_NO_NUMBA=1). ``warmup()`` compiles
or loads them up front (a few seconds the first time, ~0.3 s from numba's on-disk cache).

Generalized coordinates q = (u_11..u_1N, u_21..u_2N, theta1, theta2), theta2 absolute;
state v of eq. (11) = [du_1, du_2, u_1, u_2, dtheta1, dtheta2, theta1, theta2].

Kinematics (e_i = (cos th_i, sin th_i), n_i = (-sin th_i, cos th_i), u_i(x) = sum_k u_ik phi_ik(x), eq. 8):
  beam 1:  r = x e1 + u1(x) n1,                          0 <= x <= l1
  O2    :  r = L1 e1 + u1(l1) n1                          (eqs. 57-58 with L1 = l1 + h1)
  beam 2:  r = O2 + x e2 + u2(x) n2,                      0 <= x <= l2
  tool  :  r = O2 + L2 e2 + u2(l2) n2                     (L2 = l2 + h2)
Masses (design.md): hub 1 (J1) at O1 turning with theta1; tip unit 1 (m1, J3) at O2 turning
with theta1 (phi'(l) = 0: no rotation relative to the link); hub 2 (J2) at O2 turning with
theta2; tip unit 2 (m2, J4) at the tool point turning with theta2.

Lagrange's equations with the full kinetic energy (all centripetal, Coriolis and u^2 dtheta^2
terms; no small-deflection shortcut), strain energy 1/2 EI int u''^2 (no gravity: horizontal
plane) and the Kelvin-Voigt dissipation c_D I int du'' u'' give

    M(q) ddq + h(q, dq) = Q f + J^T(x_c) s,      h = Coriolis/centripetal + K q + D dq,

which is eqs. (1)-(4) projected on the modes. The generalized inertial force of a mass
element is (dr/dq)^T r'' (d/dt dT/ddq - dT/dq = int (dr/dq)^T r'' dm). All beam and tip
mass contributions reduce to the moments int 1, x, x^2, phi, x phi, phi phi^T of each link
(tip masses as point terms); see ``model_terms.scalar_terms``. Generalized forces (eqs. 3-4):
tau1 - tau2 on theta1 and tau2 on theta2 (motor 2 sits on link 1's tip unit, virtual work
tau1 dth1 + tau2 (dth2 - dth1)); no torque on the modes (phi'(0) = phi'(l) = 0).

Note: the paper's eq. (2) writes the centripetal term of beam 2 as u2 (dth2 - dth1)^2; with
theta2 absolute (eqs. 38, 57, 58) the frame of beam 2 turns at dth2, so this model has u2 dth2^2.
"""

from __future__ import annotations

import functools
import math
import os
import warnings
from collections.abc import Sequence
from types import ModuleType

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ._poly import Poly, PolyKernel
from .model_terms import (
    B_C,
    B_G1,
    B_G2,
    B_QA2,
    B_QD1,
    B_S,
    B_U1,
    B_W1,
    B_W2,
    K_ADJ,
    K_AL1,
    K_AL2,
    K_H1,
    K_H2,
    K_OW1,
    K_OW2,
    K_PN0,
    K_X1,
    N_BASE,
    build_terms,
    kernel_terms,
    modal_kernel,
    scalar_terms,
)
from .modes import ModeSet, mode_set
from .params import ArmParams

__all__ = ["FlexArmModel"]

#: RK4 stability bound on the imaginary axis is 2 sqrt(2) = 2.83; |lambda| dt below this is stable.
RK4_STABILITY = 2.8

External = Sequence[tuple[int, float, float]]
#: Up to this N the modal coordinates are expanded into the kernel (fewer numpy calls per rhs);
#: above it the monomial count makes the smaller block kernel faster.
_MODAL_KERNEL_MAX_N = 3
#: Set this environment variable (to anything but "" or "0") to disable the compiled numba path.
NO_NUMBA_ENV = "FLEXARM_SIM_NO_NUMBA"
_UNSET = object()
_F64 = np.dtype(np.float64)


@functools.cache
def _load_fast() -> ModuleType | None:
    """Import the numba kernels (``_fast``) once per process; None where numba is unavailable or disabled."""
    if os.environ.get(NO_NUMBA_ENV, "") not in ("", "0"):
        return None
    try:
        from . import _fast
    except Exception as exc:  # ImportError, or numba refusing this numpy
        warnings.warn(f"flexarm_sim: numba fast path unavailable ({exc}); using numpy", stacklevel=3)
        return None
    return _fast


class FlexArmModel:
    """Equations of motion, observation and helpers of the two-link flexible arm (eqs. 1-13, 57-59).

    params : validated :class:`ArmParams`; n_modes : N modes per link (default params.n_modes).
    All array methods accept a leading batch: v of shape (..., n_state). ``terms``: the
    state-independent terms of these equations (:class:`~flexarm_sim.core.model_terms.ModelTerms`).
    """

    def __init__(self, params: ArmParams, n_modes: int | None = None) -> None:
        n = params.n_modes if n_modes is None else n_modes
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"n_modes: must be an integer >= 1, got {n_modes!r}")
        N = int(n)
        p = params
        self.params = p
        self.n_modes = N
        self.n_q = 2 * N + 2
        self.n_state = 4 * N + 4
        self.dt = float(p.dt)
        self.L1 = p.rigid_length1
        self.L2 = p.rigid_length2
        self.modes: tuple[ModeSet, ModeSet] = (mode_set(p.link_length1, N), mode_set(p.link_length2, N))
        # State slices of eq. (11).
        self.idx_du = slice(0, 2 * N)
        self.idx_u = slice(2 * N, 4 * N)
        self.idx_dtheta = slice(4 * N, 4 * N + 2)
        self.idx_theta = slice(4 * N + 2, 4 * N + 4)
        self.terms = build_terms(p, self.modes, N)  # the state-independent terms (model_terms.py)
        self._kernel = PolyKernel(kernel_terms([Poly.var(i) for i in range(N_BASE)], self.terms.k), N_BASE)
        self._mkernel = modal_kernel(self.terms, N) if N <= _MODAL_KERNEL_MAX_N else None
        self._fk = _UNSET  # compiled path: (rk4, rhs, packed constants) or None, set on first use
        self._ntag = (0,) * N  # N as a tuple length: a compile-time constant of the kernels
        self._f0 = np.zeros((1, 2))  # f = None on the compiled path
        self._jacobian_rows: dict[tuple, tuple[NDArray, NDArray]] = {}  # contact_jacobians' memo

    # ------------------------------------------------------------------ constants
    # ------------------------------------------------------------------ helpers
    @property
    def C(self) -> NDArray[np.float64]:
        """Observation matrix C of eq. (13), (4, n_state): y1, y2 piezo (eq. 6), y3, y4 = a theta (eq. 7)."""
        return self.terms.C

    @property
    def K(self) -> NDArray[np.float64]:
        """Modal stiffness blockdiag(EI_1 Psi_1, EI_2 Psi_2) (N/m), (2N, 2N), eq. (49)."""
        return self.terms.K.copy()

    @property
    def D(self) -> NDArray[np.float64]:
        """Modal Kelvin-Voigt damping blockdiag(c_D I_1 Psi_1, c_D I_2 Psi_2) (N s/m), (2N, 2N)."""
        return self.terms.Dmp.copy()

    def _flat(self, v: ArrayLike) -> tuple[NDArray, tuple[int, ...]]:
        v = np.asarray(v)
        if v.shape[-1:] != (self.n_state,):
            raise ValueError(f"v: expected shape (..., {self.n_state}), got {v.shape}")
        if not np.iscomplexobj(v):
            v = v.astype(float, copy=False)
        return v.reshape(-1, self.n_state), v.shape[:-1]

    def _base_t(self, VT: NDArray) -> NDArray:
        """Base quantities of ``_kernel_terms`` (rows) for a transposed batch VT (n, B): (14, B)."""
        N2 = 2 * self.n_modes
        xT = self.terms.linT @ VT
        np.cos((VT[-1] - VT[-2]) - self.terms.phase, out=xT[B_C : B_S + 1])  # cos, sin(th2 - th1)
        c = xT[B_C]
        aM = self.terms.Mblk @ VT[N2 : 2 * N2]
        X = VT[: 2 * N2].reshape(2, N2, -1) * aM[None]
        xT[B_QD1 : B_QA2 + 1] = self.terms.sum4T @ X.reshape(2 * N2, -1)
        g1 = -c / (1.0 - self.terms.sig * c * c)
        xT[B_G1] = g1
        xT[B_G2] = c * g1
        return xT

    def _gen_force(self, f: ArrayLike | None, shape: tuple[int, ...], B: int) -> NDArray:
        """Generalized motor forces (B, 2) on (theta1, theta2): (tau1 - tau2, tau2), eqs. (3)-(4)."""
        if f is None:
            return np.zeros((B, 2))
        f = np.asarray(f)
        if f.shape[-1:] != (2,):
            raise ValueError(f"f: expected shape (..., 2) or (2,), got {f.shape}")
        return np.broadcast_to(f @ self.terms.Qf, (*shape, 2)).reshape(B, 2)

    def _external_force_t(self, xT: NDArray, external: External) -> NDArray:
        """Generalized force (n_q, B) of transverse point forces [(link, position m, force N), ...]."""
        r = np.zeros((self.n_q, xT.shape[1]), dtype=xT.dtype)
        for link, pos, force in external:
            r += self._jacobian_t(xT, link, pos) * force
        return r

    def _jacobian_t(self, xT: NDArray, link: int, pos: float) -> NDArray:
        """(dr/dq)^T n_link at x = pos on link, transposed layout (n_q, B)."""
        N = self.n_modes
        J = np.zeros((self.n_q, xT.shape[1]), dtype=xT.dtype)
        if link == 1:
            # r = x e1 + u1(x) n1 (beam) or x e1 + u1(l1) n1 (tip unit): (dr/dq)^T n1 = [phi1(x), 0, x, 0].
            J[:N] = self.modes[0].phi(min(pos, self.params.link_length1))[:, None]
            J[2 * N] = pos
        elif link == 2:
            # r = O2 + x e2 + u2(x) n2: (dr/dq)^T n2 = [cos(th2 - th1) phi1(l1), phi2(x), L1 c + U1 s, x].
            J[:N] = self.terms.e1[:, None] * xT[B_C]
            J[N : 2 * N] = self.modes[1].phi(min(pos, self.params.link_length2))[:, None]
            J[2 * N] = self.L1 * xT[B_C] + xT[B_U1] * xT[B_S]
            J[2 * N + 1] = pos
        else:
            raise ValueError(f"link: must be 1 or 2, got {link!r}")
        return J

    def _check_point(self, link: int, pos: float) -> None:
        if link not in (1, 2) or isinstance(link, bool):
            raise ValueError(f"link: must be 1 or 2, got {link!r}")
        reach = self.L1 if link == 1 else self.L2
        if not (math.isfinite(pos) and 0.0 < pos <= reach * (1 + 1e-12)):
            raise ValueError(f"position: {pos!r} m is outside (0, {reach:.6g}] m of link {link}")

    # ------------------------------------------------------------------ dynamics
    def _forces_block(self, VT: NDArray, QT: NDArray) -> tuple[NDArray, ...]:
        """Generalized forces r = Q f - h (eqs. 1-4) and the Schur data, block kernel (any N)."""
        N2 = 2 * self.n_modes
        xT = self._base_t(VT)
        out = self._kernel(xT)
        # Modal generalized forces -h_a (eqs. 1-2 projected): w^2 M u - [e1 Pn0; s2f X1] - D du - K u.
        aM = self.terms.Mblk @ VT[N2 : 2 * N2]
        r_a = (
            aM * (self.terms.rep @ out[K_OW1 : K_OW2 + 1])
            - self.terms.E2T @ out[K_PN0 : K_X1 + 1]
            - self.terms.dkT @ VT
        )
        r_t = QT - out[K_H1 : K_H2 + 1]  # eqs. (3)-(4): Q f - h
        return r_a, r_t, out[K_AL1 : K_AL2 + 1], out[K_ADJ : K_ADJ + 3], xT[B_G1], xT[B_G2]

    def _forces_modal(self, VT: NDArray, QT: NDArray) -> tuple[NDArray, ...]:
        """As ``_forces_block`` with the modal coordinates expanded into the kernel (small N, fewer calls)."""
        n, N2 = self.n_state, 2 * self.n_modes
        ker = self._mkernel
        buf = ker.buffer(VT.shape[1], VT.dtype)
        buf[: n - 2] = VT[: n - 2]  # du, u, dtheta
        ic = n - 2
        np.cos((VT[-1] - VT[-2]) - self.terms.phase, out=buf[ic : ic + 2])  # cos, sin(th2 - th1)
        c = buf[ic]
        t = c * c
        t *= self.terms.sig
        t -= 1.0
        np.divide(c, t, out=buf[ic + 2])  # g1 = -c / (1 - sig c^2)
        np.multiply(buf[ic + 2], c, out=buf[ic + 3])  # g2 = c g1
        buf[ic + 4 : ic + 6] = QT
        out = ker.evaluate(buf)
        return (
            out[:N2],
            out[N2 : N2 + 2],
            out[N2 + 2 : N2 + 4],
            out[N2 + 4 : N2 + 7],
            buf[ic + 2],
            buf[ic + 3],
        )

    def _rhs_t(
        self, VT: NDArray, QT: NDArray, external: External | None, out: NDArray | None = None
    ) -> NDArray:
        """Right-hand side in transposed layout: VT (n, B) state columns, QT (2, B) motor forces on theta.

        Block solve of M ddq = r: Maa(c)^-1 = D0^-1 + g1 R1 + g2 R2 (Woodbury, rank-2 c-coupling),
        then the 2x2 Schur system S ddth = b of the joint accelerations (S, adj S from the kernel).
        """
        N2 = 2 * self.n_modes
        forces = self._forces_modal if self._mkernel is not None else self._forces_block
        r_a, r_t, al, A, g1, g2 = forces(VT, QT)
        if external:
            rx = self._external_force_t(self._base_t(VT), external)
            r_a = r_a + rx[:N2]
            r_t = r_t + rx[N2:]
        P = self.terms.Rst @ r_a  # [D0^-1; R1; R2] r_a
        y = P[:N2] + g1 * P[N2 : 2 * N2] + g2 * P[2 * N2 :]  # Maa^-1 r_a
        Dr = self.terms.Cv @ y  # [C10, C20, S, E] . Maa^-1 r_a
        b = r_t - (Dr[0:2] + al * Dr[2:4])  # r_theta - M_theta,a Maa^-1 r_a
        idet = 1.0 / (A[0] * A[2] - A[1] * A[1])
        ddth = (A[0:2] * b[0] + A[1:3] * b[1]) * idet  # adj(S) b / det(S)
        kap = np.concatenate([ddth, al * ddth], axis=0)
        P = self.terms.Rst @ (r_a - self.terms.CvT @ kap)  # Maa^-1 (r_a - M_a,theta ddth)
        dda = P[:N2] + g1 * P[N2 : 2 * N2] + g2 * P[2 * N2 :]
        return np.concatenate([dda, VT[:N2], ddth, VT[2 * N2 : 2 * N2 + 2]], axis=0, out=out)

    # ------------------------------------------------------------------ compiled fast path
    def _init_fast(self) -> tuple | None:
        """Load the numba kernels and pack this model's constants for them (once per model)."""
        fast = _load_fast()
        if fast is None:
            self._fk = None
            return None
        k = self.terms.k
        P = fast.pack_constants(
            (k.L1, k.m0_2, k.m1_2, k.J_th1, k.J_th2),
            self.terms.e1,
            self.terms.s2f,
            self.terms.D0,
            self.terms.C10,
            self.terms.C20,
            self.terms.Mblk,
            self.terms.Dmp,
            self.terms.K,
        )
        self._fk = (fast.rk4_batch, fast.rhs_batch, P)
        return self._fk

    def compiled_constants(self) -> tuple[NDArray[np.float64], tuple] | None:
        """(packed constants, N tag) of the compiled kernels, or None where that path is off.

        What ``_fast.rk4_batch`` / ``rhs_batch`` take besides the states and torques, for code that
        calls them inside its own compiled loop (the compiled UKF): the same equations as
        :meth:`step`, one place. None: numba unavailable or disabled (``FLEXARM_SIM_NO_NUMBA``).
        """
        fk = self._init_fast() if self._fk is _UNSET else self._fk
        return None if fk is None else (fk[2], self._ntag)

    def _compiled(
        self, v: ArrayLike, f: ArrayLike | None, h: float | None = None, substeps: int = 1
    ) -> NDArray | None:
        """Run the compiled kernel: ``substeps`` RK4 steps of h (s), or the right-hand side if h is None.

        Returns None where the compiled path does not apply (no numba, complex input for
        complex-step derivatives, shapes the numpy path must judge, e.g. to raise its errors).
        """
        fk = self._fk
        if fk is None:
            return None
        if fk is _UNSET:
            fk = self._init_fast()
            if fk is None:
                return None
        if type(v) is not np.ndarray:
            v = np.asarray(v)
        if v.dtype is not _F64:
            if v.dtype.kind not in "fiub":
                return None
            v = v.astype(np.float64)
        shape, n = v.shape, self.n_state
        if not shape or shape[-1] != n:
            return None
        shape = shape[:-1]
        V = np.ascontiguousarray(v.reshape(-1, n))
        if not V.flags.writeable:  # a read-only array would need its own compiled specialization
            V = V.copy()
        if f is None:
            F = self._f0
        else:
            if type(f) is not np.ndarray:
                f = np.asarray(f)
            if f.dtype is not _F64:
                if f.dtype.kind not in "fiub":
                    return None
                f = f.astype(np.float64)
            fs = f.shape
            if fs == (2,):
                F = f.reshape(1, 2)
            elif fs == (*shape, 2):
                F = f.reshape(-1, 2)
            elif fs[-1:] == (2,):
                try:
                    F = np.broadcast_to(f, (*shape, 2)).reshape(-1, 2)
                except ValueError:
                    return None
            else:
                return None
            F = np.ascontiguousarray(F)
            if not F.flags.writeable:
                F = F.copy()
        out = np.empty(V.shape)
        if h is None:
            fk[1](V, F, fk[2], self._ntag, out)  # _fast.rhs_batch
        else:
            fk[0](V, F, fk[2], self._ntag, h, substeps, out)  # _fast.rk4_batch
        return out.reshape(*shape, n) if shape else out[0]

    def warmup(self) -> bool:
        """Compile (or load from numba's on-disk cache) the fast kernels now, e.g. at node start-up.

        Without it the first ``rhs`` / ``step`` pays that cost. Returns True if the compiled
        path is in use, False if the numpy path is (numba unavailable or disabled by the
        ``FLEXARM_SIM_NO_NUMBA`` environment variable).
        """
        v = np.zeros(self.n_state)
        return self._compiled(v, None) is not None and self._compiled(v, None, self.dt) is not None

    # ------------------------------------------------------------------ numpy path
    def _prep(self, v: ArrayLike, f: ArrayLike | None) -> tuple[NDArray, NDArray, tuple[int, ...]]:
        V, shape = self._flat(v)
        Q = self._gen_force(f, shape, V.shape[0])
        if np.iscomplexobj(Q) and not np.iscomplexobj(V):
            V = V.astype(complex)
        return np.ascontiguousarray(V.T), np.ascontiguousarray(Q.T, dtype=V.dtype), shape

    def rhs(self, v: ArrayLike, f: ArrayLike | None = None, external: External | None = None) -> NDArray:
        """Right-hand side dv/dt = F(v, f) of eq. (12) (no noise, no impulse), batched.

        v : (..., n_state); f : torques (tau1, tau2) in N m, shape (..., 2) or (2,), None = 0.
        external : optional transverse point forces [(link, position m, force N), ...]
        (sustained contact). Complex input is supported (complex-step derivatives).
        Returns (..., n_state). Real input without ``external`` goes through the compiled path.
        """
        if not external:
            out = self._compiled(v, f)
            if out is not None:
                return out
        VT, QT, shape = self._prep(v, f)
        return np.ascontiguousarray(self._rhs_t(VT, QT, external).T).reshape(*shape, self.n_state)

    def step(
        self,
        v: ArrayLike,
        f: ArrayLike | None = None,
        dt: float | None = None,
        substeps: int = 1,
        external: External | None = None,
    ) -> NDArray:
        """Advance v by dt (s, default model.dt) with torque f held constant (zero-order hold), batched.

        Classical RK4 of the full nonlinear right-hand side (eqs. 15-17), in ``substeps``
        equal sub-steps. Unlike eq. (17), which freezes A(v_f(k)) over the step, every stage
        re-evaluates the nonlinear F, so this is proper fourth-order RK4. Real input without
        ``external`` runs all stages and sub-steps in one compiled call (``_fast.rk4_batch``).
        """
        h = (self.dt if dt is None else float(dt)) / int(substeps)
        if not external:
            out = self._compiled(v, f, h, int(substeps))
            if out is not None:
                return out
        VT, QT, shape = self._prep(v, f)
        F = self._rhs_t
        Kst = np.empty((4, *VT.shape), dtype=VT.dtype)  # the four stage derivatives
        wts = np.array([h / 6.0, h / 3.0, h / 3.0, h / 6.0])
        for _ in range(int(substeps)):
            F(VT, QT, external, Kst[0])
            F(VT + (0.5 * h) * Kst[0], QT, external, Kst[1])
            F(VT + (0.5 * h) * Kst[1], QT, external, Kst[2])
            F(VT + h * Kst[2], QT, external, Kst[3])
            VT = VT + (wts @ Kst.reshape(4, -1)).reshape(VT.shape)  # v + h/6 (k1 + 2 k2 + 2 k3 + k4)
        return np.ascontiguousarray(VT.T).reshape(*shape, self.n_state)

    def linearize(
        self, v0: ArrayLike | None = None, f0: ArrayLike | None = None, discrete: bool = False
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Jacobians (A, B) of F at (v0, f0) (default zeros: the paper's A(0), B(0) of eq. 44).

        Exact to rounding (complex-step derivative). discrete=True differentiates ``step``
        (one RK4 step of model.dt) instead of the continuous right-hand side.
        """
        n = self.n_state
        v0 = np.zeros(n) if v0 is None else np.asarray(v0, dtype=float).reshape(n)
        f0 = np.zeros(2) if f0 is None else np.asarray(f0, dtype=float).reshape(2)
        fn = self.step if discrete else self.rhs
        hc = 1e-30
        Vc = v0 + 1j * hc * np.eye(n)
        A = (fn(Vc, f0).imag / hc).T
        Fc = f0 + 1j * hc * np.eye(2)
        Bm = (fn(np.broadcast_to(v0, (2, n)).astype(complex), Fc).imag / hc).T
        return A, Bm

    # ------------------------------------------------------------------ mechanics
    def _dense(self, V: NDArray) -> tuple[NDArray, NDArray]:
        """Reference mass matrix M (B, n_q, n_q) and h (B, n_q) for a flat batch (no fast path)."""
        B = V.shape[0]
        N, N2 = self.n_modes, 2 * self.n_modes
        xT = self._base_t(np.ascontiguousarray(V.T))
        Pn0, X1, h1, h2, M11, M12, M22, al1, al2 = scalar_terms(list(xT), self.terms.k)
        Msym = np.outer(self.terms.E, self.terms.Sv) + np.outer(self.terms.Sv, self.terms.E)
        M = np.zeros((B, self.n_q, self.n_q), dtype=V.dtype)
        M[:, :N2, :N2] = self.terms.D0 + xT[B_C][:, None, None] * Msym  # modal block, eqs. (1)-(2)
        col = self.terms.C0 + np.stack([al1, al2], axis=1)[:, :, None] * self.terms.SE
        M[:, :N2, N2:] = col.transpose(0, 2, 1)
        M[:, N2:, :N2] = col
        M[:, N2, N2] = M11
        M[:, N2, N2 + 1] = M[:, N2 + 1, N2] = M12
        M[:, N2 + 1, N2 + 1] = M22
        aM = V[:, N2 : 2 * N2] @ self.terms.Mblk
        wsq = np.repeat(xT[B_W1 : B_W2 + 1].T ** 2, N, axis=1)
        h = np.zeros((B, self.n_q), dtype=V.dtype)
        h[:, :N2] = -wsq * aM + np.stack([Pn0, X1], axis=1) @ self.terms.E2T.T + V @ self.terms.dkT.T
        h[:, N2] = h1
        h[:, N2 + 1] = h2
        return M, h

    def _rhs_dense(self, v: ArrayLike, f: ArrayLike | None = None) -> NDArray:
        """Reference right-hand side by a dense solve of M ddq = Q f - h (for tests)."""
        V, shape = self._flat(v)
        B = V.shape[0]
        N2 = 2 * self.n_modes
        M, h = self._dense(V)
        r = -h
        r[:, N2:] += self._gen_force(f, shape, B)
        ddq = np.linalg.solve(M, r[..., None])[..., 0]
        dv = np.concatenate([ddq[:, :N2], V[:, :N2], ddq[:, N2:], V[:, 2 * N2 : 2 * N2 + 2]], axis=1)
        return dv.reshape(*shape, self.n_state)

    def split(self, v: ArrayLike) -> tuple[NDArray, NDArray]:
        """Return (q, dq), each (..., n_q), from v (eq. 11 order -> (u1, u2, theta1, theta2))."""
        v = np.asarray(v)
        q = np.concatenate([v[..., self.idx_u], v[..., self.idx_theta]], axis=-1)
        dq = np.concatenate([v[..., self.idx_du], v[..., self.idx_dtheta]], axis=-1)
        return q, dq

    def mass_matrix(self, v: ArrayLike) -> NDArray:
        """Mass matrix M(q) (kg, kg m, kg m^2 blocks), (..., n_q, n_q); q = (u1, u2, theta1, theta2)."""
        V, shape = self._flat(v)
        return self._dense(V)[0].reshape(*shape, self.n_q, self.n_q)

    def generalized_momentum(self, v: ArrayLike) -> NDArray:
        """Generalized momentum p = M(q) dq, shape (..., n_q)."""
        V, shape = self._flat(v)
        M = self._dense(V)[0]
        dq = self.split(V)[1]
        return (M @ dq[..., None])[..., 0].reshape(*shape, self.n_q)

    def kinetic_energy(self, v: ArrayLike) -> NDArray:
        """Kinetic energy 1/2 dq^T M dq (J), shape (...)."""
        V, shape = self._flat(v)
        dq = self.split(V)[1]
        M = self._dense(V)[0]
        return 0.5 * np.einsum("bi,bij,bj->b", dq, M, dq).reshape(shape)

    def strain_energy(self, v: ArrayLike) -> NDArray:
        """Strain energy 1/2 sum_i EI_i int u_i''^2 dx = 1/2 u^T K u (J), shape (...)."""
        V, shape = self._flat(v)
        a = V[:, self.idx_u]
        return 0.5 * np.einsum("bi,ij,bj->b", a, self.terms.K, a).reshape(shape)

    def energy(self, v: ArrayLike) -> NDArray:
        """Total mechanical energy, kinetic + strain (J), shape (...). No gravity (horizontal plane)."""
        return self.kinetic_energy(v) + self.strain_energy(v)

    def power_of_torques(self, v: ArrayLike, f: ArrayLike) -> NDArray:
        """Power of the motors (W): tau1 dth1 + tau2 (dth2 - dth1), shape (...)."""
        v = np.asarray(v, dtype=float)
        f = np.asarray(f, dtype=float)
        w = v[..., self.idx_dtheta]
        return f[..., 0] * w[..., 0] + f[..., 1] * (w[..., 1] - w[..., 0])

    def contact_jacobian(self, v: ArrayLike, link: int, x: float) -> NDArray:
        """Generalized force (..., n_q) of a unit transverse force (along n_link) at x (m) on link 1 or 2.

        x in (0, l_i + h_i]; beyond l_i the point is on the rigid tip unit (deflection u_i(l_i)).
        """
        self._check_point(link, x)
        V, shape = self._flat(v)
        J = self._jacobian_t(self._base_t(np.ascontiguousarray(V.T)), link, float(x))
        return np.ascontiguousarray(J.T).reshape(*shape, self.n_q)

    def contact_jacobians(self, v: ArrayLike, points: Sequence[tuple[int, float]]) -> NDArray:
        """``contact_jacobian`` of one state v (n_state,) at many points [(link, x m), ...]: (H, n_q).

        The same rows as H calls of ``contact_jacobian`` (test_core_model.py). The rows' parts that
        do not depend on the state (the mode shapes at the points, x) are kept per list of points
        (the isolator's hypothesis grids come back every sample of a refinement).
        """
        key = tuple(points)
        static = self._jacobian_rows.get(key)
        if static is None:
            static = self._static_jacobian_rows(points)
            if len(self._jacobian_rows) >= 64:  # a bounded memo: the grids in use are few
                self._jacobian_rows.clear()
            self._jacobian_rows[key] = static
        J0, two = static
        v = np.asarray(v, dtype=float).reshape(self.n_state)
        N = self.n_modes
        # the state's terms are the same for every link-2 point (``_jacobian_t``: cos(th2 - th1)
        # phi1(l1) and L1 c + U1 s); link 1 has none
        state = self._jacobian_t(self._base_t(np.ascontiguousarray(v[:, None])), 2, self.L2)[:, 0]
        J = J0.copy()
        J[two, :N] = state[:N]
        J[two, 2 * N] = state[2 * N]
        return J

    def _static_jacobian_rows(self, points: Sequence[tuple[int, float]]) -> tuple[NDArray, NDArray]:
        """Rows of ``contact_jacobians`` (``_jacobian_t`` per point; the state's terms are set per call)."""
        xT = self._base_t(np.zeros((self.n_state, 1)))
        rows = []
        for link, x in points:
            self._check_point(link, x)
            rows.append(self._jacobian_t(xT, link, float(x))[:, 0])
        J = np.array(rows).reshape(len(points), self.n_q)
        J.setflags(write=False)
        return J, np.array([p[0] == 2 for p in points], dtype=bool)

    def apply_impulse(self, v: ArrayLike, link: int, x: float, s0: float) -> NDArray:
        """State just after a transverse impulse s0 (N s) at x (m) on link (eqs. 1-2, 5).

        The generalized momentum jumps by J^T s0: dq+ = dq + M^-1 J^T s0, q unchanged.
        """
        V, shape = self._flat(v)
        self._check_point(link, x)
        J = self._jacobian_t(self._base_t(np.ascontiguousarray(V.T)), link, float(x)).T
        M = self._dense(V)[0]
        ddq = np.linalg.solve(M, (J * float(s0))[..., None])[..., 0]
        out = V.copy()
        out[:, self.idx_du] += ddq[:, : 2 * self.n_modes]
        out[:, self.idx_dtheta] += ddq[:, 2 * self.n_modes :]
        return out.reshape(*shape, self.n_state)

    # ------------------------------------------------------------------ outputs
    def observe(self, v: ArrayLike) -> NDArray:
        """Noise-free output y = C v of eq. (13), shape (..., 4)."""
        return np.asarray(v) @ self.terms.C.T

    def _is_single(self, v: NDArray) -> bool:
        """True for one real float64 state of shape (n_state,), where the per-sample fast paths apply."""
        return v.dtype is _F64 and v.shape == (self.n_state,)

    def _tip_deflection_single(self, v: NDArray) -> tuple[float, float]:
        """(u_1(l1), u_2(l2)) of one state as floats (the same dot products as the batched path)."""
        N, i = self.n_modes, 2 * self.n_modes
        return float(v[i : i + N].dot(self.terms.e1)), float(v[i + N : i + 2 * N].dot(self.terms.e2))

    def tip_deflection(self, v: ArrayLike) -> NDArray:
        """Beam-end deflections (u_1(l1), u_2(l2)) (m) of eq. (59), shape (..., 2)."""
        v = np.asarray(v)
        if self._is_single(v):
            return np.array(self._tip_deflection_single(v))
        N = self.n_modes
        u = v[..., self.idx_u]
        return np.stack([u[..., :N] @ self.terms.e1, u[..., N:] @ self.terms.e2], axis=-1)

    def tip_position(self, v: ArrayLike) -> NDArray:
        """Tool-point position (X, Y) (m) of eqs. (57)-(58), shape (..., 2)."""
        v = np.asarray(v)
        if self._is_single(v):  # one state (per sample): scalar math, no array temporaries
            t1, t2 = v.item(-2), v.item(-1)
            if math.isfinite(t1) and math.isfinite(t2):  # else np.cos's NaN (math.cos raises)
                d1, d2 = self._tip_deflection_single(v)
                c1, s1, c2, s2 = math.cos(t1), math.sin(t1), math.cos(t2), math.sin(t2)
                X = self.L1 * c1 - d1 * s1 + self.L2 * c2 - d2 * s2  # eq. (57)
                Y = self.L1 * s1 + d1 * c1 + self.L2 * s2 + d2 * c2  # eq. (58)
                return np.array([X, Y])
        d = self.tip_deflection(v)
        t1, t2 = v[..., -2], v[..., -1]
        c1, s1, c2, s2 = np.cos(t1), np.sin(t1), np.cos(t2), np.sin(t2)
        X = self.L1 * c1 - d[..., 0] * s1 + self.L2 * c2 - d[..., 1] * s2  # eq. (57)
        Y = self.L1 * s1 + d[..., 0] * c1 + self.L2 * s2 + d[..., 1] * c2  # eq. (58)
        return np.stack([X, Y], axis=-1)

    def state(
        self,
        theta: Sequence[float] = (0.0, 0.0),
        dtheta: Sequence[float] = (0.0, 0.0),
        u: ArrayLike | None = None,
        du: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Build v in eq. (11) order from angles (rad), rates (rad/s), modal displacements u (m) and rates.

        u, du : (u_11..u_1N, u_21..u_2N), length 2N or shape (2, N); None = 0.
        """
        N = self.n_modes
        v = np.zeros(self.n_state)
        for name, val, idx in (("u", u, self.idx_u), ("du", du, self.idx_du)):
            if val is not None:
                a = np.asarray(val, dtype=float).reshape(-1)
                if a.size != 2 * N:
                    raise ValueError(f"{name}: expected {2 * N} modal values, got {a.size}")
                v[idx] = a
        for name, val, idx in (("theta", theta, self.idx_theta), ("dtheta", dtheta, self.idx_dtheta)):
            a = np.asarray(val, dtype=float).reshape(-1)
            if a.size != 2:
                raise ValueError(f"{name}: expected 2 values, got {a.size}")
            v[idx] = a
        return v

    # ------------------------------------------------------------------ noise, frequencies
    def process_noise_cov(self, dt: float | None = None) -> NDArray[np.float64]:
        """Q_d = G W G^T dt with G = I, W = process_noise_intensity I (design.md), (n_state, n_state)."""
        h = self.dt if dt is None else float(dt)
        return self.params.process_noise_intensity * h * np.eye(self.n_state)

    def observation_noise_cov(self) -> NDArray[np.float64]:
        """V = observation_noise I_4 of eq. (13) with E = I, (4, 4)."""
        return self.params.observation_noise * np.eye(4)

    def natural_frequencies(self, locked_joints: bool = False) -> NDArray[np.float64]:
        """Natural frequencies (Hz, ascending, 2N values) of the flexible modes linearised at theta = 0.

        locked_joints=False: free joints (no torque); True: theta1, theta2 held fixed.
        """
        M = self.mass_matrix(np.zeros(self.n_state))
        N2 = 2 * self.n_modes
        if locked_joints:
            lam = scipy.linalg.eigh(self.terms.K, M[:N2, :N2], eigvals_only=True)
        else:
            K = np.zeros((self.n_q, self.n_q))
            K[:N2, :N2] = self.terms.K
            lam = scipy.linalg.eigh(K, M, eigvals_only=True)[2:]  # drop the two rigid-body zeros
        return np.sqrt(np.maximum(lam, 0.0)) / (2.0 * math.pi)

    @functools.cached_property
    def _max_eig(self) -> float:
        lam = 0.0
        for d in np.linspace(0.0, math.pi, 7):
            A, _ = self.linearize(self.state(theta=(0.0, d)))
            lam = max(lam, float(np.max(np.abs(np.linalg.eigvals(A)))))
        return lam

    def max_stable_dt(self) -> float:
        """Largest stable RK4 step (s): |lambda| dt < 2.8 for the fastest mode.

        The linearisation at rest is taken over theta2 - theta1 in [0, pi] and the largest |lambda| used.
        """
        return RK4_STABILITY / self._max_eig

    def stable_substeps(self, dt: float | None = None) -> int:
        """Smallest number of RK4 sub-steps of dt (s, default model.dt) that is stable."""
        h = self.dt if dt is None else float(dt)
        return max(1, math.ceil(h / self.max_stable_dt() - 1e-12))
