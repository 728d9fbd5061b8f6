# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The sensor data of a bag of any driver, as the ukf node receives it (no ROS needed; issue #24).

:func:`read_bag` reads ``strain``, ``potentiometer`` (effort: the torque applied over
[t_{k-1}, t_k)) and ``torque_command`` (for drivers that leave ``effort`` empty), rejects and counts
malformed messages as the ukf node does, and refuses (:class:`BagDataError`, naming the bag and
why) a bag with a collision event, with contact in its ground truth (simulated runs), or without
sensor data: ``flexarm calibrate`` and ``flexarm identify`` need collision-free recordings.
Stamps may have any clock origin. :meth:`BagSensorData.samples` pairs the halves by stamp into
per-sample outputs and applied torques.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

__all__ = ["BagDataError", "BagSensorData", "JOINT_NAMES", "read_bag"]

#: Joint order of ``potentiometer`` (flexarm_sim.ros_common.JOINT_NAMES, without importing rclpy).
JOINT_NAMES = ("joint1", "joint2")
#: Contract keys (last topic component) read from a bag.
READ_KEYS = ("strain", "potentiometer", "torque_command", "ground_truth", "collision")
SENSOR_KEYS = ("strain", "potentiometer")
#: Kinds of the message sequence of :class:`BagSensorData`.
_STRAIN, _POT, _CMD = 0, 1, 2
#: Two stamps closer than this (ns) are one sample (the interface's grid tolerance).
SAME_SAMPLE_NS = 1_000


class BagDataError(ValueError):
    """A bag cannot be used; the message names the bag and says why."""


@dataclass
class BagSensorData:
    """The sensor data of one bag, in the order the ukf node would receive it (stamps in ns).

    ``seq_kind``/``seq_index``: the accepted messages in bag (log-time) order, as indices into the
    per-topic arrays. ``effort`` rows are NaN where the message's effort was empty (unknown).
    """

    path: Path
    strain_t: np.ndarray
    strain: np.ndarray
    pot_t: np.ndarray
    theta: np.ndarray
    effort: np.ndarray
    cmd_t: np.ndarray
    cmd: np.ndarray
    cmd_safe: np.ndarray
    seq_kind: np.ndarray
    seq_index: np.ndarray
    rejected: dict[str, int] = field(default_factory=dict)
    scenario: dict[str, Any] | None = None

    def samples(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per sample k with both halves: stamps (ns), y (K, 4) = strain y1, y2, θ1, θ2, applied (K, 2).

        ``applied[k]``: the torque over [t_{k-1}, t_k): the potentiometer's effort, else (a
        driver that leaves it empty) the newest non-safe-stop ``torque_command`` stamped at or
        before t_{k-1} (zero before the first). Row 0 is before the first sample: its effort,
        else zero.
        """
        s_idx = {int(t): i for i, t in enumerate(self.strain_t)}
        rows = [(int(t), s_idx[int(t)], j) for j, t in enumerate(self.pot_t) if int(t) in s_idx]
        rows.sort()
        t = np.array([r[0] for r in rows], dtype=np.int64)
        y = np.array([[*self.strain[i], *self.theta[j]] for _, i, j in rows], dtype=float).reshape(-1, 4)
        applied = np.array([self.effort[j] for _, _, j in rows], dtype=float).reshape(-1, 2)
        unknown = ~np.isfinite(applied).all(axis=1)
        if unknown.any():
            ok = ~self.cmd_safe
            ct, cf = self.cmd_t[ok], self.cmd[ok]
            order = np.argsort(ct, kind="stable")
            ct, cf = ct[order], cf[order]
            for k in np.flatnonzero(unknown):
                if k == 0:
                    applied[k] = 0.0
                    continue
                i = int(np.searchsorted(ct, t[k - 1] + SAME_SAMPLE_NS, side="right")) - 1
                applied[k] = cf[i] if i >= 0 else 0.0
        return t, y, applied

    def sample_period_ns(self) -> int:
        """Median spacing of the strain stamps (ns); 0 with fewer than two distinct stamps."""
        t = np.unique(self.strain_t)
        return int(np.median(np.diff(t))) if len(t) >= 2 else 0


def _fail(path: Path | str, why: str) -> BagDataError:
    return BagDataError(f"{path}: {why}")


def _select_topics(path: Path, types: dict[str, str], namespace: str | None) -> dict[str, str]:
    """``{contract key: topic}`` of the keys in READ_KEYS that the bag has (one topic per key)."""
    from flexarm_tools.rundata import topic_key

    prefix = None if namespace is None else "/" + namespace.strip("/") + "/"
    out: dict[str, str] = {}
    for topic in sorted(types):
        key = topic_key(topic)
        if key not in READ_KEYS or (prefix is not None and not topic.startswith(prefix)):
            continue
        if key in out:
            raise _fail(path, f"topics {out[key]} and {topic} both hold '{key}': choose one with --namespace")
        out[key] = topic
    return out


def _vector(v: Any, n: int) -> np.ndarray | None:
    """``v`` as n finite float64s, else None (the ukf node's ``finite_vector``)."""
    try:
        a = np.asarray(v, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (n,) and bool(np.all(np.isfinite(a))) else None


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def read_bag(path: str | Path, namespace: str | None = None) -> BagSensorData:
    """Read and check one bag (module docstring, steps 1-2); BagDataError names the bag and why."""
    from flexarm_tools import bag
    from flexarm_tools.run_metadata import read_run_metadata

    p = Path(path)
    if not p.exists():
        raise _fail(p, "no such bag (a rosbag2 directory or an .mcap file)")
    try:
        types = bag.topic_types(p)
    except (bag.BagError, OSError, ValueError) as exc:
        raise _fail(p, f"not a readable bag: {exc}") from None
    topics = _select_topics(p, types, namespace)
    missing = [k for k in SENSOR_KEYS if k not in topics]
    if missing:
        raise _fail(
            p,
            "no sensor data: no "
            + " and no ".join(f"'{k}' topic" for k in missing)
            + f" (topics: {', '.join(sorted(types)) or 'none'})",
        )
    key_of = {t: k for k, t in topics.items()}
    cols: dict[str, list[Any]] = {"strain_t": [], "strain": [], "pot_t": [], "theta": [], "effort": []}
    cols.update(cmd_t=[], cmd=[], cmd_safe=[], kind=[], index=[])
    rejected: dict[str, int] = {}
    events: list[tuple[int, str]] = []
    contact: list[tuple[int, float, bool]] = []
    t_first: int | None = None
    try:
        for m, msg in bag.read_decoded(p, topics=list(topics.values())):
            key = key_of[m.topic]
            if key == "collision":
                events.append((_stamp(msg), str(msg.method)))
            elif key == "ground_truth":
                f = float(getattr(msg, "contact_force", 0.0))
                hit = bool(msg.collision_applied)
                if hit or f > 0.0:
                    contact.append((_stamp(msg), f, hit))
            elif key == "strain":
                y = _vector(msg.strain, 2)
                if y is None:
                    rejected["strain"] = rejected.get("strain", 0) + 1
                    continue
                t = _stamp(msg)
                t_first = t if t_first is None else min(t_first, t)
                cols["strain_t"].append(t)
                cols["strain"].append(y)
                cols["kind"].append(_STRAIN)
                cols["index"].append(len(cols["strain_t"]) - 1)
            elif key == "potentiometer":
                names = list(msg.name)
                theta = _vector(msg.position, 2)
                effort = _vector(msg.effort, 2) if len(msg.effort) else np.full(2, np.nan)
                if sorted(names) != sorted(JOINT_NAMES) or len(names) != 2 or theta is None or effort is None:
                    rejected["potentiometer"] = rejected.get("potentiometer", 0) + 1
                    continue
                order = [names.index(j) for j in JOINT_NAMES]
                cols["pot_t"].append(_stamp(msg))
                cols["theta"].append(theta[order])
                cols["effort"].append(effort[order])
                cols["kind"].append(_POT)
                cols["index"].append(len(cols["pot_t"]) - 1)
            elif key == "torque_command":
                f = _vector(msg.torque, 2)
                if f is None:
                    rejected["torque_command"] = rejected.get("torque_command", 0) + 1
                    continue
                cols["cmd_t"].append(_stamp(msg))
                cols["cmd"].append(f)
                cols["cmd_safe"].append(bool(getattr(msg, "safe_stop", False)))
                cols["kind"].append(_CMD)
                cols["index"].append(len(cols["cmd_t"]) - 1)
    except (bag.BagError, OSError, ValueError, KeyError) as exc:
        raise _fail(p, f"cannot decode the bag: {type(exc).__name__}: {exc}") from None
    origin = t_first if t_first is not None else 0

    def rel(t: int) -> str:
        return f"{(t - origin) * 1e-9:.3f} s after the first sample"

    if events:
        t, method = min(events)
        raise _fail(
            p,
            f"refused: {len(events)} collision event(s) on {topics['collision']} (the first {rel(t)}, "
            f"method {method}); calibration and identification need collision-free recordings",
        )
    if contact:
        t, _f, _hit = min(contact)
        fmax = max(c[1] for c in contact)
        applied = sum(1 for c in contact if c[2])
        raise _fail(
            p,
            f"refused: its ground truth shows contact ({len(contact)} sample(s) from {rel(t)}: "
            f"contact_force up to {fmax:.4g} N, collision_applied in {applied}); "
            "calibration and identification need collision-free recordings",
        )
    n_s, n_p = len(cols["strain_t"]), len(cols["pot_t"])
    if n_s == 0 or n_p == 0:
        raise _fail(
            p,
            f"no sensor data: {n_s} usable message(s) on {topics['strain']}, "
            f"{n_p} on {topics['potentiometer']}" + (f" (rejected: {rejected})" if rejected else ""),
        )
    try:
        scenario = read_run_metadata(p).get("scenario")
    except (OSError, ValueError, yaml.YAMLError):
        scenario = None

    def arr(name: str, shape: tuple[int, ...], dtype: Any = float) -> np.ndarray:
        return np.asarray(cols[name], dtype=dtype).reshape(shape)

    return BagSensorData(
        path=p,
        strain_t=arr("strain_t", (n_s,), np.int64),
        strain=arr("strain", (n_s, 2)),
        pot_t=arr("pot_t", (n_p,), np.int64),
        theta=arr("theta", (n_p, 2)),
        effort=arr("effort", (n_p, 2)),
        cmd_t=arr("cmd_t", (len(cols["cmd_t"]),), np.int64),
        cmd=arr("cmd", (len(cols["cmd_t"]), 2)),
        cmd_safe=arr("cmd_safe", (len(cols["cmd_t"]),), bool),
        seq_kind=arr("kind", (len(cols["kind"]),), np.int8),
        seq_index=arr("index", (len(cols["kind"]),), np.int64),
        rejected=rejected,
        scenario=scenario if isinstance(scenario, dict) else None,
    )
