# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Contact of the flexible arm with fixed round posts in its plane (Hunt-Crossley compliant contact).

The paper (eq. 5) models a collision as an impulse; a fixed obstacle is a sustained contact
(science.md). Here the normal force of a post on a link is of Hunt-Crossley form

    F = k delta^n + lambda delta^n d(delta)/dt,   clipped at F >= 0,

with delta the penetration of the link's centre line into the post's effective circle (radius
R + h_b / 2, the post radius plus half the in-plane beam thickness of that link, so delta = 0 is
the beam's surface touching the post's surface). The material points that can touch a post are
the deflected centre lines of the kinematics of ``model`` (e_i, n_i the link axes, theta2 absolute):

  link 1:  r = x e1 + u1(min(x, l1)) n1,                     0 <= x <= L1 (beam 1, tip unit 1)
  link 2:  r = O2 + x e2 + u2(min(x, l2)) n2,                0 <= x <= L2 (beam 2, tip unit 2, tool)
           O2 = L1 e1 + u1(l1) n1

(the tip units continue the beam end straight along e_i, as phi'(l) = 0; their thickness is taken
as the beam's). For each post and link the closest material point x* minimises |r(x) - c|
(coarse grid, then safeguarded Newton steps on d/dx |r - c|^2 / 2 to |dx| < 1e-11 m). With the
unit normal n^ = (r - c) / |r - c| (post -> arm), the generalized force on q = (u1, u2, th1, th2) is

    g = F (dr/dq)^T n^     (the full 2-D point Jacobian: its axial part is not zero on a deflected link)

and d(delta)/dt = -n^ . dr/dt = -g^T dq / F. At the exact closest point (dr/dx . n^ = 0) this is
-dV/dq of V = k delta^(n+1) / (n+1) (envelope theorem), so the elastic part of the contact is
conservative and the damping part only removes energy (lambda delta^n delta_dot^2 >= 0; the clip
only cuts a force that would pull). A link-2 closest point at its hub end x* = 0 is the joint O2,
which link 1 already covers (its x = L1); it is dropped so the convex elbow is not counted twice.

The equations of motion with contact are those of ``model`` plus M(q)^-1 g(v) on the
acceleration rows of eq. (12); ``ContactModel.step`` integrates them by classical RK4 with g
re-evaluated at every stage.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .link_shape import LinkShape
from .model import External, FlexArmModel
from .obstacle import Contact, ContactResult, Obstacle, finite_number

__all__ = ["Contact", "ContactModel", "ContactPlan", "ContactResult", "Obstacle"]

#: Newton steps on the closest point stop below this step (m).
_X_TOL = 1e-11
_MAX_ITER = 60


@dataclass(frozen=True)
class ContactPlan:
    """Contact plan of one step: the (obstacle, link) pairs that can touch, and the RK4 sub-steps."""

    pairs: tuple[tuple[int, int], ...]
    substeps: int


class ContactModel:
    """Contact forces of fixed posts on the arm of ``model`` and RK4 integration with them.

    Parameters
    ----------
    model : FlexArmModel
    obstacles : sequence of Obstacle
    max_substeps : int
        Upper bound of ``substeps`` (default 64).
    reference_penetration : float
        delta_ref floor (m) of the sub-step rule, so that the first contact step is already
        resolved (default 0.5 mm).
    gate : float
        Fixed margin (m) of the gates that decide whether a contact can act in a step (default
        1 mm; it covers what the point accelerations add to the linear prediction in one step).
    n_grid : int
        Coarse grid intervals per beam of the closest-point search (default 32).
    h_omega : float
        Accuracy bound of the sub-step rule (default 0.5).

    Sub-step rule (``substeps``): for each pair that can touch within dt, at
    delta_ref = max(delta + max(delta_dot, 0) dt, reference_penetration), the linearised
    contact stiffness k_c = n delta_ref^(n-1) (k + lambda max(delta_dot, 0)) (dF/d delta) and
    damping c = lambda delta_ref^n (dF/d delta_dot) act on the effective mass at the contact
    point m_eff = 1 / (j^T M^-1 j), j = (dr/dq)^T n^; the RK4 sub-step h = dt / n_sub keeps
    h sqrt(k_c / m_eff) <= h_omega and h c / m_eff <= h_omega (h_omega = 0.5, for accuracy),
    n_sub <= max_substeps (past the cap accuracy degrades). The plant uses max(its own sub-steps,
    this). By Weyl's inequality the contact raises the arm's largest omega^2 by at most
    k_c / m_eff, so h omega <= sqrt((h omega_arm)^2 + h_omega^2): inside RK4's bound 2.8 while the
    plant's own sub-steps keep h omega_arm <= 2.75 (N = 2 at 1 ms: 0.32). Measured with h_omega =
    0.5 and lambda = 0: the mechanical energy after 300 ms of repeated contacts is within 2e-4
    (link 1, tip units) to 9e-4 (a sustained contact of beam 2) of its value before; h_omega =
    0.25 brings that to ~2e-5 at twice the cost.

    All state arguments are single states v (n_state,) in eq. (11) order.
    """

    def __init__(
        self,
        model: FlexArmModel,
        obstacles: Sequence[Obstacle],
        max_substeps: int = 64,
        reference_penetration: float = 5e-4,
        gate: float = 1e-3,
        n_grid: int = 32,
        h_omega: float = 0.5,
    ) -> None:
        self.model = model
        obs = tuple(obstacles)
        for i, ob in enumerate(obs):
            if not isinstance(ob, Obstacle):
                raise TypeError(f"obstacles[{i}]: expected Obstacle, got {type(ob).__name__}")
        if isinstance(max_substeps, bool) or int(max_substeps) != max_substeps or max_substeps < 1:
            raise ValueError(f"max_substeps: must be an integer >= 1, got {max_substeps!r}")
        if not finite_number("reference_penetration", reference_penetration) > 0.0:
            raise ValueError(f"reference_penetration: must be > 0, got {reference_penetration!r}")
        if not finite_number("gate", gate) >= 0.0:
            raise ValueError(f"gate: must be >= 0, got {gate!r}")
        self.obstacles = obs
        self.max_substeps = int(max_substeps)
        self.reference_penetration = float(reference_penetration)
        self.gate = float(gate)
        if not finite_number("h_omega", h_omega) > 0.0:
            raise ValueError(f"h_omega: must be > 0, got {h_omega!r}")
        self.h_omega = float(h_omega)
        p = model.params
        N = model.n_modes
        self._N = N
        self._links = (
            LinkShape(model.modes[0], model.L1, 0.5 * p.beam_thickness1, int(n_grid)),
            LinkShape(model.modes[1], model.L2, 0.5 * p.beam_thickness2, int(n_grid)),
        )
        for i, ob in enumerate(obs):
            if math.hypot(ob.x, ob.y) <= ob.radius + self._links[0].half:
                raise ValueError(
                    f"obstacles[{i}]: the post at ({ob.x:g}, {ob.y:g}) m covers the base joint O1"
                )
        # Mass-matrix pieces of model._dense (single state, fewer numpy calls); checked in the tests.
        t = model.terms
        self._D0 = t.D0
        self._Msym = np.outer(t.E, t.Sv) + np.outer(t.Sv, t.E)
        self._C0, self._SE, self._Mblk, self._k = t.C0, t.SE, t.Mblk, t.k
        self._e1, self._s2f = np.array(t.e1), np.array(t.s2f)
        # |v| @ _bound_w = (sum |u_1k| max|phi_1k|, same for link 2, sum |du_ik| max|phi_ik|, |w1|, |w2|).
        W = np.zeros((model.n_state, 5))
        pm = np.concatenate([self._links[0].phimax, self._links[1].phimax])
        W[2 * N : 3 * N, 0] = pm[:N]
        W[3 * N : 4 * N, 1] = pm[N:]
        W[: 2 * N, 2] = pm
        W[4 * N, 3] = W[4 * N + 1, 4] = 1.0
        self._bound_w = W
        self._zero = np.zeros(model.n_q)
        self._zero.setflags(write=False)
        self._none = ContactResult(0.0, (), self._zero, 0.0)

    # ------------------------------------------------------------------ mechanics
    def mass_matrix(self, v: NDArray) -> NDArray[np.float64]:
        """M(q) (n_q, n_q) of ``model`` at a single state v (same as model.mass_matrix, cheaper)."""
        N, N2 = self._N, 2 * self._N
        k = self._k
        d = v[-1] - v[-2]
        c, s = math.cos(d), math.sin(d)
        u = v[N2 : 2 * N2]
        U1 = float(self._e1 @ u[:N])
        S2 = float(self._s2f @ u[N:])
        aM = self._Mblk @ u
        qa1 = float(aM[:N] @ u[:N])
        qa2 = float(aM[N:] @ u[N:])
        al1 = k.L1 * c + U1 * s
        al2 = k.m1_2 * c - S2 * s
        M = np.empty((N2 + 2, N2 + 2))
        M[:N2, :N2] = self._D0 + c * self._Msym
        col = self._C0 + np.array([[al1], [al2]]) * self._SE
        M[:N2, N2:] = col.T
        M[N2:, :N2] = col
        M[N2, N2] = k.J_th1 + qa1 + k.m0_2 * U1 * U1
        M[N2, N2 + 1] = M[N2 + 1, N2] = k.m1_2 * al1 + S2 * (U1 * c - k.L1 * s)
        M[N2 + 1, N2 + 1] = k.J_th2 + qa2
        return M

    def _frame(self, v: NDArray, link: int) -> tuple[float, float, float, float, float, float]:
        """Origin (m) and axis of link: (ox, oy, cos th_link, sin th_link, cos th1, sin th1); link 2 at O2."""
        N = self._N
        t1 = float(v[-2])
        c1, s1 = math.cos(t1), math.sin(t1)
        if link == 1:
            return 0.0, 0.0, c1, s1, c1, s1
        U1 = float(self._e1 @ v[2 * N : 3 * N])
        L1 = self.model.L1
        t2 = float(v[-1])
        return L1 * c1 - U1 * s1, L1 * s1 + U1 * c1, math.cos(t2), math.sin(t2), c1, s1

    def _bounds(self, v: NDArray) -> tuple[float, float, float]:
        """Deflection bounds max|u_i(x)| (m) of both links and a bound of every point's speed (m/s)."""
        b1, b2, sdu, w1, w2 = (np.abs(v) @ self._bound_w).tolist()
        return b1, b2, w1 * (self._links[0].L + b1) + w2 * (self._links[1].L + b2) + sdu

    def _near_pairs(self, v: NDArray, margin: float) -> list[tuple[int, int]]:
        """(obstacle, link) pairs whose post is within margin (m) of the bounding region of the link."""
        if not self.obstacles:
            return []
        b1, b2, _ = self._bounds(v)
        out = []
        for link, bnd in ((1, b1), (2, b2)):
            ox, oy, ce, se, _, _ = self._frame(v, link)
            L = self._links[link - 1].L
            reach = bnd + margin + self._links[link - 1].half
            for i, ob in enumerate(self.obstacles):
                px, py = ob.x - ox, ob.y - oy
                a = px * ce + py * se
                b = py * ce - px * se
                da = a - min(max(a, 0.0), L)
                if da * da + b * b <= (ob.radius + reach) ** 2:  # distance to the rigid segment
                    out.append((i, link))
        return out

    def near(self, v: ArrayLike, margin: float = 0.0) -> bool:
        """Cheap bound: True if some post may be within margin (m) of the arm's surface at v.

        Uses the distance of each post centre to the rigid segments O1-(L1 e1) and
        O2-(O2 + L2 e2) against R + h_b / 2 + max|u_i| + margin (max|u_i| bounded by
        sum_k |u_ik| max|phi_k|). False guarantees no contact at v.
        """
        return bool(self._near_pairs(self._vec(v), float(margin)))

    def _vec(self, v: ArrayLike) -> NDArray:
        v = np.asarray(v, dtype=float)
        if v.shape != (self.model.n_state,):
            raise ValueError(f"v: expected shape ({self.model.n_state},), got {v.shape}")
        return v

    def _closest(self, v: NDArray, i: int, link: int) -> tuple | None:
        """Closest material point of link to post i: (x, delta, n^, point, j) or None (dropped O2 end)."""
        N, N2 = self._N, 2 * self._N
        ob = self.obstacles[i]
        lk = self._links[link - 1]
        ox, oy, ce, se, c1, s1 = self._frame(v, link)
        u = v[N2 : N2 + N] if link == 1 else v[N2 + N : 2 * N2]
        ul = u.tolist()
        px, py = ob.x - ox, ob.y - oy
        a = px * ce + py * se  # post centre in the link frame (e, n)
        b = py * ce - px * se
        uu = lk.tab @ u
        D = (lk.xs - a) ** 2 + (uu - b) ** 2
        j = int(D.argmin())
        last = lk.last
        phis: list[float] | None
        if j == 0 and a <= 0.0:
            x, uc, phis = 0.0, 0.0, [0.0] * N
        elif j == last and a >= lk.L:
            x, uc, phis = lk.L, float(uu[last]), None
        else:  # safeguarded Newton on D'(x) = (x - a) + (u - b) u' = 0
            xs = lk.xsl
            jl, jh = max(j - 1, 0), min(j + 1, last)
            lo, hi = xs[jl], xs[jh]
            x = xs[j]
            if 0 < j < last:  # start at the vertex of the parabola through the three grid values
                d0, d1, d2 = float(D[jl]), float(D[j]), float(D[jh])
                den = d0 - 2.0 * d1 + d2
                if den > 0.0:
                    x = min(max(x + 0.5 * (hi - x) * (d0 - d2) / den, lo), hi)
            for _ in range(_MAX_ITER):
                uc, du, ddu, phis = lk.eval(x, ul)
                g1 = (x - a) + (uc - b) * du
                if g1 > 0.0:
                    hi = x
                else:
                    lo = x
                g2 = 1.0 + du * du + (uc - b) * ddu
                xn = x - g1 / g2 if g2 > 0.0 else lo - 1.0
                if not lo < xn < hi:
                    xn = 0.5 * (lo + hi)
                if abs(xn - x) < _X_TOL:
                    break
                x = xn
        if link == 2 and x <= 0.0:
            return None  # the joint O2: link 1's x = L1 covers it
        dx, dy = x - a, uc - b  # r - c in the link frame
        dist = math.hypot(dx, dy)
        if dist > 0.0:
            ne, nn = dx / dist, dy / dist
        else:  # post centre on the centre line: push along +n
            ne, nn = 0.0, 1.0
        nx, ny = ne * ce - nn * se, ne * se + nn * ce  # n^ in the base frame
        point = (ox + x * ce - uc * se, oy + x * se + uc * ce)
        delta = ob.radius + lk.half - dist
        # j = (dr/dq)^T n^: dr/du_k = phi_k n, dr/dth_link = x n - u e (+ the O2 terms for link 2).
        jv = np.zeros(N2 + 2)
        ph = lk.tip if phis is None else np.array(phis)
        if link == 1:
            jv[:N] = ph * nn
            jv[N2] = x * nn - uc * ne
        else:
            n1n = nx * -s1 + ny * c1  # n1 . n^
            e1n = nx * c1 + ny * s1  # e1 . n^
            U1 = float(self._e1 @ v[N2 : N2 + N])
            jv[:N] = self._e1 * n1n  # dO2/du_1k = phi_1k(l1) n1
            jv[N:N2] = ph * nn
            jv[N2] = self.model.L1 * n1n - U1 * e1n  # dO2/dth1 = L1 n1 - U1 e1
            jv[N2 + 1] = x * nn - uc * ne
        return x, delta, (nx, ny), point, jv

    def _dq(self, v: NDArray) -> NDArray:
        N2 = 2 * self._N
        return np.concatenate([v[:N2], v[2 * N2 : 2 * N2 + 2]])

    def _contacts(self, v: NDArray, pairs: Sequence[tuple[int, int]]) -> tuple[NDArray, list[Contact], float]:
        """Generalized force, touching pairs and stored energy for the given candidate pairs."""
        g = None
        out: list[Contact] = []
        energy = 0.0
        dq = None
        for i, link in pairs:
            cp = self._closest(v, i, link)
            if cp is None or not cp[1] > 0.0:
                continue
            x, delta, nrm, point, jv = cp
            if dq is None:
                dq = self._dq(v)
            rate = -float(jv @ dq)  # delta_dot = -n^ . dr/dt
            ob = self.obstacles[i]
            F = ob.normal_force(delta, rate)  # Hunt-Crossley, F >= 0
            energy += ob.potential(delta)
            if F > 0.0:
                g = F * jv if g is None else g + F * jv  # g = F (dr/dq)^T n^
            out.append(Contact(i, link, x, delta, rate, F, point, nrm))
        return (self._zero if g is None else g), out, energy

    def evaluate(self, v: ArrayLike) -> ContactResult:
        """Contact at state v: total force (N), touching pairs, generalized force (n_q,), energy (J)."""
        v = self._vec(v)
        if not np.isfinite(v).all():
            raise FloatingPointError("v: state is not finite")
        pairs = self._near_pairs(v, 0.0)
        if not pairs:
            return self._none
        g, cs, energy = self._contacts(v, pairs)
        if g is not self._zero:
            g = g.copy()
            g.setflags(write=False)
        return ContactResult(float(sum(c.force for c in cs)), tuple(cs), g, energy)

    def generalized_force(self, v: ArrayLike) -> NDArray[np.float64]:
        """Generalized contact force g(v) (n_q,) on q = (u1, u2, theta1, theta2) (N, N m)."""
        v = self._vec(v)
        return np.array(self._contacts(v, self._near_pairs(v, 0.0))[0])

    # ------------------------------------------------------------------ integration
    def _margin(self, v: NDArray, dt: float) -> float:
        return 2.0 * self._bounds(v)[2] * dt + self.gate

    def plan(self, v: ArrayLike, dt: float) -> ContactPlan | None:
        """Pairs that can touch within dt (s) from v and the sub-steps of the class rule; None if none can.

        A pair can touch if delta + max(delta_dot, 0) dt + gate > 0 at v (its closest point),
        after the cheap ``near`` bound with margin 2 dt max|point speed| + gate.
        """
        v = self._vec(v)
        pairs = self._near_pairs(v, self._margin(v, dt))
        if not pairs:
            return None
        dq = self._dq(v)
        keep, n_sub, Mi = [], 1, None
        for i, link in pairs:
            cp = self._closest(v, i, link)
            if cp is None:
                continue
            delta, jv = cp[1], cp[4]
            rate = -float(jv @ dq)
            reach = delta + max(rate, 0.0) * dt
            if reach + self.gate <= 0.0:
                continue
            keep.append((i, link))
            ob = self.obstacles[i]
            if Mi is None:
                Mi = np.linalg.inv(self.mass_matrix(v))
            jMj = float(jv @ Mi @ jv)
            if not jMj > 0.0:
                continue
            d_ref = max(reach, self.reference_penetration)
            n = ob.exponent
            kc = n * d_ref ** (n - 1.0) * (ob.stiffness + ob.damping * max(rate, 0.0))
            cc = ob.damping * d_ref**n
            w = math.sqrt(kc * jMj)  # sqrt(k_c / m_eff), m_eff = 1 / (j^T M^-1 j)
            need = dt * max(w, cc * jMj) / self.h_omega
            n_sub = max(n_sub, min(self.max_substeps, math.ceil(need - 1e-9)))
        if not keep:
            return None
        return ContactPlan(tuple(keep), n_sub)

    def substeps(self, v: ArrayLike, dt: float) -> int:
        """RK4 sub-steps (>= 1, <= max_substeps) that resolve the contact over dt (s) from v (class rule)."""
        plan = self.plan(v, float(dt))
        return 1 if plan is None else plan.substeps

    def rhs(
        self,
        v: NDArray,
        f: ArrayLike | None,
        external: External | None = None,
        pairs: Sequence[tuple[int, int]] | None = None,
    ) -> tuple[NDArray, bool]:
        """dv/dt = F(v, f) + [M^-1 g(v) on the acceleration rows] (eq. 12 with contact); and whether g != 0.

        pairs : candidate (obstacle, link) pairs (default: all near ones at v).
        Non-finite v skips the contact (the model's right-hand side carries the NaN on).
        """
        dv = self.model.rhs(v, f, external=external)
        if not np.isfinite(v).all():
            return dv, False
        if pairs is None:
            pairs = self._near_pairs(v, 0.0)
        g = self._contacts(v, pairs)[0]
        if g is self._zero:
            return dv, False
        N2 = 2 * self._N
        a = np.linalg.solve(self.mass_matrix(v), g)  # M ddq = ... + g
        dv = dv.copy()
        dv[:N2] += a[:N2]
        dv[2 * N2 : 2 * N2 + 2] += a[N2:]
        return dv, True

    def step(
        self,
        v: ArrayLike,
        f: ArrayLike | None,
        dt: float,
        substeps: int | None = None,
        external: External | None = None,
        pairs: Sequence[tuple[int, int]] | None = None,
    ) -> tuple[NDArray[np.float64], bool]:
        """Classical RK4 with contact over dt (s), f held; returns (v, whether a contact force acted).

        The contact force is re-evaluated at every stage. substeps : equal sub-steps (default
        ``substeps(v, dt)``); pairs : candidate pairs for the whole step (default: those of the
        plan at v, which covers the motion over dt).
        """
        v = self._vec(v).copy()
        if pairs is None or substeps is None:
            plan = self.plan(v, float(dt))
            if pairs is None:
                pairs = () if plan is None else plan.pairs
            if substeps is None:
                substeps = 1 if plan is None else plan.substeps
        n = int(substeps)
        h = float(dt) / n
        acted = False
        for _ in range(n):
            k1, a1 = self.rhs(v, f, external, pairs)
            k2, a2 = self.rhs(v + (0.5 * h) * k1, f, external, pairs)
            k3, a3 = self.rhs(v + (0.5 * h) * k2, f, external, pairs)
            k4, a4 = self.rhs(v + h * k3, f, external, pairs)
            v = v + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            acted = acted or a1 or a2 or a3 or a4
        return v, acted
