# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Launcher faults of issue #12: SIGTERM, SIGKILL, a second Ctrl-C, typo parameters, --overwrite.

Every test runs real processes on loopback in its own ROS_DOMAIN_ID (90-95); every process it
starts, and every node the launcher started, is stopped by pid at teardown, also on failure.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from flexarm_tools.shm import held_segments, remove_orphan_segments

ROOT = Path(__file__).resolve().parents[2]
FLEXARM = ROOT / "ros2_ws" / "bin" / "flexarm"
SCEN = ROOT / "ros2_ws" / "config" / "scenarios"
TOOLS_TEST = ROOT / "ros2_ws" / "tools" / "test"
#: DDS domains of these tests (the flexarm_tools tests use 80-89, tests/conftest.py 50-59).
DOMAINS = tuple(range(90, 96))
_next = itertools.count()


def domain() -> int:
    """A domain of 90-95 for one test (per pytest-xdist worker and call)."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0").lstrip("gw")
    base = int(worker) if worker.isdigit() else 0
    return DOMAINS[(base * 2 + next(_next)) % len(DOMAINS)]


def env_for(dom: int) -> dict[str, str]:
    """Environment of a child: its domain, DDS on loopback, unbuffered output."""
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(dom), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    return env


def alive(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def children_of(pid: int) -> list[int]:
    """Direct children of ``pid`` (from /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat", encoding="ascii", errors="replace") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(d))
    return out


def cmdline(pid: int) -> str:
    """Command line of ``pid`` ('' once gone)."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


class Procs:
    """Processes a test started (and the pids it learnt of); all stopped by pid at teardown."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.popens: list[subprocess.Popen] = []
        self.extra: set[int] = set()
        self.segments: set[str] = set()

    def start(
        self, argv: list[object], env: dict[str, str] | None = None, log: str | None = None
    ) -> subprocess.Popen:
        """Start ``argv`` in its own session, output to a log file under the test's tmp dir."""
        path = self.tmp / (log or f"proc{len(self.popens)}.log")
        with open(path, "wb") as fh:
            p = subprocess.Popen(
                [str(a) for a in argv],
                env=env,
                stdout=fh,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
            )
        p.log_path = path  # type: ignore[attr-defined]
        self.popens.append(p)
        return p

    def adopt(self, pids: list[int]) -> None:
        """Also stop these pids at teardown (grandchildren, e.g. the launcher's nodes)."""
        for pid in pids:
            self.extra.add(pid)
            self.segments |= held_segments(pid)

    def stop_all(self) -> None:
        for p in self.popens:
            if p.poll() is None:
                self.segments |= held_segments(p.pid)
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                if p.poll() is not None:
                    break
                try:
                    os.kill(p.pid, sig)
                    p.wait(timeout=5)
                except (ProcessLookupError, subprocess.TimeoutExpired):
                    pass
        for pid in self.extra:
            for sig in (signal.SIGTERM, signal.SIGKILL):
                if not alive(pid):
                    break
                try:
                    os.kill(pid, sig)
                except ProcessLookupError:
                    break
                end = time.monotonic() + 3
                while alive(pid) and time.monotonic() < end:
                    time.sleep(0.05)
        remove_orphan_segments(self.segments)


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Procs]:
    """A :class:`Procs` whose processes are all stopped by pid on teardown (also on failure)."""
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.stop_all()


def output(p: subprocess.Popen) -> str:
    """What a child started by :class:`Procs` wrote so far."""
    return Path(p.log_path).read_text(errors="replace")  # type: ignore[attr-defined]


def launcher_argv(*args: object) -> list[object]:
    """``python ros2_ws/bin/flexarm launch ARGS``."""
    return [sys.executable, FLEXARM, "launch", *args]


def wait_for(cond, timeout: float, what: str, proc: subprocess.Popen | None = None) -> None:
    """Poll ``cond()`` every 50 ms until true; fail naming ``what`` (and the log of ``proc``)."""
    end = time.monotonic() + timeout
    while not cond():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"{what}: process exited with {proc.returncode}:\n{output(proc)}")
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {timeout} s" + (f"\n{output(proc)}" if proc else ""))
        time.sleep(0.05)


# ---------------------------------------------------------------- the launcher's children and signals

NODE_NAMES = ("flexarm_tools.recorder", "/ukf", "/smc", "/plant")


def survivors(pids: list[int], log_dir: Path) -> str:
    """What each process still alive is doing: its threads' state and kernel wait, its log's tail.

    A failure message to debug from (a child that outlived the launcher once in CI, not since).
    """
    out = []
    for pid in pids:
        if not alive(pid):
            continue
        lines = [f"pid {pid}: {cmdline(pid)}"]
        try:
            tids = sorted(os.listdir(f"/proc/{pid}/task"))
        except OSError:
            tids = []
        for tid in tids:
            info = []
            for name in ("comm", "wchan", "stat"):
                try:
                    with open(f"/proc/{pid}/task/{tid}/{name}", encoding="ascii", errors="replace") as f:
                        text = f.read().strip()
                except OSError:
                    continue
                info.append(text.rsplit(")", 1)[1].split()[0] if name == "stat" else text)
            lines.append(f"  thread {tid}: " + " ".join(info))
        comm = cmdline(pid)
        for log in sorted(log_dir.glob("*.log")) if log_dir.is_dir() else []:
            if log.stem in comm:
                lines.append(f"  {log.name} (tail): " + log.read_text(errors="replace")[-1500:])
        out.append("\n".join(lines))
    return "\n".join(out)


def start_recording(procs: Procs, tmp_path: Path, *extra: object) -> tuple[subprocess.Popen, Path, list[int]]:
    """Launch a lockstep run with --record; wait until its 4 children run and the bag has data."""
    bag_dir = tmp_path / "bag"
    launcher = procs.start(
        launcher_argv(SCEN / "paper_collision.yaml", "--set", "duration=30.0", "--record", bag_dir, *extra),
        env=env_for(domain()),
        log="launcher.log",
    )
    kids: list[int] = []

    def four_children() -> bool:
        kids[:] = children_of(launcher.pid)
        procs.adopt(kids)
        return len(kids) >= 4

    wait_for(four_children, 60, "the launcher's 4 children", launcher)
    mcap = bag_dir / "bag_0.mcap"
    wait_for(lambda: mcap.exists() and mcap.stat().st_size > 150_000, 90, "recorded data", launcher)
    procs.adopt(kids)
    names = " ".join(cmdline(p) for p in kids)
    assert all(n in names for n in NODE_NAMES), names
    return launcher, bag_dir, kids


def gone_within(pids: list[int], timeout: float) -> list[int]:
    """Pids still alive after ``timeout`` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and any(alive(p) for p in pids):
        time.sleep(0.05)
    return [p for p in pids if alive(p)]


def _bag_readable(bag_dir: Path) -> int:
    from flexarm_tools import bag
    from rosbags.highlevel import AnyReader

    d = bag.info(bag_dir)
    assert d["complete"] and d["has_metadata_yaml"] and d["metadata_consistent"], d
    with AnyReader([bag_dir]) as r:
        n = sum(1 for _ in r.messages())
    assert n == d["message_count"] > 0
    counts = {t["name"]: t["count"] for t in d["topics"]}
    assert counts["/flexarm/strain"] > 20
    return n


pytestmark = [pytest.mark.ros]


def test_sigterm_stops_every_child_and_closes_the_bag(procs: Procs, tmp_path: Path) -> None:
    launcher, bag_dir, kids = start_recording(procs, tmp_path)
    t0 = time.monotonic()
    os.kill(launcher.pid, signal.SIGTERM)
    assert gone_within(kids, 5.0) == [], [cmdline(p) for p in kids]
    assert launcher.wait(timeout=10) == 143, output(launcher)
    assert time.monotonic() - t0 < 10
    assert "SIGTERM, stopping nodes" in output(launcher)
    _bag_readable(bag_dir)


def test_second_sigint_while_stopping_still_closes_the_bag(procs: Procs, tmp_path: Path) -> None:
    launcher, bag_dir, kids = start_recording(procs, tmp_path)
    os.kill(launcher.pid, signal.SIGINT)
    time.sleep(0.05)
    os.kill(launcher.pid, signal.SIGINT)
    assert gone_within(kids, 5.0) == [], [cmdline(p) for p in kids]
    assert launcher.wait(timeout=10) == 130, output(launcher)
    _bag_readable(bag_dir)


def test_sigkill_of_the_launcher_kills_every_child_and_bag_recovers(procs: Procs, tmp_path: Path) -> None:
    launcher, bag_dir, kids = start_recording(procs, tmp_path)
    os.kill(launcher.pid, signal.SIGKILL)
    launcher.wait(timeout=5)
    assert gone_within(kids, 5.0) == [], survivors(kids, bag_dir.parent / "bag.logs")
    res = subprocess.run(
        [sys.executable, FLEXARM, "info", "--recover", bag_dir], capture_output=True, text=True, timeout=60
    )
    assert res.returncode == 0, res.stdout + res.stderr
    assert "State:             complete" in res.stdout
    _bag_readable(bag_dir)


def test_parent_death_signal_is_set_before_exec() -> None:
    """A child of a process that dies at once (before or after its prctl) gets SIGINT: no orphan."""
    from flexarm_launch.processes import PARENT_DEATH_SIGNAL, die_with_parent

    code = (
        "import os, subprocess, sys, time\n"
        "from flexarm_launch.processes import die_with_parent\n"
        "p = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)'],"
        " preexec_fn=die_with_parent(os.getpid()))\n"
        "print(p.pid, flush=True)\n"
        "os._exit(0)\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=30)
    pid = int(res.stdout.split()[0])
    try:
        assert gone_within([pid], 5.0) == []
    finally:
        if alive(pid):
            os.kill(pid, signal.SIGKILL)
    assert PARENT_DEATH_SIGNAL == signal.SIGINT and callable(die_with_parent(os.getpid()))


# ---------------------------------------------------------------- parameters checked before start

TYPOS = [
    (["--set", "parameters.smc.torque_limt=5"], "parameters.smc.torque_limt"),
    (["--set", "parameters.ukf.kapa=5"], "parameters.ukf.kapa"),
    (["--set", "parameters.plant.typo=1"], "parameters.plant.typo"),
    (["--set", "parameters.plant.dt=fast"], "parameters.plant.dt"),
    (["--set", "parameters.smc.torque_limit=high"], "parameters.smc.torque_limit"),
    (["--set", "parameters.recorder.chunk_sise=1"], "parameters.recorder.chunk_sise"),
    (["--compose", "--set", "parameters.ukf.kapa=5"], "parameters.ukf.kapa"),
]


def test_typo_parameters_exit_2_naming_the_key_nothing_started(tmp_path: Path) -> None:
    """Each case: exit 2, the key named, no process (no log dir, no bag, no child), no traceback."""
    dom = domain()
    for extra, key in TYPOS:
        bag_dir = tmp_path / "never"
        proc = subprocess.Popen(
            [sys.executable, FLEXARM, "launch", "paper_collision", *extra, "--record", bag_dir],
            env=env_for(dom),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )
        seen_children: set[int] = set()
        while proc.poll() is None:
            seen_children |= set(children_of(proc.pid))
            time.sleep(0.02)
        out, err = proc.communicate()
        assert proc.returncode == 2, (extra, out, err)
        assert key in err and "Traceback" not in err, (extra, err)
        assert not bag_dir.exists() and not (tmp_path / "never.logs").exists()
        assert not (tmp_path / "never.params.yaml").exists()
        assert seen_children == set(), [cmdline(p) for p in seen_children]


# ---------------------------------------------------------------- --overwrite


def _fake_bag(path: Path) -> Path:
    from flexarm_tools.bagwriter import BagWriter

    with BagWriter(path) as w:
        w.add_topic("/flexarm/collision", "flexarm_msgs/msg/CollisionEvent")
    (path / "summary.json").write_text("{}")
    return path


def test_overwrite_accepts_only_a_flexarm_bag(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from flexarm_launch.launch import check_record_dir

    home = tmp_path / "home"
    work = home / "work"
    work.mkdir(parents=True)
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(work)
    bag_dir = _fake_bag(tmp_path / "bag")
    assert check_record_dir(bag_dir, overwrite=True) is None
    assert "exists (use --overwrite" in check_record_dir(bag_dir, overwrite=False)
    (tmp_path / "empty").mkdir()
    assert check_record_dir(tmp_path / "empty", overwrite=True) is None
    assert check_record_dir(tmp_path / "new", overwrite=True) is None
    # refusals
    assert "refusing" in check_record_dir(Path("."), overwrite=True)
    assert "refusing" in check_record_dir(home, overwrite=True)
    assert "refusing" in check_record_dir(tmp_path, overwrite=True)  # holds home and cwd
    assert "refusing" in check_record_dir(Path("/"), overwrite=True)
    other = tmp_path / "notes"
    other.mkdir()
    (other / "thesis.tex").write_text("x")
    assert "holds 'thesis.tex'" in check_record_dir(other, overwrite=True)
    plotted = _fake_bag(tmp_path / "plotted")  # a bag `flexarm plot` (make demo) wrote its figures into
    (plotted / "plots").mkdir()
    for name in ("fig5_tracking.png", "summary.json"):
        (plotted / "plots" / name).write_text("x")
    assert check_record_dir(plotted, overwrite=True) is None
    (plotted / "plots" / "notes.txt").write_text("x")
    assert "holds 'plots'" in check_record_dir(plotted, overwrite=True)
    mixed = _fake_bag(tmp_path / "mixed")
    (mixed / "data.csv").write_text("1,2")
    assert "holds 'data.csv'" in check_record_dir(mixed, overwrite=True)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "x.mcap").write_bytes(b"not an mcap")
    assert "not written by the flexarm recorder" in check_record_dir(foreign, overwrite=True)
    fake_meta = tmp_path / "meta"
    fake_meta.mkdir()
    (fake_meta / "metadata.yaml").write_text("a: 1\n")
    assert "not a rosbag2" in check_record_dir(fake_meta, overwrite=True)
    (tmp_path / "file").write_text("x")
    assert "is not a directory" in check_record_dir(tmp_path / "file", overwrite=True)


def test_overwrite_refusal_from_the_command_line(tmp_path: Path) -> None:
    other = tmp_path / "notes"
    other.mkdir()
    (other / "thesis.tex").write_text("keep me")
    for target, cwd in ((other, tmp_path), (Path("."), other)):
        res = subprocess.run(
            [sys.executable, FLEXARM, "launch", "paper_collision", "--record", target, "--overwrite"],
            env=env_for(domain()),
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert res.returncode == 2, res.stderr
        assert "refusing" in res.stderr and "Traceback" not in res.stderr
        assert (other / "thesis.tex").read_text() == "keep me"
