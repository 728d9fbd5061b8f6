# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm replay BAG``: publish a recorded bag's messages again, with their recorded timing.

Usage::

    python -m flexarm_tools.replay BAG [--topics strain potentiometer | all] [--rate R]
        [--clock] [--namespace NS] [--bag-namespace NS] [--wait-for-subscribers N]
        [--wait-timeout S] [--settle S] [--lockstep TOPIC] [--lockstep-timeout S]
        [--time-offset S] [--ros-args ...]

Publishers: the graph's writers (``flexarm_sim.ros_common.data_qos``), reliable and transient
local: with ``--lockstep`` or ``--rate 0`` keep all with flow control, like the lockstep plant (a
slow keep-all reader, the recorder, slows the replay down instead of losing messages); on the
recorded timing keep last 1000, like a driver (nothing waits; the recorder counts what it loses).
Messages go out as the recorded serialized CDR (``Publisher.publish(bytes)``), never
deserialized, in log-time order (stable: equal times keep the recorded order). ``--rate``
scales the recorded timing (2 = twice as fast); ``--rate 0`` publishes as fast as
possible. Default topics: the sensor topics ``strain`` and ``potentiometer`` (what a
hardware driver publishes), so a recorded run can stand in for the hardware.

``--clock`` publishes ``rosgraph_msgs/Clock`` = the log time of each group of messages
with equal log time, before the group (the bag's own ``/clock`` is then not replayed).
``--namespace`` moves the topics from the recorded namespace (``--bag-namespace``,
default: detected from the contract topic names) to another.

Start: the replay waits until every replayed topic has at least
``--wait-for-subscribers`` subscriptions (default 1; 0: don't wait) for at most
``--wait-timeout`` s (then it exits 3 without publishing), then ``--settle`` s more.
``--lockstep TOPIC`` waits after each group until a message stamped at least that
group's time arrives on TOPIC, so a slow consumer loses nothing (exit 4 if none comes
within ``--lockstep-timeout`` s, default 30: the first UKF step may compile numba code).
For the hardware-swap run use ``--lockstep torque_command``: it paces ukf *and* smc
(with ``state_estimate`` the smc is not paced and drops estimates when it falls behind).
At the end it waits until the reliable publishers' data are acknowledged (5 s at most)
and exits 0.

``--time-offset S`` shifts every stamp by S seconds (may be negative): the header stamp
of every message whose type starts with a ``std_msgs/Header``, the ``/clock`` time
(replayed or ``--clock``) and the stamps ``--lockstep`` waits for, so a recorded run
plays like a driver whose clock started elsewhere (docs/design.md, "Driver clock").
The CDR bytes are patched in place (sec, nanosec after the encapsulation header), never
re-serialized. A shifted stamp outside [0, 2**31) s is refused before anything is
published (exit 1).
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import import_module
from pathlib import Path
from typing import Any

from . import bag, msgdefs
from .contract import CLOCK_TOPIC, CLOCK_TYPE, CONTRACT_TYPES, DEFAULT_NAMESPACE, SENSOR_TOPICS, join_topic

EXIT_BAG = 1
EXIT_NO_SUBSCRIBERS = 3
EXIT_LOCKSTEP_TIMEOUT = 4


def detect_namespace(topics: Sequence[str], default: str = DEFAULT_NAMESPACE) -> str:
    """Return the namespace most contract topics of a bag live in (``default`` if none)."""
    found = Counter(t.rsplit("/", 1)[0] or "/" for t in topics if t.rsplit("/", 1)[-1] in CONTRACT_TYPES)
    return found.most_common(1)[0][0] if found else default


def select_topics(
    bag_topics: Sequence[str], wanted: Sequence[str] | None, bag_ns: str, clock: bool
) -> list[str]:
    """Return the bag topics to replay for ``--topics`` entries (None: the sensor topics).

    An entry is ``all``, an absolute bag topic, or a name relative to ``bag_ns`` (or the
    last component of exactly one bag topic). Raises ``KeyError`` naming a missing entry.
    """
    wanted = list(SENSOR_TOPICS) if not wanted else list(wanted)
    out: list[str] = []
    for entry in wanted:
        if entry == "all":
            cands = list(bag_topics)
        elif entry in bag_topics:
            cands = [entry]
        elif join_topic(bag_ns, entry) in bag_topics:
            cands = [join_topic(bag_ns, entry)]
        else:
            cands = [t for t in bag_topics if t.rsplit("/", 1)[-1] == entry.strip("/")]
            if len(cands) != 1:
                raise KeyError(entry)
        out.extend(c for c in cands if c not in out)
    if clock:
        out = [t for t in out if t != CLOCK_TOPIC]
    return out


def remap(topic: str, bag_ns: str, namespace: str | None) -> str:
    """Move ``topic`` from ``bag_ns`` to ``namespace`` (None, or a topic outside: unchanged)."""
    if namespace is None or topic == CLOCK_TOPIC:
        return topic
    prefix = "/" + bag_ns.strip("/")
    if prefix != "/" and topic.startswith(prefix + "/"):
        return join_topic(namespace, topic[len(prefix) + 1 :])
    return topic


@dataclass
class Group:
    """Messages of one log time, in recorded order."""

    log_time: int
    messages: list[bag.RawMessage]


def group_by_time(messages: Sequence[bag.RawMessage]) -> list[Group]:
    """Group log-time-ordered messages into runs of equal log time."""
    groups: list[Group] = []
    for m in messages:
        if groups and groups[-1].log_time == m.log_time:
            groups[-1].messages.append(m)
        else:
            groups.append(Group(m.log_time, [m]))
    return groups


def release_times(groups: Sequence[Group], rate: float) -> list[float]:
    """Seconds after the start at which each group is published (all 0 for ``rate`` <= 0)."""
    if not groups or rate <= 0:
        return [0.0] * len(groups)
    t0 = groups[0].log_time
    return [(g.log_time - t0) / 1e9 / rate for g in groups]


def offset_ns(seconds: float) -> int:
    """``--time-offset`` in integer nanoseconds (rounded)."""
    return int(round(float(seconds) * 1e9))


def shift_stamp(data: bytes | memoryview, shift_ns: int) -> bytes:
    """Return CDR ``data`` with its leading ``builtin_interfaces/Time`` moved by ``shift_ns``.

    For types whose first field is a ``std_msgs/Header`` or a ``builtin_interfaces/Time``
    (``msgdefs.stamp_kind``). Raises ``ValueError`` if the result is negative, not below
    2**31 s, or the bytes hold no valid stamp.
    """
    import struct

    t = msgdefs.cdr_stamp_ns(data)
    if t is None:
        raise ValueError("no valid leading stamp")
    t += int(shift_ns)
    sec, nsec = divmod(t, 1_000_000_000)
    if t < 0 or sec >= 2**31:
        raise ValueError(f"shifted stamp {t * 1e-9:.9f} s is outside [0, 2**31) s")
    out = bytearray(data)
    little = bool(out[1] & 0x01)
    struct.pack_into("<iI" if little else ">iI", out, 4, sec, nsec)
    return bytes(out)


def clock_cdr(t_ns: int) -> bytes:
    """Serialized little-endian CDR of a ``rosgraph_msgs/Clock`` at ``t_ns``."""
    import struct

    return b"\x00\x01\x00\x00" + struct.pack("<iI", t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def parse_args(argv: Sequence[str]) -> tuple[argparse.Namespace, list[str]]:
    """Parse the command line; returns the options and the ROS arguments."""
    from .recorder import split_ros_args

    own, ros = split_ros_args(argv)
    p = argparse.ArgumentParser(prog="flexarm replay", description="Publish a recorded flexarm bag again.")
    p.add_argument("bag", type=Path, help="bag directory or .mcap file")
    p.add_argument("--topics", nargs="+", default=None, help="topics (default: strain potentiometer; 'all')")
    p.add_argument("--rate", type=float, default=1.0, help="time scale (default 1; 0 = as fast as possible)")
    p.add_argument("--clock", action="store_true", help="publish /clock from the recorded log times")
    p.add_argument(
        "--namespace", default=None, help="publish under this namespace instead of the recorded one"
    )
    p.add_argument(
        "--bag-namespace", default=None, help="namespace the bag was recorded in (default: detect)"
    )
    p.add_argument("--wait-for-subscribers", type=int, default=1, help="subscriptions per topic to wait for")
    p.add_argument("--wait-timeout", type=float, default=10.0, help="s to wait for them (default 10)")
    p.add_argument("--settle", type=float, default=0.2, help="s to wait once they are there (default 0.2)")
    p.add_argument("--lockstep", default=None, help="wait after each group for an echo on this topic")
    p.add_argument(
        "--lockstep-timeout", type=float, default=30.0, help="s to wait for each echo (default 30)"
    )
    p.add_argument(
        "--time-offset",
        type=float,
        default=0.0,
        metavar="S",
        help="shift every stamp (headers, /clock) by S seconds (default 0)",
    )
    return p.parse_args(own), ros


def main(argv: Sequence[str] | None = None) -> int:
    """Replay a bag; returns 0, or EXIT_BAG / EXIT_NO_SUBSCRIBERS / EXIT_LOCKSTEP_TIMEOUT."""
    a, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        scan = bag.scan(a.bag)
    except (bag.BagError, OSError) as exc:
        print(f"flexarm replay: {exc}", file=sys.stderr)
        return EXIT_BAG
    types = {ch.topic: scan.msgtype(ch.id) for ch in scan.channels.values()}
    bag_ns = a.bag_namespace or detect_namespace(list(types))
    try:
        topics = select_topics(list(types), a.topics, bag_ns, a.clock)
    except KeyError as exc:
        print(
            f"flexarm replay: topic {exc} not in the bag (has: {', '.join(sorted(types))})", file=sys.stderr
        )
        return EXIT_BAG
    wanted = set(topics)
    msgs = sorted((m for m in scan.messages if m.topic in wanted), key=lambda m: m.log_time)
    shift = offset_ns(a.time_offset)
    if shift:
        try:
            msgs = shift_messages(msgs, types, shift)
        except ValueError as exc:
            print(f"flexarm replay: --time-offset {a.time_offset:g}: {exc}", file=sys.stderr)
            return EXIT_BAG
    groups = group_by_time(msgs)
    out_ns = a.namespace
    return _replay(a, ros_args, {t: (remap(t, bag_ns, out_ns), types[t]) for t in topics}, groups, bag_ns)


def shift_messages(
    msgs: Sequence[bag.RawMessage], types: dict[str, str], shift_ns: int
) -> list[bag.RawMessage]:
    """Messages with stamps and log times moved by ``shift_ns`` (stamped types; others: log time only)."""
    import dataclasses

    stamped = {t: msgdefs.stamp_kind(typ) is not None for t, typ in types.items()}
    out = []
    for m in msgs:
        data = shift_stamp(m.data, shift_ns) if stamped.get(m.topic) else m.data
        if m.log_time + shift_ns < 0:
            raise ValueError(f"shifted log time {(m.log_time + shift_ns) * 1e-9:.9f} s is negative")
        out.append(dataclasses.replace(m, data=data, log_time=m.log_time + shift_ns))
    return out


def _message_class(msgtype: str) -> Any:
    pkg, name = msgdefs.split_type(msgtype)
    return getattr(import_module(f"{pkg}.msg"), name)


def _replay(
    a: argparse.Namespace,
    ros_args: list[str],
    routes: dict[str, tuple[str, str]],
    groups: list[Group],
    bag_ns: str,
) -> int:
    import signal

    import rclpy
    from flexarm_sim.ros_common import data_publisher
    from rclpy.duration import Duration
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init(args=["flexarm_replay", *ros_args])
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    node = rclpy.create_node("flexarm_replay")
    # the graph's writers (data_qos, transient local: matches volatile and transient-local readers):
    # paced (--lockstep) or as fast as possible (--rate 0) like the lockstep plant, keep all with flow
    # control (a slow recorder slows the replay); on the recorded timing like a driver, keep last 1000
    mode = "lockstep" if a.lockstep or a.rate <= 0 else "realtime"
    # volatile: compatible with any echo publisher; the start waits until the echo's publisher is
    # matched too (below), so the first echo (e.g. torque_command(0)) is not lost to discovery
    echo_qos = QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
    log = node.get_logger()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=_spin, args=(executor,), daemon=True)
    code = 0
    try:
        pubs = {
            src: data_publisher(node, _message_class(typ), dst, mode) for src, (dst, typ) in routes.items()
        }
        clock_pub = data_publisher(node, _message_class(CLOCK_TYPE), CLOCK_TOPIC, mode) if a.clock else None
        echo = _Echo()
        if a.lockstep:
            target = remap(join_topic(bag_ns, a.lockstep), bag_ns, a.namespace)
            typ = CONTRACT_TYPES.get(a.lockstep.rsplit("/", 1)[-1], "flexarm_msgs/msg/StateEstimate")
            echo_sub = node.create_subscription(
                _message_class(typ), target, echo.callback, echo_qos, raw=True
            )
        spinner.start()
        waited = [p for p in pubs.values()] + ([clock_pub] if clock_pub is not None else [])
        if a.wait_for_subscribers > 0:
            deadline = time.monotonic() + a.wait_timeout

            def unmatched() -> bool:
                if any(p.get_subscription_count() < a.wait_for_subscribers for p in waited):
                    return True
                return bool(a.lockstep) and echo_sub.get_publisher_count() < 1  # the echo's source too

            while rclpy.ok() and unmatched():
                if time.monotonic() > deadline:
                    missing = [
                        p.topic_name for p in waited if p.get_subscription_count() < a.wait_for_subscribers
                    ]
                    log.error(f"no subscriber within {a.wait_timeout} s on: {', '.join(missing)}")
                    return EXIT_NO_SUBSCRIBERS
                time.sleep(0.01)
            time.sleep(max(0.0, a.settle))
        names = ", ".join(f"{src} -> {dst}" if src != dst else src for src, (dst, _) in routes.items())
        n_msgs = sum(len(g.messages) for g in groups)
        log.info(f"replaying {n_msgs} messages ({len(groups)} stamps) at rate {a.rate:g}: {names}")
        rel = release_times(groups, a.rate)
        start = time.monotonic()
        sent = 0
        for g, at in zip(groups, rel, strict=True):
            if not rclpy.ok():
                break
            delay = start + at - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if clock_pub is not None:
                clock_pub.publish(clock_cdr(g.log_time))
            for m in g.messages:
                pubs[m.topic].publish(m.data)
                sent += 1
            if a.lockstep and not echo.wait_for(g.log_time, a.lockstep_timeout):
                log.error(f"no {a.lockstep} stamped >= {g.log_time} ns within {a.lockstep_timeout} s")
                code = EXIT_LOCKSTEP_TIMEOUT
                break
        for p in waited:
            p.wait_for_all_acked(Duration(seconds=5))
        elapsed = time.monotonic() - start
        print(f"[flexarm_replay] published {sent} messages in {elapsed:.3f} s", file=sys.stderr, flush=True)
        return code
    finally:
        rclpy.try_shutdown()
        if spinner.is_alive():
            spinner.join(timeout=2.0)
        executor.shutdown()
        node.destroy_node()


def _spin(executor: Any) -> None:
    from rclpy.executors import ExternalShutdownException

    try:
        executor.spin()
    except (ExternalShutdownException, KeyboardInterrupt):
        pass
    except Exception:  # noqa: BLE001 (context shut down by the main thread)
        pass


class _Echo:
    """Highest stamp seen on the lockstep topic."""

    def __init__(self) -> None:
        self.latest = -1
        self.cond = threading.Condition()

    def callback(self, data: bytes) -> None:
        t = msgdefs.cdr_stamp_ns(data)
        if t is None:
            return
        with self.cond:
            if t > self.latest:
                self.latest = t
                self.cond.notify_all()

    def wait_for(self, t_ns: int, timeout: float) -> bool:
        with self.cond:
            return self.cond.wait_for(lambda: self.latest >= t_ns, timeout=timeout)


if __name__ == "__main__":
    sys.exit(main())
