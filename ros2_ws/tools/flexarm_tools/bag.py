# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Read flexarm bags (rosbag2 MCAP directories or bare ``.mcap`` files), also truncated ones.

The reader goes through the MCAP records sequentially with the ``mcap`` library's own
``StreamReader``, so it needs neither the summary nor ``metadata.yaml``: a bag whose
recorder was killed (or is still recording) reads up to its last complete message.
Uncompressed chunks (what :mod:`flexarm_tools.bagwriter` writes) are parsed record by
record, so even the messages of a truncated last chunk are recovered; compressed chunks
(zstd/lz4, from other writers) are read when complete.

API::

    for m in read_messages(bag, topics=["/flexarm/strain"]):   # RawMessage, log-time order
        m.topic, m.msgtype, m.log_time, m.publish_time, m.data
    for m, msg in read_decoded(bag): ...                       # msg decoded by rosbags
    info(bag) -> dict                                          # topics, counts, times, size
    recover(bag) -> RecoveryReport                             # rewrite a killed bag readable

Decoding uses a ``rosbags`` typestore built from the bag's own ``ros2msg`` schemas, so it
needs no ROS installation (messages are rosbags dataclasses; numeric arrays are numpy).
"""

from __future__ import annotations

import io
import os
import shutil
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel as McapChannel
from mcap.records import Chunk, Footer, Header
from mcap.records import Message as McapMessage
from mcap.records import Metadata as McapMetadata
from mcap.records import Schema as McapSchema
from mcap.stream_reader import CRCValidationError, StreamReader, UnsupportedCompressionError, breakup_chunk

from .bagwriter import BagWriter, TopicInfo, bag_metadata, parse_qos_yaml, write_metadata_file

MAGIC = b"\x89MCAP0\r\n"

OP_CHUNK = 0x06

_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_CHUNK_HDR = struct.Struct("<QQQI")


class BagError(RuntimeError):
    """The path is not a readable MCAP bag."""


@dataclass(frozen=True)
class Schema:
    """An MCAP schema record."""

    id: int
    name: str
    encoding: str
    data: str


@dataclass(frozen=True)
class Channel:
    """An MCAP channel record."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class RawMessage:
    """One message of a bag: topic, type, times (ns) and serialized CDR data."""

    topic: str
    msgtype: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes
    channel_id: int = 0


@dataclass
class Scan:
    """What a sequential scan of an MCAP file found."""

    path: Path
    size: int
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[RawMessage] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    complete: bool = False
    truncated: bool = False
    partial_chunk_messages: int = 0
    readable_bytes: int = 0
    problems: list[str] = field(default_factory=list)

    @property
    def message_count(self) -> int:
        """Number of messages found."""
        return sum(self.counts.values())

    def msgtype(self, channel_id: int) -> str:
        """Type name of a channel (``""`` if its schema is unknown)."""
        ch = self.channels.get(channel_id)
        sc = self.schemas.get(ch.schema_id) if ch else None
        return sc.name if sc else ""


def mcap_file(path: str | os.PathLike[str]) -> Path:
    """Return the ``.mcap`` file of a bag directory (via ``metadata.yaml`` if present) or file."""
    p = Path(path)
    if p.is_file():
        return p
    if not p.is_dir():
        raise BagError(f"no bag at {p}")
    meta = load_metadata(p)
    if meta:
        for name in meta.get("relative_file_paths") or []:
            cand = p / Path(name).name
            if cand.is_file():
                return cand
    files = sorted(x for x in p.glob("*.mcap") if x.is_file())
    if not files:
        raise BagError(f"no .mcap file in {p}")
    return files[0]


def load_metadata(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """Return ``rosbag2_bagfile_information`` of a bag directory's ``metadata.yaml``, or None."""
    p = Path(path)
    meta = (p if p.is_dir() else p.parent) / "metadata.yaml"
    if not meta.is_file():
        return None
    try:
        data = yaml.safe_load(meta.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return None
    if not isinstance(data, dict):
        return None
    info = data.get("rosbag2_bagfile_information")
    return info if isinstance(info, dict) else None


class _Collector:
    """Collects the records the ``mcap`` stream reader yields into a :class:`Scan`."""

    def __init__(self, scan: Scan, topics: set[str] | None, keep_data: bool) -> None:
        self.scan = scan
        self.topics = topics
        self.keep_data = keep_data

    def record(self, rec: Any) -> bool:
        """Take one record; True at the footer."""
        s = self.scan
        if isinstance(rec, McapMessage):
            self.message(rec)
        elif isinstance(rec, McapSchema):
            s.schemas.setdefault(
                rec.id,
                Schema(rec.id, rec.name, rec.encoding, bytes(rec.data).decode("utf-8", errors="replace")),
            )
        elif isinstance(rec, McapChannel):
            s.channels.setdefault(
                rec.id, Channel(rec.id, rec.schema_id, rec.topic, rec.message_encoding, dict(rec.metadata))
            )
        elif isinstance(rec, Chunk):
            self.chunk(rec)
        elif isinstance(rec, Header):
            s.profile, s.library = rec.profile, rec.library
        elif isinstance(rec, McapMetadata):
            s.metadata[rec.name] = dict(rec.metadata)
        elif isinstance(rec, Footer):
            return True
        return False

    def message(self, m: Any) -> None:
        s = self.scan
        cid, log_time = m.channel_id, m.log_time
        s.counts[cid] = s.counts.get(cid, 0) + 1
        s.start_ns = log_time if s.start_ns is None else min(s.start_ns, log_time)
        s.end_ns = log_time if s.end_ns is None else max(s.end_ns, log_time)
        if not self.keep_data:
            return
        ch = s.channels.get(cid)
        topic = ch.topic if ch else f"<channel {cid}>"
        if self.topics is not None and topic not in self.topics:
            return
        s.messages.append(
            RawMessage(topic, s.msgtype(cid), log_time, m.publish_time, m.sequence, bytes(m.data), cid)
        )

    def chunk(self, chunk: Any) -> None:
        """The records of a whole chunk (``mcap.stream_reader.breakup_chunk``), CRC checked."""
        try:
            records = breakup_chunk(chunk, validate_crc=True)
        except CRCValidationError:
            self.scan.problems.append("chunk CRC mismatch (chunk read anyway)")
            records = breakup_chunk(chunk, validate_crc=False)
        except UnsupportedCompressionError as exc:
            raise BagError(f"unsupported chunk compression {chunk.compression!r}") from exc
        for rec in records:
            self.record(rec)

    def partial_chunk(self, body: bytes) -> None:
        """Salvage the whole records of a truncated, uncompressed chunk (its record stream, cut)."""
        try:
            _st, _et, _usize, _crc = _CHUNK_HDR.unpack_from(body, 0)
            (n,) = _U32.unpack_from(body, _CHUNK_HDR.size)
            p = _CHUNK_HDR.size + 4
            comp = body[p : p + n].decode("utf-8")
            p += n
            (dlen,) = _U64.unpack_from(body, p)
            p += 8
        except (ValueError, struct.error, UnicodeDecodeError):
            return
        if comp != "":
            self.scan.problems.append(f"truncated {comp} chunk dropped")
            return
        before = self.scan.message_count
        reader = StreamReader(io.BytesIO(body[p : p + dlen]), skip_magic=True)
        try:
            for rec in reader.records:
                self.record(rec)
        except (EndOfFile, McapError, ValueError, struct.error):
            pass  # the cut: every record before it is taken
        self.scan.partial_chunk_messages += self.scan.message_count - before


def scan(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None, *, keep_data: bool = True
) -> Scan:
    """Scan a bag's MCAP file sequentially (tolerates truncation); messages in file order.

    The records are read by the ``mcap`` library's own ``StreamReader`` (chunks as records, their
    contents by ``breakup_chunk``), which stops at the cut of a truncated file; the whole
    records of a truncated uncompressed last chunk are salvaged with a stream reader over what
    is left of it.
    """
    f = mcap_file(path)
    size = f.stat().st_size
    result = Scan(path=f, size=size)
    if size < len(MAGIC):
        result.truncated = True
        return result
    col = _Collector(result, set(topics) if topics is not None else None, keep_data)
    with open(f, "rb") as fh:
        if fh.read(len(MAGIC)) != MAGIC:
            raise BagError(f"{f} is not an MCAP file")
        fh.seek(0)
        reader = StreamReader(fh, emit_chunks=True, validate_crcs=False, record_size_limit=size)
        end = len(MAGIC)
        footer = False
        try:
            for rec in reader.records:
                if isinstance(rec, Footer):
                    footer = True
                    col.record(rec)
                    continue  # the reader reads the closing magic next
                col.record(rec)
                end = fh.tell()
        except EndOfFile:
            footer = False
        except BagError:
            raise
        except (McapError, ValueError, struct.error) as exc:
            result.problems.append(f"bad record at {end}: {type(exc).__name__}: {exc}")
            footer = False
        else:
            footer = footer and fh.tell() == size
        if footer:
            end = size - len(MAGIC)
        else:
            fh.seek(end)
            rest = fh.read()
            if len(rest) >= 9 and rest[0] == OP_CHUNK:
                (length,) = _U64.unpack_from(rest, 1)
                if 9 + length > len(rest):
                    col.partial_chunk(rest[9:])
    result.readable_bytes = end
    result.complete = footer
    result.truncated = not footer
    return result


def read_messages(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None, *, order: str = "log_time"
) -> Iterator[RawMessage]:
    """Yield the messages of a bag (``order``: ``"log_time"``, stable, or ``"file"``)."""
    s = scan(path, topics)
    msgs = s.messages
    if order == "log_time":
        msgs = sorted(msgs, key=lambda m: m.log_time)
    elif order != "file":
        raise ValueError(f"unknown order {order!r}")
    yield from msgs


def typestore_for(schemas: Iterable[Schema]) -> Any:
    """Return a ``rosbags`` typestore holding the types of ``ros2msg`` schemas."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    types: dict[str, Any] = {}
    for sc in schemas:
        if sc.encoding == "ros2msg" and sc.data:
            types.update(get_types_from_msg(sc.data, sc.name))
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    return store


def decode_cdr(store: Any, data: bytes, msgtype: str) -> Any:
    """Deserialize CDR ``data`` of ``msgtype`` with a rosbags typestore, tolerating trailing bytes.

    ``rclpy.serialization.serialize_message`` returns buffers with up to 8 bytes past the
    message (alignment of trailing empty ``float64[]``, uninitialised), which rosbags refuses
    ("size mismatch"); DDS delivers exact sizes. Extra trailing bytes are ignored here.
    """
    from rosbags.serde import SerdeError

    try:
        return store.deserialize_cdr(data, msgtype)
    except SerdeError as exc:
        if "size mismatch" not in str(exc):
            raise
    msgdef = store.get_msgdef(msgtype)
    func = msgdef.deserialize_cdr_le if data[1] & 1 else msgdef.deserialize_cdr_be
    message, _pos = func(memoryview(data)[4:], 0, msgdef.cls, store)
    return message


def read_decoded(
    path: str | os.PathLike[str], topics: Iterable[str] | None = None, *, order: str = "log_time"
) -> Iterator[tuple[RawMessage, Any]]:
    """Yield ``(RawMessage, decoded message)`` pairs; decoding uses the bag's own schemas."""
    s = scan(path, topics)
    store = typestore_for(s.schemas.values())
    msgs = sorted(s.messages, key=lambda m: m.log_time) if order == "log_time" else s.messages
    for m in msgs:
        yield m, decode_cdr(store, m.data, m.msgtype)


def topic_types(path: str | os.PathLike[str]) -> dict[str, str]:
    """Return ``{topic: type}`` of a bag."""
    s = scan(path, keep_data=False)
    return {ch.topic: s.msgtype(ch.id) for ch in s.channels.values()}


def info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Return a summary of a bag: topics (name, type, count, QoS), times (ns), size, state.

    Keys: ``path``, ``files``, ``size_bytes``, ``storage_identifier``, ``profile``,
    ``library``, ``ros_distro``, ``complete`` (MCAP footer present), ``has_metadata_yaml``,
    ``metadata_consistent`` (metadata.yaml counts equal the file's), ``start_ns``,
    ``end_ns``, ``duration_ns``, ``message_count``, ``topics`` (list of dicts with
    ``name``, ``type``, ``count``, ``serialization_format``, ``offered_qos_profiles``),
    ``partial_chunk_messages``, ``problems``.
    """
    p = Path(path)
    s = scan(p, keep_data=False)
    meta = load_metadata(p)
    topics = []
    for ch in sorted(s.channels.values(), key=lambda c: c.topic):
        topics.append(
            {
                "name": ch.topic,
                "type": s.msgtype(ch.id),
                "count": s.counts.get(ch.id, 0),
                "serialization_format": ch.message_encoding,
                "offered_qos_profiles": parse_qos_yaml(ch.metadata.get("offered_qos_profiles", "")),
            }
        )
    consistent = None
    if meta is not None:
        entries = meta.get("topics_with_message_count") or []
        mcounts = {t["topic_metadata"]["name"]: int(t["message_count"]) for t in entries}
        consistent = (
            mcounts == {t["name"]: t["count"] for t in topics}
            and int(meta.get("message_count", -1)) == s.message_count
        )
    rosbag2 = s.metadata.get("rosbag2", {})
    distro = rosbag2.get("ROS_DISTRO") or (meta or {}).get("ros_distro", "")
    start = s.start_ns or 0
    end = s.end_ns or 0
    return {
        "path": str(p),
        "files": [s.path.name],
        "size_bytes": s.size,
        "storage_identifier": "mcap",
        "profile": s.profile,
        "library": s.library,
        "ros_distro": distro,
        "complete": s.complete,
        "has_metadata_yaml": meta is not None,
        "metadata_consistent": consistent,
        "start_ns": start,
        "end_ns": end,
        "duration_ns": max(0, end - start),
        "message_count": s.message_count,
        "topics": topics,
        "partial_chunk_messages": s.partial_chunk_messages,
        "problems": list(s.problems),
    }


@dataclass
class RecoveryReport:
    """Result of :func:`recover`."""

    path: Path
    message_count: int
    was_complete: bool
    rewritten: bool
    metadata_written: bool
    partial_chunk_messages: int = 0
    dropped_bytes: int = 0
    original: Path | None = None


def _topic_infos(s: Scan) -> list[TopicInfo]:
    out = []
    for ch in s.channels.values():
        out.append(
            TopicInfo(
                ch.topic,
                s.msgtype(ch.id),
                parse_qos_yaml(ch.metadata.get("offered_qos_profiles", "")),
                ch.metadata.get("topic_type_hash", ""),
                s.counts.get(ch.id, 0),
                ch.id,
            )
        )
    return out


def recover(
    path: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    *,
    keep_original: bool = True,
    force: bool = False,
) -> RecoveryReport:
    """Make a bag readable by every reader after its recorder died.

    A complete MCAP file only gets a regenerated ``metadata.yaml`` (if missing, or with
    ``force``). A truncated one is rewritten (every message that can be read, in file order,
    with its schemas, channels, QoS and type hashes) with summary, index and ``metadata.yaml``.
    ``out`` None: in place (the damaged file is kept as ``<name>.mcap.truncated`` when
    ``keep_original``); else a new bag directory ``out`` (must not exist).
    """
    src_file = mcap_file(path)
    bag_dir = Path(path) if Path(path).is_dir() else src_file.parent
    s = scan(src_file)
    dropped = s.size - s.readable_bytes - (8 if s.complete else 0)
    if s.complete and out is None:
        meta_missing = load_metadata(bag_dir) is None
        if meta_missing or force:
            info_d = bag_metadata(
                src_file.name,
                _topic_infos(s),
                s.start_ns or 0,
                s.end_ns or 0,
                s.message_count,
                custom_data={"flexarm.recovered": "metadata.yaml regenerated from the MCAP file"},
            )
            write_metadata_file(bag_dir, info_d)
        return RecoveryReport(bag_dir, s.message_count, True, False, meta_missing or force, 0, 0, None)

    tmp = Path(out) if out is not None else bag_dir.parent / f".{bag_dir.name}.recovering"
    if tmp.exists():
        if out is not None:
            raise FileExistsError(f"{tmp} exists")
        shutil.rmtree(tmp)
    w = BagWriter(
        tmp,
        mcap_name=src_file.name,
        chunk_size=1 << 20,
        flush_interval=-1,
        custom_data={"flexarm.recovered": f"rewritten from a truncated file ({dropped} bytes dropped)"},
    )
    try:
        for t in sorted(_topic_infos(s), key=lambda t: t.channel_id):
            sc = s.schemas.get(s.channels[t.channel_id].schema_id)
            w.add_topic(
                t.name,
                t.msgtype,
                offered_qos_profiles=t.offered_qos_profiles,
                msgdef=sc.data if sc else "",
                type_description_hash=t.type_description_hash,
            )
        for m in s.messages:
            w.write(m.topic, m.data, m.log_time, m.publish_time, m.sequence)
    finally:
        w.close()
    original = None
    if out is None:
        if keep_original:
            original = src_file.with_name(src_file.name + ".truncated")
            os.replace(src_file, original)
        else:
            src_file.unlink()
        os.replace(tmp / src_file.name, src_file)
        write_metadata_file(bag_dir, load_metadata(tmp) or {})
        shutil.rmtree(tmp)
        result_dir = bag_dir
    else:
        result_dir = tmp
    return RecoveryReport(
        result_dir, s.message_count, s.complete, True, True, s.partial_chunk_messages, dropped, original
    )
