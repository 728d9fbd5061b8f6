# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The loop container (issue #13): the same run as the separate graph, its timing topic, its stop.

``flexarm launch --container`` runs read -> ukf -> smc -> write in one thread of one process
(``flexarm_launch/container.py``). Checked here as a user runs it, from the bags:

* in lockstep it records, topic by topic, the same messages as the separate-process graph (to
  1e-9; only the wall-clock timing fields of ``state_estimate`` differ), for a hit no shipped
  scenario has (link 2, another time and duration, another seed), so the same detection sample;
* ``loop_status`` carries the loop's counters and timing, and the launcher prints its ``loop:`` line;
* SIGINT / SIGTERM to the launcher stop the container and its telemetry process (which records)
  cleanly (130 / 143, every descendant gone, the bag complete); SIGTERM to the container itself
  ends the run early and the bag is still closed;
* a telemetry process killed mid-run stops the loop with one error line (exit 1, no traceback)
  and the bag it left recovers complete up to there.
* ``--telemetry process`` and ``--telemetry inline`` record the same bag (a driver loaded by name).

Own ROS domains 111-114; every process is stopped by pid (process group) at teardown.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
SCEN = ROOT / "ros2_ws" / "config" / "scenarios" / "nis_collision.yaml"
#: A hit no shipped scenario has: link 2, mid-link, 0.62 s, 0.02 N s, 1.2 s, seed 11.
HIT = [
    "duration=1.2",
    "collision.link=2",
    "collision.position=0.21",
    "collision.time=0.62",
    "collision.impulse=0.02",
    "seed=11",
]
#: Fields measured on the wall clock (or counting a receive-order race of the separate graph).
TIMING_FIELDS = {"step_time_us", "step_time_max_us", "deadline_misses", "samples_rejected"}


def _env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED="1")
    return env


def _stop_group(proc: subprocess.Popen) -> None:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
            proc.wait(timeout=8)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            continue


@pytest.fixture
def started() -> Any:
    """Start launcher processes in their own sessions; every one (and its group) stopped at teardown."""
    procs: list[subprocess.Popen] = []

    def start(args: list[str], domain: int, log: Path) -> subprocess.Popen:
        fh = open(log, "w")  # noqa: SIM115 - the child writes it; closed with the process
        p = subprocess.Popen(
            [sys.executable, str(FLEXARM), "launch", *args],
            env=_env(domain),
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
        p.log = log  # type: ignore[attr-defined]
        procs.append(p)
        return p

    try:
        yield start
    finally:
        for p in procs:
            _stop_group(p)


def _run(started: Any, args: list[str], domain: int, log: Path, timeout: float = 240.0) -> str:
    p = started(args, domain, log)
    try:
        p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        _stop_group(p)
    text = log.read_text(errors="replace")
    assert p.returncode == 0, text
    return text


def _read(bag: Path) -> dict[str, list[Any]]:
    from flexarm_tools.bag import read_decoded

    out: dict[str, list[Any]] = defaultdict(list)
    for raw, msg in read_decoded(bag):
        out[raw.topic].append(msg)
    return out


def _fields(msg: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in msg.__dataclass_fields__:
        v = getattr(msg, name)
        if hasattr(v, "__dataclass_fields__"):
            out.update(_fields(v, f"{prefix}{name}."))
        else:
            out[prefix + name] = v
    return out


def _equal(a: Any, b: Any) -> bool:
    if (
        isinstance(a, str | bytes | bool)
        or a is None
        or (isinstance(a, list) and a and isinstance(a[0], str))
    ):
        return a == b
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return x.shape == y.shape and bool(np.allclose(x, y, rtol=0.0, atol=1e-9, equal_nan=True))


def test_container_records_the_same_run_as_the_separate_graph(started: Any, tmp_path: Path) -> None:
    sets = [x for s in HIT for x in ("--set", s)]
    sep, con = tmp_path / "separate", tmp_path / "container"
    _run(started, [str(SCEN), *sets, "--record", str(sep)], 111, tmp_path / "separate.log")
    out = _run(started, [str(SCEN), *sets, "--container", "--record", str(con)], 112, tmp_path / "c.log")
    a, b = _read(sep), _read(con)
    assert "/flexarm/loop_status" not in a and len(b.pop("/flexarm/loop_status")) > 0
    assert sorted(a) == sorted(b)
    assert len(a["/flexarm/strain"]) == len(b["/flexarm/torque_command"]) == 1201
    for topic in a:
        assert len(a[topic]) == len(b[topic]), topic
        for i, (x, y) in enumerate(zip(a[topic], b[topic], strict=True)):
            fx, fy = _fields(x), _fields(y)
            bad = [k for k in fx if k not in TIMING_FIELDS and not _equal(fx[k], fy[k])]
            assert not bad, f"{topic}[{i}]: {bad}: {[(fx[k], fy[k]) for k in bad[:3]]}"
    # the detection: the same sample, on link 2, near the hit (errors against the plant's truth)
    (ev,) = b["/flexarm/collision"]
    t_det = ev.header.stamp.sec + ev.header.stamp.nanosec * 1e-9
    assert 0.62 < t_det <= 0.63 and ev.link == 2
    assert "loop: lockstep, 1201 cycles" in out


def test_loop_status_and_the_summary_line(started: Any, tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    out = _run(
        started,
        [
            str(SCEN),
            "--set",
            "duration=0.8",
            "--set",
            "collision.time=0.4",
            "--container",
            "--record",
            str(bag),
        ],
        113,
        tmp_path / "c.log",
    )
    st = _read(bag)["/flexarm/loop_status"]
    samples = [s.samples for s in st]
    assert samples[0] == 1 and samples == sorted(samples) and samples[-1] == 801
    last = st[-1]
    assert last.mode == "lockstep" and last.hardware == "sim" and math.isclose(last.period, 1e-3)
    assert 0 < last.latency_p50_us <= last.latency_p99_us <= last.latency_max_us
    assert last.deadline_overruns == 0  # lockstep has no deadlines
    assert (last.header.stamp.sec, last.header.stamp.nanosec) == (0, 800_000_000)
    line = next(ln for ln in out.splitlines() if ln.startswith("loop: "))
    assert "801 cycles" in line and "read->write latency p50" in line and "real-time factor" in line
    # the launcher follows loop_status: the whole run, from the first sample's stamp (which the
    # message gives, whichever message its depth-1 reader kept first) to the last one's
    assert "simulated 0.800 s in" in out, out
    assert "CPU wake-up latency" not in out  # auto: the container's loop does not sleep, none held


def _wait(cond: Any, timeout: float, what: str, proc: subprocess.Popen) -> None:
    end = time.monotonic() + timeout
    while not cond():
        assert proc.poll() is None, f"{what}: launcher exited {proc.returncode}:\n{proc.log.read_text()}"
        assert time.monotonic() < end, f"{what}: not within {timeout} s\n{proc.log.read_text()}"
        time.sleep(0.05)


def _children(pid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] not in ("Z", "X"):
                out.append(int(d))
    return out


def _descendants(pid: int) -> list[int]:
    """Children, grandchildren, ... of ``pid`` (the container's telemetry process is a grandchild)."""
    out, todo = [], [pid]
    while todo:
        kids = _children(todo.pop())
        out += kids
        todo += kids
    return out


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
    except OSError:
        return False


def _recording(p: subprocess.Popen, bag: Path) -> list[int]:
    """Wait until the launcher's container and its telemetry process (which writes the bag) record."""
    kids: list[int] = []

    def running() -> bool:
        kids[:] = _descendants(p.pid)
        mcap = bag / "bag_0.mcap"
        return len(kids) >= 2 and mcap.exists() and mcap.stat().st_size > 200_000

    _wait(running, 90, "the container recording", p)
    return kids


def _bag_complete(bag: Path) -> dict[str, int]:
    from flexarm_tools import bag as bagmod

    d = bagmod.info(bag)
    assert d["complete"] and d["has_metadata_yaml"] and d["metadata_consistent"], d
    return {t["name"]: t["count"] for t in d["topics"]}


@pytest.mark.parametrize(
    ("target", "sig", "code"),
    [
        ("launcher", signal.SIGINT, 130),
        ("launcher", signal.SIGTERM, 143),
        ("container", signal.SIGTERM, 0),
    ],
)
def test_container_stops_cleanly_and_the_bag_is_closed(
    started: Any, tmp_path: Path, target: str, sig: int, code: int
) -> None:
    bag = tmp_path / "bag"
    p = started(
        [str(SCEN), "--set", "duration=30.0", "--container", "--record", str(bag)], 114, tmp_path / "l.log"
    )
    kids = _recording(p, bag)
    container = next(k for k in kids if "flexarm_launch.container" in Path(f"/proc/{k}/cmdline").read_text())
    os.kill(p.pid if target == "launcher" else container, sig)
    # (the launcher's own 5 s bound is tests/faults/test_launcher_signals.py's; here the telemetry
    # process also publishes and records the container's backlog to the end before it closes the
    # bag: a loaded machine needs longer)
    end = time.monotonic() + 20.0
    while any(_alive(k) for k in kids) and time.monotonic() < end:
        time.sleep(0.05)
    assert not [k for k in kids if _alive(k)], "children left after 20 s"
    assert p.wait(timeout=15) == code, p.log.read_text()
    counts = _bag_complete(bag)
    assert 20 < counts["/flexarm/strain"] < 30001  # stopped mid-run, what was published is there
    assert counts["/flexarm/torque_command"] >= counts["/flexarm/strain"] - 1


def test_a_dead_telemetry_process_stops_the_loop_with_a_clear_error(started: Any, tmp_path: Path) -> None:
    """SIGKILL of the telemetry process: the container stops (exit 1, no traceback), the bag recovers."""
    bag = tmp_path / "bag"
    p = started(
        [str(SCEN), "--set", "duration=30.0", "--container", "--record", str(bag)], 113, tmp_path / "l.log"
    )
    kids = _recording(p, bag)
    from flexarm_tools.shm import held_segments, remove_orphan_segments

    tel = next(k for k in kids if "flexarm_launch.telemetry" in Path(f"/proc/{k}/cmdline").read_text())
    segments = held_segments(tel)  # a killed participant leaves its shared memory behind
    os.kill(tel, signal.SIGKILL)
    try:
        assert p.wait(timeout=30) != 0
    finally:
        remove_orphan_segments(segments)
    # the launcher's output and the container's log (next to the bag)
    text = (tmp_path / "l.log").read_text() + "".join(f.read_text() for f in tmp_path.glob("bag.logs/*.log"))
    assert "the telemetry process went away (exit -9): the loop stops" in text, text[-3000:]
    assert "Traceback" not in text, text[-3000:]
    assert not [k for k in kids if _alive(k)]
    res = subprocess.run(
        [sys.executable, str(FLEXARM), "info", "--recover", str(bag)],
        env=_env(113),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0 and "State:             complete" in res.stdout, res.stdout + res.stderr
    assert _bag_complete(bag)["/flexarm/strain"] > 20


def test_both_telemetry_kinds_record_the_same_bag(tmp_path: Path) -> None:
    """``--telemetry process`` (default) and ``inline`` with ``--record``: the same messages, all of them.

    A driver of its own clock (the fake driver, origin 5000 s, 2 ms samples): what the bags hold
    is the driver's samples and the chain's answers, sample for sample, whoever published them.
    """
    conf = tmp_path / "fake.yaml"
    conf.write_text("dt_ns: 2000000\nt0_ns: 5000000000000\n")
    bags = {}
    for kind in ("process", "inline"):
        bags[kind] = tmp_path / kind
        res = subprocess.run(
            [
                sys.executable,
                "-m",
                "flexarm_launch.container",
                "--telemetry",
                kind,
                "--record",
                str(bags[kind]),
            ]
            + ["--hardware", "flexarm_sim.hardware.fake:FakeDriver", "--hardware-params", str(conf)]
            + ["--mode", "lockstep", "--duration", "0.2"]
            + ["--ros-args", "-r", "__ns:=/fake_rec", "-p", "dt:=0.002"],
            env=_env(114),
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert res.returncode == 0, res.stdout + res.stderr
        assert ("published by a telemetry process" if kind == "process" else "by the loop's thread") in (
            res.stdout + res.stderr
        )
    a, b = _read(bags["process"]), _read(bags["inline"])
    for topic in ("/fake_rec/strain", "/fake_rec/potentiometer", "/fake_rec/torque_command"):
        assert len(a[topic]) == len(b[topic]) == 101, topic  # k = 0..100
        for x, y in zip(a[topic], b[topic], strict=True):
            fx, fy = _fields(x), _fields(y)
            assert fx.keys() == fy.keys() and all(_equal(fx[k], fy[k]) for k in fx), topic
    assert a["/fake_rec/strain"][0].header.stamp.sec == 5000
    assert len(a["/fake_rec/loop_status"]) == len(b["/fake_rec/loop_status"]) >= 2
    for bag in bags.values():
        assert _bag_complete(bag)["/fake_rec/state_estimate"] == 101


def test_a_driver_loaded_by_name_runs_in_the_container(tmp_path: Path) -> None:
    """Any HardwareInterface by ``module:Class``: here the tests' fake driver, clock origin 5000 s."""
    conf = tmp_path / "fake.yaml"
    conf.write_text("dt_ns: 2000000\nt0_ns: 5000000000000\n")
    base = [sys.executable, "-m", "flexarm_launch.container"]
    res = subprocess.run(
        [*base, "--hardware", "flexarm_sim.hardware.fake:FakeDriver", "--hardware-params", str(conf)]
        + ["--mode", "lockstep", "--duration", "0.2", "--ros-args", "-r", "__ns:=/fake", "-p", "dt:=0.002"],
        env=_env(114),
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert "hardware flexarm_sim.hardware.fake:FakeDriver" in out
    assert "loop: lockstep, 101 cycles" in out  # 0.2 s of 2 ms samples, k = 0..100
    for spec, needle in (
        ("flexarm_sim.hardware.fake:NoSuchDriver", "flexarm_sim.hardware.fake has no 'NoSuchDriver'"),
        ("flexarm_sim.hardware.interface:Sample", "not a HardwareInterface subclass"),
    ):
        bad = subprocess.run(
            [*base, "--hardware", spec], env=_env(114), capture_output=True, text=True, timeout=60
        )
        assert bad.returncode == 2 and needle in bad.stderr, bad.stderr


def _affinity(tid: int) -> set[int]:
    try:
        return set(os.sched_getaffinity(tid))
    except OSError:  # the thread ended meanwhile
        return set()


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="a CPU alone needs two CPUs or more")
def test_a_realtime_container_has_its_loop_cpu_alone(started: Any, tmp_path: Path) -> None:
    """Realtime: the loop thread alone on the last CPU, every other thread of the run off it.

    The container's other threads, its telemetry process and the launcher; the run ends normally.
    """
    cpu = max(os.sched_getaffinity(0))
    bag = tmp_path / "bag"
    log = tmp_path / "rt.log"
    args = [str(SCEN), "--set", "duration=3.0", "--container", "--mode", "realtime", "--record", str(bag)]
    p = started(args, 115, log)
    kids = _recording(p, bag)  # the loop runs (it pins itself before its first cycle)
    container = next(k for k in kids if "flexarm_launch.container" in Path(f"/proc/{k}/cmdline").read_text())
    seen: dict[str, set[int]] = {}
    for pid in [p.pid, *kids]:
        for tid in (int(t) for t in os.listdir(f"/proc/{pid}/task")):
            if pid == container and tid == container:
                seen["loop"] = _affinity(tid)  # the container's main thread runs the loop
            else:
                seen.setdefault("others", set()).update(_affinity(tid))
    p.wait(timeout=120)
    text = log.read_text(errors="replace")
    assert p.returncode == 0, text
    assert seen["loop"] == {cpu}, seen
    assert cpu not in seen["others"] and seen["others"], seen  # launcher, telemetry, DDS threads
    line = next(ln for ln in text.splitlines() if ln.startswith("loop: "))
    assert "loop: realtime, 3001 cycles" in line and "% on time" in line
    assert line.endswith(f"loop CPU {cpu} alone; waits busily; telemetry waiting at most 0 KiB"), line
    own = (tmp_path / "bag.logs" / "container.log").read_text(errors="replace")
    assert f"loop thread alone on CPU {cpu}" in own, own
    assert _bag_complete(bag)["/flexarm/loop_status"] >= 30


def test_a_bad_loop_cpu_is_refused_before_anything_starts(tmp_path: Path) -> None:
    bad = os.cpu_count() + 3
    for argv in (
        [str(FLEXARM), "launch", str(SCEN), "--container", "--mode", "realtime", "--loop-cpu", str(bad)],
        ["-m", "flexarm_launch.container", "--loop-cpu", "fast"],
    ):
        res = subprocess.run(
            [sys.executable, *argv], env=_env(115), capture_output=True, text=True, timeout=60
        )
        assert res.returncode == 2, res.stdout + res.stderr
        assert "--loop-cpu" in res.stderr, res.stderr
