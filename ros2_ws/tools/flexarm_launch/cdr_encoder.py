# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""A compiled CDR encoder for rclpy messages: the loop container's serializer.

Why: ``rclpy.serialization.serialize_message`` costs 10-30 us a message on this machine, whatever
its size (``/clock``, 12 bytes: 10 us; ``strain``, 36 bytes: 18-32 us), since it converts the whole
Python message to its C struct first. The container's loop serializes the 8 messages of every
sample itself (``telemetry.LinkPublisher``), ~145 us of a ~560 us lockstep cycle (py-spy: 23 % of
the loop, its largest single cost). This module writes the same CDR with ``struct`` instead:
for each message class it generates, once, one Python function whose fixed-size runs of fields
(the nested messages flattened: ``header.stamp.sec`` ...) are one ``Struct.pack`` each, with the
alignment padding of the format inlined; strings and sequences append their length and bytes.

The format (OMG CDR, XCDR1, little endian, as ``rmw_fastrtps`` writes it): a 4-byte
encapsulation header ``00 01 00 00``; every primitive aligned to its size (bool, int8/uint8: 1;
... float64, int64/uint64: 8) counted from the byte after the header; a string is its uint32
length with the terminating NUL, its UTF-8 bytes and the NUL; a sequence its uint32 count and its
elements; a fixed array its elements. Padding bytes are zeros (rclpy leaves them, and up to 8
bytes past the end, uninitialized: its buffer is the size *estimate*), so the same message gives
the same bytes, run after run.

What it does not write: ``wstring``, ``char``, ``byte``/``octet`` fields, ``long double``. A class
with one of those raises :class:`Unsupported` at :func:`encoder`, and its callers keep rclpy's
serializer for it (:func:`serializer`). The flexarm contract's types (``flexarm_msgs``,
``sensor_msgs/JointState``, ``geometry_msgs/PointStamped``, ``rosgraph_msgs/Clock``) have none.

Checked in ``test/test_cdr_encoder.py`` against two independent decoders (rclpy's, rosbags') and
rosbags' own encoder (whose padding is zeros too: byte for byte), with random contents.
"""

from __future__ import annotations

import array
import struct
from collections.abc import Callable
from typing import Any

import numpy

#: Encapsulation header: CDR, little endian, no options.
HEADER = b"\x00\x01\x00\x00"

#: rosidl basic type -> (struct code, size and alignment in bytes).
BASIC: dict[str, tuple[str, int]] = {
    "boolean": ("?", 1),
    "int8": ("b", 1),
    "uint8": ("B", 1),
    "int16": ("h", 2),
    "uint16": ("H", 2),
    "int32": ("i", 4),
    "uint32": ("I", 4),
    "int64": ("q", 8),
    "uint64": ("Q", 8),
    "float": ("f", 4),
    "double": ("d", 8),
}

#: Struct codes that are also ``array.array`` type codes of the same size (rclpy keeps numeric
#: sequences as such arrays; bool sequences as lists).
ARRAY_CODES = frozenset("bBhHiIqQfd")


class Unsupported(TypeError):
    """A message class with a field this encoder does not write (rclpy's serializer is kept)."""


class _Gen:
    """Generates one message class's encoder: Python source, appending to the bytearray ``b``.

    Keeps what is known of the write position (relative to the payload's start, after the
    4-byte header) as a residue modulo ``mod``: exact (mod 8) until the first string or sequence,
    then what the last runtime alignment established. A fixed field whose alignment divides
    ``mod`` needs no runtime work: consecutive ones are packed by one ``Struct``.
    """

    def __init__(self) -> None:
        self.lines: list[str] = []
        self.consts: dict[str, Any] = {"_array": array.array, "_pack_u32": struct.Struct("<I").pack}
        self.fmt = ""  # the pending fixed run: struct format
        self.args: list[str] = []  # and its values
        self.mod, self.res = 8, 0
        self.tmp = 0

    # -- the pending run of fixed fields
    def _flush(self) -> None:
        if not self.fmt:
            return
        name = f"_s{len(self.consts)}"
        self.consts[name] = struct.Struct("<" + self.fmt)
        self.lines.append(f"b += {name}.pack({', '.join(self.args)})")
        self.fmt, self.args = "", []

    def _align(self, size: int) -> None:
        """Pad to ``size``: inline when the residue tells how much, else at run time."""
        if size == 1:
            return
        if self.mod % size == 0:
            pad = -self.res % size
            self.fmt += "x" * pad
            self.res = (self.res + pad) % self.mod
        else:
            self._flush()
            self.lines.append(f"b += b'\\0' * ((4 - len(b)) % {size})")
            self.mod, self.res = size, 0

    def _advance(self, nbytes: int) -> None:
        self.res = (self.res + nbytes) % self.mod

    def _unknown(self) -> None:
        """After a string or sequence: only the byte alignment is known."""
        self.mod, self.res = 1, 0

    def _var(self) -> str:
        self.tmp += 1
        return f"v{self.tmp}"

    # -- fields
    def primitive(self, code: str, size: int, expr: str) -> None:
        """A basic field, into the pending run."""
        self._align(size)
        self.fmt += code
        self.args.append(expr)
        self._advance(size)

    def fixed_array(self, code: str, size: int, expr: str, count: int) -> None:
        """A fixed array of basic values: rclpy keeps a numpy array of the type, written as is."""
        self._align(size)
        self._flush()
        dt = f"_dt{len(self.consts)}"
        self.consts[dt] = numpy.dtype("<" + code)
        self.consts["_ndarray"], self.consts["_as_bytes"] = numpy.ndarray, _as_bytes
        v = self._var()
        self.lines.append(f"{v} = {expr}")
        self.lines.append(
            f"b += {v}.tobytes() if type({v}) is _ndarray and {v}.dtype is {dt} "
            f"and {v}.size == {count} else _as_bytes({v}, {dt}, {count})"
        )
        self._advance(size * count)

    def string(self, expr: str) -> None:
        self._align(4)
        self._flush()
        v = self._var()
        self.lines.append(f"{v} = {expr}.encode()")
        self.lines.append(f"b += _pack_u32(len({v}) + 1)")
        self.lines.append(f"b += {v}")
        self.lines.append("b += b'\\0'")
        self._unknown()

    def sequence(self, code: str, size: int, expr: str) -> None:
        self._align(4)
        self._flush()
        v = self._var()
        self.lines.append(f"{v} = {expr}")
        self.lines.append(f"b += _pack_u32(len({v}))")
        if size > 4:
            self.lines.append(f"if len({v}):")
            self.lines.append(f"    b += b'\\0' * ((4 - len(b)) % {size})")
        if code not in ARRAY_CODES:  # bool: rclpy keeps a list
            self.lines.append(f"b += struct.pack('<%d{code}' % len({v}), *{v})")
            self.consts["struct"] = struct
        else:
            same = f"type({v}) is _array and {v}.typecode == {code!r}"
            self.lines.append(f"b += ({v} if {same} else _array({code!r}, {v})).tobytes()")
        self._unknown()

    def field(self, typ: Any, expr: str) -> None:
        """One field of rosidl type ``typ`` (``SLOT_TYPES`` entry), read as ``expr``."""
        from rosidl_parser import definition as d

        if isinstance(typ, d.BasicType):
            code, size = _basic(typ)
            self.primitive(code, size, expr)
        elif isinstance(typ, d.AbstractString) and not isinstance(typ, d.AbstractWString):
            self.string(expr)
        elif isinstance(typ, d.NamespacedType):
            self.message(_message_class(typ), expr)
        elif isinstance(typ, d.Array):
            value = typ.value_type
            if isinstance(value, d.BasicType):
                code, size = _basic(value)
                self.fixed_array(code, size, expr, typ.size)
            else:
                self._loop(value, expr, typ.size)
        elif isinstance(typ, d.AbstractSequence):
            value = typ.value_type
            if isinstance(value, d.BasicType):
                code, size = _basic(value)
                self.sequence(code, size, expr)
            else:
                self._align(4)
                self._flush()
                v = self._var()
                self.lines.append(f"{v} = {expr}")
                self.lines.append(f"b += _pack_u32(len({v}))")
                self._unknown()
                self._loop(value, v, None)
        else:
            raise Unsupported(f"field type {type(typ).__name__}")

    def _loop(self, value: Any, expr: str, count: int | None) -> None:
        """Elements that are strings (inline) or messages (each through its own encoder)."""
        from rosidl_parser import definition as d

        self._flush()
        v = self._var()
        if isinstance(value, d.NamespacedType):
            name = f"_f{len(self.consts)}"
            self.consts[name] = encoder(_message_class(value), payload_only=True)
            self.lines.append(f"for {v} in {expr}:")
            self.lines.append(f"    {name}(b, {v})")
        elif isinstance(value, d.AbstractString) and not isinstance(value, d.AbstractWString):
            e = self._var()
            self.lines.append(f"for {v} in {expr}:")
            self.lines.append(f"    {e} = {v}.encode()")
            self.lines.append("    b += b'\\0' * ((4 - len(b)) % 4)")
            self.lines.append(f"    b += _pack_u32(len({e}) + 1)")
            self.lines.append(f"    b += {e}")
            self.lines.append("    b += b'\\0'")
        else:
            raise Unsupported(f"array of {type(value).__name__}")
        if count is not None:
            self.lines.append(f"if len({expr}) != {count}:")
            self.lines.append(f"    raise ValueError('array of {count} expected')")
        self._unknown()

    def message(self, cls: Any, expr: str) -> None:
        """A nested message, flattened into this function (its fields read as ``expr.field``)."""
        if not cls.SLOT_TYPES:  # an empty message: its IDL struct's one uint8 member, 0
            self.primitive("B", 1, "0")
        for slot, typ in zip(_slots(cls), cls.SLOT_TYPES, strict=True):
            self.field(typ, f"{expr}.{slot}")  # the slot, not its property (a call less)

    def compile(self, name: str, payload_only: bool) -> Callable[..., Any]:
        self._flush()
        body = self.lines or ["pass"]
        if payload_only:  # appends a nested element to b (its alignment from b's length)
            src = f"def {name}(b, m):\n" + "".join(f"    {ln}\n" for ln in body)
        else:
            src = f"def {name}(m):\n    b = bytearray(HEADER)\n" + "".join(f"    {ln}\n" for ln in body)
            src += "    return bytes(b)\n"
        scope = dict(self.consts, HEADER=HEADER)
        exec(compile(src, f"<cdr {name}>", "exec"), scope)  # noqa: S102 - code generated from the type
        fn = scope[name]
        fn.source = src
        return fn


def _as_bytes(v: Any, dtype: Any, count: int) -> bytes:
    """A fixed array given as anything else than rclpy's numpy array of its type."""
    a = numpy.asarray(v, dtype=dtype)
    if a.shape != (count,):
        raise ValueError(f"array of {count} expected, got shape {a.shape}")
    return a.tobytes()


def _basic(typ: Any) -> tuple[str, int]:
    try:
        return BASIC[typ.typename]
    except KeyError:
        raise Unsupported(f"basic type {typ.typename}") from None


def _slots(cls: Any) -> list[str]:
    """The slots of an rclpy message class's fields, in order (``_header`` for ``header``)."""
    return [s for s in cls.__slots__ if s != "_check_fields"]


def _message_class(typ: Any) -> Any:
    import importlib

    module = importlib.import_module(".".join(typ.namespaces))
    return getattr(module, typ.name)


_CACHE: dict[tuple[Any, bool], Callable[..., Any]] = {}


def encoder(cls: Any, payload_only: bool = False) -> Callable[..., Any]:
    """The compiled encoder of rclpy message class ``cls``: ``encoder(cls)(msg) -> bytes``.

    Raises :class:`Unsupported` for a class with a field it does not write. ``payload_only``:
    a function ``(b, msg)`` that appends the message's fields to ``b`` (for the elements of
    sequences of messages), aligned from ``b``'s length.
    """
    key = (cls, payload_only)
    fn = _CACHE.get(key)
    if fn is None:
        gen = _Gen()
        if payload_only:
            gen.mod, gen.res = 1, 0  # where it starts is known only at run time
            # a message's first field aligns it; the encoder of its elements starts with that
        gen.message(cls, "m")
        fn = _CACHE[key] = gen.compile(f"encode_{cls.__name__}", payload_only)
    return fn


def serializer(cls: Any) -> tuple[Callable[[Any], bytes], str]:
    """The fastest correct serializer for ``cls`` and its name: this module's, or rclpy's.

    The compiled encoder is checked once here on the class's default message (rclpy decodes its
    bytes, and the decoded message encodes to the same bytes); where it cannot be built or that
    check fails, rclpy's ``serialize_message`` is returned.
    """
    from rclpy.serialization import deserialize_message, serialize_message

    try:
        fn = encoder(cls)
        sample = cls()
        data = fn(sample)
        if fn(deserialize_message(data, cls)) != data:
            raise Unsupported("round trip differs")
    except Exception:  # noqa: BLE001 - any failure keeps the reference serializer
        return serialize_message, "rclpy"
    return fn, "compiled"
