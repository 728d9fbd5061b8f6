# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Recorder node: every contract topic, serialized, into a rosbag2 MCAP bag directory.

Usage::

    python -m flexarm_tools.recorder --out DIR [--namespace /flexarm] [--topics T ...]
        [--chunk-size BYTES] [--flush-interval S] [--log-time stamp|receive] [--depth N]
        [--duration S] [--ready-file PATH] [--status-file PATH] [--poll-interval S]
        [--pause-file PATH] [--ros-args ...]

Subscriptions are raw (``raw=True``): messages are never deserialized. They are created
at start, before any publisher exists, for every topic of the contract of
``docs/design.md`` (``/clock`` included) or for ``--topics`` (contract keys, names
relative to the namespace, absolute names, or ``NAME:pkg/msg/Type``; a name with no known
type is subscribed once it appears in the ROS graph).

Times: MCAP ``log_time`` is the message's own sample time when its type starts with a
``std_msgs/Header`` (header stamp) or a ``builtin_interfaces/Time`` (``/clock``), read from
the CDR bytes, so that a lockstep run gives the same bag every time; ``publish_time`` is
the receive time (system clock, ns). ``--log-time receive`` uses the receive time for both
(what ``ros2 bag record`` does). Messages of types without a stamp use the receive time.

Readiness: after the subscriptions exist the node logs ``recording N topics: ...`` and
writes ``--ready-file`` (JSON: pid, bag, topics). ``--status-file`` (JSON, replaced
atomically) says, from the recorder's own subscriptions, how many publishers each topic has
*matched* (``matched``), and is rewritten whenever that changes: ``flexarm launch`` starts the
plant only once every topic of the graph has its publisher matched there (a recording complete
from k = 0). Its ``progress`` (rewritten every 0.1 s: messages ``received``, monotonic times of the
``last_message`` and of the last poll, ``behind`` when that poll left messages waiting,
``caught_up_since`` the time since which no poll did) tells the launcher when the recorder has
taken everything in flight, before it stops the nodes
(:func:`flexarm_launch.recording.settle_recording`). At the end it also holds the counts
(``received``) and losses (``lost``).

Ending: SIGINT or SIGTERM (or ``--duration`` seconds) finishes the bag: the recorder
keeps taking the messages still in flight until none came for 0.2 s, or, after 2 s, until a
poll empties every subscription (a backlog is taken to the end, not cut at 2 s; 30 s at most; a
second signal stops at once), then writes the last chunk, the ``rosbag2`` metadata
record, summary, footer and ``metadata.yaml``, and exits 0. After SIGKILL the bag
holds every flushed chunk; ``flexarm_tools.bag.recover(DIR)`` rewrites it complete.

QoS: reliable, transient local, keep all (``--depth 0``, the default; ``--depth N``: keep
last N) for every topic: the subscription never drops a sample it has not taken, and transient
local also delivers the samples a publisher sent just before the match. A keep-all reader stores
5000 samples per topic (Fast DDS's default resource limit) and acknowledges only what it stored,
so a recorder that falls behind holds the writers' histories (``flexarm_sim.ros_common.data_qos``):
in lockstep the plant's keep-all writers then wait for it (the loop slows down, nothing is lost),
and the ukf's and smc's keep-last 10000 writers hold what that leaves behind; in realtime the
keep-last 1000 writers never wait, and what they drop is counted here. A topic on which a
publisher offers only best effort or only volatile durability is subscribed again with
that (the graph is checked every 0.25 s; what it sent before is lost). Messages
missing between the first and the last received of a publisher (gaps in the publication
sequence numbers) are counted, logged and written to the bag's ``custom_data``
(``flexarm.sequence_gaps``). ``flexarm.messages_lost`` (JSON ``{topic: n}``, always written)
also counts what a publisher sent before the first message received (a writer's sequence
numbers start at 1): every message lost between a publisher's start and its last received one.

Testing aid: while ``--pause-file`` (default: the environment's ``FLEXARM_RECORDER_PAUSE_FILE``,
so that a launched recorder can be paused too) exists the recorder takes nothing (a recorder stuck
on a slow disk): its subscriptions go on receiving into their histories, and once those are full
the writers' flow control or losses show (``tests/faults/test_under_load.py``). A stop request
ends the pause.

Flush policy (what a SIGKILL of the recorder can lose): the chunk in progress is closed and
handed to the OS (``write``, no fsync; a killed process loses nothing the OS holds) after
``--chunk-size`` bytes or ``--flush-interval`` (default 0.01 s, i.e. after every poll that
took messages), so a kill loses at most the messages of one poll interval (10 ms) plus those
not yet taken from DDS: about 2 x 10 ms of traffic (0.7 % of a realtime run's messages at 1 kHz).

Executor: the subscriptions are polled: a timer (every ``--poll-interval`` s, default
10 ms) takes every waiting message (``take_message``), and the subscriptions sit in a
callback group the executor never runs, so a message costs no executor wake-up (about
15 us per message instead of about 100 us with one callback per message).
rclpy's ``SingleThreadedExecutor`` spins the node: rclpy 9.1.2's ``EventsExecutor`` fails
on raw subscriptions (``SystemError`` with message info, a busy hang without).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import import_module
from pathlib import Path
from typing import Any

from . import msgdefs
from .bagwriter import BagWriter
from .contract import CLOCK_TOPIC, CONTRACT_TYPES, DEFAULT_NAMESPACE, contract_topics, join_topic

#: Messages one poll takes from one subscription at most (fairness between topics).
DRAIN_MAX = 2000
#: After SIGINT/SIGTERM the recorder goes on taking messages until none came for
#: STOP_QUIET_S; after STOP_GRACE_S it stops at the first poll that emptied every subscription
#: (what comes later is new traffic), after STOP_MAX_S in any case (a second signal stops at once).
STOP_QUIET_S = 0.2
STOP_GRACE_S = 2.0
STOP_MAX_S = 30.0
#: How often the status file's ``progress`` is rewritten (s).
PROGRESS_PERIOD_S = 0.1
#: How often the graph is checked for new topic types and best-effort publishers (s).
GRAPH_CHECK_S = 0.25


@dataclass
class RecorderConfig:
    """Settings of a recording (see the module docstring for their meaning)."""

    out: Path
    namespace: str = DEFAULT_NAMESPACE
    topics: dict[str, str | None] = field(default_factory=dict)
    chunk_size: int = 32 * 1024
    flush_interval: float = 0.01
    log_time: str = "stamp"
    depth: int = 0
    duration: float | None = None
    ready_file: Path | None = None
    status_file: Path | None = None
    poll_interval: float = 0.01
    pause_file: Path | None = None
    handle_signals: bool = True
    metadata: dict[str, str] = field(default_factory=dict)  # extra custom_data (what produced the run)


def split_ros_args(argv: Sequence[str]) -> tuple[list[str], list[str]]:
    """Split ``argv`` into (own arguments, ROS arguments from ``--ros-args`` on)."""
    argv = list(argv)
    if "--ros-args" in argv:
        i = argv.index("--ros-args")
        return argv[:i], argv[i:]
    return argv, []


def resolve_topics(namespace: str, entries: Sequence[str] | None) -> dict[str, str | None]:
    """Return ``{absolute topic: type or None}`` for ``--topics`` entries (None: all of the contract).

    An entry is a contract key (``strain``), a name relative to ``namespace`` or absolute,
    optionally followed by ``:pkg/msg/Type``. Contract topics get their contract type.
    """
    names = _contract_names()
    known = contract_topics(namespace, names)
    if not entries:
        return dict(known)
    out: dict[str, str | None] = {}
    for entry in entries:
        name, _, typ = entry.partition(":")
        if name in CONTRACT_TYPES:
            name = names.get(name, name)
        topic = join_topic(namespace, name) if name != "clock" else CLOCK_TOPIC
        out[topic] = msgdefs.normalize_type(typ) if typ else known.get(topic)
    return out


def _contract_names() -> dict[str, str]:
    """Topic names of the contract from ``flexarm_sim.ros_common.TOPICS`` (keys if unavailable)."""
    try:
        from flexarm_sim.ros_common import TOPICS

        return dict(TOPICS)
    except ImportError:
        return {k: k for k in CONTRACT_TYPES}


def parse_args(argv: Sequence[str] | None = None) -> tuple[RecorderConfig, list[str]]:
    """Parse the command line; returns the config and the ROS arguments."""
    own, ros = split_ros_args(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(
        prog="flexarm record", description="Record the flexarm topics to an MCAP bag."
    )
    p.add_argument("--out", "-o", required=True, type=Path, help="bag directory to create (must not exist)")
    p.add_argument("--namespace", default=DEFAULT_NAMESPACE, help="graph namespace (default /flexarm)")
    p.add_argument("--topics", nargs="+", default=None, help="topics to record (default: the whole contract)")
    p.add_argument("--chunk-size", type=int, default=32 * 1024, help="bytes per MCAP chunk (default 32768)")
    p.add_argument(
        "--flush-interval", type=float, default=0.01, help="flush a partial chunk after S seconds (0.01)"
    )
    p.add_argument("--log-time", choices=("stamp", "receive"), default="stamp", help="what log_time is")
    p.add_argument("--depth", type=int, default=0, help="subscription queue depth (default 0: keep all)")
    p.add_argument("--duration", type=float, default=None, help="stop after S seconds (wall clock)")
    p.add_argument("--ready-file", type=Path, default=None, help="write this JSON file once subscribed")
    p.add_argument(
        "--status-file", type=Path, default=None, help="JSON file: matched publishers per topic, final counts"
    )
    p.add_argument("--poll-interval", type=float, default=0.01, help="s between takes (default 0.01)")
    p.add_argument(
        "--metadata",
        type=Path,
        default=None,
        help="JSON object of strings added to the bag's custom_data (flexarm_tools.run_metadata)",
    )
    env_pause = os.environ.get("FLEXARM_RECORDER_PAUSE_FILE")
    p.add_argument(
        "--pause-file",
        type=Path,
        default=Path(env_pause) if env_pause else None,
        help="testing aid: take nothing while this file exists",
    )
    a = p.parse_args(own)
    from flexarm_tools.run_metadata import read_metadata_json

    try:
        metadata = read_metadata_json(a.metadata)
    except ValueError as exc:
        p.error(str(exc))
    cfg = RecorderConfig(
        out=a.out,
        namespace=a.namespace,
        topics=resolve_topics(a.namespace, a.topics),
        chunk_size=a.chunk_size,
        flush_interval=a.flush_interval,
        log_time=a.log_time,
        depth=a.depth,
        duration=a.duration,
        ready_file=a.ready_file,
        status_file=a.status_file,
        poll_interval=a.poll_interval,
        pause_file=a.pause_file,
        metadata=metadata,
    )
    return cfg, ros


def message_class(msgtype: str) -> Any:
    """Import the rclpy message class of ``pkg/msg/Type``."""
    pkg, name = msgdefs.split_type(msgtype)
    return getattr(import_module(f"{pkg}.msg"), name)


def make_recorder_node(cfg: RecorderConfig, context: Any = None) -> Any:
    """Create the recorder node (rclpy must be initialised); spin it with a SingleThreadedExecutor.

    The node's only executor entity is a timer (every ``poll_interval`` s) that takes the
    messages waiting in all subscriptions; the subscriptions sit in a callback group the
    executor never runs, so a message costs no executor wake-up. With
    ``cfg.handle_signals`` it takes over SIGINT/SIGTERM (graceful stop, see the module
    docstring); otherwise call ``node.request_stop()`` and, once rclpy is shut down,
    ``node.close()``. The node shuts its context down itself when the stop is complete.
    """
    from flexarm_sim.ros_common import polled_callback_group
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    class RecorderNode(Node):
        """Raw subscriptions feeding a :class:`~flexarm_tools.bagwriter.BagWriter`."""

        def __init__(self) -> None:
            super().__init__("flexarm_recorder", context=context)
            self.cfg = cfg
            self.exit_code = 0
            self.writer = BagWriter(
                cfg.out,
                chunk_size=cfg.chunk_size,
                flush_interval=cfg.flush_interval,
                custom_data={
                    **cfg.metadata,
                    "flexarm.namespace": cfg.namespace,
                    "flexarm.log_time_mode": cfg.log_time,
                },
            )
            self._polled = polled_callback_group()
            self._subs: dict[str, Any] = {}
            self._stamped: dict[str, bool] = {}
            self._types: dict[str, str] = {}
            self._best_effort: dict[str, bool] = {}
            self._volatile: dict[str, bool] = {}
            self._pending: dict[str, None] = {}
            # per (topic, publisher gid): [first, last, count] of publication sequence numbers
            self._seq: dict[tuple[str, bytes], list[int]] = {}
            self.received = 0
            self._stop_requested: float | None = None
            self._last_message = time.monotonic()
            self._last_graph_check = 0.0
            self._matched: dict[str, int] = {}
            self._all_matched = False
            self._behind = False  # the last poll left messages waiting (a subscription gave DRAIN_MAX)
            self._last_poll = time.monotonic()
            self._caught_up_since: float | None = self._last_poll  # since then no poll was behind
            self._progress_written = 0.0
            for topic, typ in cfg.topics.items():
                if typ is None:
                    self._pending[topic] = None
                else:
                    self._subscribe(topic, typ)
            self.create_timer(cfg.poll_interval, self._poll)
            if cfg.duration is not None:
                self._stop_timer = self.create_timer(cfg.duration, self._duration_over)
            if cfg.handle_signals:
                signal.signal(signal.SIGINT, self._on_signal)
                signal.signal(signal.SIGTERM, self._on_signal)
            names = ", ".join(sorted(self._subs))
            self.get_logger().info(f"recording {len(self._subs)} topics to {cfg.out}: {names}")
            if self._pending:
                self.get_logger().info(f"waiting for the type of: {', '.join(sorted(self._pending))}")
            if cfg.ready_file is not None:
                tmp = cfg.ready_file.with_name(cfg.ready_file.name + ".tmp")
                tmp.write_text(
                    json.dumps({"pid": os.getpid(), "bag": str(cfg.out), "topics": sorted(self._subs)}),
                    encoding="utf-8",
                )
                os.replace(tmp, cfg.ready_file)

        def _subscribe(self, topic: str, typ: str, best_effort: bool = False, volatile: bool = False) -> None:
            """Subscribe ``topic`` raw, keep last ``depth``.

            Reliable and transient local (the contract's DATA_QOS) unless ``best_effort`` /
            ``volatile`` (a publisher offers only that).
            """
            cls = message_class(typ)
            self._stamped[topic] = cfg.log_time == "stamp" and msgdefs.stamp_kind(typ) is not None
            msgdefs.full_definition(typ)  # a missing definition fails now, not at the first message
            self._types[topic] = typ
            self._best_effort[topic] = best_effort
            self._volatile[topic] = volatile
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST if cfg.depth > 0 else HistoryPolicy.KEEP_ALL,
                depth=cfg.depth if cfg.depth > 0 else 1000,
                reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.VOLATILE if volatile else DurabilityPolicy.TRANSIENT_LOCAL,
            )
            self._subs[topic] = self.create_subscription(
                cls, topic, _never_called, qos, callback_group=self._polled, raw=True
            )

        def _poll(self) -> None:
            """Timer: take every waiting message; stop when asked; flush; check the graph."""
            behind = False
            paused = cfg.pause_file is not None and self._stop_requested is None and cfg.pause_file.exists()
            for topic, sub in list(self._subs.items()) if not paused else ():
                behind = self._drain(topic, sub) or behind
            behind = behind or paused
            now = time.monotonic()
            self._behind, self._last_poll = behind, now
            if behind:
                self._caught_up_since = None
            elif self._caught_up_since is None:
                self._caught_up_since = now
            if self._stop_requested is not None:
                waited = now - self._stop_requested
                if (
                    now - self._last_message >= STOP_QUIET_S
                    or (waited >= STOP_GRACE_S and not behind)
                    or waited >= STOP_MAX_S
                ):
                    self._shutdown()
                    return
            if cfg.status_file is not None and now - self._progress_written >= PROGRESS_PERIOD_S:
                self._progress_written = now
                self.write_status()
            self.writer.maybe_flush(slack=cfg.poll_interval / 2)  # at the latest one poll after a message
            if now - self._last_graph_check >= GRAPH_CHECK_S:
                self._last_graph_check = now
                self._check_graph()
                self._check_matched()
            elif not self._all_matched and cfg.status_file is not None:
                self._check_matched()

        def _check_matched(self) -> None:
            """Publishers matched by each subscription; rewrite the status file when that changed."""
            matched = {}
            for topic, sub in self._subs.items():
                try:
                    matched[topic] = int(sub.get_publisher_count())
                except Exception:  # noqa: BLE001 (context shut down)
                    return
            self._all_matched = all(matched.values())
            if matched != self._matched:
                self._matched = matched
                self.write_status()

        def write_status(self, final: bool = False) -> None:
            """Write ``--status-file`` (atomically): matched publishers; at the end counts and losses."""
            if cfg.status_file is None:
                return
            doc: dict[str, Any] = {
                "pid": os.getpid(),
                "bag": str(cfg.out),
                "matched": self._matched,
                "progress": {
                    "received": self.received,
                    "last_message": self._last_message if self.received else None,
                    "polled": self._last_poll,
                    "behind": self._behind,
                    "caught_up_since": self._caught_up_since,
                },
            }
            if final:
                doc.update(
                    final=True,
                    received={t: i.message_count for t, i in sorted(self.writer.topics.items())},
                    lost=self.messages_lost(),
                    sequence_gaps=self.sequence_gaps(),
                    chunks=self.writer.chunks_flushed,
                )
            tmp = cfg.status_file.with_name(cfg.status_file.name + ".tmp")
            try:
                tmp.write_text(json.dumps(doc, sort_keys=True), encoding="utf-8")
                os.replace(tmp, cfg.status_file)
            except OSError as exc:
                print(f"[flexarm_recorder] cannot write {cfg.status_file}: {exc}", file=sys.stderr)

        def _drain(self, topic: str, sub: Any) -> bool:
            """Take up to DRAIN_MAX waiting messages of ``topic``; True if it took that many."""
            for _ in range(DRAIN_MAX):
                try:
                    with sub.handle:
                        taken = sub.handle.take_message(sub.msg_type, True)
                except Exception:  # noqa: BLE001 (context shut down while taking)
                    return False
                if taken is None:
                    return False
                self._record(topic, taken[0], taken[1])
            return True

        def _check_graph(self) -> None:
            """Subscribe topics whose type appeared; weaken the QoS where a publisher needs it."""
            if self._pending:
                graph = dict(self.get_topic_names_and_types())
                for topic in list(self._pending):
                    types = graph.get(topic)
                    if types:
                        del self._pending[topic]
                        self._subscribe(topic, msgdefs.normalize_type(types[0]))
                        self.get_logger().info(f"recording {topic} ({types[0]})")
            for topic in list(self._subs):
                infos = self.get_publishers_info_by_topic(topic)
                be = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos)
                vol = any(i.qos_profile.durability == DurabilityPolicy.VOLATILE for i in infos)
                if (be and not self._best_effort[topic]) or (vol and not self._volatile[topic]):
                    be, vol = be or self._best_effort[topic], vol or self._volatile[topic]
                    what = ", ".join(x for x, on in (("best effort", be), ("volatile", vol)) if on)
                    self.get_logger().warning(f"{topic}: a publisher offers only {what}; subscribing so")
                    self._drain(topic, self._subs[topic])
                    self.destroy_subscription(self._subs.pop(topic))
                    self._subscribe(topic, self._types[topic], best_effort=be, volatile=vol)

        def _record(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
            recv = int(info.get("received_timestamp") or 0) or time.time_ns()
            log_time = msgdefs.cdr_stamp_ns(data) if self._stamped[topic] else None
            if log_time is None:
                log_time = recv
            if topic not in self.writer.topics:
                self._add_topic(topic)
            seq = info.get("publication_sequence_number") or 0
            self.writer.write(topic, data, log_time, recv, seq)
            self.received += 1
            self._last_message = time.monotonic()
            gid = info.get("publisher_gid")
            if seq and gid:
                key = (topic, bytes(gid.get("data", b"")))
                st = self._seq.get(key)
                if st is None:
                    self._seq[key] = [seq, seq, 1]
                else:
                    st[0], st[1], st[2] = min(st[0], seq), max(st[1], seq), st[2] + 1

        def sequence_gaps(self) -> dict[str, int]:
            """Messages missing between the first and last received of each publisher, per topic."""
            gaps: dict[str, int] = {}
            for (topic, _gid), (first, last, count) in self._seq.items():
                missing = last - first + 1 - count
                if missing > 0:
                    gaps[topic] = gaps.get(topic, 0) + missing
            return gaps

        def messages_lost(self) -> dict[str, int]:
            """Per topic: messages each publisher sent up to its last received one that are not in the bag.

            A writer's sequence numbers start at 1, so this counts a lost beginning too (a topic
            with nothing lost is listed with 0).
            """
            lost: dict[str, int] = dict.fromkeys(self._subs, 0)
            for (topic, _gid), (_first, last, count) in self._seq.items():
                lost[topic] = lost.get(topic, 0) + max(0, last - count)
            return lost

        def _add_topic(self, topic: str) -> None:
            try:
                qos = [i.qos_profile for i in self.get_publishers_info_by_topic(topic)]
            except Exception:  # noqa: BLE001 (graph query after shutdown)
                qos = []
            self.writer.add_topic(topic, self._types[topic], offered_qos_profiles=qos)

        def _shutdown(self) -> None:
            import rclpy

            rclpy.try_shutdown(context=self.context)

        def request_stop(self) -> None:
            """Stop once the messages in flight are taken (0.2 s quiet, 2 s at most); twice: at the next poll.

            Called from the signal handler too: the second request does not shut rclpy down
            itself (that would land in the middle of whatever the main thread runs, and the
            executor's next wait raised RCLError), it makes the next poll do it.
            """
            if self._stop_requested is not None:
                self._stop_requested = -math.inf  # waited = inf >= STOP_MAX_S at the next poll
                return
            self._stop_requested = time.monotonic()

        def _on_signal(self, signum: int, _frame: Any) -> None:
            """SIGINT/SIGTERM: :meth:`request_stop`."""
            self.request_stop()

        def _duration_over(self) -> None:
            self.get_logger().info(f"--duration {cfg.duration} s reached")
            self._stop_timer.cancel()
            self._stop_requested = time.monotonic()

        def close(self) -> None:
            """Finish the bag (called by ``run_node`` on every exit path)."""
            if self.writer.closed:
                return
            for topic, sub in self._subs.items():
                self._drain(topic, sub)
            for topic in self._subs:
                if topic not in self.writer.topics:
                    self.writer.add_topic(topic, self._types[topic], offered_qos_profiles=[])
            gaps = self.sequence_gaps()
            lost = self.messages_lost()
            self.writer.custom_data["flexarm.messages_lost"] = json.dumps(lost, sort_keys=True)
            if any(lost.values()):
                print(
                    f"[flexarm_recorder] WARNING: messages lost: { {t: n for t, n in lost.items() if n} }",
                    file=sys.stderr,
                )
            if gaps:
                self.writer.custom_data["flexarm.sequence_gaps"] = json.dumps(gaps, sort_keys=True)
                print(
                    f"[flexarm_recorder] WARNING: messages missing (sequence gaps): {gaps}", file=sys.stderr
                )
            self.writer.close()
            self.write_status(final=True)
            counts = ", ".join(f"{t}={i.message_count}" for t, i in sorted(self.writer.topics.items()))
            print(
                f"[flexarm_recorder] wrote {cfg.out}: {self.writer.message_count} messages ({counts})",
                file=sys.stderr,
                flush=True,
            )

    return RecorderNode()


def _never_called(_msg: Any) -> None:
    """Callback of the polled subscriptions (the executor never runs them)."""
    raise AssertionError("polled subscription callback called")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the recorder until SIGINT/SIGTERM (or ``--duration``); returns the exit code."""
    cfg, ros_args = parse_args(argv)
    if cfg.out.exists() and (not cfg.out.is_dir() or any(cfg.out.iterdir())):
        print(f"flexarm record: {cfg.out} exists and is not empty", file=sys.stderr)
        return 2
    from flexarm_sim.node_process import run_node

    return run_node(lambda: make_recorder_node(cfg), args=["flexarm_recorder", *ros_args], executor="single")


if __name__ == "__main__":
    sys.exit(main())
