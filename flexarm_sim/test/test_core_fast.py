# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The compiled (numba) fast path of model.rhs / model.step equals the numpy path.

Reference: the dense solve ``_rhs_dense`` (M ddq = Q f - h, numpy.linalg.solve) and the numpy
RK4 of ``step`` (``_rhs_t``, the block/Woodbury path), run on the same model with the compiled
path switched off. Errors are normwise per state: max |a - b| / max |b| over the state's
components (elementwise ratios are meaningless for components that cancel to ~0).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from flexarm_sim.core import model as model_mod
from flexarm_sim.core.model import FlexArmModel
from flexarm_sim.core.params import load_params
from flexarm_sim.core.simulation import ContactForce, Plant

pytest.importorskip("numba")

P0 = load_params()
TOL = 1e-12
MODES = (1, 2, 3, 4, 6)


def random_states(m, n, seed=0):
    rng = np.random.default_rng(seed)
    V = np.zeros((n, m.n_state))
    V[:, m.idx_theta] = rng.uniform(-math.pi, math.pi, (n, 2))
    V[:, m.idx_dtheta] = rng.normal(0, 2.0, (n, 2))
    V[:, m.idx_u] = rng.normal(0, 5e-3, (n, 2 * m.n_modes))
    V[:, m.idx_du] = rng.normal(0, 0.2, (n, 2 * m.n_modes))
    return V


def rel(a, b):
    """Largest normwise relative difference over the rows (states)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    return float(np.max(np.abs(a - b).max(axis=-1) / np.abs(b).max(axis=-1)))


def numpy_path(m, fn, *args, **kw):
    """Call m.fn with the compiled path switched off (the reference numpy implementation)."""
    saved = m._fk
    m._fk = None
    try:
        return getattr(m, fn)(*args, **kw)
    finally:
        m._fk = saved


@pytest.fixture(scope="module", params=MODES)
def model(request):
    m = FlexArmModel(P0, request.param)
    assert m.warmup() is True
    return m


def test_warmup_enables_the_compiled_path(model):
    assert isinstance(model._fk, tuple)
    # The compiled kernels really run: numba dispatchers hold one specialization for this N.
    rk4, rhs, _ = model._fk
    assert any(sig[3].count == model.n_modes for sig in rk4.signatures)
    assert any(sig[3].count == model.n_modes for sig in rhs.signatures)


def test_rhs_equals_dense_solve_and_numpy_path(model):
    m = model
    V = random_states(m, 400, seed=m.n_modes)
    f = np.random.default_rng(1).normal(size=(400, 2))
    fast = m.rhs(V, f)
    dense = m._rhs_dense(V, f)
    blocks = numpy_path(m, "rhs", V, f)
    assert rel(fast, dense) <= TOL
    assert rel(fast, blocks) <= TOL
    # Per component (the joint accelerations are 10-100x smaller than the modal ones, so a
    # normwise error of the whole solution shows as 1e-12 of theirs, depending on the BLAS
    # kernel): each acceleration within the componentwise forward-error bound of a
    # backward-stable solve of M ddq = r (Skeel; Higham, Accuracy and Stability, 7.2),
    # |d ddq| <= n_q eps |M^-1| (|M| |ddq| + |r|); 0.04-0.21 of it measured on OpenBLAS's
    # native, SandyBridge and Prescott kernels.
    M, h = m._dense(V)
    r = -h
    r[:, 2 * m.n_modes :] += m._gen_force(f, (len(V),), len(V))
    ddq = np.concatenate([dense[:, m.idx_du], dense[:, m.idx_dtheta]], axis=1)
    got = np.concatenate([fast[:, m.idx_du], fast[:, m.idx_dtheta]], axis=1)
    size = np.einsum("bij,bj->bi", np.abs(M), np.abs(ddq)) + np.abs(r)
    bound = m.n_q * np.finfo(float).eps * np.einsum("bij,bj->bi", np.abs(np.linalg.inv(M)), size)
    assert np.all(np.abs(got - ddq) <= bound)
    # The velocity rows are copied exactly (dv/dt = [ddu, du, ddth, dth], eq. 11).
    np.testing.assert_array_equal(fast[:, m.idx_u], V[:, m.idx_du])
    np.testing.assert_array_equal(fast[:, m.idx_theta], V[:, m.idx_dtheta])


@pytest.mark.parametrize(("dt", "substeps"), [(None, 1), (1e-3, 3), (2.5e-4, 1), (0.7e-3, 2)])
def test_step_equals_numpy_rk4(model, dt, substeps):
    m = model
    V = random_states(m, 60, seed=7 + m.n_modes)
    f = np.random.default_rng(2).normal(size=(60, 2))
    fast = m.step(V, f, dt=dt, substeps=substeps)
    ref = numpy_path(m, "step", V, f, dt=dt, substeps=substeps)
    assert rel(fast, ref) <= TOL
    assert rel(fast - V, ref - V) <= TOL  # the increment itself, not only the state
    # One state at a time gives the same as the batch (the UKF's sigma points vs filterpy).
    for i in (0, 31, 59):
        np.testing.assert_allclose(m.step(V[i], f[i], dt=dt, substeps=substeps), fast[i], rtol=0, atol=0)


def test_trajectory_matches_numpy_over_many_steps():
    m = FlexArmModel(P0, 2)
    v = m.state(theta=(0.6, -0.72), dtheta=(1.0, -1.5), u=[1e-3, 2e-4, -1e-3, 1e-4])
    a = b = v
    f = np.array([0.05, -0.02])
    for _ in range(300):
        a = m.step(a, f)
        b = numpy_path(m, "step", b, f)
    assert rel(a, b) <= 1e-11
    assert rel(a - v, b - v) <= 1e-10


def test_shapes_broadcasting_and_dtypes():
    m = FlexArmModel(P0, 2)
    V = random_states(m, 25, seed=3)
    f = np.random.default_rng(3).normal(size=(25, 2))
    ref = numpy_path(m, "step", V, f)
    out = m.step(V, f)
    assert out.shape == (25, m.n_state) and out.dtype == np.float64
    assert rel(out, ref) <= TOL
    # Leading batch axes, f per state or one f for all, f broadcast along an axis.
    np.testing.assert_array_equal(m.step(V.reshape(5, 5, -1), f.reshape(5, 5, 2)).reshape(25, -1), out)
    one = m.step(V, (0.1, -0.2))
    assert rel(one, numpy_path(m, "step", V, (0.1, -0.2))) <= TOL
    np.testing.assert_array_equal(one[4], m.step(V[4], [0.1, -0.2]))
    fb = np.array([[0.1, -0.2], [0.3, 0.4], [0.0, 1.0], [-1.0, 0.5], [0.2, 0.2]])[:, None, :]
    got = m.step(V.reshape(5, 5, -1), fb)
    assert got.shape == (5, 5, m.n_state)
    assert rel(got, numpy_path(m, "step", V.reshape(5, 5, -1), fb)) <= TOL
    # f = None means zero torque; single state returns (n,).
    assert m.step(V[0]).shape == (m.n_state,)
    np.testing.assert_array_equal(m.step(V[0]), m.step(V[0], (0.0, 0.0)))
    assert rel(m.rhs(V[0]), numpy_path(m, "rhs", V[0])) <= TOL
    # Non-contiguous and Fortran-ordered input, integer input, lists.
    Vf = np.asfortranarray(V)
    np.testing.assert_array_equal(m.step(Vf, f), out)
    W = np.zeros((25, 2 * m.n_state))
    W[:, ::2] = V
    np.testing.assert_array_equal(m.step(W[:, ::2], f), out)
    vi = np.zeros(m.n_state, dtype=int)
    vi[-2:] = (1, 2)
    np.testing.assert_array_equal(m.step(vi, [1, 0]), m.step(vi.astype(float), [1.0, 0.0]))
    np.testing.assert_array_equal(m.step(list(V[2]), list(f[2])), out[2])
    # Read-only input (np.frombuffer, broadcast views) reuses the compiled code (no new specialization).
    rk4 = m._fk[0]
    n_sig = len(rk4.signatures)
    Vr, fr = V.copy(), f[0].copy()
    Vr.flags.writeable = False
    fr.flags.writeable = False
    np.testing.assert_array_equal(m.step(Vr, fr), m.step(V, f[0]))
    np.testing.assert_array_equal(m.step(V, np.broadcast_to(f[0], (25, 2))), m.step(V, f[0]))
    assert len(rk4.signatures) == n_sig
    # The input is not modified and the output is a new array.
    V0 = V.copy()
    out2 = m.step(V, f)
    np.testing.assert_array_equal(V, V0)
    assert not np.shares_memory(out2, V)


def test_errors_are_those_of_the_numpy_path():
    m = FlexArmModel(P0, 2)
    with pytest.raises(ValueError, match="v: expected shape"):
        m.step(np.zeros(m.n_state + 1))
    with pytest.raises(ValueError, match="v: expected shape"):
        m.rhs(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="f: expected shape"):
        m.step(np.zeros(m.n_state), np.zeros(3))
    with pytest.raises(ValueError):
        m.step(np.zeros((4, m.n_state)), np.zeros((3, 2)))  # f does not broadcast


def test_complex_and_external_forces_take_the_numpy_path():
    m = FlexArmModel(P0, 2)
    V = random_states(m, 5, seed=4)
    f = np.array([0.2, -0.1])
    # Complex-step: the compiled path does not take complex input; results stay complex and exact.
    Vc = V + 1j * 1e-30 * np.eye(m.n_state)[:5]
    got = m.step(Vc, f)
    assert np.iscomplexobj(got)
    np.testing.assert_array_equal(got, numpy_path(m, "step", Vc, f))
    assert np.iscomplexobj(m.step(V, f + 1j * 1e-30 * np.array([1.0, 0.0])))
    # Jacobian of one RK4 step (complex step, numpy path) vs a central difference of the compiled step.
    A, _ = m.linearize(V[0], f, discrete=True)
    E = 1e-6 * np.eye(m.n_state)
    Afd = ((m.step(V[0] + E, f) - m.step(V[0] - E, f)) / 2e-6).T
    np.testing.assert_allclose(A, Afd, rtol=1e-6, atol=1e-6 * np.abs(A).max())
    # A sustained point force goes through the numpy path; external=[] is the compiled path.
    ext = [(2, 0.1, 1.5)]
    np.testing.assert_array_equal(m.step(V, f, external=ext), numpy_path(m, "step", V, f, external=ext))
    np.testing.assert_array_equal(m.step(V, f, external=[]), m.step(V, f))
    assert rel(m.step(V, f, external=ext), m.step(V, f)) > 1e-9  # the force does act


def test_plant_without_events_equals_the_general_branch():
    m = FlexArmModel(P0, 2)
    v0 = m.state(theta=(0.6, -0.72), u=[1e-4, 0, 1e-4, 0])
    a = Plant(m, seed=5)
    b = Plant(m, seed=5)
    a.reset(v0)
    b.reset(v0)
    # A contact force far in the future keeps b on the event-splitting branch (ext empty).
    b.schedule(ContactForce(link=1, position=0.1, start=10.0, end=11.0, force=1.0))
    f = np.array([0.05, -0.02])
    for _ in range(50):
        assert a.step(f) is False
        assert b.step(f) is False
    np.testing.assert_array_equal(a.state, b.state)
    assert a.k == b.k == 50 and len(b.events) == 1
    # And the plant is the compiled model step plus w(k) (noise off: exactly the model step).
    c = Plant(m, seed=5, process_noise=False)
    c.reset(v0)
    c.step(f)
    np.testing.assert_array_equal(c.state, m.step(v0, f))
    assert rel(c.state, numpy_path(m, "step", v0, f)) <= TOL


def _run(code: str, **env: str) -> str:
    e = {**os.environ, **env}
    r = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], env=e, capture_output=True, text=True, timeout=300
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_environment_variable_disables_numba_and_fresh_process_hits_the_cache():
    code = """
        import json
        import sys
        from flexarm_sim.core.model import FlexArmModel
        from flexarm_sim.core.params import load_params
        m = FlexArmModel(load_params(), 2)
        ok = m.warmup()
        v = m.state(theta=(0.6, -0.72), dtheta=(1.0, 0.5))
        hits = sum(sys.modules["flexarm_sim.core._fast"].rk4_batch.stats.cache_hits.values()) if ok else -1
        print(json.dumps([ok, hits, m.step(v, (0.1, 0.2)).tolist(), m.compiled_constants() is None]))
    """
    ok, hits, off, no_constants = json.loads(_run(code, **{model_mod.NO_NUMBA_ENV: "1"}))
    assert ok is False and hits == -1 and no_constants  # nothing for a compiled caller either
    ok, hits, on, no_constants = json.loads(_run(code))  # this process already compiled N = 2 (cache on disk)
    assert ok is True and hits >= 1 and not no_constants
    assert rel(np.array(on), np.array(off)) <= TOL


def test_compiled_constants_drive_the_kernel_as_step_does(model):
    """What a compiled caller (the compiled UKF) gets runs the same equations as ``step``."""
    from flexarm_sim.core import _fast

    P, ntag = model.compiled_constants()
    V = random_states(model, 5, seed=3)
    F = np.random.default_rng(4).normal(0.0, 0.5, (5, 2))
    out = np.empty_like(V)
    _fast.rk4_batch(V, F, P, ntag, model.dt, 1, out)
    assert rel(out, model.step(V, F)) <= TOL
    assert len(ntag) == model.n_modes
