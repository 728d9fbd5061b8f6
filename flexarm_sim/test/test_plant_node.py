# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Process tests of the ``plant`` node (issue #3) on loopback DDS, plus its parameter checks.

The plant runs as its own process (the installed ``ros2 run`` executable); the
test process plays the rest of the graph: a responder answers each strain(k)
with a torque command stamped t_k and records every topic.
"""

from __future__ import annotations

import importlib.util
import math
import re
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from flexarm_sim.plant_node import DEFAULTS, ConfigError, check_config

from flexarm_sim import plant_node

ROOT = Path(__file__).resolve().parents[2]
PKG = Path(__file__).resolve().parents[1]


def _load_fixtures() -> Any:
    """The repository's shared process fixtures (tests/conftest.py), loaded under a private name."""
    spec = importlib.util.spec_from_file_location("flexarm_process_fixtures", ROOT / "tests" / "conftest.py")
    assert spec and spec.loader, "tests/conftest.py not found"
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


_fx = _load_fixtures()
ros_domain_id = _fx.ros_domain_id
ros_env = _fx.ros_env
spawn = _fx.spawn

DT_NS = 1_000_000


def plant_exe() -> str:
    """The plant executable where ``ros2 run flexarm_sim plant`` finds it."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix("flexarm_sim")) / "lib" / "flexarm_sim" / "plant"
    assert path.is_file(), f"{path} missing: run scripts/setup.sh"
    return str(path)


def plant_argv(ns: str, **params: Any) -> list[str]:
    argv = [plant_exe(), "--ros-args", "-r", f"__ns:={ns}", "--log-level", "info"]
    for k, v in params.items():
        val = ("true" if v else "false") if isinstance(v, bool) else str(v)
        argv += ["-p", f"{k}:={val}"]
    return argv


def unique_ns() -> str:
    import uuid

    return f"/ptest_{uuid.uuid4().hex[:8]}"


class Graph:
    """The rest of the graph in the test process: records the plant's topics, answers in lockstep.

    ``answer(k)`` returns None (no answer) or a list of actions for sample k, each a torque
    ``[tau1, tau2]`` (stamped t_k), a ``(j, torque)`` pair (stamped t_j) or raw ``bytes``.
    """

    ALL = ("strain", "potentiometer", "ground_truth", "clock")

    def __init__(self, domain: int, ns: str, answer: Any = None, topics: tuple[str, ...] = ALL) -> None:
        import rclpy
        from flexarm_sim.ros_common import DATA_QOS
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState

        from flexarm_msgs.msg import ArmState, Strain, TorqueCommand

        # The recorder's queues are deep (a loaded test process must not lose samples); volatile
        # readers match writers of either durability.
        rec = QoSProfile(
            reliability=ReliabilityPolicy.RELIABLE,
            history=HistoryPolicy.KEEP_LAST,
            depth=10000,
            durability=DurabilityPolicy.VOLATILE,
        )
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("test_graph", namespace=ns, context=self.ctx)
        self.answer = answer
        self.topics = topics
        self.strain: list[tuple[int, float, Any]] = []
        self.joint: list[Any] = []
        self.truth: list[Any] = []
        self.clock: list[int] = []
        self.sent: dict[int, np.ndarray] = {}
        self.TorqueCommand = TorqueCommand
        self.pub = self.node.create_publisher(TorqueCommand, "torque_command", DATA_QOS)
        self.subs = [self.node.create_subscription(Strain, "strain", self._on_strain, rec)]
        if "potentiometer" in topics:
            self.subs.append(
                self.node.create_subscription(JointState, "potentiometer", self.joint.append, rec)
            )
        if "ground_truth" in topics:
            self.subs.append(self.node.create_subscription(ArmState, "ground_truth", self.truth.append, rec))
        if "clock" in topics:
            self.subs.append(self.node.create_subscription(Clock, "/clock", self._on_clock, rec))
        self.ex = EventsExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.ctx.ok():
            self.ex.spin_once(timeout_sec=0.05)

    def _on_clock(self, msg: Any) -> None:
        self.clock.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)

    def _on_strain(self, msg: Any) -> None:
        t_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.strain.append((t_ns, time.monotonic(), msg))
        if self.answer is None:
            return
        k = t_ns // DT_NS
        out = self.answer(k)
        if out is None:
            return
        for item in out:
            if isinstance(item, bytes):
                self.pub.publish(item)
                continue
            stamp_k, torque = item if isinstance(item, tuple) else (k, item)
            self.send(stamp_k, torque)

    def send(self, k: int, torque: Any) -> None:
        from flexarm_sim.ros_common import sample_stamp

        cmd = self.TorqueCommand()
        cmd.header.stamp = sample_stamp(k, DT_NS)
        cmd.torque = np.asarray(torque, dtype=float)
        if np.all(np.isfinite(cmd.torque)) and k not in self.sent:
            self.sent[k] = cmd.torque.copy()
        self.pub.publish(cmd)

    def drain(self, n: int, timeout: float = 10.0) -> None:
        """Wait until every recorded topic holds ``n`` messages (the plant may exit before we read them)."""
        lists = [self.strain] + [
            lst
            for lst, t in ((self.joint, "potentiometer"), (self.truth, "ground_truth"), (self.clock, "clock"))
            if t in self.topics
        ]
        end = time.monotonic() + timeout
        while time.monotonic() < end and any(len(lst) < n for lst in lists):
            time.sleep(0.02)
        time.sleep(0.05)  # and nothing more arrives

    def wait_matched(self, timeout: float = 20.0) -> None:
        """Wait until every subscription sees the plant's writer and the plant reads our commands."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            matched = all(s.get_publisher_count() >= 1 for s in self.subs)
            if matched and self.pub.get_subscription_count() >= 1:
                time.sleep(0.3)  # the writers' side of each pair finishes matching
                return
            time.sleep(0.02)
        raise AssertionError("the plant's topics did not match the test graph")

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        cli = self.node.create_client(srv_type, name)
        assert cli.wait_for_service(timeout_sec=timeout), f"service {name} not available"
        fut = cli.call_async(request)
        end = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < end:
            time.sleep(0.01)
        assert fut.done(), f"{name} did not answer"
        return fut.result()

    def close(self) -> None:
        import rclpy

        self._stop.set()
        self._thread.join(timeout=5.0)
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)


@pytest.fixture
def graph(ros_domain_id: int) -> Any:
    made: list[Graph] = []

    def _make(ns: str, answer: Any = None, topics: tuple[str, ...] = Graph.ALL) -> Graph:
        g = Graph(ros_domain_id, ns, answer, topics)
        made.append(g)
        return g

    try:
        yield _make
    finally:
        for g in made:
            g.close()


def stamps(msgs: list[Any]) -> list[int]:
    return [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in msgs]


def final_counters(out: str) -> tuple[int, int, int]:
    """(rejected, late, missing) from the plant's closing log line."""
    m = re.search(r"commands rejected (\d+), late (\d+), missing (\d+)", out)
    assert m, f"no summary line in the plant's output:\n{out}"
    return int(m[1]), int(m[2]), int(m[3])


def wait_exit(child: Any, timeout: float) -> int:
    rc = child.wait(timeout)
    assert rc is not None, f"plant still running after {timeout} s:\n{child.output()}"
    return rc


# --- parameters (no ROS) -------------------------------------------------------


def test_plant_yaml_matches_declared_defaults() -> None:
    doc = yaml.safe_load((PKG / "config" / "plant.yaml").read_text())
    params = doc["/**/plant"]["ros__parameters"]
    assert params == DEFAULTS
    assert {type(v) for v in params.values()} <= {str, int, float, bool}


@pytest.mark.parametrize(
    "key,value,needle",
    [
        ("mode", "fast", "mode:"),
        ("dt", -0.001, "dt:"),
        ("dt", math.nan, "dt:"),
        ("duration", 0.0, "duration:"),
        ("duration", 0.0015, "duration:"),
        ("modes", 0, "modes:"),
        ("modes", 2.0, "modes:"),
        ("seed", -1, "seed:"),
        ("process_noise", 1, "process_noise:"),
        ("collision_link", 3, "collision_link:"),
        ("command_timeout", 0.0, "command_timeout:"),
        ("min_subscribers", -1, "min_subscribers:"),
        ("substeps", 0, "substeps:"),
        ("initial_theta1", "x", "initial_theta1:"),
    ],
)
def test_check_config_names_the_bad_key(key: str, value: Any, needle: str) -> None:
    with pytest.raises(ConfigError) as err:
        check_config({key: value})
    assert str(err.value).startswith(needle)


def test_check_config_accepts_defaults_and_integers_for_floats() -> None:
    cfg = check_config({"dt": 0.002, "duration": 1, "collision_link": 1, "collision_time": 0})
    assert cfg.samples == 500 and cfg.dt_ns == 2_000_000 and cfg.duration == 1.0
    with pytest.raises(ConfigError, match="^collision_time:"):
        check_config({"collision_link": 1, "collision_time": 5.0, "duration": 3.0})
    with pytest.raises(ConfigError, match="^contact_end:"):
        check_config({"contact_link": 2, "contact_start": 1.0, "contact_end": 1.0})


# --- process tests ---------------------------------------------------------------


@pytest.mark.ros
def test_bad_parameters_exit_2_naming_the_key(spawn: Any) -> None:
    cases = {
        "dt": {"dt": -1.0},
        "arm.tip_mass1": {"arm.tip_mass1": -0.3},
        "collision_position": {"collision_link": 1, "collision_position": 0.9},
        "dtt": {"dtt": 0.001},
        "mode": {"mode": "warp"},
    }
    children = {key: spawn(plant_argv(unique_ns(), **p)) for key, p in cases.items()}
    for key, child in children.items():
        rc = wait_exit(child, 20.0)
        out = child.output()
        assert rc == plant_node.EXIT_BAD_PARAMETER, f"{key}: rc {rc}\n{out}"
        assert f"{key}:" in out, out
        assert "Traceback" not in out, out


@pytest.mark.ros
def test_lockstep_one_message_per_sample_with_consecutive_stamps(spawn: Any, graph: Any) -> None:
    ns = unique_ns()
    K = 400
    g = graph(ns, answer=lambda k: [[0.01 * (k % 7), -0.02]])
    child = spawn(plant_argv(ns, duration=K / 1000, seed=3))
    rc = wait_exit(child, 60.0)
    out = child.output()
    assert rc == 0, out
    g.drain(K + 1)
    expected = [k * DT_NS for k in range(K + 1)]
    assert [t for t, _, _ in g.strain] == expected
    assert stamps(g.joint) == expected
    assert stamps(g.truth) == expected
    assert g.clock == expected
    # potentiometer: names, theta = y3, y4, effort = the torque applied over [t_{k-1}, t_k)
    assert all(list(j.name) == ["joint1", "joint2"] for j in g.joint)
    assert list(g.joint[0].effort) == [0.0, 0.0]
    for k in (1, 2, 100, K):
        assert np.allclose(g.joint[k].effort, g.sent[k - 1]), k
        assert np.allclose(g.truth[k].applied_torque, g.sent[k - 1]), k
    truth = g.truth[K]
    assert truth.modes == 2 and len(truth.state) == 4 * 2 + 4
    assert truth.rejected_commands == 0 and truth.late_commands == 0 and truth.missing_commands == 0
    assert not any(m.collision_applied for m in g.truth)
    # ground truth and the measurement agree: y3, y4 are theta1, theta2 (+ noise ~ 1e-4 rad)
    th = np.array([list(m.state)[-2:] for m in g.truth])
    pos = np.array([list(j.position) for j in g.joint])
    assert np.abs(th - pos).max() < 1e-3
    assert abs(th[0, 0] - 0.60) < 1e-9 and abs(th[0, 1] + 0.72) < 1e-9
    span = g.strain[-1][1] - g.strain[0][1]
    print(f"lockstep with a Python responder in the test process: {K / span:.0f} samples/s")
    assert "done:" in out


@pytest.mark.ros
def test_lockstep_is_deterministic_for_a_seed(spawn: Any, graph: Any) -> None:
    # two plants side by side (own namespaces), same seed, same commands: identical samples
    runs = []
    for _ in range(2):
        ns = unique_ns()
        g = graph(ns, answer=lambda k: [[0.05, -0.01]])
        runs.append((g, spawn(plant_argv(ns, duration=0.05, seed=11))))
    for _, child in runs:
        assert wait_exit(child, 60.0) == 0, child.output()
    for g, _ in runs:
        g.drain(51)
    (g1, _), (g2, _) = runs
    y1 = [list(m.strain) + list(j.position) for (_, _, m), j in zip(g1.strain, g1.joint, strict=True)]
    y2 = [list(m.strain) + list(j.position) for (_, _, m), j in zip(g2.strain, g2.joint, strict=True)]
    assert len(y1) == 51 and y1 == y2
    assert y1[10] != y1[11]  # the samples do change


@pytest.mark.ros
def test_lockstep_rejects_bad_commands_and_keeps_going(spawn: Any, graph: Any) -> None:
    from flexarm_sim.ros_common import sample_stamp
    from rclpy.serialization import serialize_message

    from flexarm_msgs.msg import TorqueCommand

    good = TorqueCommand()
    good.header.stamp = sample_stamp(10, DT_NS)
    truncated = serialize_message(good)[:-8]  # a payload with one torque value too few

    def answer(k: int) -> Any:
        if k == 10:  # NaN, inf, truncated, wrong stamp (past, future): all rejected; then the real one
            return [
                [math.nan, 0.0],
                [0.0, math.inf],
                truncated,
                (k - 1, [0.1, 0.1]),
                (k + 1, [0.1, 0.1]),
                [0.02, 0.03],
            ]
        return [[0.0, 0.0]]

    ns = unique_ns()
    g = graph(ns, answer=answer)
    child = spawn(plant_argv(ns, duration=0.05))
    rc = wait_exit(child, 60.0)
    out = child.output()
    assert rc == 0, out
    g.drain(51)
    assert [t for t, _, _ in g.strain] == [k * DT_NS for k in range(51)]
    assert np.allclose(g.joint[11].effort, [0.02, 0.03])
    assert [m.rejected_commands for m in g.truth[10:12]] == [0, 5]
    assert g.truth[-1].rejected_commands == 5
    assert "rejected" in out and "malformed" in out
    assert "Traceback" not in out


@pytest.mark.ros
def test_lockstep_times_out_with_exit_3(spawn: Any, graph: Any) -> None:
    ns = unique_ns()
    g = graph(ns, answer=None)  # subscribes and has a torque publisher, never answers
    child = spawn(plant_argv(ns, command_timeout=0.5))
    rc = wait_exit(child, 30.0)
    out = child.output()
    assert rc == plant_node.EXIT_COMMAND_TIMEOUT, out
    assert "command_timeout" in out and "k = 0" in out
    assert [t for t, _, _ in g.strain] == [0]
    assert "Traceback" not in out


@pytest.mark.ros
def test_inject_collision_shows_in_ground_truth_at_its_sample(spawn: Any, graph: Any) -> None:
    from std_srvs.srv import Trigger

    from flexarm_msgs.srv import InjectCollision

    ns = unique_ns()
    g = graph(ns, answer=lambda k: [[0.0, 0.0]])
    child = spawn(
        plant_argv(
            ns,
            duration=0.15,
            autostart=False,
            collision_link=2,
            collision_position=0.2,
            collision_time=0.1,
            collision_impulse=0.05,
            contact_link=1,
            contact_position=0.3,
            contact_start=0.02,
            contact_end=0.025,
            contact_force=1e-3,
            process_noise=False,
            observation_noise=False,
        )
    )

    def inject(link: int, position: float, impulse: float, t: float) -> Any:
        req = InjectCollision.Request(link=link, position=position, impulse=impulse, time=t)
        return g.call(InjectCollision, "inject_collision", req)

    for bad in ((3, 0.1, 0.1, 0.0), (1, -0.1, 0.1, 0.0), (1, 0.5, 0.1, 0.0), (1, 0.1, math.nan, 0.0)):
        res = inject(*bad)
        assert not res.success and res.message, bad
    assert not inject(1, 0.1, 0.1, 1.0).success  # after the end of the run
    assert inject(1, 0.15, 1e-4, 0.0).success  # time 0 = the next sample, t_1 (a tap)
    res = inject(1, 0.15, 0.1, 0.05)
    assert res.success and "sample 50" in res.message
    g.wait_matched()
    res = g.call(Trigger, "plant/start", Trigger.Request())
    assert res.success, res.message
    rc = wait_exit(child, 60.0)
    assert rc == 0, child.output()
    g.drain(151)
    flags = [k for k, m in enumerate(g.truth) if m.collision_applied]
    # taps at t_1 and t_c = 0.05 s (service), contact force on [0.02, 0.025) s, scenario impulse at 0.1 s
    assert flags == [1, 21, 22, 23, 24, 25, 50, 100], flags
    # The impulse jumps the modal velocities at once (the positions, hence y, one sample later).
    # No noise and no torque: before t = 0.05 s only the tap at t_1 moves the arm.
    du = np.array([list(m.state)[:4] for m in g.truth])
    jumps = np.abs(np.diff(du, axis=0)).max(axis=1)  # jumps[k - 1]: change from k - 1 to k
    assert jumps[49] > 50 * jumps[1:48].max(), (jumps[49], jumps[1:48].max())  # (the contact is weak)
    u = np.array([list(m.state)[4:8] for m in g.truth])
    assert np.allclose(u[50], u[49] + (u[49] - u[48]), atol=1e-6)  # positions not yet jumped at k = 50


@pytest.mark.ros
def test_realtime_runs_at_1khz_and_counts_missing_commands(spawn: Any, graph: Any) -> None:
    from std_srvs.srv import Trigger

    ns = unique_ns()
    K = 1000
    g = graph(ns, answer=None, topics=("strain",))  # a light recorder: it must keep up at 1 kHz
    child = spawn(plant_argv(ns, mode="realtime", duration=K / 1000, autostart=False, realtime_priority=10))
    g.wait_matched()
    res = g.call(Trigger, "plant/start", Trigger.Request())
    assert res.success, res.message
    rc = wait_exit(child, 30.0)
    out = child.output()
    assert rc == 0, out
    g.drain(K + 1)
    # One message per sample, in order, stamps k dt. (On a loaded 2-core machine DDS may drop a
    # sample on its way to a starved reader; allow 1 % but never a duplicate or a foreign stamp.)
    got = [t for t, _, _ in g.strain]
    assert got == sorted(set(got)) and set(got) <= {k * DT_NS for k in range(K + 1)}
    assert got[0] == 0 and got[-1] == K * DT_NS and len(got) >= 0.99 * (K + 1), len(got)
    # Absolute deadlines: the K periods take K ms of wall time (plus the lateness of the last one),
    # as the plant measures it and, more loosely (receive-side delays), as the subscriber sees it.
    m = re.search(r"samples 0\.\.\d+ in ([0-9.]+) s wall", out)
    assert m and 1.0 * K / 1000 <= float(m[1]) < 1.3 * K / 1000, out
    span = g.strain[-1][1] - g.strain[0][1]
    assert 0.8 * K / 1000 < span < 1.5 * K / 1000, f"{K} samples arrived over {span:.3f} s of wall time"
    # steps 1..K-1 began without a command (step 0 never has one)
    assert final_counters(out) == (0, 0, K - 1)
    assert "wake-up lateness" in out
    print(out.strip().splitlines()[-1])


@pytest.mark.ros
def test_realtime_holds_the_newest_command(spawn: Any, graph: Any) -> None:
    from std_srvs.srv import Trigger

    ns = unique_ns()
    K = 500
    # the answer encodes k and is never zero; ground truth and /clock are not recorded (load)
    g = graph(ns, answer=lambda k: [[0.001 * (k + 1), -0.001 * (k + 1)]], topics=("strain", "potentiometer"))
    child = spawn(plant_argv(ns, mode="realtime", duration=K / 1000, autostart=False, realtime_priority=10))
    g.wait_matched()
    assert g.call(Trigger, "plant/start", Trigger.Request()).success
    rc = wait_exit(child, 30.0)
    out = child.output()
    assert rc == 0, out
    g.drain(K + 1)
    effort = {int(ts) // DT_NS: np.asarray(j.effort) for ts, j in zip(stamps(g.joint), g.joint, strict=True)}
    lost = sum(1 for k in range(2, K + 1) if k not in effort)
    assert len(effort) == len(g.joint) and lost <= 0.02 * K, lost  # see the 1 kHz test on losses
    # Every applied torque is one we sent for an earlier sample (zero-order hold on the newest):
    # the command from y(j) can act from t_{j+1} on, so effort(k) (over [t_{k-1}, t_k)) is from j <= k - 2.
    on_time = 0
    for k in range(2, K + 1):
        if k not in effort:
            continue
        eff = effort[k]
        j = round(eff[0] / 0.001) - 1  # -1: the initial zero torque, no command yet
        assert -1 <= j <= k - 2 and np.allclose(eff, g.sent[j] if j >= 0 else 0.0), (k, eff)
        on_time += j == k - 2
    rejected, late, missing = final_counters(out)
    assert rejected == 0
    # The counters agree with what was applied: a step began either with its command or "missing";
    # a late command always left its step without it.
    assert (K - 1) - missing - lost <= on_time <= (K - 1) - missing, (on_time, missing, lost)
    assert late <= missing < K - 1, out
    print(out.strip().splitlines()[-1])


# --- issue #10: range figures, the range stop, the obstacle contact -------------------------


@pytest.mark.ros
def test_huge_impulse_stops_the_run_at_the_range_check(spawn: Any, graph: Any) -> None:
    """2 N s on link 2 bends beam 2 far past 30 %: the sample is published, then exit 4 with the reason."""
    ns = unique_ns()
    g = graph(ns, answer=lambda k: [[0.0, 0.0]])
    child = spawn(
        plant_argv(
            ns,
            duration=0.5,
            collision_link=2,
            collision_position=0.2,
            collision_time=0.05,
            collision_impulse=2.0,
            process_noise=False,
            observation_noise=False,
        )
    )
    rc = wait_exit(child, 60.0)
    out = child.output()
    assert rc == plant_node.EXIT_OUT_OF_RANGE, out
    assert "out of range: beam 2 deflection" in out and "deflection_limit 30 %" in out, out
    assert "Traceback" not in out
    g.drain(len(g.truth) + 1, timeout=2.0)
    last = g.truth[-1]
    k_last = last.header.stamp.sec * 1000 + last.header.stamp.nanosec // 1_000_000
    assert 50 < k_last < 500, k_last  # stopped soon after the hit, long before the end
    assert last.deflection_ratio[1] > 0.30
    before = [m for m in g.truth if m.header.stamp.nanosec < 50_000_000 and m.header.stamp.sec == 0]
    assert before and all(max(m.deflection_ratio) == 0.0 and max(m.bending_stress) == 0.0 for m in before)
    assert all(m.contact_force == 0.0 for m in g.truth)
    # stress follows the deflection: past yield well before 30 % deflection of the thin beam 2
    assert last.bending_stress[1] > 4.0e8


@pytest.mark.ros
def test_obstacle_contact_force_is_published(spawn: Any, graph: Any) -> None:
    """A post 1.5 mm ahead of beam 1: a constant tau1 turns link 1 into it; ground_truth shows the force."""
    theta1 = 0.6
    ahead = theta1 + 0.08  # 0.15 m * sin(0.08) = 12 mm from the beam's axis: 1.5 mm gap at r_eff = 10.5 mm
    ns = unique_ns()
    g = graph(ns, answer=lambda k: [[0.3, 0.0]])
    child = spawn(
        plant_argv(
            ns,
            duration=0.4,
            obstacle_x=0.15 * math.cos(ahead),
            obstacle_y=0.15 * math.sin(ahead),
            obstacle_radius=0.01,
            process_noise=False,
            observation_noise=False,
        )
    )
    rc = wait_exit(child, 60.0)
    assert rc == 0, child.output()
    g.drain(401)
    force = np.array([m.contact_force for m in g.truth])
    flags = np.array([m.collision_applied for m in g.truth])
    assert len(force) == 401
    touched = np.flatnonzero(force > 0.0)
    assert len(touched) and touched[0] > 10, touched[:3]  # not at the start: the gap closes first
    assert force.max() > 0.5  # the torque presses the beam on the post
    assert np.all(flags[touched[1:]])  # every contact sample is flagged (the step ending there acted)
    assert force[0] == 0.0


@pytest.mark.parametrize(
    ("key", "value", "needle"),
    [("obstacle_radius", -0.01, "obstacle_radius"), ("deflection_limit", 1.5, "deflection_limit")],
)
def test_bad_obstacle_and_range_parameters_name_the_key(key: str, value: float, needle: str) -> None:
    with pytest.raises(plant_node.ConfigError, match=needle):
        plant_node.check_config({key: value})


def test_bad_obstacle_law_names_the_key() -> None:
    with pytest.raises(plant_node.ConfigError, match="obstacle_stiffness"):
        plant_node.check_config({"obstacle_radius": 0.01, "obstacle_stiffness": -1.0})
