# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Obstacle contact (Hunt-Crossley) of flexarm_sim.core.contact and its use in the Plant."""

from __future__ import annotations

import math

import numpy as np
import pytest
from flexarm_sim.core.contact import ContactModel, Obstacle
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params
from flexarm_sim.core.simulation import ContactForce, Impulse, Plant, simulate

R = 0.01  # post radius (m) of the tests
HALF = 0.5e-3  # half the in-plane beam thickness (1 mm strips) (m)
REFF = R + HALF


@pytest.fixture(scope="module")
def model():
    return FlexArmModel(load_params(), n_modes=2)


@pytest.fixture(scope="module")
def free_model():
    """No structural damping: the mechanical energy is conserved without contact."""
    m = FlexArmModel(load_params(overrides={"kelvin_voigt_damping": 0.0}), n_modes=2)
    m.warmup()
    return m


def axes(th):
    return np.array([math.cos(th), math.sin(th)]), np.array([-math.sin(th), math.cos(th)])


def deflected(model):
    return model.state(
        theta=(0.3, 0.9),
        dtheta=(0.7, -1.1),
        u=[0.012, -0.003, 0.006, 0.002],
        du=[0.2, -0.4, 0.3, 0.1],
    )


def link_point(model, v, link, x):
    """r(x) of the model's kinematics (model.modes phi), base frame."""
    N = model.n_modes
    u = v[model.idx_u]
    th1, th2 = v[-2], v[-1]
    e1, n1 = axes(th1)
    if link == 1:
        return x * e1 + (model.modes[0].phi(min(x, model.modes[0].length)) @ u[:N]) * n1
    e2, n2 = axes(th2)
    o2 = model.L1 * e1 + (model.modes[0].tip @ u[:N]) * n1
    return o2 + x * e2 + (model.modes[1].phi(min(x, model.modes[1].length)) @ u[N:]) * n2


# ---------------------------------------------------------------- obstacle and validation
@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"radius": -1.0}, "radius"),
        ({"radius": 0.0}, "radius"),
        ({"stiffness": 0.0}, "stiffness"),
        ({"damping": -1.0}, "damping"),
        ({"exponent": 0.5}, "exponent"),
        ({"x": float("nan")}, "x"),
        ({"y": "1"}, "y"),
        ({"stiffness": True}, "stiffness"),
    ],
)
def test_bad_obstacle_names_the_field(kwargs, field):
    args = {"x": 0.2, "y": 0.1, **kwargs}
    with pytest.raises(ValueError, match=rf"^{field}: "):
        Obstacle(**args)


def test_hunt_crossley_law():
    ob = Obstacle(0.2, 0.1)
    assert (ob.radius, ob.stiffness, ob.damping, ob.exponent) == (0.01, 2.0e5, 3.0e5, 1.5)
    d = 1e-3
    assert ob.normal_force(d, 0.0) == pytest.approx(2.0e5 * d**1.5)
    assert ob.normal_force(d, 0.1) == pytest.approx(d**1.5 * (2.0e5 + 3.0e5 * 0.1))
    assert ob.normal_force(-1e-4, 5.0) == 0.0 and ob.normal_force(0.0, 5.0) == 0.0
    assert ob.potential(d) == pytest.approx(2.0e5 * d**2.5 / 2.5) and ob.potential(-d) == 0.0


def test_contact_model_rejects_a_post_on_the_base(model):
    with pytest.raises(ValueError, match=r"^obstacles\[1\]: "):
        ContactModel(model, [Obstacle(0.3, 0.3), Obstacle(0.005, 0.0)])
    with pytest.raises(ValueError, match=r"^max_substeps: "):
        ContactModel(model, [Obstacle(0.3, 0.3)], max_substeps=0)


def test_mass_matrix_matches_the_model(model):
    cm = ContactModel(model, [Obstacle(0.3, 0.3)])
    for v in (deflected(model), model.state(theta=(-2.0, 1.4), u=[-0.02, 0.01, 0.03, -0.01])):
        np.testing.assert_allclose(cm.mass_matrix(v), model.mass_matrix(v), rtol=0, atol=1e-14)


# ---------------------------------------------------------------- (d) geometry
def test_post_is_found_on_the_right_link_at_the_right_point(model):
    th1, th2 = 0.3, 0.9
    v = model.state(theta=(th1, th2))
    e1, n1 = axes(th1)
    e2, n2 = axes(th2)
    o2 = model.L1 * e1
    d0 = 1.0e-3
    cases = [  # (link, x, contact point, direction from the point to the post centre)
        (1, 0.15, 0.15 * e1, n1),  # beam 1
        (1, 0.32, 0.32 * e1, -n1),  # tip unit 1 (l1 = 0.30 < x < L1 = 0.34)
        (2, 0.10, o2 + 0.10 * e2, n2),  # beam 2
        (2, model.L2, o2 + model.L2 * e2, e2),  # the tool point, end-on
    ]
    for link, x, p, d in cases:
        c = p + (REFF - d0) * d
        cm = ContactModel(model, [Obstacle(*c, radius=R)])
        res = cm.evaluate(v)
        assert len(res.contacts) == 1, (link, x, res.contacts)
        ct = res.contacts[0]
        assert ct.obstacle == 0 and ct.link == link
        assert ct.x == pytest.approx(x, abs=1e-9)
        assert ct.penetration == pytest.approx(d0, abs=1e-12)
        np.testing.assert_allclose(ct.point, p, atol=1e-12)
        np.testing.assert_allclose(ct.normal, -d, atol=1e-9)  # from the post to the arm
        assert ct.force == pytest.approx(2.0e5 * d0**1.5) and res.force == ct.force
        # a post just clear of the surface is near but not touching
        far = ContactModel(model, [Obstacle(*(p + (REFF + 1e-4) * d), radius=R)])
        assert far.near(v, 2e-4) and far.evaluate(v).contacts == () and far.evaluate(v).force == 0.0


def test_closest_point_of_a_deflected_arm_is_stationary_and_minimal(model):
    v = deflected(model)
    for link, x0, side in ((1, 0.17, 1.0), (1, 0.295, -1.0), (2, 0.21, 1.0), (2, 0.05, -1.0)):
        p = link_point(model, v, link, x0)
        th = v[-2] if link == 1 else v[-1]
        _, n = axes(th)
        c = p + side * (REFF - 2e-3) * n
        res = ContactModel(model, [Obstacle(*c, radius=R)]).evaluate(v)
        (ct,) = [ct for ct in res.contacts if ct.link == link]
        xs = np.linspace(0.0, model.L1 if link == 1 else model.L2, 200001)
        dist = np.array([np.linalg.norm(link_point(model, v, link, x) - c) for x in xs[::50]])
        i = int(np.argmin(dist)) * 50
        fine = np.array(
            [np.linalg.norm(link_point(model, v, link, x) - c) for x in xs[max(i - 60, 0) : i + 60]]
        )
        assert REFF - ct.penetration == pytest.approx(fine.min(), abs=1e-10)  # minimal distance
        np.testing.assert_allclose(ct.point, link_point(model, v, link, ct.x), atol=1e-13)  # the model's r(x)
        h = 1e-6  # stationary: (r - c) . r'(x*) = 0
        dr = (link_point(model, v, link, ct.x + h) - link_point(model, v, link, ct.x - h)) / (2 * h)
        assert abs((np.asarray(ct.point) - c) @ dr) < 1e-9


def test_tool_contact_point_is_the_tip_position(model):
    v = deflected(model)
    tip = model.tip_position(v)
    _, n2 = axes(v[-1])
    res = ContactModel(model, [Obstacle(*(tip + (REFF - 1e-3) * axes(v[-1])[0]), radius=R)]).evaluate(v)
    (ct,) = res.contacts
    assert ct.link == 2 and ct.x == model.L2
    np.testing.assert_allclose(ct.point, tip, atol=1e-14)


def test_elastic_force_is_minus_the_gradient_of_the_contact_potential(model):
    """Envelope theorem with the full 2-D point Jacobian (axial part included): g = -dV/dq."""
    v = deflected(model)
    v[model.idx_du] = 0.0
    v[model.idx_dtheta] = 0.0  # delta_dot = 0: F = k delta^n
    obs = [
        Obstacle(*(link_point(model, v, 1, 0.2) + (REFF - 1.5e-3) * axes(v[-2])[1]), radius=R),
        Obstacle(*(link_point(model, v, 2, 0.12) - (REFF - 1e-3) * axes(v[-1])[1]), radius=R),
    ]
    cm = ContactModel(model, obs)
    res = cm.evaluate(v)
    assert {ct.link for ct in res.contacts} == {1, 2}
    q_idx = list(range(*model.idx_u.indices(model.n_state))) + list(
        range(*model.idx_theta.indices(model.n_state))
    )
    grad = np.empty(model.n_q)
    for i, j in enumerate(q_idx):
        h = 1e-7
        vp, vm = v.copy(), v.copy()
        vp[j] += h
        vm[j] -= h
        grad[i] = (cm.evaluate(vp).energy - cm.evaluate(vm).energy) / (2 * h)
    np.testing.assert_allclose(res.generalized, -grad, rtol=2e-6, atol=1e-9 * np.abs(grad).max())
    np.testing.assert_allclose(cm.generalized_force(v), res.generalized, rtol=0, atol=0)
    # the axial part matters on a deflected arm: a transverse-only force F (n^.n1) J(x) would fail the check
    ct = res.contacts[0]
    one = ContactModel(model, obs[:1]).evaluate(v)
    transverse = ct.force * float(np.dot(ct.normal, axes(v[-2])[1])) * model.contact_jacobian(v, 1, ct.x)
    assert not np.allclose(transverse, one.generalized, rtol=1e-3, atol=0)  # 1 % off on theta1 here


def test_penetration_rate_is_the_time_derivative(model):
    v = deflected(model)
    cm = ContactModel(
        model, [Obstacle(*(link_point(model, v, 1, 0.2) + (REFF - 1.5e-3) * axes(v[-2])[1]), radius=R)]
    )
    ct = cm.evaluate(v).contacts[0]
    h = 1e-7
    q_dot = np.zeros(model.n_state)  # move the positions along q_dot
    q_dot[model.idx_u] = v[model.idx_du]
    q_dot[model.idx_theta] = v[model.idx_dtheta]
    dp = (
        cm.evaluate(v + h * q_dot).contacts[0].penetration
        - cm.evaluate(v - h * q_dot).contacts[0].penetration
    ) / (2 * h)
    assert ct.penetration_rate == pytest.approx(dp, rel=1e-6)


# ---------------------------------------------------------------- (c) no tensile force
def test_a_separating_point_is_never_pulled(model):
    d0 = 1e-3
    ob = Obstacle(0.2, REFF - d0)  # above link 1 at theta1 = 0: n^ = -n1, delta_dot = 0.2 dtheta1
    cm = ContactModel(model, [ob])
    v_crit = -ob.stiffness / ob.damping  # delta_dot where k + lambda delta_dot = 0
    for rate, expect in ((0.5, "push"), (-0.3, "push"), (1.2 * v_crit, "zero"), (5 * v_crit, "zero")):
        v = model.state(dtheta=(rate / 0.2, 0.0))
        res = cm.evaluate(v)
        (ct,) = res.contacts
        assert ct.penetration == pytest.approx(d0) and ct.penetration_rate == pytest.approx(rate)
        if expect == "zero":
            assert ct.force == 0.0 and res.force == 0.0
            assert not np.any(res.generalized)
            dv, acted = cm.rhs(v, None)
            assert not acted and np.array_equal(dv, model.rhs(v, None))
        else:
            assert ct.force > 0.0
            # the force pushes the arm away from the post: along -Y on theta1 (g_theta1 = F x n^.n1 < 0)
            assert res.generalized[2 * model.n_modes] < 0.0


def test_damped_bounce_force_stays_compressive(free_model):
    m = free_model
    ob = Obstacle(0.2, REFF + 1e-3, damping=10 * 2.0e5)  # alpha = 10 s/m: strongly damped
    plant = Plant(m, process_noise=False, observation_noise=False, obstacles=[ob])
    plant.reset(m.state(dtheta=(1.0, 0.0)))
    rates = []
    for _ in range(120):
        for ct in plant.contact.contacts:
            assert ct.force >= 0.0
            rates.append(ct.penetration_rate)
        plant.step((0.0, 0.0))
    assert min(rates) < 0.0 < max(rates)  # it did approach and separate


# ---------------------------------------------------------------- (a) energy
ENERGY_CASES = {  # post centre, initial rates: link 1 beam, tip unit 1, beam 2, tool point
    "beam1": ((0.20, REFF + 2e-3), (1.0, 0.0)),
    "tip_unit1": ((0.32, REFF + 2e-3), (1.0, 0.0)),
    "beam2": ((0.50, REFF + 2e-3), (0.0, 1.0)),
    "tool": ((0.62, REFF + 2e-3), (0.0, 1.0)),
}
EXPECT_LINK = {
    "beam1": (1, 0.0, 0.30),
    "tip_unit1": (1, 0.30, 0.34),
    "beam2": (2, 0.0, 0.28),
    "tool": (2, 0.28, 0.29),
}
#: lambda = 0: |E - E0| / E0 after the contact (RK4 with h omega <= 0.5; measured <= 1.7e-4 over 300 ms).
ENERGY_RTOL = 5e-4
#: Along any run, E (+ contact energy) never exceeds E0 by more than this (measured <= 7e-5).
RISE_RTOL = 2e-4


def run_energy(m, case, damping, n=300):
    c, rates = ENERGY_CASES[case]
    plant = Plant(m, process_noise=False, observation_noise=False, obstacles=[Obstacle(*c, damping=damping)])
    v0 = m.state(dtheta=rates)
    plant.reset(v0)
    E0 = float(m.energy(v0))
    E, Ec, F, acted, where = [], [], [], [], []
    for _ in range(n):
        res = plant.contact
        E.append(float(m.energy(plant.state)))
        Ec.append(res.energy)
        F.append(res.force)
        where += [(ct.link, ct.x) for ct in res.contacts]
        acted.append(plant.step((0.0, 0.0)))
    return E0, np.array(E), np.array(Ec), np.array(F), np.array(acted), where


@pytest.mark.parametrize("case", list(ENERGY_CASES))
def test_elastic_contact_conserves_energy(free_model, case):
    E0, E, Ec, F, acted, where = run_energy(free_model, case, 0.0)
    link, lo, hi = EXPECT_LINK[case]
    assert where and all(lk == link and lo <= x <= hi for lk, x in where), where[:3]
    touched = np.nonzero(F)[0]
    assert touched.size > 3 and touched[0] > 2
    assert acted[touched[0] - 1]  # the step that brought the first force reported it
    after = np.arange(len(F)) > touched[0]
    free = after & (F == 0.0) & (Ec == 0.0)
    assert free.any()
    assert np.abs(E[free] - E0).max() <= ENERGY_RTOL * E0  # energy after = energy before
    assert np.abs(E + Ec - E0).max() <= ENERGY_RTOL * E0  # and throughout, with the contact's energy
    assert (E + Ec).max() <= E0 * (1 + RISE_RTOL)
    assert E[touched].min() < E0 * (1 - 10 * ENERGY_RTOL)  # the contact did store energy


@pytest.mark.parametrize("case", list(ENERGY_CASES))
def test_damped_contact_dissipates(free_model, case):
    E0, E, Ec, F, _, _ = run_energy(free_model, case, 3.0e5)
    touched = np.nonzero(F)[0]
    assert touched.size > 3
    assert E[-1] < E0 * (1 - 20 * ENERGY_RTOL)  # strictly lower after (measured 1.5-27 %)
    assert E.max() <= E0 * (1 + RISE_RTOL) and (E + Ec).max() <= E0 * (1 + RISE_RTOL)


# ---------------------------------------------------------------- (b) impulse equivalence
@pytest.mark.parametrize(("post_x", "link"), [(0.2, 1), (0.5, 2)])
def test_stiff_short_contact_transfers_the_equivalent_impulse(model, post_x, link):
    k = 1e10  # contact of ~0.15 ms, ~1e-5 m deep, against modes of >= 20 ms period
    cm = ContactModel(model, [Obstacle(post_x, REFF + 2e-5, stiffness=k, damping=0.5 * k)])
    v = model.state(dtheta=(1.0, 1.0))
    h = 2e-6
    F, recs, states = [], [], [v]
    for _ in range(2000):
        res = cm.evaluate(v)
        F.append(res.force)
        if res.force > 0.0:
            recs.append(res.contacts[0])
        elif recs:
            break
        v, _ = cm.step(v, None, h)
        states.append(v)
    F = np.array(F)
    i0, i1 = int(np.nonzero(F)[0][0]), len(F) - 1
    assert F[i1] == 0.0 and 10 < i1 - i0 < 500
    S = np.trapezoid(F, dx=h)  # the impulse int F dt (N s)
    peak = max(recs, key=lambda ct: ct.force)
    vb, va = states[i0 - 1], states[i1]
    th = vb[-2] if link == 1 else vb[-1]
    s0 = S * float(np.dot(peak.normal, axes(th)[1]))  # transverse impulse along n_link
    assert peak.link == link and s0 < 0.0
    dp = model.generalized_momentum(va) - model.generalized_momentum(vb)
    jS = model.contact_jacobian(vb, link, peak.x) * s0
    assert np.linalg.norm(dp - jS) <= 2e-3 * np.linalg.norm(jS)  # measured 2-3e-4
    vi = model.apply_impulse(vb, link, peak.x, s0)
    dq_a, dq_i, dq_b = model.split(va)[1], model.split(vi)[1], model.split(vb)[1]
    assert np.linalg.norm(dq_a - dq_i) <= 2e-3 * np.linalg.norm(dq_i - dq_b)


# ---------------------------------------------------------------- (f) sub-steps
def test_substeps_grow_with_stiffness_and_damping(model):
    v = model.state(dtheta=(0.5, 0.0))  # link 1 at x = 0.2 approaching at 0.1 m/s, 0.5 mm deep
    subs = [
        ContactModel(model, [Obstacle(0.2, REFF - 5e-4, stiffness=k, damping=0.0)]).substeps(v, model.dt)
        for k in (1e3, 1e5, 1e7, 1e9, 1e11, 1e14)
    ]
    assert subs == sorted(subs) and subs[0] == 1 and 1 < subs[3] < subs[4] and subs[-1] == 64, subs
    damped = [
        ContactModel(model, [Obstacle(0.2, REFF - 5e-4, stiffness=1e3, damping=lam)]).substeps(v, model.dt)
        for lam in (0.0, 1e7, 1e9)
    ]
    assert damped == sorted(damped) and damped[-1] > damped[0], damped
    far = ContactModel(model, [Obstacle(0.2, 0.1, stiffness=1e14)])
    assert far.substeps(v, model.dt) == 1 and far.plan(v, model.dt) is None


# ---------------------------------------------------------------- (e) plant integration
def test_far_obstacle_leaves_the_plant_bit_identical(model):
    def run(obstacles):
        plant = Plant(model, seed=7, process_noise_states="rates", obstacles=obstacles)
        plant.reset(model.state(theta=(0.6, -0.72), dtheta=(0.3, -0.2)))
        plant.schedule(Impulse(link=1, position=0.15, time=0.0405, impulse=0.05))
        plant.schedule(ContactForce(link=2, position=0.1, start=0.06, end=0.0805, force=0.5))
        rows, flags = [], []
        for _ in range(150):
            rows.append(np.concatenate([plant.state, plant.measure()]))
            assert plant.contact_force == 0.0 and plant.contact.contacts == ()
            flags.append(plant.step((0.05, -0.02)))
        return np.array(rows), flags

    base, fb = run(())
    # beyond the reach, and within it but away from the arm's path
    other, fo = run([Obstacle(-0.5, -0.5), Obstacle(-0.1, 0.45)])
    assert np.array_equal(base, other) and fb == fo and any(fb)
    a = simulate(model, 0.1, model.state(theta=(0.6, -0.72)), lambda k, t, y: (0.05, 0.0), seed=2)
    b = simulate(
        model,
        0.1,
        model.state(theta=(0.6, -0.72)),
        lambda k, t, y: (0.05, 0.0),
        seed=2,
        obstacles=[Obstacle(-0.5, 0.0)],
    )
    assert np.array_equal(a.v, b.v) and np.array_equal(a.y, b.y)


def test_plant_reports_contact_and_set_obstacles(free_model):
    m = free_model
    plant = Plant(m, process_noise=False, observation_noise=False)
    assert plant.obstacles == () and plant.contact_force == 0.0
    ob = Obstacle(0.2, REFF + 1e-3)
    plant.set_obstacles([ob])
    assert plant.obstacles == (ob,)
    plant.reset(m.state(dtheta=(1.0, 0.0)))
    hits = []
    for _ in range(40):
        hits.append(plant.step((0.0, 0.0)))
        if plant.contact_force > 0.0:
            break
    assert plant.contact_force > 0.0 and hits[-1]
    ct = plant.contact.contacts[0]
    assert ct.link == 1 and abs(ct.x - 0.2) < 1e-3 and plant.contact.generalized.shape == (m.n_q,)
    plant.set_obstacles([])
    assert plant.contact_force == 0.0 and plant.step((0.0, 0.0)) is False


def test_events_act_together_with_contact(free_model):
    m = free_model
    ob = Obstacle(0.2, REFF + 1e-3)
    v0 = m.state(dtheta=(1.0, 0.0))

    def plant_at_contact():
        p = Plant(m, process_noise=False, observation_noise=False, obstacles=[ob])
        p.reset(v0)
        while p.contact_force == 0.0:
            p.step((0.0, 0.0))
        return p

    a, b = plant_at_contact(), plant_at_contact()
    k = a.k
    # an on-grid impulse at t_{k+1} acts after the contact step: the same as applying it afterwards
    a.schedule(Impulse(link=2, position=0.2, time=(k + 1) * m.dt, impulse=0.01))
    assert a.step((0.0, 0.0)) is True and b.step((0.0, 0.0)) is True
    np.testing.assert_array_equal(a.state, m.apply_impulse(b.state, 2, 0.2, 0.01))
    # a zero contact force through the split-step path changes nothing but rounding
    a.schedule(ContactForce(link=1, position=0.1, start=(k + 1) * m.dt, end=(k + 4) * m.dt, force=0.0))
    c = Plant(m, process_noise=False, observation_noise=False, obstacles=[ob])
    c.reset(a.state)
    for _ in range(3):
        assert a.step((0.0, 0.0)) is True and c.step((0.0, 0.0)) is True
    np.testing.assert_allclose(a.state, c.state, rtol=0, atol=1e-12)
    # an off-grid impulse in contact splits the step and acts
    c.reset(a.state)
    a.schedule(Impulse(link=1, position=0.25, time=(a.k + 0.4) * m.dt, impulse=-0.02))
    assert a.step((0.0, 0.0)) is True and c.step((0.0, 0.0)) is True and np.isfinite(a.state).all()
    dp = m.generalized_momentum(a.state) - m.generalized_momentum(c.state)
    np.testing.assert_allclose(dp, m.contact_jacobian(c.state, 1, 0.25) * -0.02, rtol=0.05, atol=2e-4)


def test_non_finite_state_skips_the_contact_and_the_plant_raises(model):
    cm = ContactModel(model, [Obstacle(0.2, REFF - 1e-3)])
    v = model.state()
    v[0] = np.nan
    dv, acted = cm.rhs(v, None)
    assert not acted and np.isnan(dv).any()
    plant = Plant(model, process_noise=False, observation_noise=False, obstacles=[Obstacle(0.2, REFF + 1e-4)])
    plant.reset(model.state(dtheta=(1.0, 0.0)))
    plant._v = np.full(model.n_state, np.nan)  # as after a blown-up step
    with pytest.raises(FloatingPointError):
        plant.step((0.0, 0.0))
