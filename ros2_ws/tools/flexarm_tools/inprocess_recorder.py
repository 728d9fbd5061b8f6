# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The recorder where the messages are made: serialized CDR bytes, once, straight into the bag.

rosbag2's answer for a loop that a separate recorder cannot keep up with (its composable
``Recorder`` node, ``ros2 component load ... rosbag2_transport::Recorder``): record in the process
that publishes. The loop container (``flexarm_launch/container.py``) serializes each message of a
contract topic once (``rclpy.serialization``) and hands the bytes to its telemetry process
(``flexarm_launch/telemetry.py``), which calls :meth:`InProcessRecorder.write` and publishes the
same bytes (``publish_raw``): a message costs one serialization instead of the publisher's own
conversion plus a separate recorder's receive, take and write, and DDS readers (``ros2 topic
echo``, a separate recorder, the launcher) still get every message.

The bag is the separate recorder's (``flexarm_tools/recorder.py``), message for message:

* the same topics (every contract topic and ``/clock``; a topic with no message is listed with
  no QoS), the same ``offered_qos_profiles`` (the publishers', from the graph) and type hashes;
* ``log_time`` = the header stamp read from the CDR bytes (``log_time="stamp"``) or, like
  ``publish_time``, the wall-clock time of the write (``"receive"``); ``sequence`` = the topic's
  publication number (1, 2, ...: one writer per topic);
* ``custom_data``: ``flexarm.namespace``, ``flexarm.log_time_mode``, ``flexarm.messages_lost``
  (0 per topic unless the caller reports losses to :meth:`close`) and ``flexarm.recorder`` =
  ``in-process``;
* the status file (``status_file``) at :meth:`close`: ``final``, ``received`` and ``lost`` per
  topic, as :func:`flexarm_launch.recording.recording_report` reads it.

Chunks are flushed after ``chunk_size`` bytes or ``flush_interval`` s (what a crash can lose, as
for the separate recorder); :meth:`close` finishes the bag. One thread writes: no lock.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from . import msgdefs
from .bagwriter import BagWriter
from .contract import DEFAULT_NAMESPACE
from .recorder import resolve_topics


class InProcessRecorder:
    """Write serialized messages of the contract topics into a rosbag2 MCAP bag (see the module docstring).

    Parameters
    ----------
    out : bag directory to create (must not exist or be empty).
    namespace : graph namespace of the contract topics (default ``/flexarm``).
    log_time : ``"stamp"`` (header stamp) or ``"receive"`` (publish wall time), as the recorder's.
    chunk_size : bytes per MCAP chunk; flush_interval : s after which a partial chunk is flushed.
    status_file : JSON file written at :meth:`close` (counts and losses), or None.
    graph_node : an rclpy node whose graph gives each topic's offered QoS (None: none recorded).
    """

    def __init__(
        self,
        out: str | os.PathLike[str],
        *,
        namespace: str = DEFAULT_NAMESPACE,
        log_time: str = "stamp",
        chunk_size: int = 32 * 1024,
        flush_interval: float = 0.01,
        status_file: str | os.PathLike[str] | None = None,
        graph_node: Any = None,
        metadata: dict[str, str] | None = None,
    ) -> None:
        if log_time not in ("stamp", "receive"):
            raise ValueError(f"log_time: expected 'stamp' or 'receive', got {log_time!r}")
        self.out = Path(out)
        self.topics = resolve_topics(namespace, None)  # {absolute topic: type}
        self.log_time = log_time
        self.status_file = Path(status_file) if status_file is not None else None
        self.writer = BagWriter(
            self.out,
            chunk_size=chunk_size,
            flush_interval=flush_interval,
            custom_data={
                **dict(metadata or {}),
                "flexarm.namespace": namespace,
                "flexarm.log_time_mode": log_time,
                "flexarm.recorder": "in-process",
            },
        )
        self.graph_node = graph_node
        self.received = 0
        self._seq: dict[str, int] = {}  # topic -> the last sequence number written
        self._stamped: dict[str, bool] = {}

    # ------------------------------------------------------------------ messages
    def write(self, topic: str, data: bytes) -> bool:
        """Record one serialized message of ``topic`` (False: not a contract topic, not recorded)."""
        typ = self.topics.get(topic)
        if typ is None or self.writer.closed:
            return False
        if topic not in self.writer.topics:
            self._add_topic(topic, typ)
            self._stamped[topic] = self.log_time == "stamp" and msgdefs.stamp_kind(typ) is not None
        now = time.time_ns()
        log_time = msgdefs.cdr_stamp_ns(data) if self._stamped[topic] else None
        seq = self._seq[topic] = self._seq.get(topic, 0) + 1
        self.writer.write(topic, data, now if log_time is None else log_time, now, seq)
        self.received += 1
        return True

    def _add_topic(self, topic: str, typ: str) -> None:
        qos: list[Any] = []
        if self.graph_node is not None:
            try:  # the QoS the graph shows for the topic's publishers, as the separate recorder records it
                qos = [i.qos_profile for i in self.graph_node.get_publishers_info_by_topic(topic)]
            except Exception:  # noqa: BLE001 (graph query after shutdown)
                qos = []
        self.writer.add_topic(topic, typ, offered_qos_profiles=qos)

    # ------------------------------------------------------------------ the end
    def flush(self) -> None:
        """Hand the chunk in progress to the OS (call between cycles when the loop idles)."""
        self.writer.maybe_flush()

    def close(self, lost: dict[str, int] | None = None) -> Path:
        """Finish the bag (topics without messages listed), write the status file; returns the bag dir.

        ``lost``: messages per topic that were published but never reached :meth:`write`.
        """
        if self.writer.closed:
            return self.out
        for topic, typ in self.topics.items():
            if topic not in self.writer.topics:
                self.writer.add_topic(topic, typ, offered_qos_profiles=[])
        lost = {t: int((lost or {}).get(t, 0)) for t in self.topics}
        self.writer.custom_data["flexarm.messages_lost"] = json.dumps(lost, sort_keys=True)
        self.writer.close()
        if self.status_file is not None:
            doc = {
                "pid": os.getpid(),
                "bag": str(self.out),
                "final": True,
                "in_process": True,
                "matched": dict.fromkeys(self.topics, 1),
                "received": {t: i.message_count for t, i in sorted(self.writer.topics.items())},
                "lost": lost,
                "sequence_gaps": {},
                "chunks": self.writer.chunks_flushed,
            }
            tmp = self.status_file.with_name(self.status_file.name + ".tmp")
            tmp.write_text(json.dumps(doc, sort_keys=True), encoding="utf-8")
            os.replace(tmp, self.status_file)
        return self.out

    def summary(self) -> str:
        """One line: messages per topic."""
        counts = ", ".join(f"{t}={i.message_count}" for t, i in sorted(self.writer.topics.items()))
        return f"recorded in-process to {self.out}: {self.writer.message_count} messages ({counts})"
