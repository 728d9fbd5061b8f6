# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Shared ROS glue of the flexarm nodes: QoS, topic names, stamps, the node base class.

This is adapter code (it imports rclpy); the algorithms live in the ``core``
packages. Every node of the graph uses these helpers so the topic contract of
``docs/design.md`` is spelled in one place. A node process's start, spin loop and end
(SIGINT / SIGTERM) are in ``node_process.py``.
"""

from __future__ import annotations

import array
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flexarm_sim import exit_codes
from flexarm_sim.node_process import STOP_SIGNALLED

#: History depth of the keep-last data profiles: 1 s of samples at 1 kHz.
DATA_DEPTH = 1000

#: QoS of every data-topic *subscription* (the nodes', the tools') and of every writer in
#: realtime: reliable, keep last 1000, transient local.
#: Transient local closes the start-up race of discovery: a reader matched a moment
#: after the writer published (e.g. the plant's command subscription seeing the smc's
#: writer before the smc's writer sees it) still receives the writer's last samples,
#: so sample k = 0 and its command are never lost in lockstep. Readers with volatile
#: durability (e.g. other tools) stay compatible.
#: A keep-last reader acknowledges what it stores and drops its own oldest unread sample: it never
#: holds a writer back, so the loop's own readers never slow the loop (see :func:`data_qos`).
DATA_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=DATA_DEPTH,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Writers in lockstep: reliable, keep all, transient local (flow control, see :func:`data_qos`).
LOCKSTEP_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_ALL,
    depth=DATA_DEPTH,  # ignored by keep all (Fast DDS's resource limit, 5000 samples, applies)
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: History of the writers of a node that is not told the timing mode (ukf, smc; see :func:`data_qos`).
REACTIVE_DEPTH = 10_000
REACTIVE_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=REACTIVE_DEPTH,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: How long a :class:`DataPublisher` waits, before it is destroyed, for its samples to be acknowledged.
ACK_WAIT_S = 10.0
#: A :class:`DataPublisher` held back by a reader warns after this many seconds, then every
#: FLOW_LOG_PERIOD_S.
FLOW_WARN_AFTER_S = 1.0
#: A keep-last writer's write the middleware refuses is retried this long (s), then dropped.
REFUSED_RETRY_S = 0.005
FLOW_LOG_PERIOD_S = 5.0


def data_qos(mode: str | None) -> QoSProfile:
    """QoS of a data-topic *writer* in timing ``mode`` (``"lockstep"``, ``"realtime"``, None: not known).

    Every profile is reliable and transient local, so every reader of :data:`DATA_QOS` (and any
    volatile or best-effort one) matches every writer in both modes. Measured with rmw_fastrtps_cpp
    9.3.3 / Fast DDS 3.2 (a reliable keep-all reader, like the recorder's, that takes nothing while
    12000 samples are written as fast as possible):

    * keep-all writer: the reader's history takes 5000 samples and the writer's 5000 more (Fast DDS's
      default ``max_samples``; rmw exposes no resource limit and ignores the depth); from then on each
      write blocks 100 ms (``max_blocking_time``) and fails with ``RCLError: ... cannot publish data``:
      that sample is not sent (it takes no sequence number). What was written is never lost.
    * keep-last N writer: never blocks; once the reader's 5000 and the writer's N are full, the writer
      drops its oldest unacknowledged sample: lost for that reader (a sequence gap the recorder counts).
      Now and then, written as fast as possible to a reader that takes nothing, a write is refused
      for a moment ("cannot publish data"; retried, it went out 0.26 ms later): see DataPublisher.
    * keep-last reader: never blocks any writer; it keeps its own last N.

    Hence:

    * ``"lockstep"`` (the plant, which paces the loop): :data:`LOCKSTEP_QOS`, keep all. Its
      :class:`DataPublisher` retries the failed write, so a keep-all reader 10000 samples behind
      holds the plant until it takes samples again: the loop slows down, nothing is lost.
    * ``"realtime"``: :data:`DATA_QOS`, keep last 1000: nothing may wait; what a slow reader loses
      is counted by the recorder (sequence gaps).
    * ``None``: :data:`REACTIVE_QOS`, keep last 10000, for the ukf and smc, which publish only in
      answer to the plant's samples and are not told the mode. It never blocks (realtime-safe), and
      in lockstep it holds what the plant's flow control can leave behind: a keep-all reader is at
      most 10000 plant samples behind, plus 2000 between its own topics (the recorder's DRAIN_MAX),
      of which its own history holds 5000.
    """
    if mode == "lockstep":
        return LOCKSTEP_QOS
    if mode == "realtime":
        return DATA_QOS
    if mode is None:
        return REACTIVE_QOS
    raise ValueError(f"unknown timing mode {mode!r} (lockstep, realtime or None)")


class DataPublisher(Publisher):
    """Publisher of a data topic: flow control for keep-all writers; acknowledged before it goes.

    ``publish``: when a keep-all writer's history is full of samples a reliable reader has not
    acknowledged, the write fails after 100 ms (:func:`data_qos`); it is retried until the sample
    goes out, with a warning after :data:`FLOW_WARN_AFTER_S` s of waiting and then every
    :data:`FLOW_LOG_PERIOD_S` s: the caller (the lockstep loop) waits for the reader. A keep-last
    writer's refused write is retried for :data:`REFUSED_RETRY_S` only, then dropped and counted
    (:meth:`_retry_refused`). Any other failure is raised.
    ``destroy``: first waits up to :data:`ACK_WAIT_S` s until the reliable readers acknowledged every
    sample, so that a node ending by itself (the plant after its last sample) does not take its last
    samples with it; once the context is shut down (SIGINT) there is no waiting. Measured: with
    nothing outstanding that takes up to Fast DDS's heartbeat period (3 s) for a keep-all writer.
    Both wait in short slices and release the GIL in between: rclpy holds it during a blocked
    write or ``wait_for_all_acked``, and in a composed process (``flexarm launch --compose``) the
    middleware's delivery threads need it too; one long wait there stalled the repairs a paused
    recorder needed until every wait had timed out (the samples were then lost, uncounted).
    Create it with :func:`data_publisher`.
    """

    #: seconds the writes of this publisher waited for a reader, in total
    flow_wait_s = 0.0
    #: keep-last writes the middleware refused for :data:`REFUSED_RETRY_S` (dropped samples)
    dropped = 0

    def publish(self, msg: Any) -> None:
        """Publish ``msg``; a keep-all writer held back by a reader waits (see the class)."""
        self._flexarm_published = True
        if self._try_publish(msg):
            return
        if self.qos_profile.history != HistoryPolicy.KEEP_ALL:
            self._retry_refused(msg)
            return
        t0 = time.monotonic()
        next_log = t0 + FLOW_WARN_AFTER_S
        from rclpy.logging import get_logger

        while True:
            tried = time.monotonic()
            if self._try_publish(msg):
                break
            if STOP_SIGNALLED.is_set():  # the process is stopping: the sample is dropped
                return
            now = time.monotonic()
            # let other threads have the GIL (held during the try): in a composed process the
            # middleware's own threads may need it to deliver what frees the writer's history
            time.sleep(0.01 if now - tried < 0.01 else 0.001)
            if now >= next_log:
                next_log = now + FLOW_LOG_PERIOD_S
                get_logger("flexarm.flow_control").warning(
                    f"{self.topic_name}: a reliable keep-all reader (the recorder?) has not taken "
                    f"samples for {now - t0:.1f} s; the writer waits for it"
                )
        self.flow_wait_s += time.monotonic() - t0

    def _try_publish(self, msg: Any) -> bool:
        """One write: True if it went out, False if the middleware refused it (the callers retry).

        Refused: "cannot publish data" with the context still up. Any other failure is raised.
        """
        try:
            super().publish(msg)
            return True
        except Exception as exc:  # noqa: BLE001 (RCLError: only the refusal is the callers')
            if "cannot publish data" in str(exc) and _context_ok(self):
                return False
            raise

    def _retry_refused(self, msg: Any) -> None:
        """A keep-last write the middleware refused: retried for :data:`REFUSED_RETRY_S`, then dropped.

        A keep-last writer never waits for a reader, but Fast DDS refuses a write now and then when
        a reader has stopped taking and samples are written as fast as possible (about one run in
        five of ``tests/faults/test_under_load.py``'s 12000 samples per topic). Raising there ended
        the node; the sample goes out a moment later instead, or is dropped, counted in
        :attr:`dropped` and logged (a drop takes no sequence number: the recorder cannot see it).
        """
        end = time.monotonic() + REFUSED_RETRY_S
        while not STOP_SIGNALLED.is_set():
            time.sleep(0.0001)
            if self._try_publish(msg):
                return
            if time.monotonic() >= end:
                break
        self.dropped += 1
        from rclpy.logging import get_logger

        get_logger("flexarm.flow_control").warning(
            f"{self.topic_name}: the middleware refused a sample for {REFUSED_RETRY_S * 1e3:.0f} ms "
            f"(a keep-last writer: nothing waits); dropped ({self.dropped} so far)"
        )

    def destroy(self) -> None:
        """Wait (bounded) until every sample is acknowledged, then destroy the publisher."""
        published = getattr(self, "_flexarm_published", True)  # False: never published (nothing to wait for)
        if (
            published
            and self.qos_profile.reliability == ReliabilityPolicy.RELIABLE
            and _context_ok(self)
            and not STOP_SIGNALLED.is_set()
        ):
            from rclpy.duration import Duration

            # short waits with the GIL released in between (see publish), ACK_WAIT_S in all
            end = time.monotonic() + ACK_WAIT_S
            try:
                while not self.wait_for_all_acked(Duration(nanoseconds=50_000_000)):
                    if time.monotonic() >= end or not _context_ok(self) or STOP_SIGNALLED.is_set():
                        break
                    time.sleep(0.002)
            except Exception:  # noqa: BLE001 (the context went away meanwhile)
                pass
        super().destroy()


def _context_ok(pub: Publisher) -> bool:
    """True while the publisher's context is valid (a publish or wait can still succeed)."""
    ctx = getattr(pub, "_flexarm_context", None)
    return bool(ctx is None or ctx.ok())


def data_publisher(
    node: Node, msg_type: Any, topic: str, mode: str | None = None, qos: QoSProfile | None = None
) -> DataPublisher:
    """Create the :class:`DataPublisher` of a data topic with the QoS of :func:`data_qos` ``(mode)``.

    ``qos``: that profile instead (the loop container's telemetry process gives its writers the
    QoS of the node publishers they stand in for).
    """
    pub = node.create_publisher(
        msg_type, topic, data_qos(mode) if qos is None else qos, publisher_class=DataPublisher
    )
    pub._flexarm_context = node.context  # noqa: SLF001 (read by _context_ok)
    pub._flexarm_published = False  # noqa: SLF001 (read by destroy: no acknowledgement to wait for)
    return pub


#: Topic names of the contract, relative to the graph namespace (default ``/flexarm``).
TOPICS: dict[str, str] = {
    "strain": "strain",
    "potentiometer": "potentiometer",
    "torque_command": "torque_command",
    "state_estimate": "state_estimate",
    "collision": "collision",
    "collision_isolation": "collision_isolation",
    "ground_truth": "ground_truth",
    "reference": "reference",
    "controller_status": "controller_status",
    "loop_status": "loop_status",  # the loop container's timing (flexarm launch --container only)
}

#: Service names of the contract, relative to the namespace.
SERVICES: dict[str, str] = {
    "set_suspend": "set_suspend",
    "inject_collision": "inject_collision",
    "ukf_reset": "ukf/reset",
    "plant_start": "plant/start",
}

DEFAULT_NAMESPACE = "/flexarm"
JOINT_NAMES = ("joint1", "joint2")
BASE_FRAME = "base"


def ns_to_stamp(t_ns: int) -> Time:
    """Return a ``builtin_interfaces/Time`` for an integer time in nanoseconds."""
    t_ns = int(t_ns)
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def stamp_to_ns(stamp: Time) -> int:
    """Return the integer nanoseconds of a ``builtin_interfaces/Time``."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def sample_stamp(k: int, dt_ns: int) -> Time:
    """Stamp of sample k: t_k = k * dt, exact in integer nanoseconds."""
    return ns_to_stamp(int(k) * int(dt_ns))


def sample_index(stamp: Time, dt_ns: int) -> int:
    """Sample index k of a stamp (rounded to the nearest sample)."""
    return int(round(stamp_to_ns(stamp) / int(dt_ns)))


def dt_to_ns(dt_s: float) -> int:
    """Sample period in integer nanoseconds (stamps never accumulate float error)."""
    return int(round(float(dt_s) * 1e9))


def finite_vector(values: Any, size: int) -> np.ndarray | None:
    """Return ``values`` as a float array of length ``size`` if all entries are finite, else None."""
    if type(values) is array.array and values.typecode == "d" and len(values) == size:
        # the messages' float64[] fields (per sample, several times): no numpy temporaries
        if all(map(math.isfinite, values)):
            return np.array(values, dtype=np.float64)  # (a copy, through the buffer protocol)
        return None
    try:
        arr = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        return None
    return arr


def nan_if_none(x: float | None) -> float:
    """Map None to NaN (message fields for unknown values)."""
    return math.nan if x is None else float(x)


class Throttle:
    """Call a log function at most once per ``period_s`` seconds (wall clock), counting the rest."""

    def __init__(self, period_s: float = 1.0) -> None:
        self.period_s = period_s
        self._last: dict[str, float] = {}
        self.suppressed: dict[str, int] = {}

    def __call__(self, key: str, log: Callable[[str], Any], text: str | Callable[[], str]) -> None:
        """Log ``text`` under ``key`` unless the same key logged less than a period ago.

        ``text`` may be a callable returning the text: it is then only called (formatted)
        when the line is logged, not for every suppressed one (per-sample call sites).
        """
        now = time.monotonic()
        if now - self._last.get(key, -math.inf) >= self.period_s:
            extra = self.suppressed.pop(key, 0)
            if callable(text):
                text = text()
            log(text + (f" (+{extra} similar suppressed)" if extra else ""))
            self._last[key] = now
        else:
            self.suppressed[key] = self.suppressed.get(key, 0) + 1


def polled_callback_group() -> Any:
    """A callback group whose entities the executor never waits on nor runs: the owner polls them.

    Used for high-rate subscriptions whose messages are taken in batches on a timer
    (``take`` on the subscription) instead of one executor callback per message:
    the recorder's raw subscriptions and the launcher's ``/clock``.
    """
    from rclpy.callback_groups import CallbackGroup

    class PolledGroup(CallbackGroup):
        def can_execute(self, entity: Any) -> bool:
            return False

        def beginning_execution(self, entity: Any) -> bool:
            return False

        def ending_execution(self, entity: Any) -> None:
            return None

    return PolledGroup()


class FlexarmNode(Node):
    """Base of the plant, ukf and smc nodes: what ``run_nodes`` relies on, declared once.

    ``done``: set True to end the process (the plant after its duration or a range stop);
    ``exit_code``: the process's exit code (``flexarm_sim.exit_codes``; ``run_nodes`` returns the
    largest of its nodes'); ``close()``: release timers and threads before the node is destroyed.
    """

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.done = False
        self.exit_code = exit_codes.OK
        #: None: :meth:`emit` publishes at once. A list: it queues ``(publisher, message)`` there
        #: instead (the loop container calls the nodes' callbacks directly and publishes their
        #: output after the driver's ``write``, off the critical path).
        self.outbox: list[tuple[Any, Any]] | None = None

    def get_logger(self) -> Any:
        """The node's logger, as :class:`~flexarm_sim.fast_logging.FastLogger` (µs per message, not ms)."""
        logger = self.__dict__.get("_flexarm_logger")
        if logger is None:
            from flexarm_sim.fast_logging import fast_logger

            logger = self._flexarm_logger = fast_logger(super().get_logger())
        return logger

    def emit(self, publisher: Any, msg: Any) -> None:
        """Publish ``msg`` on ``publisher``, or queue it in :attr:`outbox` when one is set.

        A queued message is published as it is then: the nodes refill some messages every
        sample, so the owner of the outbox publishes it before the node's next callback.
        """
        if self.outbox is None:
            publisher.publish(msg)
        else:
            self.outbox.append((publisher, msg))

    def close(self) -> None:
        """Release timers and threads (called by ``run_nodes`` before ``destroy_node``)."""

    def undeclared_parameters(self) -> list[str]:
        """Names given to the node (params file, ``-p``) that it did not declare, sorted.

        Call after the node declared all its parameters; every flexarm node refuses these at
        start-up (exit 2, the first one named). ``use_sim_time`` (declared by rclpy) and
        ``qos_overrides.*`` (read by rclpy when publishers are created) are never unknown.
        """
        given = set(getattr(self, "_parameter_overrides", {}) or {})
        declared = set(getattr(self, "_parameters", {}) or {}) | {"use_sim_time"}
        return sorted(n for n in given - declared if not n.startswith("qos_overrides."))

    def declare_table(self, table: Any) -> dict[str, Any]:
        """Declare every parameter of a ``ParameterTable``; return ``{name: given value}`` unchecked.

        Each is declared with its default and a ``ParameterDescriptor`` filled from the table
        (description with the unit, ``additional_constraints``, range) and ``read_only`` (the
        nodes read their parameters once, at start-up: ``ros2 param set`` is refused instead
        of silently doing nothing). ``dynamic_typing`` stays on so that an ``int`` given for a
        ``double`` reaches the table's own check, which names the key; a value rclpy refuses
        at declaration (out of the descriptor's range) is checked by the table the same way.
        Call ``table.validate`` on the result, then :meth:`undeclared_parameters`.
        """
        from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

        values: dict[str, Any] = {}
        overrides = getattr(self, "_parameter_overrides", {}) or {}
        for p in table:
            given = overrides.get(p.name)
            if given is not None:  # the table's message for a value rclpy would refuse
                table.check(p.name, given.value)
            try:
                param = self.declare_parameter(p.name, p.default, parameter_descriptor(p))
            except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
                raise table.error(p.name, str(exc)) from None
            values[p.name] = param.value
        return values


def parameter_descriptor(param: Any, read_only: bool = True) -> Any:
    """The ``rcl_interfaces/ParameterDescriptor`` of a table entry (``core.parameter_table.Param``)."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    f = param.descriptor_fields()
    d = ParameterDescriptor(
        description=f["description"],
        additional_constraints=f["additional_constraints"],
        dynamic_typing=True,
        read_only=read_only,
    )
    if "floating_point_range" in f:
        lo, hi = f["floating_point_range"]
        d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
    if "integer_range" in f:
        lo, hi = f["integer_range"]
        d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=0)]
    return d
