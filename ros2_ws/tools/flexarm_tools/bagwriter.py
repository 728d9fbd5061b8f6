# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Crash-safe writer of rosbag2 (version 9, MCAP storage) bag directories (pure, no rclpy).

A bag directory ``NAME/`` holds ``NAME_0.mcap`` and, once closed, ``metadata.yaml``.
The MCAP file has the ``ros2`` profile, one ``ros2msg`` schema per type (the ``.msg`` text
with all dependencies, see :mod:`flexarm_tools.msgdefs`), ``cdr`` channels whose metadata
carries ``offered_qos_profiles`` (YAML) and ``topic_type_hash``, uncompressed chunks with
message indexes, and, on :meth:`BagWriter.close`, a ``rosbag2`` metadata record
(``serialized_metadata``), the summary (schemas, channels, Statistics, chunk and metadata
indexes) and the footer.

Crash safety: chunks are small (``chunk_size`` bytes of messages, default 32 KiB) and every
finished chunk is flushed to the OS at once (also after ``flush_interval`` seconds with
fewer bytes; the recorder uses 0.01 s), so a killed writer loses at most the chunk in progress; chunks are not
compressed, so :func:`flexarm_tools.bag.recover` can even salvage whole messages from a
truncated last chunk. ``metadata.yaml`` is written only on close (atomically);
``recover`` regenerates it for a bag whose writer was killed.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from . import msgdefs

ROSBAG2_VERSION = 9
ROS_DISTRO = "kilted"
LIBRARY = "flexarm_tools.bagwriter"
#: Written into ``custom_data`` of every bag: how its log times were chosen.
LOG_TIME_NOTE = (
    "log_time = the message's header stamp (or the Clock value for /clock) when its type has one, "
    "else the receive time; publish_time = receive time (ns since the Unix epoch)"
)


class _NoAliasDumper(yaml.SafeDumper):
    """YAML dumper that writes repeated objects in full (no ``&id001`` anchors)."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def _dump(data: Any) -> str:
    return yaml.dump(data, Dumper=_NoAliasDumper, default_flow_style=False, sort_keys=False)


#: rosbag2's spelling of an infinite QoS duration.
INFINITE_DURATION = {"sec": 2147483647, "nsec": 4294967295}


def _policy_name(value: Any, default: str) -> str:
    name = getattr(value, "name", None)
    if name is None:
        return str(value).lower() if value is not None else default
    name = str(name).lower()
    return "best_effort" if name == "best_effort" else name


def _duration_dict(value: Any) -> dict[str, int]:
    if value is None:
        return {"sec": 0, "nsec": 0}
    if isinstance(value, Mapping):
        return {"sec": int(value.get("sec", 0)), "nsec": int(value.get("nsec", 0))}
    ns = int(getattr(value, "nanoseconds", value))
    if ns < 0 or ns >= INFINITE_DURATION["sec"] * 1_000_000_000:
        return dict(INFINITE_DURATION)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def qos_to_dict(qos: Any) -> dict[str, Any]:
    """Return the rosbag2 (version 9) dict of a QoS profile (an rclpy ``QoSProfile`` or a dict).

    Works by attribute names, so rclpy is not imported here.
    """
    if isinstance(qos, Mapping):
        return dict(qos)
    return {
        "history": _policy_name(getattr(qos, "history", None), "keep_last"),
        "depth": int(getattr(qos, "depth", 0) or 0),
        "reliability": _policy_name(getattr(qos, "reliability", None), "reliable"),
        "durability": _policy_name(getattr(qos, "durability", None), "volatile"),
        "deadline": _duration_dict(getattr(qos, "deadline", None)),
        "lifespan": _duration_dict(getattr(qos, "lifespan", None)),
        "liveliness": _policy_name(getattr(qos, "liveliness", None), "automatic"),
        "liveliness_lease_duration": _duration_dict(getattr(qos, "liveliness_lease_duration", None)),
        "avoid_ros_namespace_conventions": bool(getattr(qos, "avoid_ros_namespace_conventions", False)),
    }


def qos_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """Return the YAML string rosbag2 stores as a channel's ``offered_qos_profiles``."""
    if not profiles:
        return ""
    return _dump([dict(p) for p in profiles]).strip()


def parse_qos_yaml(text: str) -> list[dict[str, Any]]:
    """Inverse of :func:`qos_yaml` (an empty or invalid string gives ``[]``)."""
    if not text:
        return []
    try:
        loaded = yaml.safe_load(text)
    except yaml.YAMLError:
        return []
    return [dict(x) for x in loaded] if isinstance(loaded, list) else []


@dataclass
class TopicInfo:
    """A topic of a bag: name, type, QoS profiles, type hash and its message count."""

    name: str
    msgtype: str
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ""
    message_count: int = 0
    channel_id: int = 0


def bag_metadata(
    mcap_name: str,
    topics: Iterable[TopicInfo],
    start_ns: int,
    end_ns: int,
    message_count: int,
    *,
    custom_data: Mapping[str, str] | None = None,
    ros_distro: str = ROS_DISTRO,
) -> dict[str, Any]:
    """Return the ``rosbag2_bagfile_information`` dict (version 9) of a one-file MCAP bag."""
    if message_count == 0:
        start_ns = end_ns = 0
    duration = max(0, int(end_ns) - int(start_ns))
    return {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": int(message_count),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": [dict(q) for q in t.offered_qos_profiles],
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": int(t.message_count),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [mcap_name],
        "files": [
            {
                "path": mcap_name,
                "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
                "duration": {"nanoseconds": duration},
                "message_count": int(message_count),
            }
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro,
    }


def metadata_yaml(info: Mapping[str, Any]) -> str:
    """Return the text of ``metadata.yaml`` for a ``rosbag2_bagfile_information`` dict."""
    return _dump({"rosbag2_bagfile_information": dict(info)})


def write_metadata_file(bag_dir: Path, info: Mapping[str, Any]) -> Path:
    """Write ``bag_dir/metadata.yaml`` atomically (temporary file, then rename)."""
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(metadata_yaml(info), encoding="utf-8")
    os.replace(tmp, path)
    return path


class BagWriter:
    """Write a rosbag2 bag directory with one MCAP file, in small flushed chunks.

    ``path`` is the bag directory; it is created and must not exist or be empty; the MCAP
    file is ``mcap_name`` (default ``<dir name>_0.mcap``, as rosbag2 names it).
    Topics are added with :meth:`add_topic` (any time before their first message) and
    messages written as serialized CDR with :meth:`write`. Call :meth:`close` to finish
    (or use the writer as a context manager).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        chunk_size: int = 32 * 1024,
        flush_interval: float = 0.5,
        custom_data: Mapping[str, str] | None = None,
        fsync: bool = False,
        mcap_name: str | None = None,
    ) -> None:
        self.path = Path(path)
        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise FileExistsError(f"{self.path} exists and is not an empty directory")
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / (mcap_name or f"{self.path.name}_0.mcap")
        self.chunk_size = int(chunk_size)
        self.flush_interval = float(flush_interval)
        self.custom_data = {"flexarm.log_time": LOG_TIME_NOTE, **dict(custom_data or {})}
        self.fsync = fsync
        self.topics: dict[str, TopicInfo] = {}
        self._schemas: dict[str, int] = {}
        self._pending = 0
        self._last_flush = time.monotonic()
        self.message_count = 0
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.chunks_flushed = 0
        self.closed = False
        self._file = open(self.mcap_path, "xb")  # noqa: SIM115 (closed in close())
        # The mcap writer never closes a chunk by itself (huge chunk_size): this class does,
        # so that every finished chunk is flushed to the file at once.
        self._writer = McapWriter(
            self._file,
            chunk_size=1 << 40,
            compression=CompressionType.NONE,
            enable_crcs=True,
        )
        self._writer.start(profile="ros2", library=LIBRARY)
        self._file.flush()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def add_topic(
        self,
        name: str,
        msgtype: str,
        *,
        offered_qos_profiles: Sequence[Any] = (),
        msgdef: str | None = None,
        type_description_hash: str | None = None,
    ) -> TopicInfo:
        """Register a topic (schema + channel); returns its :class:`TopicInfo`.

        ``msgdef`` defaults to :func:`flexarm_tools.msgdefs.full_definition` (ament index),
        ``type_description_hash`` to :func:`flexarm_tools.msgdefs.type_hash`.
        ``offered_qos_profiles`` are rclpy QoS profiles or rosbag2 QoS dicts.
        """
        if self.closed:
            raise RuntimeError("bag is closed")
        if name in self.topics:
            raise ValueError(f"topic {name} already added")
        msgtype = msgdefs.normalize_type(msgtype)
        if msgtype not in self._schemas:
            text = msgdef if msgdef is not None else msgdefs.full_definition(msgtype)
            self._schemas[msgtype] = self._writer.register_schema(msgtype, "ros2msg", text.encode("utf-8"))
        qos = [qos_to_dict(q) for q in offered_qos_profiles]
        thash = msgdefs.type_hash(msgtype) if type_description_hash is None else type_description_hash
        channel_id = self._writer.register_channel(
            name,
            "cdr",
            self._schemas[msgtype],
            {"offered_qos_profiles": qos_yaml(qos), "topic_type_hash": thash},
        )
        info = TopicInfo(name, msgtype, qos, thash, 0, channel_id)
        self.topics[name] = info
        return info

    def write(
        self,
        topic: str,
        data: bytes | memoryview,
        log_time: int,
        publish_time: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Write one serialized message; times are integer ns."""
        info = self.topics[topic]
        log_time = int(log_time)
        self._writer.add_message(
            channel_id=info.channel_id,
            log_time=log_time,
            data=bytes(data),
            publish_time=int(log_time if publish_time is None else publish_time),
            sequence=int(sequence) & 0xFFFFFFFF,
        )
        info.message_count += 1
        self.message_count += 1
        self.start_ns = log_time if self.start_ns is None else min(self.start_ns, log_time)
        self.end_ns = log_time if self.end_ns is None else max(self.end_ns, log_time)
        self._pending += len(data) + 31
        if self._pending >= self.chunk_size:
            self.flush()
        elif self.flush_interval >= 0 and time.monotonic() - self._last_flush >= self.flush_interval:
            self.flush()

    def flush(self) -> None:
        """Finish the chunk in progress (if it holds messages) and flush it to the file."""
        if self.closed:
            return
        if self._pending:
            self.chunks_flushed += 1
        self._writer.flush()
        if self.fsync:
            os.fsync(self._file.fileno())
        self._pending = 0
        self._last_flush = time.monotonic()

    def maybe_flush(self, slack: float = 0.0) -> None:
        """Flush if the last flush is older than ``flush_interval`` - ``slack`` s (call from a timer)."""
        if self._pending and time.monotonic() - self._last_flush >= self.flush_interval - slack:
            self.flush()

    def metadata(self) -> dict[str, Any]:
        """Return the ``rosbag2_bagfile_information`` dict of what was written so far."""
        return bag_metadata(
            self.mcap_path.name,
            self.topics.values(),
            self.start_ns or 0,
            self.end_ns or 0,
            self.message_count,
            custom_data=self.custom_data,
        )

    def close(self) -> Path:
        """Write the metadata record, summary and footer, then ``metadata.yaml``; returns the bag dir."""
        if self.closed:
            return self.path
        info = self.metadata()
        self._writer.flush()
        self._writer.add_metadata(
            "rosbag2",
            {
                "serialized_metadata": _dump(info),
                "ROS_DISTRO": ROS_DISTRO,
            },
        )
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self.closed = True
        write_metadata_file(self.path, info)
        return self.path
