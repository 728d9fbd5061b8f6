# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Process test of the ``ukf`` node on loopback (own ROS_DOMAIN_ID 60-69).

The test process plays the plant: it publishes strain + potentiometer samples
(and torque commands) and reads ``state_estimate``. Every child is stopped by
pid, also when an assertion fails.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
EXE = ROOT / "ros2_ws" / "install" / "flexarm_estimator" / "lib" / "flexarm_estimator" / "ukf"
DT_NS = 1_000_000
_domains = itertools.cycle(range(60, 70))


def _env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    return env


def _stop(proc: subprocess.Popen, sig=signal.SIGTERM, timeout: float = 10.0) -> int | None:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    return proc.returncode


@pytest.fixture
def ukf_proc(tmp_path):
    """Start the installed ``ukf`` executable in its own domain; stop it by pid afterwards."""
    if not EXE.exists():
        pytest.skip(f"{EXE} not built (bash scripts/setup.sh)")
    domain = next(_domains)
    log = open(tmp_path / "ukf.log", "w+")  # noqa: SIM115 - closed in finally
    proc = subprocess.Popen(
        [str(EXE), "--ros-args", "-p", "detector:=nis"],
        env=_env(domain),
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        yield proc, domain, tmp_path / "ukf.log"
    finally:
        _stop(proc)
        log.close()


class Harness:
    """rclpy side of the test: publishers of the sensor topics, a collector of estimates."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from flexarm_sim.ros_common import DATA_QOS
        from sensor_msgs.msg import JointState
        from std_srvs.srv import Trigger

        from flexarm_msgs.msg import StateEstimate, Strain, TorqueCommand

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("ukf_test_harness", namespace="/flexarm", context=self.ctx)
        self.ex = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.Strain, self.JointState, self.TorqueCommand = Strain, JointState, TorqueCommand
        self.pub_s = self.node.create_publisher(Strain, "strain", DATA_QOS)
        self.pub_p = self.node.create_publisher(JointState, "potentiometer", DATA_QOS)
        self.pub_t = self.node.create_publisher(TorqueCommand, "torque_command", DATA_QOS)
        self.estimates: list = []
        self.node.create_subscription(StateEstimate, "state_estimate", self.estimates.append, DATA_QOS)
        self.reset_client = self.node.create_client(Trigger, "ukf/reset")
        self.Trigger = Trigger

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)

    def spin_until(self, cond, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            self.ex.spin_once(timeout_sec=0.02)
        return cond()

    def wait_connected(self, timeout: float = 20.0) -> bool:
        def ok():
            return (
                self.pub_s.get_subscription_count() > 0
                and self.pub_p.get_subscription_count() > 0
                and self.pub_t.get_subscription_count() > 0
                and self.node.count_publishers("/flexarm/state_estimate") > 0
            )

        return self.spin_until(ok, timeout)

    def stamp(self, k: int):
        from flexarm_sim.ros_common import sample_stamp

        return sample_stamp(k, DT_NS)

    def strain(self, k: int, y=(0.0, 0.0)) -> None:
        m = self.Strain()
        m.header.stamp = self.stamp(k)
        m.strain = np.asarray(y, dtype=float)
        self.pub_s.publish(m)

    def pot(self, k: int, theta=(0.60, -0.72), effort=(0.0, 0.0), names=("joint1", "joint2")) -> None:
        m = self.JointState()
        m.header.stamp = self.stamp(k)
        m.name = list(names)
        m.position = [float(v) for v in theta]
        m.effort = [float(v) for v in effort]
        self.pub_p.publish(m)

    def torque(self, k: int, f=(0.0, 0.0)) -> None:
        m = self.TorqueCommand()
        m.header.stamp = self.stamp(k)
        m.torque = np.asarray(f, dtype=float)
        self.pub_t.publish(m)


@pytest.fixture
def harness(ukf_proc):
    proc, domain, log = ukf_proc
    h = Harness(domain)
    try:
        if not h.wait_connected():
            pytest.fail("ukf did not connect: " + log.read_text())
        yield h, proc, log
    finally:
        h.close()


def _k(est) -> int:
    return round((est.header.stamp.sec * 1_000_000_000 + est.header.stamp.nanosec) / DT_NS)


def _finite(est) -> bool:
    return all(math.isfinite(v) for v in est.state) and all(math.isfinite(v) for v in est.covariance_diagonal)


def test_one_estimate_per_sample_and_bad_input_rejected(harness):
    h, proc, log = harness
    K = 40
    for k in range(K):
        h.strain(k, (1e-5 * math.sin(k / 5), 0.0))
        h.pot(k, effort=(0.01, 0.0))
    assert h.spin_until(lambda: len(h.estimates) >= K, 20.0), log.read_text()
    assert [_k(e) for e in h.estimates] == list(range(K))
    last = h.estimates[-1]
    assert last.samples_processed == K and last.samples_rejected == 0
    assert len(last.state) == 12 and len(last.covariance_diagonal) == 12
    assert last.detector == "nis" and last.threshold == pytest.approx(36.09, abs=0.01)
    assert last.step_time_us > 0 and last.step_time_max_us >= last.step_time_us

    # bad input: NaN strain, short position array, wrong joint names, NaN effort, NaN torque,
    # a repeated stamp; then a complete sample that goes backwards: a driver restart (issue #12)
    k = K
    h.strain(k, (math.nan, 0.0))
    h.pot(k, theta=(0.6,))
    h.pot(k, names=("shoulder", "elbow"))
    h.pot(k, effort=(math.nan, 0.0))
    h.torque(k - 1, (math.inf, 0.0))
    h.strain(K - 1)  # repeated
    h.pot(K - 1)
    h.strain(3)  # backwards
    h.pot(3)
    # then good samples again
    for k in range(K + 1, K + 6):
        h.strain(k)
        h.pot(k, effort=(0.0, 0.0))
    assert h.spin_until(lambda: len(h.estimates) >= K + 5, 20.0), log.read_text()
    time.sleep(0.2)
    h.ex.spin_once(timeout_sec=0.1)
    assert proc.poll() is None, "ukf died: " + log.read_text()
    ks = [_k(e) for e in h.estimates]
    # the bad sample K never produced an estimate; the restart at 3 did, and the new clock runs on
    assert ks == list(range(K)) + [3] + list(range(K + 1, K + 6))
    assert all(_finite(e) for e in h.estimates)
    last = h.estimates[-1]
    # 5 bad messages (NaN strain, short position, wrong names, NaN effort, inf torque) + 2 repeated halves
    assert last.samples_rejected == 7, last.samples_rejected
    assert last.samples_processed == K + 6
    # the restart sample is update-only from v0, P0: the same estimate as sample 0 (same y)
    np.testing.assert_allclose(h.estimates[K].state, h.estimates[0].state, rtol=0, atol=1e-15)
    text = log.read_text()
    assert "rejected" in text
    assert text.count("driver restart:") == 1, text


def test_torque_command_used_when_effort_is_empty_and_reset_service(harness):
    h, proc, log = harness
    h.strain(0)
    h.pot(0, effort=())
    assert h.spin_until(lambda: len(h.estimates) >= 1, 10.0), log.read_text()
    h.strain(1)
    h.pot(1, effort=())
    # sample 1 waits for the command stamped t_0
    assert not h.spin_until(lambda: len(h.estimates) >= 2, 0.5)
    h.torque(0, (0.5, -0.2))
    assert h.spin_until(lambda: len(h.estimates) >= 2, 10.0), log.read_text()
    # a torque shows up in the estimated joint rates (θ̇ moves away from 0)
    assert any(abs(v) > 0 for v in h.estimates[1].state[-4:-2])

    assert h.reset_client.wait_for_service(timeout_sec=10.0)
    fut = h.reset_client.call_async(h.Trigger.Request())
    assert h.spin_until(fut.done, 10.0) and fut.result().success
    h.strain(2)
    h.pot(2, effort=())
    assert h.spin_until(lambda: len(h.estimates) >= 3, 10.0), log.read_text()
    # after the reset, sample 2 is update-only from v̂0, P0 with the same y as sample 0: same estimate
    e0, e1, e2 = h.estimates[:3]
    assert list(e1.state) != list(e0.state)
    np.testing.assert_allclose(e2.state, e0.state, rtol=0, atol=1e-15)
    np.testing.assert_allclose(e2.covariance_diagonal, e0.covariance_diagonal, rtol=1e-12)
    # the reset also forgot the last stamp (issue #12): a driver starting again at 0 is accepted
    fut = h.reset_client.call_async(h.Trigger.Request())
    assert h.spin_until(fut.done, 10.0) and fut.result().success
    h.strain(0)
    h.pot(0, effort=(0.0, 0.0))
    assert h.spin_until(lambda: len(h.estimates) >= 4, 10.0), log.read_text()
    assert _k(h.estimates[3]) == 0 and h.estimates[3].samples_rejected == 0
    assert "driver restart:" not in log.read_text()  # a reset, not a restart


def test_huge_forward_gap_and_restart_never_jam(harness):
    """Issue #12: a stamp near 2**31 s re-initialises (no per-interval work); the clock then goes back."""
    h, proc, log = harness
    for k in range(5):
        h.strain(k)
        h.pot(k)
    assert h.spin_until(lambda: len(h.estimates) >= 5, 20.0), log.read_text()
    far = (2**31 - 1) * 1000  # samples: 2**31 - 1 s
    h.strain(far)
    h.pot(far)
    assert h.spin_until(lambda: len(h.estimates) >= 6, 5.0), "hung on the forward gap: " + log.read_text()
    for k in range(5, 15):  # the ordinary clock again: a driver restart, then normal samples
        h.strain(k)
        h.pot(k)
    assert h.spin_until(lambda: len(h.estimates) >= 16, 10.0), log.read_text()
    assert [_k(e) for e in h.estimates] == [*range(5), far, *range(5, 15)]
    assert all(_finite(e) for e in h.estimates) and proc.poll() is None
    assert h.estimates[-1].samples_rejected == 0
    text = log.read_text()
    assert "gap of more than max_gap" in text and text.count("driver restart:") == 1


def test_unknown_parameter_exits_2_naming_the_key(tmp_path):
    """Issue #12: a typo in a parameter name is refused at start-up (exit 2, key named)."""
    if not EXE.exists():
        pytest.skip(f"{EXE} not built")
    proc = subprocess.Popen(
        [str(EXE), "--ros-args", "-p", "detectr:=nis"],
        env=_env(next(_domains)),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = proc.communicate(timeout=60)
    finally:
        _stop(proc)
    assert proc.returncode == 2, out
    assert "'detectr'" in out and "unknown parameter" in out, out


def test_sigterm_exits_zero(ukf_proc):
    proc, _, log = ukf_proc
    end = time.monotonic() + 30.0
    while "detector=" not in log.read_text() and time.monotonic() < end and proc.poll() is None:
        time.sleep(0.05)  # up and spinning once the start-up line is logged
    assert proc.poll() is None, log.read_text()
    assert _stop(proc, signal.SIGTERM) == 0, log.read_text()


def test_bad_parameter_exits_nonzero_naming_the_key(tmp_path):
    if not EXE.exists():
        pytest.skip(f"{EXE} not built")
    proc = subprocess.Popen(
        [str(EXE), "--ros-args", "-p", "kappa:=-20"],
        env=_env(next(_domains)),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        out, _ = proc.communicate(timeout=30)
    finally:
        _stop(proc)
    assert proc.returncode not in (0, None)
    assert "kappa" in out
