# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Graph-level tests of issue #6: ``flexarm launch`` as a user runs it, bags read with ``rosbags``.

Each test runs real processes on loopback in its own ROS_DOMAIN_ID; the launcher
stops its nodes by pid, and the fixtures kill anything left (also on failure).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from flexarm_launch.recording import per_sample_topics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
SCEN = ROOT / "ros2_ws" / "config" / "scenarios"
CONTRACT_PER_SAMPLE = per_sample_topics()  # one message per sample k (flexarm_launch.recording)
_domain = iter(range(20, 40))


def _env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    return env


def _kill_group(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                return
            try:
                proc.wait(timeout=8)
                return
            except subprocess.TimeoutExpired:
                continue


def launch(args: list[str], domain: int, timeout: float = 240.0) -> subprocess.CompletedProcess:
    """Run ``flexarm launch ARGS`` to completion in its own session (killed on timeout)."""
    proc = subprocess.Popen(
        [sys.executable, str(FLEXARM), "launch", *args],
        env=_env(domain),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill_group(proc)
        out, err = proc.communicate()
        raise AssertionError(f"flexarm launch timed out\n{out}\n{err}") from None
    finally:
        _kill_group(proc)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def read_bag(path: Path) -> dict[str, list[tuple[int, object]]]:
    """All messages per topic, decoded by the independent rosbags library (AnyReader)."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, object]]] = {}
    with AnyReader([path]) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, reader.deserialize(raw, conn.msgtype)))
    return out


def stamp_s(msg: object) -> float:
    st = msg.header.stamp
    return st.sec + st.nanosec * 1e-9


@pytest.fixture(scope="module")
def collision_run(tmp_path_factory):
    bag = tmp_path_factory.mktemp("collision") / "bag"
    res = launch([str(SCEN / "paper_collision.yaml"), "--record", str(bag)], next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    return bag, res, read_bag(bag)


def test_collision_bag_is_complete_and_readable(collision_run):
    bag, res, msgs = collision_run
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:  # the rosbag2 directory reader with its metadata.yaml
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert reader.message_count == sum(counts.values())
    samples = 3001  # k = 0..3000 for 3 s at 1 ms
    for topic in CONTRACT_PER_SAMPLE:
        assert len(msgs.get(topic, [])) == samples, (topic, len(msgs.get(topic, [])))
        assert counts[topic] == samples
    ks = [round(stamp_s(m) * 1000) for _, m in msgs["/flexarm/state_estimate"]]
    assert ks == list(range(samples))
    assert "bag:" in res.stdout and "collision detected" in res.stdout
    assert re.search(r"tracking RMS \(up to t = 1\.000 s\): [0-9.]+ mm", res.stdout), res.stdout
    m = re.search(
        r"hold error vs ground-truth impact point: max ([0-9.]+) mm, end [0-9.]+ mm \(from t = 1\.501 s\)",
        res.stdout,
    )
    assert m and float(m.group(1)) <= 5.0, res.stdout
    assert re.search(r"hold error vs the controller's hold point: max [0-9.]+ mm", res.stdout), res.stdout
    assert "warning: beam 1 deflection peaked at" in res.stdout  # 0.5 N s is outside the model (scenario)
    pc = json.loads((bag / "summary.json").read_text())["plant_commands"]
    assert pc == {
        "rejected": 0,
        "late": 0,
        "missing": 0,
        "intervals": 3000,
    }  # lockstep: every command in time
    assert "realtime:" not in res.stdout


def _first_event_s(msgs) -> float:
    events = msgs.get("/flexarm/collision", [])
    assert events, "no collision event recorded"
    t_first = stamp_s(events[0][1])
    assert all(stamp_s(m) >= 1.0 for _, m in events)
    return t_first


def true_impact_tip(msgs) -> tuple[float, np.ndarray]:
    """Time (s) and ground-truth tool position of the first sample an impulse or a contact acted."""
    for _, m in msgs["/flexarm/ground_truth"]:
        if m.collision_applied or m.contact_force > 0.0:
            return stamp_s(m), np.array([m.tip.x, m.tip.y])
    raise AssertionError("no impact in the ground truth")


def _hold_error_after(msgs, t_first: float) -> float:
    """Largest distance of the true tool from the TRUE tip at the impact, from t_d + 0.5 s on."""
    status = [m for _, m in msgs["/flexarm/controller_status"]]
    held = [m for m in status if stamp_s(m) >= t_first + 0.5]
    assert held and all(m.mode == "SUSPENDED" for m in held)
    _, impact = true_impact_tip(msgs)
    tips = np.array(
        [[m.tip.x, m.tip.y] for _, m in msgs["/flexarm/ground_truth"] if stamp_s(m) >= t_first + 0.5]
    )
    return float(np.linalg.norm(tips - impact, axis=1).max())


def test_collision_detected_at_impact(collision_run):
    _, _, msgs = collision_run
    t_first = _first_event_s(msgs)
    assert 1.000 <= t_first <= 1.005, t_first
    status = {round(stamp_s(m) * 1000): m.mode for _, m in msgs["/flexarm/controller_status"]}
    assert status[round(t_first * 1000)] == "SUSPENDED"
    assert all(v == "TRACKING" for k, v in status.items() if k < 1000)


def test_the_separate_graph_holds_the_cpu_wakeup_latency(collision_run):
    """--cpu-latency-us auto holds 0 us for separate processes and nothing for the container.

    The launcher says whether the kernel took it; a bad value is refused naming the option.
    """
    from flexarm_launch.launch import cpu_latency_for
    from flexarm_sim.realtime import CPU_LATENCY_DEVICE

    _, res, _ = collision_run
    if os.access(CPU_LATENCY_DEVICE, os.W_OK):
        assert "CPU wake-up latency held at 0 us while the run lasts" in res.stderr, res.stderr
    else:
        assert "CPU wake-up latency: not held (" in res.stderr, res.stderr
    assert cpu_latency_for("auto", container=False) == 0
    assert cpu_latency_for("auto", container=True) is None
    assert cpu_latency_for("none", container=False) is None
    assert cpu_latency_for("20", container=True) == 20
    with pytest.raises(ValueError, match="^--cpu-latency-us: "):
        cpu_latency_for("soon", container=False)


def test_paper_collision_tip_held_within_5_mm(collision_run):
    """0.5 N s, the paper's r(k): the true tip stays within 5 mm of the true tip at the impact (Fig. 7).

    The controller's hold point (X_c, Y_c) is its estimate of that point, taken before the impact
    corrupted the filter: within 1 mm of the truth.
    """
    _, _, msgs = collision_run
    assert _hold_error_after(msgs, _first_event_s(msgs)) <= 5e-3
    _, impact = true_impact_tip(msgs)
    st = [m for _, m in msgs["/flexarm/controller_status"] if m.mode == "SUSPENDED"][0]
    assert np.hypot(st.hold_position.x - impact[0], st.hold_position.y - impact[1]) <= 1e-3


def test_nis_collision_detected_and_tip_held(tmp_path):
    """The same impact point and time, a 0.1 N·s hit: the strain NIS (shipped), suspend, hold within 5 mm."""
    bag = tmp_path / "bag"
    res = launch([str(SCEN / "nis_collision.yaml"), "--record", str(bag)], next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    msgs = read_bag(bag)
    t_first = _first_event_s(msgs)
    assert 1.000 <= t_first <= 1.005, t_first
    assert msgs["/flexarm/collision"][0][1].method == "strain_nis"
    assert _hold_error_after(msgs, t_first) <= 5e-3
    # the refined isolation, isolation_window (30 ms) after the event: link 1, 0.15 m, 0.1 N s, t_c = 1 s
    (iso,) = [m for _, m in msgs["/flexarm/collision_isolation"]]
    assert stamp_s(iso) == pytest.approx(t_first + 0.030, abs=1e-9)
    assert iso.link == 1 and abs(iso.position - 0.15) <= 0.005 and abs(abs(iso.impulse) - 0.1) <= 0.005
    t_est = iso.estimated_time.sec + iso.estimated_time.nanosec * 1e-9
    assert abs(t_est - 1.0) <= 3e-4


def test_tracking_without_collision(tmp_path):
    bag = tmp_path / "bag"
    res = launch([str(SCEN / "paper_tracking.yaml"), "--record", str(bag)], next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    msgs = read_bag(bag)
    assert not msgs.get("/flexarm/collision")
    ref = {round(stamp_s(m) * 1000): (m.point.x, m.point.y) for _, m in msgs["/flexarm/reference"]}
    truth = {round(stamp_s(m) * 1000): (m.tip.x, m.tip.y) for _, m in msgs["/flexarm/ground_truth"]}
    ks = sorted(set(ref) & set(truth))
    assert len(ks) == 3001
    err = np.linalg.norm(np.array([truth[k] for k in ks]) - np.array([ref[k] for k in ks]), axis=1)
    rms = float(np.sqrt(np.mean(err**2)))
    assert rms <= 3e-3, rms


def test_replay_drives_the_estimator_like_the_simulator(collision_run, tmp_path):
    """Hardware swap: sensor data from `flexarm replay` instead of the plant; same detection sample."""
    live_bag, _, live = collision_run
    live_k = round(stamp_s(live["/flexarm/collision"][0][1]) * 1000)
    domain = next(_domain)
    bag2 = tmp_path / "replayed"
    log = tmp_path / "launcher.log"
    # --idle-timeout: the launcher ends by itself once the replayed data reach the scenario's last
    # sample (counted from the first sample it saw: --settle below lets its reader match first);
    # the idle timeout ends it otherwise. It must outlast the longest silence of a working run: the
    # first UKF step may compile numba code (seconds on a loaded machine: a 3 s timeout stopped the
    # nodes mid-compile, issue #12), which the replay's own 30 s lockstep timeout allows for.
    with open(log, "wb") as fh:
        launcher = subprocess.Popen(
            [
                sys.executable,
                str(FLEXARM),
                "launch",
                str(SCEN / "paper_collision.yaml"),
                "--no-sim",
                "--record",
                str(bag2),
                "--idle-timeout",
                "20",
            ],
            env=_env(domain),
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        # the launcher says so once the ukf, smc and recorder are matched (not a fixed sleep)
        end = time.monotonic() + 180
        while "waiting for a driver" not in log.read_text(errors="replace"):
            assert launcher.poll() is None, log.read_text(errors="replace")
            assert time.monotonic() < end, log.read_text(errors="replace")
            time.sleep(0.1)
        rep = subprocess.run(
            [
                sys.executable,
                str(FLEXARM),
                "replay",
                str(live_bag),
                "--topics",
                "strain",
                "potentiometer",
                "--clock",
                # as fast as the graph answers: the next sample goes out once the
                # controller answered the previous one (as the plant does in lockstep)
                "--rate",
                "0",
                "--lockstep",
                "torque_command",
                "--settle",
                "1.0",
            ],
            env=_env(domain),
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert rep.returncode == 0, rep.stdout + rep.stderr
        launcher.wait(timeout=120)
        assert launcher.returncode == 0, log.read_text(errors="replace")
    finally:
        _kill_group(launcher)
    replayed = read_bag(bag2)
    events = replayed.get("/flexarm/collision", [])
    assert events, "the estimator saw no collision in the replayed data"
    assert round(stamp_s(events[0][1]) * 1000) == live_k
    assert len(replayed["/flexarm/state_estimate"]) == 3001


def test_invalid_scenario_exits_nonzero_and_starts_nothing(tmp_path):
    bag = tmp_path / "never"
    t0 = time.monotonic()
    res = launch([str(SCEN / "paper_collision.yaml"), "--set", "collision.link=3", "--record", str(bag)], 99)
    assert res.returncode != 0
    assert "collision.link" in res.stderr
    assert not bag.exists() and not (tmp_path / "never.logs").exists()
    assert time.monotonic() - t0 < 20


def test_compose_runs_the_same_graph(tmp_path):
    bag = tmp_path / "bag"
    res = launch([str(SCEN / "paper_collision.yaml"), "--compose", "--record", str(bag)], next(_domain))
    assert res.returncode == 0, res.stdout + res.stderr
    msgs = read_bag(bag)
    assert len(msgs["/flexarm/state_estimate"]) == 3001
    t_first = stamp_s(msgs["/flexarm/collision"][0][1])
    assert 1.000 <= t_first <= 1.005
