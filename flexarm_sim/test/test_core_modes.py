# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Clamped-guided assumed modes, eqs. (8)-(10), checked against independent quadrature."""

from __future__ import annotations

import math

import numpy as np
import pytest
from flexarm_sim.core.modes import ModeSet, frequency_roots, mode_set
from scipy.integrate import quad


def test_frequency_roots_match_the_published_values():
    r = frequency_roots(5)
    np.testing.assert_allclose(r[:3], [2.365020, 5.497804, 8.639380], atol=1e-6)
    assert np.all(np.abs(np.tan(r) + np.tanh(r)) < 1e-12)
    # Asymptotically (4k - 1) pi / 4, monotone and one root per branch.
    r12 = frequency_roots(12)
    k = np.arange(1, 13)
    assert abs(r12[-1] - (4 * 12 - 1) * math.pi / 4) < 1e-12
    assert np.all(np.abs(r12 - (4 * k - 1) * math.pi / 4) < 0.03)
    assert np.all(np.diff(r12) > 3.0)
    with pytest.raises(ValueError, match="^n:"):
        frequency_roots(0)


@pytest.mark.parametrize(("length", "n"), [(0.3, 2), (0.28, 6), (0.3, 12)])
def test_boundary_conditions_of_eq10(length, n):
    m = mode_set(length, n)
    b = m.beta
    assert np.all(np.abs(m.phi(0.0)) < 1e-12)
    assert np.all(np.abs(m.phi(0.0, 1) / b) < 1e-12)
    assert np.all(np.abs(m.phi(length, 1) / b) < 1e-12)
    assert np.all(np.abs(m.phi(length, 3) / b**3) < 1e-12)
    # The free ones are not zero: phi(l) = +-(about sqrt 2) and phi''(0) != 0.
    assert np.all(np.abs(m.tip) > 1.0)
    assert np.all(np.abs(m.phi(0.0, 2)) > 1.0)


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
@pytest.mark.parametrize(("length", "n"), [(0.3, 3), (0.28, 12)])
def test_orthonormality_with_scipy_quad(length, n):
    m = mode_set(length, n)
    G = np.empty((n, n))
    P = np.empty((n, n))
    for j in range(n):
        for k in range(j, n):
            G[j, k] = G[k, j] = quad(lambda x, j=j, k=k: m.phi(x)[j] * m.phi(x)[k], 0, length, limit=200)[0]
            P[j, k] = P[k, j] = quad(
                lambda x, j=j, k=k: m.phi(x, 2)[j] * m.phi(x, 2)[k], 0, length, limit=200
            )[0]
    np.testing.assert_allclose(G / length, np.eye(n), atol=1e-10)  # (1/l) int phi_j phi_k = delta
    np.testing.assert_allclose(m.gram, G, atol=1e-10 * length)
    scale = length * m.beta[:, None] ** 2 * m.beta[None, :] ** 2
    np.testing.assert_allclose(m.psi / scale, P / scale, atol=1e-10)
    # Psi of eq. (49) is diagonal, l beta^4 (self-adjoint boundary conditions).
    np.testing.assert_allclose(m.psi / scale, np.eye(n), atol=1e-10)


def test_derivatives_are_consistent_and_solve_eq9():
    m = mode_set(0.3, 4)
    x = np.linspace(0.02, 0.28, 9)
    h = 1e-6
    for d in range(3):
        fd = (m.phi(x + h, d) - m.phi(x - h, d)) / (2 * h)
        np.testing.assert_allclose(fd / m.beta ** (d + 1), m.phi(x, d + 1) / m.beta ** (d + 1), atol=1e-7)
    # EI/(rho S) phi'''' = lambda phi with lambda / (EI/rho S) = beta^4 (eq. 9).
    h4 = 1e-4
    fd4 = (m.phi(x + h4, 2) - 2 * m.phi(x, 2) + m.phi(x - h4, 2)) / h4**2
    np.testing.assert_allclose(fd4 / m.beta**4, m.phi(x), atol=1e-5)
    assert m.phi(x).shape == (9, 4) and m.phi(np.zeros((2, 3)), 1).shape == (2, 3, 4)


def test_mode_integrals_and_piezo_integral_of_eq6():
    length, n = 0.28, 4
    m = mode_set(length, n)
    for k in range(n):
        assert math.isclose(m.integral[k], quad(lambda x, k=k: m.phi(x)[k], 0, length)[0], abs_tol=1e-12)
        assert math.isclose(m.moment[k], quad(lambda x, k=k: x * m.phi(x)[k], 0, length)[0], abs_tol=1e-12)
        xi, bs = 3e-3, 3e-2
        film = quad(lambda x, k=k: m.phi(x, 2)[k], xi, xi + bs)[0]  # int_xi^{xi+b_s} phi''
        assert math.isclose(m.slope_difference(xi, bs)[k], film, rel_tol=1e-10, abs_tol=1e-12)


def test_high_modes_are_evaluated_without_cancellation():
    # Reference: the textbook form cosh - cos - sigma (sinh - sin) in 60-digit arithmetic (mpmath),
    # root refined in that precision too; N = 12 has cosh(beta l) ~ 1e20, hopeless in doubles.
    mp = pytest.importorskip("mpmath")
    mp.mp.dps = 60
    length = 0.3
    m = mode_set(length, 12)
    x = [0.05, 0.15, 0.25, 0.299, 0.3]
    for k in (0, 5, 11):
        z = mp.findroot(lambda t: mp.tan(t) + mp.tanh(t), mp.mpf(m.beta_l[k]))
        assert abs(float(z) - m.beta_l[k]) < 1e-14
        sig = (mp.sinh(z) + mp.sin(z)) / (mp.cosh(z) - mp.cos(z))
        b = z / length
        ref = [mp.cosh(b * xi) - mp.cos(b * xi) - sig * (mp.sinh(b * xi) - mp.sin(b * xi)) for xi in x]
        ratio = m.phi(np.array(x))[:, k] / np.array([float(r) for r in ref])
        np.testing.assert_allclose(ratio / ratio[0], 1.0, atol=1e-12)


def test_bare_beam_frequencies():
    m = ModeSet(0.3, 2)
    f = m.frequencies_hz(0.3666666666, 0.352)
    np.testing.assert_allclose(f, (m.beta_l / 0.3) ** 2 * math.sqrt(0.3666666666 / 0.352) / (2 * math.pi))
    with pytest.raises(ValueError, match="^length:"):
        ModeSet(-1.0, 2)
