# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Process tests of the ``smc`` node on loopback (own ROS_DOMAIN_ID, every process stopped by pid)."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros

rclpy = pytest.importorskip("rclpy")
from flexarm_controller.core.kinematics import TwoLinkKinematics  # noqa: E402
from flexarm_sim.core.model import FlexArmModel  # noqa: E402
from flexarm_sim.core.params import load_params  # noqa: E402
from flexarm_sim.ros_common import DATA_QOS, sample_stamp  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from flexarm_msgs.msg import (  # noqa: E402
    CollisionEvent,
    ControllerStatus,
    StateEstimate,
    TorqueCommand,
)
from flexarm_msgs.srv import SetSuspend  # noqa: E402

DOMAIN = 70 + (os.getpid() % 10)
NS = "/flexarm"
DT_NS = 1_000_000
N_STATE = 12
KIN = TwoLinkKinematics(0.34, 0.29)


def _exe() -> list[str]:
    """The installed console script (where `ros2 run` looks), else the module."""
    root = Path(__file__).resolve().parents[2]
    exe = root / "ros2_ws" / "install" / "flexarm_controller" / "lib" / "flexarm_controller" / "smc"
    if exe.is_file() and os.access(exe, os.X_OK):
        return [str(exe)]
    return [sys.executable, "-m", "flexarm_controller.smc_node"]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(DOMAIN), PYTHONUNBUFFERED="1")
    return env


def _stop(proc: subprocess.Popen) -> int | None:
    """SIGINT, then SIGTERM, then SIGKILL, by pid; return the exit code."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            break
        proc.send_signal(sig)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            continue
    return proc.poll()


def start_smc(*ros_args: str, ns: str = NS) -> subprocess.Popen:
    args = [*_exe(), "--ros-args", "-r", f"__ns:={ns}", *ros_args]
    return subprocess.Popen(args, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


class Probe:
    """Test-side node: publishes estimates and collisions, records commands, calls set_suspend."""

    def __init__(self, ns: str = NS) -> None:
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=DOMAIN)
        self.node = rclpy.create_node("smc_probe", namespace=ns, context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.pub_est = self.node.create_publisher(StateEstimate, "state_estimate", DATA_QOS)
        self.pub_col = self.node.create_publisher(CollisionEvent, "collision", DATA_QOS)
        self.cmds: list[TorqueCommand] = []
        self.status: list[ControllerStatus] = []
        self.refs: list[PointStamped] = []
        self.subs = [
            self.node.create_subscription(TorqueCommand, "torque_command", self.cmds.append, DATA_QOS),
            self.node.create_subscription(
                ControllerStatus, "controller_status", self.status.append, DATA_QOS
            ),
            self.node.create_subscription(PointStamped, "reference", self.refs.append, DATA_QOS),
        ]
        self.cli = self.node.create_client(SetSuspend, "set_suspend")

    def spin_until(self, cond, timeout: float = 10.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            self.ex.spin_once(timeout_sec=0.01)
        return cond()

    def wait_matched(self, timeout: float = 20.0) -> None:
        ok = self.spin_until(
            lambda: (
                self.pub_est.get_subscription_count() > 0
                and self.pub_col.get_subscription_count() > 0
                and all(s.get_publisher_count() > 0 for s in self.subs)
                and self.cli.service_is_ready()
            ),
            timeout,
        )
        assert ok, "smc did not come up (publishers/subscribers/service not matched)"

    def estimate(self, k: int, state=None, fired: bool = False) -> None:
        msg = StateEstimate()
        msg.header.stamp = sample_stamp(k, DT_NS)
        msg.state = list(state if state is not None else rest_state())
        msg.detector_fired = fired
        self.pub_est.publish(msg)

    def collision(self, k: int, onset: int | None = None) -> None:
        """Event fired at sample k; ``onset``: the estimated onset sample (None: unknown = the stamp)."""
        msg = CollisionEvent()
        msg.header.stamp = sample_stamp(k, DT_NS)
        msg.method = "paper"
        msg.link = 1
        msg.position = math.nan
        msg.impulse = math.nan
        msg.estimated_time = sample_stamp(onset, DT_NS) if onset is not None else msg.header.stamp
        self.pub_col.publish(msg)

    def call(self, suspend: bool) -> SetSuspend.Response:
        fut = self.cli.call_async(SetSuspend.Request(suspend=suspend))
        assert self.spin_until(fut.done, 10.0), "set_suspend did not answer"
        return fut.result()

    def clear(self) -> None:
        self.cmds.clear()
        self.status.clear()
        self.refs.clear()

    def close(self) -> None:
        self.node.destroy_node()
        self.ex.shutdown()
        rclpy.try_shutdown(context=self.ctx)


def rest_state(p=(0.5, 0.0)) -> np.ndarray:
    """Arm at rest with the rigid tip at p."""
    v = np.zeros(N_STATE)
    v[-2:] = KIN.inverse(p)
    return v


def stamp_k(msg) -> int:
    return round((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec) / DT_NS)


@contextlib.contextmanager
def running_smc(*ros_args: str, stop_signal=signal.SIGINT, ns: str = NS):
    """Start smc and a probe; on exit stop smc with ``stop_signal`` and check it exits 0 (clean shutdown)."""
    proc = start_smc(*ros_args, ns=ns)
    probe = None
    try:
        probe = Probe(ns)
        probe.wait_matched()
        yield proc, probe
    finally:
        if probe is not None:
            probe.close()
        if proc.poll() is None:
            proc.send_signal(stop_signal)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        code = _stop(proc)  # escalates by pid if it did not stop
        out, err = proc.communicate()
        proc.captured = (out, err)
    assert code == 0, f"smc exit {code} after {stop_signal!r}\n{out}\n{err}"


@pytest.fixture(scope="module")
def node():
    """One smc process with a long watchdog (5 s) for the tests below; stopped by SIGINT.

    stop_method torque_limit: these tests read the hold point of eq. (55) in the published
    reference from the suspension on (the budgeted stop's reference reaches it later:
    ``test_budgeted_stop_and_suspend_at_in_the_node``).
    """
    args = ("-p", "watchdog_timeout:=5.0", "-p", "stop_method:=torque_limit")
    with running_smc(*args, stop_signal=signal.SIGINT) as (proc, probe):
        yield proc, probe


@pytest.fixture
def graph(node):
    """The module's smc with the probe's records cleared; the mode is TRACKING again after the test."""
    proc, probe = node
    probe.clear()
    yield proc, probe
    probe.call(False)  # back to TRACKING (answers false if it already is)


def test_one_command_per_estimate_with_its_stamp(graph):
    _, probe = graph
    res = probe.call(True)
    assert not res.success and "no state estimate" in res.message  # nothing to hold yet
    assert math.isnan(res.hold_position.x)
    for k in range(20):
        probe.estimate(k)
        assert probe.spin_until(
            lambda k=k: len(probe.cmds) == k + 1 and len(probe.status) == k + 1 and len(probe.refs) == k + 1
        )
    assert [stamp_k(c) for c in probe.cmds] == list(range(20))
    assert [stamp_k(r) for r in probe.refs] == list(range(20))
    np.testing.assert_allclose([probe.refs[0].point.x, probe.refs[0].point.y], [0.5, 0.0], atol=1e-12)
    assert all(r.header.frame_id == "base" for r in probe.refs)
    # at rest on the reference at t = 0 the error is zero, so is the torque
    np.testing.assert_allclose(probe.cmds[0].torque, 0.0, atol=1e-9)
    # the reference starts to move (quintic law): later commands are non-zero and finite
    assert np.all(np.isfinite([c.torque for c in probe.cmds]))
    assert np.any(np.abs(probe.cmds[-1].torque) > 0.0)
    st = probe.status[-1]
    assert st.mode == "TRACKING" and not st.watchdog_active
    assert st.commands_sent == 20 and st.rejected_estimates == 0
    assert math.isnan(st.hold_position.x)


def test_bad_estimates_are_rejected_without_crash(graph):
    proc, probe = graph
    probe.estimate(105)
    assert probe.spin_until(lambda: len(probe.status) == 1)
    rejected0 = probe.status[-1].rejected_estimates
    bad_nan = rest_state()
    bad_nan[3] = math.nan
    probe.estimate(106, bad_nan)  # NaN
    probe.estimate(107, np.zeros(7))  # wrong size
    probe.estimate(105)  # repeated stamp
    probe.estimate(108)  # good
    assert probe.spin_until(lambda: len(probe.refs) == 2 and len(probe.status) == 2)
    assert probe.status[-1].rejected_estimates - rejected0 == 3
    assert [stamp_k(c) for c in probe.cmds] == [105, 108]
    assert [stamp_k(r) for r in probe.refs] == [105, 108]
    assert all(not c.safe_stop for c in probe.cmds)
    assert proc.poll() is None


def test_backward_stamp_is_a_driver_restart_that_rebases_t0(graph):
    """Issue #12: an older stamp is a restart: t0 re-based, state reset, counted; never jammed."""
    _, probe = graph
    probe.estimate(3000, rest_state((0.48, 0.02)))
    assert probe.spin_until(lambda: len(probe.status) == 1)
    assert probe.call(True).success  # suspended at (0.48, 0.02) before the restart
    probe.estimate(3001, rest_state((0.48, 0.02)))
    assert probe.spin_until(lambda: len(probe.status) == 2 and probe.status[-1].mode == "SUSPENDED")
    restarts0 = probe.status[-1].driver_restarts
    rejected0 = probe.status[-1].rejected_estimates
    for k in range(5, 15):  # the driver's clock starts again at 5 ms
        probe.estimate(k)
    assert probe.spin_until(lambda: len(probe.status) == 12 and len(probe.refs) == 12)
    assert [stamp_k(c) for c in probe.cmds[2:]] == list(range(5, 15))  # every sample answered
    st = probe.status[-1]
    assert st.driver_restarts == restarts0 + 1 and st.rejected_estimates == rejected0
    assert st.mode == "TRACKING" and math.isnan(st.hold_position.x)
    # t0 = 5 ms: the reference restarts at the line's start (0.5, 0) at the first new sample
    np.testing.assert_allclose([probe.refs[2].point.x, probe.refs[2].point.y], [0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(probe.cmds[2].torque, 0.0, atol=1e-9)


def test_set_suspend_service(graph):
    _, probe = graph
    res = probe.call(False)
    assert not res.success and "tracking" in res.message
    p_tip = (0.48, 0.02)
    probe.estimate(200, rest_state(p_tip))
    assert probe.spin_until(lambda: len(probe.refs) == 1 and len(probe.status) == 1)
    res = probe.call(True)
    assert res.success, res.message
    np.testing.assert_allclose([res.hold_position.x, res.hold_position.y], p_tip, atol=1e-9)
    res2 = probe.call(True)
    assert not res2.success and "already suspended" in res2.message
    np.testing.assert_allclose([res2.hold_position.x, res2.hold_position.y], p_tip, atol=1e-9)
    for k in range(201, 600, 50):  # the reference stays at the held point while the line would move on
        probe.estimate(k, rest_state(p_tip))
    assert probe.spin_until(lambda: len(probe.refs) == 9 and len(probe.status) == 9)
    for r in probe.refs[1:]:
        np.testing.assert_allclose([r.point.x, r.point.y], p_tip, atol=1e-12)
    assert probe.status[-1].mode == "SUSPENDED"
    res = probe.call(False)
    assert res.success, res.message
    assert math.isnan(res.hold_position.x)
    probe.estimate(552, rest_state(p_tip))  # one sample after the resume (last estimate: k = 551)
    assert probe.spin_until(lambda: len(probe.refs) == 10 and len(probe.status) == 10)
    # resumed without a jump: the re-planned reference starts at the held point (quintic law)
    np.testing.assert_allclose([probe.refs[-1].point.x, probe.refs[-1].point.y], p_tip, atol=1e-8)
    assert probe.status[-1].mode == "TRACKING"
    assert not probe.call(False).success


def test_collision_event_suspends_at_the_detection_sample(graph):
    _, probe = graph
    k0 = 1000
    line_tip = [(0.5 - 1e-4 * k, 1e-4 * k) for k in range(12)]
    for k in range(10):
        probe.estimate(k0 + k, rest_state(line_tip[k]))
    assert probe.spin_until(lambda: len(probe.refs) == 10 and len(probe.status) == 10)
    # the event (fired at k0 + 7, estimated onset k0 + 5) arrives after the estimate of its sample:
    # hold = tip of the last estimate before the onset (k0 + 4), predicted 1 ms to the onset by
    # one RK4 step under the torque commanded then (core/hold_point.py)
    probe.collision(k0 + 7, onset=k0 + 5)
    assert probe.spin_until(lambda: False, 0.2) is False  # let it arrive
    probe.estimate(k0 + 10, rest_state(line_tip[10]), fired=True)
    assert probe.spin_until(lambda: len(probe.refs) == 11 and len(probe.status) == 11)
    model = FlexArmModel(load_params(), n_modes=2)
    hold = model.tip_position(model.step(rest_state(line_tip[4]), np.asarray(probe.cmds[4].torque)))
    assert stamp_k(probe.cmds[4]) == k0 + 4
    np.testing.assert_allclose([probe.refs[-1].point.x, probe.refs[-1].point.y], hold, atol=1e-9)
    st = probe.status[-1]
    assert st.mode == "SUSPENDED" and st.reaction == "suspend"
    assert st.stop_reason == "" and st.safety_stops == 0
    np.testing.assert_allclose([st.hold_position.x, st.hold_position.y], hold, atol=1e-9)
    assert np.linalg.norm(hold - line_tip[4]) < 1e-4  # at rest the prediction moves it by < 0.1 mm


def test_detector_rising_edge_waits_for_its_event(graph):
    _, probe = graph
    k0 = 2000
    for k in range(5):
        probe.estimate(k0 + k)
    assert probe.spin_until(lambda: len(probe.refs) == 5)
    tip5 = (0.499, 0.001)
    probe.estimate(k0 + 5, rest_state(tip5), fired=True)  # the event of this sample comes right after
    probe.collision(k0 + 5)  # onset unknown: the hold point is the tip of k0 + 4, not the corrupted k0 + 5
    assert probe.spin_until(lambda: len(probe.refs) == 6 and len(probe.status) == 6)
    # the command of that sample already uses the suspend reference (the node waited for the event)
    np.testing.assert_allclose([probe.refs[-1].point.x, probe.refs[-1].point.y], (0.5, 0.0), atol=1e-9)
    assert probe.status[-1].mode == "SUSPENDED"


def test_watchdog_engages_and_recovers_and_sigterm_exits_zero():
    # default parameters (20 ms watchdog), own namespace (the module's node runs side by side)
    with running_smc(stop_signal=signal.SIGTERM, ns="/flexarm_wd") as (_, probe):
        for k in range(3):
            probe.estimate(k)
        assert probe.spin_until(lambda: len(probe.refs) == 3)
        # no estimates now: after 20 ms (wall) a zero-torque command stamped t_last + dt
        assert probe.spin_until(lambda: any(s.watchdog_active for s in probe.status), 3.0)
        safe = [c for c in probe.cmds if stamp_k(c) > 2]
        assert safe and stamp_k(safe[0]) == 3
        np.testing.assert_allclose(safe[0].torque, 0.0)
        # distinguishable from a sample's command (issue #12): a lockstep plant never takes it
        assert all(c.safe_stop for c in safe) and not any(c.safe_stop for c in probe.cmds[:3])
        assert sorted(stamp_k(c) for c in safe) == [stamp_k(c) for c in safe]  # increasing stamps
        assert [s for s in probe.status if s.watchdog_active][-1].watchdog_trips == 1
        n_before = len(probe.cmds)
        probe.estimate(100)
        assert probe.spin_until(lambda: any(stamp_k(c) == 100 for c in probe.cmds[n_before:]))
        assert not [c for c in probe.cmds[n_before:] if stamp_k(c) == 100][0].safe_stop
        assert probe.spin_until(lambda: stamp_k(probe.status[-1]) == 100)
        assert not probe.status[-1].watchdog_active
        assert probe.status[-1].watchdog_trips == 1


def test_collision_event_before_the_first_estimate_is_kept():
    """The event's own topic may overtake the estimates (DDS orders one topic): kept until t0 is set."""
    with running_smc("-p", "watchdog_timeout:=5.0", ns="/flexarm_early") as (_proc, probe):
        probe.collision(5)
        probe.spin_until(lambda: False, timeout=0.5)  # delivered before any estimate
        for k in range(5):
            probe.estimate(k)
        probe.estimate(5, fired=True)
        assert probe.spin_until(lambda: len(probe.status) == 6)
        assert [m.mode for m in probe.status] == ["TRACKING"] * 5 + ["SUSPENDED"]


def test_budgeted_stop_and_suspend_at_in_the_node():
    """suspend_at: the node suspends at that sample by itself; the stop is planned and logged.

    The published reference leaves the path without a step (the budgeted stop, core/stop.py)
    and the planned stop is logged once with its predicted peak deflection.
    """
    with running_smc("-p", "watchdog_timeout:=5.0", "-p", "suspend_at:=0.005", ns="/flexarm_at") as (
        proc,
        probe,
    ):
        for k in range(12):
            probe.estimate(k)
        assert probe.spin_until(lambda: len(probe.status) == 12 and len(probe.refs) == 12)
        assert [m.mode for m in probe.status] == ["TRACKING"] * 5 + ["SUSPENDED"] * 7
        refs = np.array([[r.point.x, r.point.y] for r in probe.refs])
        assert np.linalg.norm(np.diff(refs, axis=0), axis=1).max() < 1e-3
    _out, err = proc.captured
    assert err.count("stop within") == 1 and "predicted peak" in err, err


def test_safety_stop_is_published_latched_and_logged_once():
    """Estimates that leave the envelope after a detection: STOPPED, reason, count, resume refused."""
    args = ("-p", "watchdog_timeout:=5.0", "-p", "stop_method:=torque_limit")
    with running_smc(*args, ns="/flexarm_stop") as (proc, probe):
        for k in range(5):
            probe.estimate(k)
        probe.collision(5)
        probe.estimate(5, fired=True)
        assert probe.spin_until(lambda: len(probe.status) == 6 and probe.status[-1].mode == "SUSPENDED")
        far = rest_state((0.3, 0.3))  # 0.36 m from the hold point (0.5, 0): beyond envelope_radius
        for k in range(6, 10):
            probe.estimate(k, far)
        assert probe.spin_until(lambda: len(probe.status) == 10 and len(probe.cmds) == 10)
        st = probe.status[-1]
        assert st.mode == "STOPPED" == ControllerStatus.MODE_STOPPED
        assert "envelope" in st.stop_reason and st.safety_stops == 1 and st.reaction == "suspend"
        limit = 20.0  # torque_limit of smc.yaml
        assert all(np.all(np.abs(c.torque) <= limit + 1e-9) for c in probe.cmds)
        res = probe.call(False)
        assert not res.success and "stopped" in res.message
        assert not probe.call(True).success
        assert probe.status[-1].mode == "STOPPED"
        bad = far.copy()
        bad[0] = math.nan  # after a detection a non-finite estimate still gets a (zero) command
        probe.estimate(10, bad)
        assert probe.spin_until(lambda: len(probe.cmds) == 11 and len(probe.status) == 11)
        assert stamp_k(probe.cmds[-1]) == 10
        np.testing.assert_allclose(probe.cmds[-1].torque, 0.0)
        assert probe.status[-1].rejected_estimates == 1 and probe.status[-1].mode == "STOPPED"
    _out, err = proc.captured
    assert err.count("safety stop at t =") == 1, err
    # the model kernels of the reaction's hold-point prediction were loaded at start-up
    assert "hold-point prediction compiled" in err, err


def test_bad_parameters_exit_nonzero_naming_the_key():
    cases = {"delta": "delta:=-1.0", "trajectory_D": "trajectory_D:=0.9", "q5": "q5:=-2.0"}
    procs = {key: start_smc("-p", arg) for key, arg in cases.items()}  # side by side: one start-up time
    try:
        for key, proc in procs.items():
            out, err = proc.communicate(timeout=60)
            assert proc.returncode not in (0, None), (key, out, err)
            assert f"'{key}'" in err, err
    finally:
        for proc in procs.values():
            _stop(proc)


def test_unknown_parameter_exits_2_naming_the_key():
    """Issue #12: a typo (``torque_limt``) is refused at start-up, not silently ignored."""
    proc = start_smc("-p", "torque_limt:=[5.0, 5.0]")
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        _stop(proc)
    assert proc.returncode == 2, (out, err)
    assert "'torque_limt'" in err and "unknown parameter" in err, err


def test_any_clock_origin_starts_the_reference_at_the_first_sample():
    """Issue #12: estimates stamped from 10^6 s: reference at the line's start, no saturated torque."""
    with running_smc("-p", "watchdog_timeout:=5.0", ns="/flexarm_t0") as (_, probe):
        k0 = 1_000_000_000  # 10^6 s in samples of 1 ms
        for k in range(k0, k0 + 10):
            probe.estimate(k)
        assert probe.spin_until(lambda: len(probe.refs) == 10 and len(probe.status) == 10)
        np.testing.assert_allclose([probe.refs[0].point.x, probe.refs[0].point.y], [0.5, 0.0], atol=1e-12)
        assert [stamp_k(c) for c in probe.cmds] == list(range(k0, k0 + 10))  # the driver's stamps
        np.testing.assert_allclose(probe.cmds[0].torque, 0.0, atol=1e-9)
        assert all(np.all(np.abs(c.torque) < 1.0) for c in probe.cmds)  # far below the 20 N m limit
        assert probe.status[-1].saturated_commands == 0 and probe.status[-1].driver_restarts == 0


# ------------------------------------------------------------------ pure: clock origin


def test_sample_clock_classifies_first_next_repeat_restart():
    from flexarm_controller.core.clock import SampleClock, StampKind

    c = SampleClock()
    st = c.classify(7_000_000)
    assert st.kind is StampKind.FIRST and st.rel_ns == 0
    c.accept(st)
    st = c.classify(9_000_000)
    assert st.kind is StampKind.NEXT and st.rel_ns == 2_000_000 and st.t == pytest.approx(2e-3)
    c.accept(st)
    assert c.classify(9_000_000).kind is StampKind.REPEAT
    with pytest.raises(ValueError):
        c.accept(c.classify(9_000_000))
    st = c.classify(1_000_000)
    assert st.kind is StampKind.RESTART and st.rel_ns == 0
    c.accept(st)
    assert c.t0_ns == 1_000_000 and c.restarts == 1 and c.relative_ns(4_000_000) == 3_000_000


def test_sample_clock_refuses_stamps_off_the_grid():
    from flexarm_controller.core.clock import SampleClock, StampKind

    c = SampleClock(dt_ns=1_000_000)
    c.accept(c.classify(10**15 + 17))  # any origin
    assert c.classify(10**15 + 17 + 3_000_000).kind is StampKind.NEXT
    assert c.classify(10**15 + 17 + 3_000_900).kind is StampKind.NEXT  # 0.9 us: on the grid
    st = c.classify(10**15 + 17 + 2_500_000)
    assert st.kind is StampKind.OFF_GRID
    with pytest.raises(ValueError):
        c.accept(st)
    assert SampleClock().classify(10**15).kind is StampKind.FIRST  # without dt: no grid check


def test_controller_reset_starts_the_run_again():
    from flexarm_controller.core.config import build_model, load_defaults, validate
    from flexarm_controller.core.controller import TipController

    cfg = validate(load_defaults())
    ctrl = TipController(build_model(cfg), cfg)
    v = rest_state()
    first = [ctrl.step(k * 1e-3, v).f.copy() for k in range(5)]
    ok, _ = ctrl.set_suspend(True)
    assert ok and ctrl.mode.value == "SUSPENDED"
    for k in range(5, 400):
        ctrl.step(k * 1e-3, v)
    ctrl.reset()
    assert ctrl.mode.value == "TRACKING" and ctrl.hold_position is None and ctrl.last_k is None
    again = [ctrl.step(k * 1e-3, v).f.copy() for k in range(5)]
    np.testing.assert_allclose(again, first, rtol=0, atol=1e-12)  # the same run from t = 0
    assert ctrl.resets == 1 and ctrl.commands == 405
