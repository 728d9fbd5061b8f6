# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The compiled CDR encoder (``flexarm_launch.cdr_encoder``) against rclpy and rosbags.

Random contents of every contract type and of standard types with every kind of field the
encoder writes (nested messages, strings, fixed arrays, sequences of numbers, of strings and of
messages, bools, every integer width, float32): the bytes must decode with rclpy to the same
message and be, byte for byte, what rosbags' own encoder writes for the same values (an encoder
written independently of this one, with zero padding too).
"""

from __future__ import annotations

import array
import importlib
import random
import struct
from typing import Any

import numpy as np
import pytest
from flexarm_launch.cdr_encoder import Unsupported, encoder, serializer
from flexarm_tools import msgdefs
from flexarm_tools.contract import CLOCK_TYPE, CONTRACT_TYPES

#: Standard types with the field kinds the contract's types do not have.
OTHER_TYPES = [
    "sensor_msgs/msg/Imu",  # fixed float64[9], nested Quaternion
    "sensor_msgs/msg/PointCloud2",  # sequence of messages with strings, uint8[], bool
    "sensor_msgs/msg/CameraInfo",  # float64[] then fixed arrays, a nested message with a bool
    "sensor_msgs/msg/BatteryState",  # float32, float32[], string[], uint8
    "std_msgs/msg/Float32MultiArray",  # sequence of messages, then float32[]
    "std_msgs/msg/Int16MultiArray",
    "std_msgs/msg/Int8MultiArray",
    "std_msgs/msg/UInt64MultiArray",
    "sensor_msgs/msg/JoyFeedback",  # uint8, uint8, float32: static padding from the start
    "sensor_msgs/msg/NavSatStatus",  # int8, uint16
    "geometry_msgs/msg/PoseWithCovariance",  # no header: float64 from the start, float64[36]
    "std_msgs/msg/String",
    "std_msgs/msg/Bool",
    "std_msgs/msg/Empty",
]

TYPES = [*CONTRACT_TYPES.values(), CLOCK_TYPE, *OTHER_TYPES]

INT_RANGES = {
    "int8": (-(2**7), 2**7 - 1),
    "uint8": (0, 2**8 - 1),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}
ALPHABET = "abcXYZ _/0é∂🤖"


def msg_class(name: str) -> Any:
    pkg, _, typ = name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), typ)


def random_value(typ: Any, rng: random.Random) -> Any:
    """A random value of rosidl type ``typ``, as a user would assign it."""
    from rosidl_parser import definition as d

    if isinstance(typ, d.BasicType):
        t = typ.typename
        if t == "boolean":
            return rng.random() < 0.5
        if t in INT_RANGES:
            lo, hi = INT_RANGES[t]
            return rng.choice([lo, hi, 0, rng.randint(lo, hi)])
        if t == "float":
            return struct.unpack("<f", struct.pack("<f", rng.uniform(-1e6, 1e6)))[0]
        return rng.choice([rng.uniform(-1e9, 1e9), 1e-300, -0.0, float("inf")])
    if isinstance(typ, d.AbstractString):
        return "".join(rng.choice(ALPHABET) for _ in range(rng.randint(0, 9)))
    if isinstance(typ, d.NamespacedType):
        return random_message(msg_class("/".join([*typ.namespaces, typ.name])), rng)
    if isinstance(typ, d.Array):
        return [random_value(typ.value_type, rng) for _ in range(typ.size)]
    if isinstance(typ, d.AbstractSequence):
        return [random_value(typ.value_type, rng) for _ in range(rng.choice([0, 1, 2, 5]))]
    raise AssertionError(f"no generator for {typ}")


def random_message(cls: Any, rng: random.Random) -> Any:
    msg = cls()
    for slot, typ in zip([s for s in cls.__slots__ if s != "_check_fields"], cls.SLOT_TYPES, strict=True):
        setattr(msg, slot[1:], random_value(typ, rng))
    return msg


def to_rosbags(msg: Any, name: str, store: Any) -> Any:
    """The same values as a rosbags message of ``store`` (numpy arrays for arrays and sequences)."""
    cls = store.types[name]
    fields = store.fielddefs[name][1]
    if not type(msg).SLOT_TYPES:  # rosbags spells out the IDL's dummy member of an empty struct
        return cls(*[0] * len(fields))
    slots = [s for s in msg.__slots__ if s != "_check_fields"]
    pairs = zip(slots, fields, strict=True)
    return cls(*[_convert(getattr(msg, slot), node, desc, store) for slot, (_, (node, desc)) in pairs])


def _convert(v: Any, node: int, desc: Any, store: Any) -> Any:
    from rosbags.interfaces import Nodetype

    if node == Nodetype.BASE:
        return v
    if node == Nodetype.NAME:
        return to_rosbags(v, desc, store)
    sub_node, sub_desc = desc[0]
    if sub_node == Nodetype.BASE and sub_desc[0] != "string":
        dtype = {"bool": np.bool_, "float32": np.float32, "float64": np.float64}.get(sub_desc[0], sub_desc[0])
        return np.asarray(list(v), dtype=dtype)
    return [_convert(x, sub_node, sub_desc, store) for x in v]


@pytest.fixture(scope="module")
def store() -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    s = get_typestore(Stores.LATEST)
    for name in CONTRACT_TYPES.values():
        s.register(get_types_from_msg(msgdefs.ament_msg_source(name), name))
    return s


@pytest.mark.parametrize("name", TYPES)
def test_random_messages_match_rclpy_and_rosbags(name: str, store: Any) -> None:
    from rclpy.serialization import deserialize_message

    cls = msg_class(name)
    encode = encoder(cls)
    rng = random.Random(f"cdr {name}")
    for _ in range(40):
        msg = random_message(cls, rng)
        data = encode(msg)
        assert isinstance(data, bytes)
        assert deserialize_message(data, cls) == msg
        assert data == bytes(store.serialize_cdr(to_rosbags(msg, name, store), name))
        decoded = store.deserialize_cdr(data, name)  # rosbags' decoder reads it too
        assert bytes(store.serialize_cdr(decoded, name)) == data


@pytest.mark.parametrize("name", TYPES)
def test_default_message_and_the_same_bytes_every_time(name: str) -> None:
    from rclpy.serialization import deserialize_message, serialize_message

    cls = msg_class(name)
    msg = cls()
    data = encoder(cls)(msg)
    assert data == encoder(cls)(cls()) and data[:4] == b"\x00\x01\x00\x00"
    ref = serialize_message(msg)  # rclpy's buffer is its size estimate: the payload, then slack
    assert len(ref) >= len(data) and deserialize_message(data, cls) == msg
    assert serializer(cls)[1] == "compiled"


def test_contract_layout_by_hand() -> None:
    """One message decoded by hand: where the alignment of each field puts it."""
    from std_msgs.msg import Header

    from flexarm_msgs.msg import TorqueCommand

    msg = TorqueCommand(header=Header(frame_id="base"), torque=[1.5, -2.0], safe_stop=True)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 9
    data = encoder(TorqueCommand)(msg)
    body = data[4:]
    assert struct.unpack_from("<iII", body, 0) == (7, 9, 5)
    assert body[12:17] == b"base\0"
    assert body[17:24] == bytes(7)  # float64 aligned to 8 from the payload's start
    assert struct.unpack_from("<2d?", body, 24) == (1.5, -2.0, True)
    assert len(body) == 41


def test_storage_other_than_rclpys_is_written_the_same() -> None:
    """Sequences as lists or numpy, fixed arrays as lists: the same bytes as rclpy's own types."""
    from sensor_msgs.msg import JointState

    from flexarm_msgs.msg import Strain

    a = JointState(name=["j1", "j2"], position=[0.25, 0.5])
    enc = encoder(JointState)
    ref = enc(a)
    b = JointState(name=["j1", "j2"])
    b._position = np.array([0.25, 0.5])  # bypassing the setter's conversion to array.array
    assert enc(b) == ref
    b._position = [0.25, 0.5]
    assert enc(b) == ref
    b._position = array.array("f", [0.25, 0.5])  # another type code: converted
    assert enc(b) == ref
    s = Strain()
    s.strain = [1.0, 2.0]
    ref = encoder(Strain)(s)
    s._strain = [1.0, 2.0]
    assert encoder(Strain)(s) == ref
    s._strain = np.array([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="array of 2"):
        encoder(Strain)(s)


def test_unsupported_field_keeps_rclpys_serializer() -> None:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Byte

    with pytest.raises(Unsupported, match="octet"):
        encoder(Byte)
    fn, name = serializer(Byte)
    assert name == "rclpy" and fn is serialize_message


def test_link_publishers_of_the_contract_use_the_compiled_encoder() -> None:
    from flexarm_launch.telemetry import LinkPublisher

    class Original:
        topic_name, qos_profile = "/t", None

    for name in [*CONTRACT_TYPES.values(), CLOCK_TYPE]:
        Original.msg_type = msg_class(name)
        pub = LinkPublisher(None, 0, Original)
        assert pub.serializer == "compiled", name
