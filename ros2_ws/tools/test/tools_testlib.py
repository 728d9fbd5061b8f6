# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Helpers of the flexarm_tools tests: exact CDR of rclpy messages, synthetic run bags."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from flexarm_tools import bag, msgdefs
from flexarm_tools.bagwriter import BagWriter
from flexarm_tools.contract import CLOCK_TYPE, CONTRACT_TYPES

DATA_QOS = {
    "history": "keep_last",
    "depth": 100,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": {"sec": 0, "nsec": 0},
    "lifespan": {"sec": 0, "nsec": 0},
    "liveliness": "automatic",
    "liveliness_lease_duration": {"sec": 0, "nsec": 0},
    "avoid_ros_namespace_conventions": False,
}

ALL_TYPES = [*CONTRACT_TYPES.values(), CLOCK_TYPE]
TEST_DIR = Path(__file__).resolve().parent
_STORE = None


def store() -> Any:
    """A rosbags typestore of every contract type (built from the ament .msg files)."""
    global _STORE
    if _STORE is None:
        _STORE = bag.typestore_for(bag.Schema(0, t, "ros2msg", msgdefs.full_definition(t)) for t in ALL_TYPES)
    return _STORE


def type_name(msg: Any) -> str:
    """``pkg/msg/Type`` of an rclpy message."""
    return f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"


def exact_cdr(msg: Any) -> bytes:
    """CDR of an rclpy message with its exact length (as DDS delivers it).

    ``rclpy.serialization.serialize_message`` appends up to 8 uninitialised bytes; the
    message is decoded and re-encoded by rosbags, which writes the exact size.
    """
    from rclpy.serialization import serialize_message

    t = type_name(msg)
    return bytes(store().serialize_cdr(bag.decode_cdr(store(), serialize_message(msg), t), t))


def stamp(t_ns: int) -> Any:
    """builtin_interfaces/Time of ``t_ns``."""
    from builtin_interfaces.msg import Time

    return Time(sec=int(t_ns) // 1_000_000_000, nanosec=int(t_ns) % 1_000_000_000)


@dataclass
class SyntheticRun:
    """Arrays of a designed run (k = 0..n-1, dt = 1 ms) from which the bag is written."""

    t_ns: np.ndarray
    ref: np.ndarray
    gt_tip: np.ndarray
    est_tip: np.ndarray
    r: np.ndarray
    nis: np.ndarray
    torque: np.ndarray
    hold: np.ndarray
    k_impact: int
    k_detect: int
    line_d: float = 0.5


def design_run(n: int = 2000, k_impact: int = 1000, k_detect: int = 1003) -> SyntheticRun:
    """A straight-line run X + Y = 0.5 with a known tracking error, an impact and a hold."""
    t = np.arange(n) * 1e-3
    s = np.clip(t / 2.0, 0.0, 1.0)
    line = np.stack([0.5 * (1 - s), 0.5 * s], axis=1)
    gt = line + np.stack([0.002 * np.sin(7 * t), 0.001 * np.cos(5 * t)], axis=1)
    est = gt + 1e-4
    hold = est[k_detect].copy()
    ref = line.copy()
    ref[k_detect:] = hold
    after = t[k_impact:] - t[k_impact]
    wobble = 0.01 * np.exp(-after / 0.1)
    gt[k_impact:] = hold + np.stack([wobble * np.cos(40 * after), wobble * np.sin(40 * after)], axis=1)
    est[k_impact:] = gt[k_impact:] + 1e-4
    r = np.full(n, 1e-9)
    r[k_impact + 1 : k_impact + 12] = 1e-5
    nis = np.full(n, 3.0)
    nis[k_impact + 1 : k_impact + 6] = 80.0
    torque = np.stack([0.1 * np.sin(t), -0.05 * np.cos(3 * t)], axis=1)
    torque[(3 * n) // 4] = [0.7, -0.4]
    return SyntheticRun(
        (np.arange(n) * 1_000_000).astype(np.int64), ref, gt, est, r, nis, torque, hold, k_impact, k_detect
    )


def write_run_bag(
    path: Path,
    run: SyntheticRun,
    *,
    namespace: str = "/flexarm",
    ground_truth: bool = True,
    reference: bool = True,
    collision: bool = True,
    chunk_size: int = 32 * 1024,
) -> Path:
    """Write the messages of ``run`` as a recorder would (log_time = stamps)."""
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from flexarm_msgs.msg import (
        ArmState,
        CollisionEvent,
        ControllerStatus,
        StateEstimate,
        Strain,
        TorqueCommand,
    )

    topics = {f"{namespace}/{k}": t for k, t in CONTRACT_TYPES.items()}
    topics["/clock"] = CLOCK_TYPE
    if not ground_truth:
        del topics[f"{namespace}/ground_truth"]
    if not reference:
        del topics[f"{namespace}/reference"]
    with BagWriter(path, chunk_size=chunk_size) as w:
        for name, typ in topics.items():
            w.add_topic(name, typ, offered_qos_profiles=[DATA_QOS])

        def put(key: str, msg: Any, t: int) -> None:
            name = "/clock" if key == "clock" else f"{namespace}/{key}"
            if name in topics:
                w.write(name, exact_cdr(msg), t, t + 50_000)

        for k, t in enumerate(run.t_ns):
            st = stamp(t)
            ck = Clock()
            ck.clock = st
            put("clock", ck, t)
            s = Strain()
            s.header.stamp = st
            s.strain = [1e-5 * math.sin(k), 0.0]
            put("strain", s, t)
            p = JointState()
            p.header.stamp = st
            p.name = ["joint1", "joint2"]
            p.position = [0.6, -0.72]
            p.effort = [] if k == 0 else list(run.torque[k - 1])
            put("potentiometer", p, t)
            g = ArmState()
            g.header.stamp = st
            g.state = [0.0] * 12
            g.modes = 2
            g.tip.x, g.tip.y = float(run.gt_tip[k, 0]), float(run.gt_tip[k, 1])
            g.applied_torque = list(run.torque[k - 1]) if k else [0.0, 0.0]
            g.collision_applied = k == run.k_impact
            put("ground_truth", g, t)
            e = StateEstimate()
            e.header.stamp = st
            e.state = [0.0] * 12
            e.covariance_diagonal = [1e-6] * 12
            e.tip.x, e.tip.y = float(run.est_tip[k, 0]), float(run.est_tip[k, 1])
            e.residual_r = float(run.r[k])
            e.nis = float(run.nis[k])
            e.detector = "paper"
            e.threshold = 1e-7
            e.detector_fired = bool(run.r[k] > 1e-7)
            put("state_estimate", e, t)
            if collision and k == run.k_detect:
                c = CollisionEvent()
                c.header.stamp = st
                c.method = "paper"
                c.statistic = float(run.r[k])
                c.threshold = 1e-7
                c.link = 1
                c.position = math.nan
                c.impulse = math.nan
                c.estimated_time = st
                put("collision", c, t)
            tc = TorqueCommand()
            tc.header.stamp = st
            tc.torque = list(run.torque[k])
            put("torque_command", tc, t)
            ref = PointStamped()
            ref.header.stamp = st
            ref.header.frame_id = "base"
            ref.point.x, ref.point.y = float(run.ref[k, 0]), float(run.ref[k, 1])
            put("reference", ref, t)
            cs = ControllerStatus()
            cs.header.stamp = st
            suspended = collision and k >= run.k_detect
            cs.mode = "SUSPENDED" if suspended else "TRACKING"
            hx, hy = run.hold if suspended else (math.nan, math.nan)
            cs.hold_position.x, cs.hold_position.y = float(hx), float(hy)
            put("controller_status", cs, t)
    return path
