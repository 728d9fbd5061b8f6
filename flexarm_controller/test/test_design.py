# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""SMC design of eqs. (43)-(51) on the flexarm_sim model: Q ordering, Riccati (47), S (46), condition (51)."""

import dataclasses

import control
import numpy as np
import pytest
import scipy.linalg
from flexarm_controller.core.config import load_config
from flexarm_controller.core.design import (
    LINEARIZATIONS,
    PAPER_Q,
    design_for_model,
    design_smc,
    weight_matrix,
)
from flexarm_controller.core.kinematics import TwoLinkKinematics
from flexarm_controller.core.smc import SlidingModeLaw

model_mod = pytest.importorskip("flexarm_sim.core.model")
params_mod = pytest.importorskip("flexarm_sim.core.params")


@pytest.fixture(scope="module")
def model():
    return model_mod.FlexArmModel(params_mod.load_params(), n_modes=2)


@pytest.fixture(scope="module")
def start_angles(model):
    return TwoLinkKinematics(model.L1, model.L2).inverse([0.5, 0.0])


def hamiltonian_care(A, B, Q):
    """Independent CARE solution (R = I) from the stable invariant subspace of the Hamiltonian."""
    n = A.shape[0]
    H = np.block([[A, -B @ B.T], [-Q, -A.T]])
    T, Z, sdim = scipy.linalg.schur(H, output="real", sort="lhp")
    assert sdim == n
    U1, U2 = Z[:n, :n], Z[n:, :n]
    return np.linalg.solve(U1.T, U2.T).T


def care_residual(A, B, Q, P):
    """R(P) = A^T P + P A - P B B^T P + Q (eq. 47 with R = I) and its backward error.

    The backward error is ||R(P)||_F over the sum of the norms of the four terms (Higham's
    normwise measure): a backward-stable solver leaves it at a small multiple of the unit
    roundoff whatever the BLAS kernel.
    """
    R = A.T @ P + P @ A - P @ B @ B.T @ P + Q
    fro = np.linalg.norm
    scale = 2.0 * fro(A) * fro(P) + fro(B) ** 2 * fro(P) ** 2 + fro(Q)
    return R, fro(R) / scale


def test_model_lengths_and_paper_angles(model, start_angles):
    assert model.L1 == pytest.approx(0.34) and model.L2 == pytest.approx(0.29)
    np.testing.assert_allclose(start_angles, [0.60, -0.72], atol=0.01)


def test_q_blocks_follow_the_state_order_of_eq_11(model):
    N = model.n_modes
    psi1, psi2 = model.modes[0].psi, model.modes[1].psi
    q = np.arange(1.0, 13.0)  # distinct weights q_i = i
    Q = weight_matrix(q, psi1, psi2)
    assert Q.shape == (4 * N + 4, 4 * N + 4)
    np.testing.assert_allclose(Q, Q.T)

    def cost(index):
        v = np.zeros(4 * N + 4)
        v[index] = 1.0
        return v @ Q @ v

    # eq. (11): [du1 (N), du2 (N), u1 (N), u2 (N), dth1, dth2, th1, th2]
    assert cost(4 * N) == 9.0  # q9 on de1
    assert cost(4 * N + 1) == 11.0  # q11 on de2
    assert cost(4 * N + 2) == 10.0  # q10 on e1
    assert cost(4 * N + 3) == 12.0  # q12 on e2
    for j in range(N):
        assert cost(j) == pytest.approx(1.0 + 3.0 * psi1[j, j])  # Theta1 = q1 I + q3 Psi1 on du1
        assert cost(N + j) == pytest.approx(5.0 + 7.0 * psi2[j, j])  # Theta3 on du2
        assert cost(2 * N + j) == pytest.approx(2.0 + 4.0 * psi1[j, j])  # Theta2 on u1
        assert cost(3 * N + j) == pytest.approx(6.0 + 8.0 * psi2[j, j])  # Theta4 on u2
    # no cross terms between the blocks
    blocks = [slice(0, N), slice(N, 2 * N), slice(2 * N, 3 * N), slice(3 * N, 4 * N), slice(4 * N, None)]
    for a in blocks:
        for b in blocks:
            if a != b:
                assert not np.any(Q[a, b])
    # the weighted curvature term is the strain energy integral of (48): u'' = phi''^T u
    x = np.linspace(0.0, model.modes[0].length, 4001)
    phi2 = model.modes[0].phi(x, deriv=2)  # (len(x), N)
    u = np.array([1e-3, -4e-4][:N])
    integral = np.trapezoid((phi2 @ u) ** 2, x)
    assert u @ psi1 @ u == pytest.approx(integral, rel=1e-3)


def test_weight_matrix_rejects_bad_q(model):
    with pytest.raises(ValueError, match="12"):
        weight_matrix([1.0] * 11, model.modes[0].psi, model.modes[1].psi)
    with pytest.raises(ValueError, match="non-negative"):
        weight_matrix([-1.0] + [1.0] * 11, model.modes[0].psi, model.modes[1].psi)


@pytest.mark.parametrize("linearization", ["zero", "start"])
def test_riccati_solution(model, start_angles, linearization):
    d = design_for_model(model, PAPER_Q, linearization, start_angles=start_angles)
    n = model.n_state
    assert d.P.shape == (n, n)
    np.testing.assert_allclose(d.P, d.P.T, rtol=0, atol=1e-12 * np.abs(d.P).max())
    eig = np.linalg.eigvalsh(d.P)
    assert eig.min() >= -1e-9 * eig.max()  # positive semi-definite
    assert d.riccati_residual() < 1e-8  # eq. (47)
    # scipy's solver (the same Schur method with balancing) agrees with python-control's
    P_scipy = scipy.linalg.solve_continuous_are(d.A, d.B, d.Q, np.eye(2))
    scale = np.abs(d.P).max()
    assert np.abs(P_scipy - d.P).max() < 1e-8 * scale
    # An independent solution from the Hamiltonian's stable subspace, unbalanced. P spans ten
    # decades (eigenvalues 1e0 .. 1e11) and cond(U1) is ~1e11, so its forward error depends on
    # the rounding of the BLAS kernel (1e-4 .. 4e-3 of max |P| measured across OpenBLAS's
    # Haswell, Zen, SandyBridge, Prescott kernels): no fixed tolerance on P_ham - P is right on
    # every CPU. What holds everywhere is the problem's own perturbation theory: (i) P_ham
    # solves (47) to rounding (backward error), and (ii) its difference from P is, to first
    # order, the response of the closed-loop Lyapunov operator to its residual,
    # Acl^T dP + dP Acl = R(P_ham) with Acl = A - B S. A P that were wrong by more than the
    # remainder would show in (ii).
    P_ham = hamiltonian_care(d.A, d.B, d.Q)
    eps = np.finfo(float).eps
    R_ham, backward_ham = care_residual(d.A, d.B, d.Q, P_ham)
    _, backward = care_residual(d.A, d.B, d.Q, d.P)
    assert backward < 100 * eps and backward_ham < 100 * eps
    A_cl = d.A - d.B @ d.B.T @ d.P
    dP = scipy.linalg.solve_continuous_lyapunov(A_cl.T, R_ham)  # A_cl^T X + X A_cl = R(P_ham)
    first_order_remainder = np.linalg.norm((P_ham - d.P) - dP)
    assert first_order_remainder <= 0.05 * np.linalg.norm(dP) + 1e-12 * np.linalg.norm(d.P)
    K, _, _ = control.lqr(d.A, d.B, d.Q, np.eye(2))
    np.testing.assert_allclose(d.S, np.asarray(K), rtol=1e-8, atol=1e-10 * np.abs(d.S).max())
    # S = B^T P (46); S B_e positive definite, so F > 0 satisfies (51)
    np.testing.assert_allclose(d.S, d.B.T @ d.P)
    assert d.sign == 1 and np.all(np.linalg.eigvalsh(d.SB) > 0)
    # the LQR loop A - B S is stable
    assert np.all(np.linalg.eigvals(d.A - d.B @ d.S).real < 0)


def test_linearization_points_differ_only_through_the_relative_angle(model, start_angles):
    d0 = design_for_model(model, PAPER_Q, "zero")
    d1 = design_for_model(model, PAPER_Q, "start", start_angles=start_angles)
    rel = float(start_angles[1] - start_angles[0])
    d2 = design_for_model(model, PAPER_Q, "angles", angles=(0.0, rel))
    np.testing.assert_allclose(d1.B, d2.B, rtol=1e-9, atol=1e-12)
    assert np.abs(d0.B - d1.B).max() > 1e-3 * np.abs(d0.B).max()  # the stretched arm is another plant
    assert set(LINEARIZATIONS) == {"zero", "start", "angles"}
    with pytest.raises(ValueError, match="linearization"):
        design_for_model(model, PAPER_Q, "middle")


def test_sign_condition_51(model, start_angles):
    d = design_for_model(model, PAPER_Q, "start", start_angles=start_angles)
    with pytest.raises(ValueError, match="51"):
        SlidingModeLaw(d, F=-1.0)
    SlidingModeLaw(d, F=0.0)  # equivalent control only is allowed
    # with S = B^T P, S B_e = B^T P B is positive definite whatever the sign of B (P unchanged)
    dn = design_smc(d.A, -d.B, d.Q)
    assert dn.sign == 1 and np.all(np.linalg.eigvalsh(dn.SB) > 0)
    # a hyperplane with S B_e negative definite would need F < 0
    neg = dataclasses.replace(d, SB=-d.SB, sign=-1)
    with pytest.raises(ValueError, match="51"):
        SlidingModeLaw(neg, F=1.0)
    SlidingModeLaw(neg, F=-1.0)


def test_law_53_and_saturation(model, start_angles):
    d = design_for_model(model, PAPER_Q, "start", start_angles=start_angles)
    law = SlidingModeLaw(d, F=1.0, delta=0.5, torque_limit=(0.05, 0.05))
    rng = np.random.default_rng(1)
    v_e = 1e-3 * rng.standard_normal(model.n_state)
    out = law(v_e)
    sigma = d.S @ v_e
    f_expected = -np.linalg.solve(d.SB, d.S @ d.A @ v_e) - sigma / (np.linalg.norm(sigma) + 0.5)
    np.testing.assert_allclose(out.sigma, sigma)
    np.testing.assert_allclose(out.f_raw, f_expected, rtol=1e-12)
    np.testing.assert_allclose(out.f, np.clip(f_expected, -0.05, 0.05))
    assert out.saturated == bool(np.any(np.abs(f_expected) > 0.05))
    # zero error -> zero torque; the switching term is bounded by F
    np.testing.assert_allclose(law(np.zeros(model.n_state)).f, 0.0)
    law0 = SlidingModeLaw(d, F=0.0, delta=0.5)
    big = 1e3 * v_e
    diff = SlidingModeLaw(d, F=1.0, delta=0.5)(big).f_raw - law0(big).f_raw
    assert np.linalg.norm(diff) < 1.0


def test_config_errors_from_the_design(model):
    from flexarm_controller.core.config import ConfigError
    from flexarm_controller.core.controller import TipController

    with pytest.raises(ConfigError) as err:
        TipController(model, load_config({"F": -1.0}))
    assert err.value.key == "F"
    with pytest.raises(ConfigError) as err:
        TipController(model, load_config({"trajectory_D": 0.7}))
    assert err.value.key == "trajectory_D" and "0.63" in str(err.value)
