# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Equations of motion of flexarm_sim.core.model against independent references.

The reference mechanics here is written from the kinematics alone (positions of quadrature
points of both beams and of the tip masses, eqs. 8, 57-58): M = sum m J^T J with J by complex-step
differentiation of the positions, the Coriolis/centripetal vector from finite differences of M
(Christoffel symbols), K from quadrature of EI phi''^2. Nothing of the model's closed form is reused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params
from scipy.optimize import brentq

P0 = load_params()
P_UNDAMPED = load_params(overrides={"kelvin_voigt_damping": 0.0})


@pytest.fixture(scope="module")
def model():
    return FlexArmModel(P0, n_modes=2)


@pytest.fixture(scope="module")
def model_undamped():
    return FlexArmModel(P_UNDAMPED, n_modes=2)


def random_states(m, n, seed=0, big=True):
    rng = np.random.default_rng(seed)
    V = np.zeros((n, m.n_state))
    V[:, m.idx_theta] = rng.uniform(-math.pi, math.pi, (n, 2))
    V[:, m.idx_dtheta] = rng.normal(0, 2.0, (n, 2))
    V[:, m.idx_u] = rng.normal(0, 5e-3 if big else 1e-4, (n, 2 * m.n_modes))
    V[:, m.idx_du] = rng.normal(0, 0.2, (n, 2 * m.n_modes))
    return V


# ----------------------------------------------------------------- independent reference mechanics
def _frames(t):
    return np.array([np.cos(t), np.sin(t)]), np.array([-np.sin(t), np.cos(t)])


def ref_points(m, q, n_gauss=40):
    """Positions (P, 2) of mass points (beam quadrature nodes, O2, tool point) and masses (P,)."""
    p, N = m.params, m.n_modes
    a1, a2, t1, t2 = q[:N], q[N : 2 * N], q[2 * N], q[2 * N + 1]
    e1, n1 = _frames(t1)
    e2, n2 = _frames(t2)
    xg, wg = np.polynomial.legendre.leggauss(n_gauss)
    x1, w1 = 0.5 * p.link_length1 * (xg + 1), 0.5 * p.link_length1 * wg
    x2, w2 = 0.5 * p.link_length2 * (xg + 1), 0.5 * p.link_length2 * wg
    u1 = m.modes[0].phi(x1) @ a1
    u2 = m.modes[1].phi(x2) @ a2
    U1 = m.modes[0].phi(p.link_length1) @ a1
    U2 = m.modes[1].phi(p.link_length2) @ a2
    L1, L2 = p.link_length1 + p.tip_offset1, p.link_length2 + p.tip_offset2
    beam1 = x1[:, None] * e1 + u1[:, None] * n1
    O2 = L1 * e1 + U1 * n1
    beam2 = O2 + x2[:, None] * e2 + u2[:, None] * n2
    tool = O2 + L2 * e2 + U2 * n2
    pos = np.concatenate([beam1, O2[None], beam2, tool[None]])
    mass = np.concatenate([p.mass_per_length1 * w1, [p.tip_mass1], p.mass_per_length2 * w2, [p.tip_mass2]])
    return pos, mass


def ref_mass_matrix(m, q):
    nq = m.n_q
    h = 1e-30
    pos0, mass = ref_points(m, q)
    J = np.empty((pos0.shape[0], 2, nq))
    for j in range(nq):
        dq = np.zeros(nq, dtype=complex)
        dq[j] = 1j * h
        J[:, :, j] = ref_points(m, q + dq)[0].imag / h
    M = np.einsum("p,pai,paj->ij", mass, J, J)
    p = m.params
    M[2 * m.n_modes, 2 * m.n_modes] += p.hub_inertia1 + p.tip_inertia1  # turn with theta1
    M[2 * m.n_modes + 1, 2 * m.n_modes + 1] += p.hub_inertia2 + p.tip_inertia2  # turn with theta2
    return M


def ref_bias(m, q, dq, eps=1e-6):
    """Coriolis/centripetal vector c_i = sum_jk (d_k M_ij - 1/2 d_i M_jk) dq_j dq_k (no stiffness)."""
    nq = m.n_q
    dM = np.empty((nq, nq, nq))
    scale = np.where(np.arange(nq) < 2 * m.n_modes, 1e-3, 1.0)
    for k in range(nq):
        e = np.zeros(nq)
        e[k] = eps * scale[k]
        dM[k] = (ref_mass_matrix(m, q + e) - ref_mass_matrix(m, q - e)) / (2 * e[k])
    return np.einsum("kij,j,k->i", dM, dq, dq) - 0.5 * np.einsum("ijk,j,k->i", dM, dq, dq)


def ref_stiffness(m):
    p = m.params
    xg, wg = np.polynomial.legendre.leggauss(80)
    out = []
    for ms, length, EI in (
        (m.modes[0], p.link_length1, p.flexural_rigidity1),
        (m.modes[1], p.link_length2, p.flexural_rigidity2),
    ):
        x, w = 0.5 * length * (xg + 1), 0.5 * length * wg
        d2 = ms.phi(x, 2)
        out.append(EI * (d2 * w[:, None]).T @ d2)
    return scipy.linalg.block_diag(*out)


# ----------------------------------------------------------------- tests
def test_sizes_and_state_layout(model):
    assert (model.n_modes, model.n_q, model.n_state) == (2, 6, 12)
    v = model.state(theta=(0.6, -0.72), dtheta=(0.1, 0.2), u=[1, 2, 3, 4], du=[[5, 6], [7, 8]])
    np.testing.assert_array_equal(v, [5, 6, 7, 8, 1, 2, 3, 4, 0.1, 0.2, 0.6, -0.72])  # eq. (11)
    assert math.isclose(model.L1, 0.34) and math.isclose(model.L2, 0.29) and model.dt == 1e-3
    with pytest.raises(ValueError, match="^u:"):
        model.state(u=[1, 2, 3])
    with pytest.raises(ValueError, match="^n_modes:"):
        FlexArmModel(P0, n_modes=0)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_mass_matrix_matches_kinematics_and_is_spd(n):
    m = FlexArmModel(P0, n)
    V = random_states(m, 6, seed=n)
    M = m.mass_matrix(V)
    for i in range(V.shape[0]):
        q, _ = m.split(V[i])
        Mr = ref_mass_matrix(m, q)
        np.testing.assert_allclose(M[i], Mr, rtol=1e-11, atol=1e-13)
    np.testing.assert_array_equal(M, M.transpose(0, 2, 1))
    assert np.linalg.eigvalsh(M).min() > 0
    # Also SPD over many configurations (cheap check).
    W = random_states(m, 500, seed=10 + n)
    assert np.linalg.eigvalsh(m.mass_matrix(W)).min() > 0


@pytest.mark.parametrize("n", [1, 2])
def test_accelerations_match_lagrange_reference(n):
    m = FlexArmModel(P_UNDAMPED, n)
    K = ref_stiffness(m)
    np.testing.assert_allclose(m.K, K, rtol=1e-10, atol=1e-12 * np.abs(K).max())
    V = random_states(m, 4, seed=3 + n)
    f = np.array([0.3, -0.2])
    acc = m.rhs(V, f)
    for i in range(V.shape[0]):
        q, dq = m.split(V[i])
        M = ref_mass_matrix(m, q)
        rhs = -ref_bias(m, q, dq)
        rhs[: 2 * n] -= K @ q[: 2 * n]
        rhs[2 * n :] += [f[0] - f[1], f[1]]  # eqs. (3)-(4): virtual work of the two motors
        ddq = np.linalg.solve(M, rhs)
        got = np.concatenate([acc[i, m.idx_du], acc[i, m.idx_dtheta]])
        np.testing.assert_allclose(got, ddq, rtol=1e-6, atol=1e-6 * np.abs(ddq).max())


def test_fast_path_equals_dense_solve_and_batches():
    for n in (1, 2, 3, 4):  # N <= 3: modal kernel, N = 4: block kernel
        m = FlexArmModel(P0, n)
        assert (m._mkernel is not None) == (n <= 3)
        V = random_states(m, 25, seed=n)
        f = np.random.default_rng(n).normal(size=(25, 2))
        a, b = m.rhs(V, f), m._rhs_dense(V, f)
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * np.abs(b).max())
        # Leading batch axes and broadcasting of f.
        np.testing.assert_allclose(m.rhs(V.reshape(5, 5, -1), f.reshape(5, 5, 2)).reshape(25, -1), a)
        np.testing.assert_allclose(m.rhs(V[3], f[3]), a[3], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(m.rhs(V, (0.1, 0.2))[7], m.rhs(V[7], [0.1, 0.2]), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(m.step(V, f)[4], m.step(V[4], f[4]), rtol=1e-12, atol=1e-14)
        # A sustained point force adds M^-1 J^T F to the accelerations.
        ext = [(2, 0.1, 1.5), (1, 0.32, -0.7)]
        dq = np.linalg.solve(
            m.mass_matrix(V),
            (1.5 * m.contact_jacobian(V, 2, 0.1) - 0.7 * m.contact_jacobian(V, 1, 0.32))[..., None],
        )[..., 0]
        expect = b.copy()
        expect[:, m.idx_du] += dq[:, : 2 * n]
        expect[:, m.idx_dtheta] += dq[:, 2 * n :]
        np.testing.assert_allclose(
            m.rhs(V, f, external=ext), expect, rtol=1e-10, atol=1e-10 * np.abs(b).max()
        )


def rigid_textbook(m, th, dth):
    """Rigid two-link arm in absolute angles with the same inertias (modal coordinates frozen)."""
    p = m.params
    l1, l2, L1, L2 = p.link_length1, p.link_length2, m.L1, m.L2
    rs1, rs2 = p.mass_per_length1, p.mass_per_length2
    I1 = p.hub_inertia1 + p.tip_inertia1 + rs1 * l1**3 / 3 + p.tip_mass1 * L1**2  # about O1
    mass2 = rs2 * l2 + p.tip_mass2
    first2 = rs2 * l2**2 / 2 + p.tip_mass2 * L2  # mass2 * (centre of mass distance from O2)
    I2 = p.hub_inertia2 + p.tip_inertia2 + rs2 * l2**3 / 3 + p.tip_mass2 * L2**2  # about O2
    d = th[1] - th[0]
    M = np.array([[I1 + mass2 * L1**2, L1 * first2 * math.cos(d)], [L1 * first2 * math.cos(d), I2]])
    h = np.array([-L1 * first2 * math.sin(d) * dth[1] ** 2, L1 * first2 * math.sin(d) * dth[0] ** 2])
    return M, h


def test_rigid_limit_matches_textbook_two_link(model):
    rng = np.random.default_rng(7)
    N2 = 2 * model.n_modes
    for _ in range(10):
        th, dth = rng.uniform(-3, 3, 2), rng.normal(0, 3, 2)
        v = model.state(theta=th, dtheta=dth)
        M, h = model._dense(v[None])
        Mr, hr = rigid_textbook(model, th, dth)
        np.testing.assert_allclose(M[0, N2:, N2:], Mr, rtol=1e-12)
        np.testing.assert_allclose(h[0, N2:], hr, rtol=1e-9, atol=1e-12)
        # Frozen modes: joint accelerations of M_tt ddth = Q f - h_t equal the rigid arm's.
        f = rng.normal(0, 0.5, 2)
        ddth = np.linalg.solve(M[0, N2:, N2:], [f[0] - f[1] - h[0, N2], f[1] - h[0, N2 + 1]])
        ddr = np.linalg.solve(Mr, [f[0] - f[1] - hr[0], f[1] - hr[1]])
        np.testing.assert_allclose(ddth, ddr, rtol=1e-9)


def test_stiff_beams_converge_to_the_rigid_arm():
    th0, f = (0.6, -0.72), np.array([0.2, -0.05])
    T = 0.1

    def rigid_run(h, n):
        th, dth = np.array(th0), np.zeros(2)
        m = FlexArmModel(P0, 1)

        def F(y):
            M, hh = rigid_textbook(m, y[:2], y[2:])
            return np.concatenate([y[2:], np.linalg.solve(M, [f[0] - f[1] - hh[0], f[1] - hh[1]])])

        y = np.concatenate([th, dth])
        for _ in range(n):
            k1 = F(y)
            k2 = F(y + h / 2 * k1)
            k3 = F(y + h / 2 * k2)
            k4 = F(y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return y[:2]

    ref = rigid_run(1e-4, round(T / 1e-4))
    errs = []
    for factor in (1e2, 1e4):
        m = FlexArmModel(load_params(overrides={"youngs_modulus": P0.youngs_modulus * factor}), 1)
        sub = m.stable_substeps(1e-3)
        v = m.state(theta=th0)
        for _ in range(round(T / 1e-3)):
            v = m.step(v, f, substeps=sub)
        errs.append(np.abs(v[m.idx_theta] - ref).max())
    assert errs[1] < 1e-5
    assert errs[1] < errs[0] / 30  # deviation ~ 1 / EI


def test_contact_jacobian_is_the_virtual_work_of_a_normal_force(model):
    V = random_states(model, 3, seed=5)
    h = 1e-30
    for v in V:
        q, _ = model.split(v)
        N = model.n_modes
        for link, x in ((1, 0.15), (1, 0.3), (1, 0.33), (2, 0.05), (2, 0.28), (2, 0.29)):

            def point(qq, link=link, x=x, N=N):
                a1, a2, t1, t2 = qq[:N], qq[N : 2 * N], qq[2 * N], qq[2 * N + 1]
                e1, n1 = _frames(t1)
                e2, n2 = _frames(t2)
                if link == 1:
                    return x * e1 + (model.modes[0].phi(min(x, 0.3)) @ a1) * n1
                O2 = model.L1 * e1 + (model.modes[0].phi(0.3) @ a1) * n1
                return O2 + x * e2 + (model.modes[1].phi(min(x, 0.28)) @ a2) * n2

            Jp = np.empty((2, model.n_q))
            for j in range(model.n_q):
                dq = np.zeros(model.n_q, dtype=complex)
                dq[j] = 1j * h
                Jp[:, j] = point(q + dq).imag / h
            normal = _frames(q[2 * N + link - 1])[1]
            np.testing.assert_allclose(
                model.contact_jacobian(v, link, x), normal @ Jp, rtol=1e-12, atol=1e-14
            )
    with pytest.raises(ValueError, match="^position:"):
        model.contact_jacobian(V[0], 1, 0.35)
    with pytest.raises(ValueError, match="^link:"):
        model.contact_jacobian(V[0], 3, 0.1)


def test_contact_jacobians_of_many_points_are_the_single_point_rows(model):
    # the isolator's hypothesis grids: both links, beam and tip unit, in any order
    pts = [(2, 0.29), (1, 0.05), (2, 0.01), (1, 0.33), (1, 0.3), (2, 0.28), (1, 0.15)]
    for v in random_states(model, 3, seed=11):
        J = model.contact_jacobians(v, pts)
        assert J.shape == (len(pts), model.n_q)
        for row, (link, x) in zip(J, pts, strict=True):
            np.testing.assert_allclose(row, model.contact_jacobian(v, link, x), rtol=1e-13, atol=1e-15)
    with pytest.raises(ValueError, match="^position:"):
        model.contact_jacobians(v, [(1, 0.1), (2, 0.5)])
    with pytest.raises(ValueError, match="^link:"):
        model.contact_jacobians(v, [(0, 0.1)])


def test_impulse_changes_momentum_by_jt_s0(model):
    V = random_states(model, 5, seed=9, big=False)
    N = model.n_modes
    for link, x in ((1, 0.15), (2, 0.14)):
        v1 = model.apply_impulse(V, link, x, 0.1)
        dp = model.generalized_momentum(v1) - model.generalized_momentum(V)
        J = model.contact_jacobian(V, link, x)
        np.testing.assert_allclose(dp, 0.1 * J, rtol=1e-10, atol=1e-13)
        np.testing.assert_array_equal(v1[:, model.idx_u], V[:, model.idx_u])  # positions do not jump
        np.testing.assert_array_equal(v1[:, model.idx_theta], V[:, model.idx_theta])
        du = v1[:, model.idx_du] - V[:, model.idx_du]
        n1, n2 = np.linalg.norm(du[:, :N], axis=1), np.linalg.norm(du[:, N:], axis=1)
        assert np.all(n2 > 2 * n1) if link == 2 else np.all(n1 > n2)
    # The impulse is the limit of a short strong contact force of the same integral.
    v = V[0]
    tau = 1e-6
    vf = model.step(v, None, dt=tau, substeps=1, external=[(2, 0.14, 0.1 / tau)])
    vi = model.apply_impulse(v, 2, 0.14, 0.1)
    np.testing.assert_allclose(vf[model.idx_du], vi[model.idx_du], rtol=1e-3, atol=1e-6)


def test_linearize_matches_central_differences(model):
    for v0, f0 in (
        (np.zeros(model.n_state), np.zeros(2)),
        (random_states(model, 1, 11)[0], np.array([0.2, -0.1])),
    ):
        A, B = model.linearize(v0, f0)
        n = model.n_state
        Afd = np.empty((n, n))
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1e-6
            Afd[:, j] = (model.rhs(v0 + e, f0) - model.rhs(v0 - e, f0)) / 2e-6
        Bfd = np.stack(
            [(model.rhs(v0, f0 + d) - model.rhs(v0, f0 - d)) / 2e-6 for d in 1e-6 * np.eye(2)], axis=1
        )
        np.testing.assert_allclose(A, Afd, rtol=1e-6, atol=1e-6 * np.abs(A).max())
        np.testing.assert_allclose(B, Bfd, rtol=1e-6, atol=1e-6 * np.abs(B).max())
    # At rest and theta = 0, B has only the motor inputs on the accelerations (eqs. 3-4, 44).
    A, B = model.linearize()
    assert np.all(B[model.idx_u] == 0) and np.all(B[model.idx_theta] == 0)
    Ad, Bd = model.linearize(discrete=True)
    # RK4 linearised at an equilibrium is the 4th-order Taylor polynomial of exp(A dt).
    Ah = A * model.dt
    taylor = np.eye(model.n_state) + Ah + Ah @ Ah / 2 + Ah @ Ah @ Ah / 6 + Ah @ Ah @ Ah @ Ah / 24
    np.testing.assert_allclose(Ad, taylor, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(Bd[model.idx_dtheta], model.dt * B[model.idx_dtheta], rtol=0.05)


def test_observation_tip_and_noise(model):
    v = random_states(model, 1, seed=2)[0]
    N = model.n_modes
    p = model.params
    y = model.observe(v)
    u1 = v[model.idx_u][:N]
    film = model.modes[0].phi(p.sensor_position + p.sensor_length, 1) - model.modes[0].phi(
        p.sensor_position, 1
    )
    assert math.isclose(y[0], p.sensor_gain1 * film @ u1, rel_tol=1e-12)  # eq. (6)
    np.testing.assert_allclose(y[2:], v[model.idx_theta])  # eq. (7), a = 1
    q, _ = model.split(v)
    pos, _ = ref_points(model, q)
    np.testing.assert_allclose(model.tip_position(v), pos[-1], rtol=1e-12)  # eqs. (57)-(58)
    d = model.tip_deflection(v)
    assert math.isclose(d[1], model.modes[1].phi(0.28) @ v[model.idx_u][N:])  # eq. (59)
    np.testing.assert_allclose(model.process_noise_cov(), 1e-8 * np.eye(12))  # W dt
    np.testing.assert_allclose(model.observation_noise_cov(), 1e-8 * np.eye(4))


def test_natural_frequencies_converge_to_exact_guided_beam_with_tip_mass():
    m = FlexArmModel(P0, 6)
    p = m.params
    mu = p.tip_mass2 / (p.mass_per_length2 * p.link_length2)

    def freq_eq(z):
        return (
            math.sin(z) * math.cosh(z)
            + math.cos(z) * math.sinh(z)
            + mu * z * (math.cos(z) * math.cosh(z) - 1)
        )

    roots = [brentq(freq_eq, 1.0, 3.0), brentq(freq_eq, 4.0, 6.0)]
    exact = (
        (np.array(roots) / p.link_length2) ** 2
        * math.sqrt(p.flexural_rigidity2 / p.mass_per_length2)
        / (2 * math.pi)
    )
    N = m.n_modes
    M = m.mass_matrix(np.zeros(m.n_state))
    ritz = np.sqrt(scipy.linalg.eigh(m.K[N:, N:], M[N : 2 * N, N : 2 * N], eigvals_only=True)[:2]) / (
        2 * math.pi
    )
    assert np.all(ritz >= exact * (1 - 1e-12))  # Rayleigh-Ritz bounds from above
    np.testing.assert_allclose(ritz, exact, rtol=2e-3)
    f_free, f_locked = m.natural_frequencies(), m.natural_frequencies(locked_joints=True)
    assert f_free.shape == (12,) and np.all(np.diff(f_free) > 0)
    assert np.all(f_free >= f_locked * (1 - 1e-9))  # releasing the joints stiffens nothing away


def test_rk4_stability_bound():
    m = FlexArmModel(P_UNDAMPED, 6)
    assert m.stable_substeps() == math.ceil(m.dt / m.max_stable_dt())
    assert m.stable_substeps() >= 2  # N = 6 needs sub-stepping at 1 ms
    v = m.state(theta=(0.0, 0.0), u=np.full(12, 1e-6))
    A, _ = m.linearize(v * 0)
    lam = np.abs(np.linalg.eigvals(A)).max()
    assert m.max_stable_dt() <= 2.8 / lam * (1 + 1e-12)
    E0 = m.energy(v)
    for dt, grows in ((2.7 / lam, False), (3.0 / lam, True)):
        w = v.copy()
        with np.errstate(all="ignore"):
            for _ in range(60):
                w = m.step(w, None, dt=dt)
            E = m.energy(w)
        assert (not np.isfinite(E) or E > 10 * E0) == grows


# ----------------------------------------------------------------- energy
def _run(m, v, n, dt=None, f=None):
    E = [m.energy(v)]
    for k in range(n):
        v = m.step(v, None if f is None else f(k), dt=dt)
        E.append(m.energy(v))
    return v, np.array(E)


def test_energy_is_conserved_without_damping_noise_and_torque(model_undamped):
    m = model_undamped
    # Two non-trivial states, run as one batch for 10 s of RK4 at 1 ms:
    # (a) both joints turning, both links deflected 0.1 mm in their first modes;
    # (b) at rest, 1 mm first-mode deflections: nearly all the energy in the flexible modes.
    v0 = np.stack(
        [
            m.state(theta=(0.6, -0.72), dtheta=(1.0, -1.5), u=[1e-4, 0, 1e-4, 0]),
            m.state(theta=(0.6, -0.72), u=[1e-3, 0, 1e-3, 0]),
        ]
    )
    v, E = _run(m, v0, 10_000)
    drift = np.abs(E - E[0]).max(axis=0) / E[0]
    assert drift[0] < 1e-6
    # (b) misses 1e-6 at 1 ms: RK4's amplitude loss (w dt)^6 / 72 per step on the 42-51 Hz modes.
    # The drift is an integration error (order 5 in dt), not a modelling one: at dt / 4 it is
    # 4^5 = 1024 times smaller and meets the bound (over 1 s here; 10 s figures in the report).
    d1 = abs(E[1000, 1] / E[0, 1] - 1)
    assert drift[1] > 1e-6
    _, E4 = _run(m, v0[1], 4000, dt=2.5e-4)
    d4 = abs(E4[-1] / E4[0] - 1)
    assert 600 < d1 / d4 < 1500
    assert d4 < 1e-6


def test_damping_never_increases_energy(model):
    v0 = model.state(theta=(0.6, -0.72), dtheta=(1.0, -1.5), u=[1e-3, 1e-4, 1e-3, 1e-4])
    _, E = _run(model, v0, 2000)
    assert np.all(np.diff(E) < 0)
    strong = FlexArmModel(load_params(overrides={"kelvin_voigt_damping": 4.84e7}), 2)
    _, E = _run(strong, strong.state(theta=(0.6, -0.72), u=[1e-3, 1e-4, 1e-3, 1e-4]), 500)
    assert np.all(np.diff(E) < 0) and E[-1] < 0.9 * E[0]


def test_energy_change_equals_work_of_the_torques(model_undamped):
    m = model_undamped

    def f(k):
        t = k * m.dt
        return np.array([0.3 * math.sin(math.pi * t), -0.1 * math.cos(1.4 * math.pi * t)])

    v = m.state(theta=(0.6, -0.72))
    E0, W = m.energy(v), 0.0
    for k in range(2000):
        vn = m.step(v, f(k))
        dth = vn[m.idx_theta] - v[m.idx_theta]
        W += f(k)[0] * dth[0] + f(k)[1] * (dth[1] - dth[0])  # exact work of a held torque
        v = vn
    assert abs(W) > 1e-3
    assert abs(m.energy(v) - E0 - W) < 1e-7 * abs(W)
