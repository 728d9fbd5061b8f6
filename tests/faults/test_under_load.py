# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Recordings with both cores busy (issue #12): complete in lockstep, every loss counted in realtime.

A CPU hog per core runs beside every test of this module (started once, killed by pid at the
end, also on failure). The QoS they check is ``flexarm_sim.ros_common.data_qos``:

* lockstep, separate processes and ``--compose``: the paper_collision recording holds every sample
  of every per-sample topic from k = 0 (3001 of 3001), the summary and the bag's metadata say none
  was lost, the counters of the ukf and smc agree, and the collision is detected at k = 1001;
* lockstep, ``--compose``, 7001 samples with the recorder paused (``--pause-file``: it takes
  nothing, as if stuck on a slow disk) until the end: still complete (keep-last 1000 writers would
  lose what exceeds the recorder's 5000 and their own 1000: ~1000 samples of every topic here);
* a keep-all (lockstep) writer against a paused recorder waits instead of losing (the flow
  control of ``DataPublisher``); a keep-last (realtime) one never waits, and the recorder counts
  exactly what it lost;
* realtime (the recorded sensor data replayed at 1 kHz into the ukf and smc, as a driver publishes
  them; the recorder keep-last 1000 and paused for the whole replay): the losses the summary and
  ``flexarm.messages_lost`` report per topic are exactly what is missing in the bag (against the
  driver's sample count and the ukf's own counter).

The recorder is paused rather than stopped (SIGSTOP): a stopped process does not answer Fast DDS's
shared-memory port health check, and a writer may then never deliver to it again, without any
sequence gap to count (seen once here: the replay's topics stopped at k = 338 for good).

Domains 102-107; every process is stopped by pid at teardown, also on failure.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from faultlib import cpu_hog_per_core
from flexarm_launch.recording import per_sample_topics
from test_launcher_signals import (
    SCEN,
    TOOLS_TEST,
    Procs,
    env_for,
    launcher_argv,
    output,
    wait_for,
)

pytestmark = [pytest.mark.ros]

SCENARIO = SCEN / "paper_collision.yaml"
DT_NS = 1_000_000
#: Topics with one message per sample k in the paper_collision graph.
PER_SAMPLE = per_sample_topics()  # one message per sample k (flexarm_launch.recording)
#: Topics the plant publishes once per sample k = 0..K (its sample count is known).
PLANT_TOPICS = ["/flexarm/strain", "/flexarm/potentiometer", "/flexarm/ground_truth", "/clock"]
#: The sample paper_collision's detector fires at (impact at t = 1.000 s; the scenario file).
DETECTION_K = 1001
DOMAINS = {
    "flow_lockstep": 102,
    "flow_realtime": 103,
    "graph": 104,
    "compose": 105,
    "paused": 106,
    "realtime": 107,
}


@pytest.fixture(scope="module", autouse=True)
def cpu_hogs() -> Iterator[list[subprocess.Popen]]:
    """One busy-looping process per core beside every test of the module; killed by pid at the end."""
    with cpu_hog_per_core() as hogs:
        yield hogs


@pytest.fixture(name="procs")
def _procs(tmp_path: Path) -> Iterator[Procs]:
    """Processes of one test, all stopped by pid at teardown (also on failure)."""
    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.stop_all()


# -------------------------------------------------------------------------------- helpers
def _stamps(bag_dir: Path, topic: str) -> list[int]:
    from flexarm_tools import bag

    return [m.log_time for m in bag.read_messages(bag_dir, [topic])]


def _lost_in_metadata(bag_dir: Path) -> dict[str, int]:
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return json.loads(meta["custom_data"]["flexarm.messages_lost"])


def _recording(bag_dir: Path) -> dict[str, Any]:
    return json.loads((bag_dir / "summary.json").read_text())["recording"]


def _launch(procs: Procs, bag_dir: Path, dom: int, *extra: object) -> subprocess.Popen:
    return procs.start(
        launcher_argv(SCENARIO, "--record", bag_dir, "--match-timeout", 120, *extra),
        env=env_for(dom),
        log="launcher.log",
    )


def _assert_complete_lockstep(bag_dir: Path, text: str, samples: int) -> None:
    """Every per-sample topic holds k = 0..samples-1 exactly; nothing lost anywhere; counters agree."""
    assert "none lost" in text, text
    for topic in PER_SAMPLE:
        stamps = _stamps(bag_dir, topic)
        assert stamps == [k * DT_NS for k in range(samples)], (topic, len(stamps), stamps[:3])
    lost = _lost_in_metadata(bag_dir)
    assert set(PER_SAMPLE) <= set(lost) and not any(lost.values()), lost
    rep = _recording(bag_dir)
    assert rep["total_lost"] == 0, rep
    assert rep["publisher_counters"] == {
        "state_estimate.samples_processed": samples,
        "controller_status.commands_sent": samples,
    }


def _detection_k(bag_dir: Path) -> int:
    stamps = _stamps(bag_dir, "/flexarm/collision")
    assert stamps, "no collision event recorded"
    return round(stamps[0] / DT_NS)


_SIM = re.compile(r"([0-9.]+) / [0-9.]+ s sim")


def _sim_time(launcher: subprocess.Popen) -> float:
    """The simulated time of the launcher's last progress line (0 before the first)."""
    found = _SIM.findall(output(launcher))
    return float(found[-1]) if found else 0.0


# -------------------------------------------------------------------- writer flow control
def _paused_recorder_run(procs: Procs, tmp_path: Path, mode: str, samples: int) -> dict[str, Any]:
    """Synthetic ``mode`` writers publish ``samples`` as fast as they can while the recorder is paused.

    The pause ends once the writers either published everything or warned that they wait for the
    recorder (the flow control's warning after 1 s of waiting), 90 s at most.
    """
    from flexarm_tools import bag

    env = env_for(DOMAINS[f"flow_{mode}"])
    out, ready, log, started, done, pause = (
        tmp_path / n for n in ("bag", "ready.json", "pub.json", "go", "published", "pause")
    )
    pause.touch()
    rec = procs.start(
        [
            sys.executable, "-m", "flexarm_tools.recorder", "--out", out, "--ready-file", ready,
            "--pause-file", pause,
        ],
        env,
        log="recorder.log",
    )  # fmt: skip
    wait_for(ready.exists, 60, "recorder ready", rec)
    pub = procs.start(
        [
            sys.executable, TOOLS_TEST / "synthetic_publisher.py", "--samples", samples, "--period", 0,
            "--mode", mode, "--log", log, "--started", started, "--published", done,
            "--ack-timeout", 30, "--wait-timeout", 60,
        ],
        env,
        log="publisher.log",
    )  # fmt: skip
    try:
        wait_for(
            lambda: done.exists() or "the writer waits for it" in output(pub), 90, "writers done or held", pub
        )
        published_while_paused = done.exists()
        waited_while_paused = "the writer waits for it" in output(pub)
    finally:
        pause.unlink()
    assert pub.wait(timeout=120) == 0, output(pub)
    rec.send_signal(signal.SIGINT)
    assert rec.wait(timeout=60) == 0, output(rec)
    counts = {t["name"]: t["count"] for t in bag.info(out)["topics"]}
    published = {
        (key if key.startswith("/") else f"/flexarm/{key}"): n
        for key, n in json.loads(log.read_text())["counts"].items()
    }
    return {
        "published": published,
        "counts_in_bag": {t: counts.get(t, 0) for t in published},
        "lost": _lost_in_metadata(out),
        "log": json.loads(log.read_text()),
        "published_while_paused": published_while_paused,
        "waited_while_paused": waited_while_paused,
    }


#: More than a paused keep-all reader (5000) and a writer (5000 keep all, 1000 keep last) hold.
FLOW_SAMPLES = 12000


def test_keep_all_writer_waits_for_a_paused_recorder_and_loses_nothing(procs: Procs, tmp_path: Path) -> None:
    r = _paused_recorder_run(procs, tmp_path, "lockstep", FLOW_SAMPLES)
    assert r["waited_while_paused"] and not r["published_while_paused"], r["log"]["flow_wait_s"]
    assert r["log"]["flow_wait_s"] > 0.5, r["log"]["flow_wait_s"]
    assert r["counts_in_bag"] == r["published"], (r["counts_in_bag"], r["published"])
    assert not any(r["lost"].values()), r["lost"]


def test_keep_last_writer_never_waits_and_every_loss_is_counted(procs: Procs, tmp_path: Path) -> None:
    r = _paused_recorder_run(procs, tmp_path, "realtime", FLOW_SAMPLES)
    assert r["published_while_paused"] and not r["waited_while_paused"]
    assert r["log"]["flow_wait_s"] == 0.0
    missing = {t: n - r["counts_in_bag"][t] for t, n in r["published"].items()}
    assert missing["/flexarm/strain"] > 0, (
        f"the paused recorder lost nothing: the test means nothing ({missing})"
    )
    assert {t: r["lost"][t] for t in missing} == missing, (r["lost"], missing)


# ---------------------------------------------------------------------------- the graph
@pytest.fixture(scope="module")
def lockstep_run(
    cpu_hogs: list[subprocess.Popen], tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Path]:
    """paper_collision in lockstep, separate processes, recorded beside the hogs (once per module)."""
    tmp = tmp_path_factory.mktemp("lockstep")
    procs = Procs(tmp)
    try:
        bag_dir = tmp / "bag"
        launcher = _launch(procs, bag_dir, DOMAINS["graph"])
        rc = launcher.wait(timeout=300)
        text = output(launcher)
        assert rc == 0, text
        (tmp / "launcher.txt").write_text(text)
        yield bag_dir
    finally:
        procs.stop_all()


def test_lockstep_recording_holds_every_sample_from_k0(lockstep_run: Path) -> None:
    text = (lockstep_run.parent / "launcher.txt").read_text()
    _assert_complete_lockstep(lockstep_run, text, 3001)
    assert _detection_k(lockstep_run) == DETECTION_K


def test_composed_lockstep_recording_holds_every_sample_from_k0(procs: Procs, tmp_path: Path) -> None:
    bag_dir = tmp_path / "bag"
    launcher = _launch(procs, bag_dir, DOMAINS["compose"], "--compose")
    rc = launcher.wait(timeout=300)
    text = output(launcher)
    assert rc == 0, text
    _assert_complete_lockstep(bag_dir, text, 3001)
    assert _detection_k(bag_dir) == DETECTION_K


def test_lockstep_recording_survives_a_recorder_paused_to_the_end(procs: Procs, tmp_path: Path) -> None:
    """7001 samples, the recorder taking nothing until the last: the writers hold what its history cannot.

    Its keep-all history holds 5000 per topic; the plant's keep-all writers (5000) and the ukf's and
    smc's keep-last 10000 ones hold the rest, the plant's exit waits for their acknowledgment and
    the launcher for the recorder to catch up before it stops the nodes.
    """
    bag_dir, pause = tmp_path / "bag", tmp_path / "pause"
    duration = 7.0
    pause.touch()
    env = env_for(DOMAINS["paused"])
    env["FLEXARM_RECORDER_PAUSE_FILE"] = str(pause)
    launcher = procs.start(
        launcher_argv(
            SCENARIO,
            "--compose",
            "--set",
            f"duration={duration}",
            "--record",
            bag_dir,
            "--match-timeout",
            120,
        ),
        env=env,
        log="launcher.log",
    )
    plant_log = tmp_path / "bag.logs" / "composed.log"

    def at_the_end() -> bool:
        # the launcher's progress (a best-effort /clock reader) can miss the last samples while the
        # writers wait for the recorder (CI once: progress stuck at 6.8 s, the plant done at 7.0 s,
        # the pause never lifted); the plant's own "done" line says it too
        last = f"done: samples 0..{round(duration / 0.001)}"
        done = plant_log.exists() and last in plant_log.read_text(errors="replace")
        return done or _sim_time(launcher) >= duration - 0.1

    try:
        wait_for(at_the_end, 300, "the run to reach its end", launcher)
    finally:
        pause.unlink()
    rc = launcher.wait(timeout=300)
    text = output(launcher)
    assert rc == 0, text
    _assert_complete_lockstep(bag_dir, text, round(duration / 0.001) + 1)


def test_realtime_losses_counted_are_the_missing_messages(
    procs: Procs, tmp_path: Path, lockstep_run: Path
) -> None:
    """Realtime: every message the bag lacks is counted, per topic, in the summary and the metadata.

    The driver is ``flexarm replay`` of the lockstep run's sensor data on its recorded timing (1 kHz,
    keep-last writers like a realtime driver's: nothing waits), into ``flexarm launch --no-sim``.
    The recorder (``parameters.recorder.depth=1000``: keep last 1000) is paused for the whole
    replay, so that it must lose: it keeps the last 1000 of every topic. (The simulated plant in
    realtime is no use here: on two busy cores three processes do not close the 1 kHz loop in time,
    the plant holds stale torques and its range check ends the run within 0.2 s.)
    """
    from flexarm_tools import bag

    bag_dir, pause = tmp_path / "bag", tmp_path / "pause"
    dom = DOMAINS["realtime"]
    pause.touch()
    env = env_for(dom)
    env["FLEXARM_RECORDER_PAUSE_FILE"] = str(pause)
    launcher = procs.start(
        launcher_argv(
            SCENARIO, "--no-sim", "--mode", "realtime", "--set", "parameters.recorder.depth=1000",
            "--record", bag_dir, "--match-timeout", 120, "--idle-timeout", 5,
        ),
        env=env,
        log="launcher.log",
    )  # fmt: skip
    try:
        wait_for(lambda: "waiting for a driver" in output(launcher), 240, "the graph to be matched", launcher)
        replay = procs.start(
            [
                sys.executable, "-m", "flexarm_tools.replay", lockstep_run, "--topics", "strain",
                "potentiometer", "--wait-for-subscribers", 2, "--wait-timeout", 60,
            ],
            env=env_for(dom),
            log="replay.log",
        )  # fmt: skip
        assert replay.wait(timeout=120) == 0, output(replay)
    finally:
        pause.unlink()
    rc = launcher.wait(timeout=120)
    text = output(launcher)
    assert rc == 0, text
    samples = 3001
    lost_meta = _lost_in_metadata(bag_dir)
    rep = _recording(bag_dir)
    assert rep["lost"] == lost_meta and rep["total_lost"] == sum(lost_meta.values())
    msgs: dict[str, list[Any]] = {}
    for msg in bag.read_messages(bag_dir, order="file"):
        msgs.setdefault(msg.topic, []).append(msg)
    driver = ["/flexarm/strain", "/flexarm/potentiometer"]
    graph = [
        "/flexarm/state_estimate",
        "/flexarm/torque_command",
        "/flexarm/reference",
        "/flexarm/controller_status",
    ]
    # per topic: what the publisher's sequence numbers say is missing (they start at 1)
    for topic in driver + graph:
        got = msgs.get(topic, [])
        last_seq = max((x.sequence for x in got), default=0)
        assert lost_meta[topic] == last_seq - len(got), (topic, lost_meta[topic], last_seq, len(got))
    # independent of the sequence numbers: the driver published every sample k = 0..K once ...
    for topic in driver:
        got = {round(x.log_time / DT_NS) for x in msgs.get(topic, [])}
        assert got <= set(range(samples)), topic
        assert lost_meta[topic] == samples - len(got), (topic, lost_meta[topic], samples - len(got))
    # ... and the ukf counts the estimates it published
    est = [d for _m, d in bag.read_decoded(bag_dir, ["/flexarm/state_estimate"])]
    assert est
    assert lost_meta["/flexarm/state_estimate"] == int(est[-1].samples_processed) - len(est)
    assert all(lost_meta[t] > 0 for t in driver + graph), lost_meta
    assert "LOST" in text, text
