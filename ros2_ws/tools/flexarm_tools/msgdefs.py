# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Message definitions for MCAP ``ros2msg`` schemas and stamps from raw CDR (pure, no rclpy).

``full_definition("flexarm_msgs/msg/Strain")`` returns the type's ``.msg`` text followed,
for every (transitive) dependency, by a line of 80 ``=``, a line ``MSG: pkg/Type`` and
that type's ``.msg`` text: the format rosbag2 writes and Foxglove, ``mcap_ros2`` and
``rosbags`` read. The ``.msg`` files are found through the ament index
(``get_package_share_directory(pkg)/msg/Type.msg``); the RIHS01 type hash comes from the
``Type.json`` type description that rosidl installs next to it.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path

SEPARATOR = "=" * 80

PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)


class DefinitionError(LookupError):
    """A message type or one of its dependencies could not be found or parsed."""


def split_type(msgtype: str) -> tuple[str, str]:
    """Split ``pkg/msg/Type`` or ``pkg/Type`` into ``(pkg, Type)``."""
    parts = msgtype.strip("/").split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise DefinitionError(f"not a message type name: {msgtype!r}")


def normalize_type(msgtype: str) -> str:
    """Return the ``pkg/msg/Type`` spelling of a message type."""
    pkg, name = split_type(msgtype)
    return f"{pkg}/msg/{name}"


def _share_dir(pkg: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    try:
        return Path(get_package_share_directory(pkg))
    except PackageNotFoundError as exc:
        raise DefinitionError(f"package {pkg!r} is not in the ament index (AMENT_PREFIX_PATH)") from exc


def ament_msg_source(msgtype: str) -> str:
    """Return the ``.msg`` text of ``msgtype`` from the ament index."""
    pkg, name = split_type(msgtype)
    path = _share_dir(pkg) / "msg" / f"{name}.msg"
    try:
        return path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DefinitionError(f"no definition of {msgtype} at {path}") from exc


def field_types(text: str, pkg: str) -> list[str]:
    """Return the field types of a ``.msg`` text in order (``pkg/msg/Type`` for complex types).

    Parsed by ``rosbags.typesys.get_types_from_msg`` (the ``.msg`` grammar of ROS 2).
    Constants (``type NAME=value``) are skipped; primitive types are returned by name
    (``float64``; array and bound suffixes dropped); ``Header`` alone means
    ``std_msgs/msg/Header``; an unqualified complex type is in the same package ``pkg``.
    """
    from rosbags.typesys import TypesysError, get_types_from_msg
    from rosbags.typesys.base import Nodetype

    try:
        types = get_types_from_msg(text, f"{pkg}/msg/_Parsed")
    except TypesysError as exc:
        raise DefinitionError(f"cannot parse message definition of package {pkg}: {exc}") from exc
    out: list[str] = []
    for _consts, fields in types.values():
        for _name, (kind, desc) in fields:
            if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                kind, desc = desc[0]
            out.append(str(desc[0]) if kind == Nodetype.BASE else normalize_type(str(desc)))
    return out


def dependencies(msgtype: str, source: Callable[[str], str] = ament_msg_source) -> list[str]:
    """Return the transitive complex dependencies of ``msgtype`` (depth first, each once)."""
    seen: list[str] = []

    def visit(typ: str) -> None:
        pkg, _ = split_type(typ)
        for dep in field_types(source(typ), pkg):
            if dep in PRIMITIVES or dep in seen or dep == typ:
                continue
            seen.append(dep)
            visit(dep)

    visit(normalize_type(msgtype))
    return seen


def concatenate(msgtype: str, source: Callable[[str], str] = ament_msg_source) -> str:
    """Return the rosbag2 ``ros2msg`` schema text of ``msgtype`` built from ``source``."""
    parts = [source(normalize_type(msgtype)).rstrip("\n")]
    for dep in dependencies(msgtype, source):
        pkg, name = split_type(dep)
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{source(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


@lru_cache(maxsize=256)
def full_definition(msgtype: str) -> str:
    """Return the ``ros2msg`` schema text of ``msgtype`` (dependencies from the ament index)."""
    return concatenate(msgtype)


@lru_cache(maxsize=256)
def type_hash(msgtype: str) -> str:
    """Return the ``RIHS01_...`` type description hash of ``msgtype``, or ``""`` if unknown."""
    pkg, name = split_type(msgtype)
    try:
        desc = json.loads((_share_dir(pkg) / "msg" / f"{name}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError, DefinitionError):
        return ""
    want = normalize_type(msgtype)
    for item in desc.get("type_hashes", []):
        if item.get("type_name") == want:
            return str(item.get("hash_string", ""))
    return ""


@lru_cache(maxsize=256)
def stamp_kind(msgtype: str) -> str | None:
    """Return ``"header"``/``"time"`` if the first field of ``msgtype`` is a Header/Time, else None.

    For both, the stamp's ``sec``/``nanosec`` are the first 8 bytes after the 4-byte CDR
    encapsulation header, so :func:`cdr_stamp_ns` reads them without deserializing.
    """
    try:
        pkg, _ = split_type(msgtype)
        fields = field_types(ament_msg_source(normalize_type(msgtype)), pkg)
    except DefinitionError:
        return None
    if not fields:
        return None
    if fields[0] == "std_msgs/msg/Header":
        return "header"
    if fields[0] == "builtin_interfaces/msg/Time":
        return "time"
    return None


def cdr_stamp_ns(data: bytes | memoryview) -> int | None:
    """Return the leading ``builtin_interfaces/Time`` of a CDR message in ns (None if invalid).

    Valid for types whose first field is a ``std_msgs/Header`` or a ``builtin_interfaces/Time``
    (:func:`stamp_kind`). Negative times and a nanosec field >= 1e9 are invalid.
    """
    if len(data) < 12:
        return None
    little = bool(data[1] & 0x01)
    sec, nsec = struct.unpack_from("<iI" if little else ">iI", data, 4)
    if sec < 0 or nsec >= 1_000_000_000:
        return None
    return sec * 1_000_000_000 + nsec
