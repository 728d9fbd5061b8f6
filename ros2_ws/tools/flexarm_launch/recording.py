# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The launcher's recording: which ``--record`` directories it may write or replace, and what it lost.

``check_record_dir`` refuses a directory ``--overwrite`` must not delete (anything but a flexarm
bag: ``metadata.yaml`` of a rosbag2 bag and/or ``.mcap`` files the recorder wrote, with nothing
but the files a run puts there; never ``.``, a directory holding it, the home directory or ``/``).
The recorder's status file says which topics it has matched (the plant starts only once all are),
whether it has taken everything in flight (``settle_recording``: the launcher stops the nodes only
then) and how many messages each publisher sent that the bag lacks (``recording_report``).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

BAG_FILES = ("metadata.yaml", "metadata.yaml.tmp", "summary.json")
BAG_SUFFIXES = (".mcap", ".mcap.truncated")


def _mcap_written_by_recorder(path: Path) -> bool:
    """True if ``path`` is an MCAP file whose header names the flexarm bag writer."""
    from flexarm_tools.bagwriter import LIBRARY
    from mcap.records import Header
    from mcap.stream_reader import StreamReader

    try:
        with open(path, "rb") as f:
            for rec in StreamReader(f).records:
                return isinstance(rec, Header) and rec.library == LIBRARY
    except Exception:  # noqa: BLE001 (not an MCAP file, or empty)
        return False
    return False


def _plot_file(path: Path) -> bool:
    """What ``flexarm plot --out DIR/plots`` writes there (``make demo``): figures and summary.json."""
    return path.is_file() and (path.suffix == ".png" or path.name == "summary.json")


def bag_problem(path: Path) -> str | None:
    """Why the existing directory ``path`` is not a flexarm bag (None: it is one)."""
    if not path.is_dir():
        return "is not a directory"
    entries = sorted(path.iterdir())
    if not entries:
        return None  # empty: nothing to lose
    is_bag = False
    for e in entries:
        if e.name == "metadata.yaml":
            try:
                doc = yaml.safe_load(e.read_text(encoding="utf-8"))
            except (OSError, yaml.YAMLError, UnicodeDecodeError):
                return "has a metadata.yaml that is not a rosbag2 bag's"
            if not (isinstance(doc, dict) and "rosbag2_bagfile_information" in doc):
                return "has a metadata.yaml that is not a rosbag2 bag's"
            is_bag = True
        elif e.name.endswith(BAG_SUFFIXES) and e.is_file():
            if not _mcap_written_by_recorder(e):
                if e.name.endswith(".mcap"):
                    return f"holds {e.name}, not written by the flexarm recorder"
            else:
                is_bag = True
        elif e.name == "plots" and e.is_dir() and all(_plot_file(x) for x in e.iterdir()):
            continue
        elif e.name in BAG_FILES and e.is_file():
            continue
        else:
            return f"holds {e.name!r}, which a flexarm bag does not"
    return None if is_bag else "is not a flexarm bag (no metadata.yaml, no recorder .mcap)"


def check_record_dir(record_dir: Path, overwrite: bool) -> str | None:
    """Error text if ``--record record_dir`` (with/without ``--overwrite``) must be refused, else None."""
    try:
        target = record_dir.resolve()
    except OSError as exc:
        return f"--record {record_dir}: {exc}"
    protected = {Path("/").resolve(), Path.home().resolve(), Path.cwd().resolve()}
    if target in protected or any(p.is_relative_to(target) for p in protected if p != Path("/")):
        return f"--record {record_dir}: refusing to record into (or replace) {target}"
    if not record_dir.exists() and not record_dir.is_symlink():
        return None
    if not overwrite:
        if record_dir.is_dir() and not any(record_dir.iterdir()):
            return None
        return f"{record_dir} exists (use --overwrite or another --record DIR)"
    if record_dir.is_symlink():
        return f"--overwrite: {record_dir} is a symbolic link; refusing to replace it"
    why = bag_problem(record_dir)
    if why is not None:
        return f"--overwrite: refusing to delete {record_dir}: it {why}"
    return None


def log_dir_problem(log_dir: Path) -> str | None:
    """Why the launcher's old ``NAME.logs`` directory must not be deleted (None: only node logs)."""
    if not log_dir.exists():
        return None
    if not log_dir.is_dir() or log_dir.is_symlink():
        return f"{log_dir} exists and is not a log directory of flexarm launch"
    bad = [e.name for e in log_dir.iterdir() if not (e.is_file() and e.suffix == ".log")]
    return f"{log_dir} holds {bad[0]!r}, not a node log; refusing to delete it" if bad else None


def recorder_status(path: Path) -> dict[str, Any] | None:
    """The recorder's status file (matched publishers, counts), None while it is not there or torn."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def recorder_unmatched(status: dict[str, Any] | None, topics: list[str]) -> list[str]:
    """Topics whose publisher the recorder's subscription has not matched yet."""
    matched = (status or {}).get("matched", {})
    return [t for t in topics if int(matched.get(t, 0)) < 1]


#: After the run the launcher waits until every poll of the recorder for this long left nothing waiting.
SETTLE_QUIET_S = 0.3
#: ... at most this long; then it stops the nodes anyway (the recorder's own stop takes the rest).
SETTLE_MAX_S = 60.0


def recorder_settled(status: dict[str, Any] | None, since: float, quiet_s: float = SETTLE_QUIET_S) -> bool:
    """True if the recorder's polls have left nothing waiting for ``quiet_s`` s, all after ``since``.

    ``since`` and the status's times are ``time.monotonic()`` (CLOCK_MONOTONIC, one clock for every
    process of the machine): the recorder's own poll times, so a recorder that is not scheduled
    (a loaded machine) is never taken for one that has caught up.
    """
    p = (status or {}).get("progress") or {}
    caught_up, polled = p.get("caught_up_since"), p.get("polled")
    if caught_up is None or polled is None or p.get("behind"):
        return False
    return float(polled) - max(float(caught_up), since) >= quiet_s


def settle_recording(
    status_file: Path | None,
    spin: Callable[[float], Any],
    *,
    quiet_s: float = SETTLE_QUIET_S,
    max_s: float = SETTLE_MAX_S,
    idle_s: float = 0.5,
) -> bool:
    """At the end of a run, before the nodes are stopped: spin until the recorder has taken everything.

    A node that is stopped takes along what its writer holds and no reader has acknowledged: the
    samples of a recorder that fell behind (its keep-all history full, docs/design.md "QoS"). So the
    launcher waits (``spin(0.05)`` meanwhile) until :func:`recorder_settled` says so, ``max_s`` s at
    most or until the recorder's process is gone; without a recording (``status_file`` None) it
    spins ``idle_s``. Returns False if it gave up.
    """
    if status_file is None:
        spin(idle_s)
        return True
    t0 = time.monotonic()
    while time.monotonic() - t0 < max_s:
        status = recorder_status(status_file)
        if recorder_settled(status, t0, quiet_s):
            return True
        pid = int((status or {}).get("pid") or 0)
        if pid and not _alive(pid):
            return False
        spin(0.05)
    return False


def _alive(pid: int) -> bool:
    """True while process ``pid`` exists and has not exited (a zombie not yet reaped counts as gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return True
    return stat.rpartition(")")[2].split()[:1] != ["Z"]


def recording_report(
    record_dir: Path | None, status: dict[str, Any] | None, expected: dict[str, int] | None = None
) -> dict[str, Any] | None:
    """What the recorder received and lost per topic (its final status), with the publishers' counters.

    ``lost`` counts, per topic, the messages each publisher sent up to its last received one that
    are not in the bag (publication sequence numbers). The counters the nodes put in their
    messages check the tail: ``StateEstimate.samples_processed`` and
    ``ControllerStatus.commands_sent`` of the last message recorded. ``expected``: messages each
    topic must hold (a lockstep run that ended by itself: K + 1 per sample topic); ``short`` lists
    the topics with fewer, which sequence numbers cannot show (a tail that never arrived leaves no
    gap).
    """
    if record_dir is None or not status or not status.get("final"):
        return None
    received = status.get("received", {})
    rep: dict[str, Any] = {
        "received": received,
        "lost": {t: n for t, n in (status.get("lost") or {}).items()},
        "total_lost": int(sum((status.get("lost") or {}).values())),
        "short": {
            t: int(n) - int(received.get(t, 0))
            for t, n in (expected or {}).items()
            if int(received.get(t, 0)) < int(n)
        },
        "expected": dict(expected or {}),
    }
    try:
        from flexarm_tools import bag

        counters: dict[str, int] = {}
        for topic, field_name in (
            ("state_estimate", "samples_processed"),
            ("controller_status", "commands_sent"),
        ):
            full = [t for t in rep["received"] if t.endswith("/" + topic)]
            if not full:
                continue
            last = None
            for _m, msg in bag.read_decoded(record_dir, full):
                last = msg
            if last is not None:
                counters[f"{topic}.{field_name}"] = int(getattr(last, field_name))
        rep["publisher_counters"] = counters
    except Exception as exc:  # noqa: BLE001 (the report is informative; the bag is there)
        rep["publisher_counters_error"] = f"{type(exc).__name__}: {exc}"
    return rep


def recording_line(rep: dict[str, Any]) -> str:
    """The launch summary's line on the recording: messages, and what was lost per topic."""
    total = sum(int(n) for n in rep["received"].values())
    short = rep.get("short") or {}
    tail = ""
    if short:
        n = max(rep["expected"].values())
        tail = f"; SHORT of the run's {n} samples: " + ", ".join(
            f"{t} -{k}" for t, k in sorted(short.items())
        )
    if rep["total_lost"] == 0:
        return f"recording: {total} messages, none lost (every publisher's sequence complete){tail}"
    lost = ", ".join(f"{t} {n}" for t, n in sorted(rep["lost"].items()) if n)
    return f"recording: {total} messages, LOST {rep['total_lost']}: {lost}{tail}"


#: Topics with one message per sample k = 0..K in a lockstep run of the simulator (docs/design.md).
PER_SAMPLE_TOPICS = (
    "strain",
    "potentiometer",
    "ground_truth",
    "state_estimate",
    "torque_command",
    "reference",
    "controller_status",
)


def per_sample_topics(namespace: str = "/flexarm") -> list[str]:
    """The absolute names of :data:`PER_SAMPLE_TOPICS` in ``namespace``, and ``/clock``."""
    ns = namespace.rstrip("/")
    return [f"{ns}/{t}" for t in PER_SAMPLE_TOPICS] + ["/clock"]


def lockstep_expected(namespace: str, last_k: int) -> dict[str, int]:
    """{topic: K + 1} for the per-sample topics (and ``/clock``) of a lockstep run that ended by itself."""
    return dict.fromkeys(per_sample_topics(namespace), int(last_k) + 1)


def container_record_options(recorder_options: list[str]) -> list[str]:
    """The loop container's ``--record-*`` options from the recorder's (``parameters.recorder``).

    ``chunk_size``, ``flush_interval`` and ``log_time`` mean the same in-process; ``poll_interval``
    and ``depth`` are about DDS subscriptions, which the in-process recorder has none of.
    """
    keep = {"--chunk-size", "--flush-interval", "--log-time"}
    pairs = zip(recorder_options[::2], recorder_options[1::2], strict=True)
    return [x for k, v in pairs if k in keep for x in ("--record-" + k[2:], v)]


#: Exit code of the plant node when its range check stopped the run (one definition, in the plant's config).
