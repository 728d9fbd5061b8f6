# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Shared ROS glue of the flexarm nodes: QoS, topic names, stamps, clean shutdown.

This is adapter code (it imports rclpy); the algorithms live in the ``core``
packages. Every node of the graph uses these helpers so the topic contract of
``docs/design.md`` is spelled in one place.
"""

from __future__ import annotations

import math
import os
import signal
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flexarm_sim import exit_codes

#: QoS of every data topic of the contract: reliable, keep last 1000 (1 s at 1 kHz, so a
#: reader that falls behind for a moment, e.g. the recorder on a busy machine, loses
#: nothing), transient local.
#: Transient local closes the start-up race of discovery: a reader matched a moment
#: after the writer published (e.g. the plant's command subscription seeing the smc's
#: writer before the smc's writer sees it) still receives the writer's last samples,
#: so sample k = 0 and its command are never lost in lockstep. Readers with volatile
#: durability (e.g. other tools) stay compatible.
DATA_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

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


def make_executor(kind: str = "events") -> Any:
    """Return an rclpy executor: ``"events"`` (EventsExecutor, lowest latency) or ``"single"``."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    raise ValueError(f"executor: unknown kind {kind!r} (use 'events' or 'single')")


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


def spin_until_done(executor: Any, nodes: Sequence[Any], poll_s: float = 0.1) -> None:
    """Spin ``executor`` until rclpy shuts down or any node sets ``node.done = True``.

    ``EventsExecutor.spin()`` does not return when the context shuts down (rclpy
    9.1.2), so we loop on ``spin_once`` with a timeout; a node ends the process
    (e.g. the plant after its duration) by setting ``done``.
    """
    import rclpy

    while rclpy.ok() and not any(getattr(n, "done", False) for n in nodes):
        executor.spin_once(timeout_sec=poll_s)


def _spin_profiled(executor: Any, nodes: Sequence[Any]) -> None:
    """``spin_until_done``; under cProfile when ``FLEXARM_PROFILE_DIR`` is set (a diagnostic).

    The profile goes to ``$FLEXARM_PROFILE_DIR/<node names>.<pid>.pstats`` and the
    process CPU time (user, system, s) and wall time of the spin to a ``.cpu`` file next
    to it; ``FLEXARM_PROFILE=cpu`` writes only the ``.cpu`` file (no cProfile overhead).
    """
    out = os.environ.get("FLEXARM_PROFILE_DIR")
    if not out:
        spin_until_done(executor, nodes)
        return
    import cProfile

    name = "+".join(n.get_name() for n in nodes) + f".{os.getpid()}"
    t0 = os.times()
    prof = None if os.environ.get("FLEXARM_PROFILE") == "cpu" else cProfile.Profile()
    try:
        if prof is None:
            spin_until_done(executor, nodes)
        else:
            prof.runcall(spin_until_done, executor, nodes)
    finally:
        t1 = os.times()
        os.makedirs(out, exist_ok=True)
        if prof is not None:
            prof.dump_stats(os.path.join(out, name + ".pstats"))
        with open(os.path.join(out, name + ".cpu"), "w", encoding="utf-8") as fh:
            fh.write(f"{t1.user - t0.user:.3f} {t1.system - t0.system:.3f} {t1.elapsed - t0.elapsed:.3f}\n")


def run_nodes(
    node_factories: Sequence[Callable[[], Any]], args: Sequence[str] | None = None, executor: str = "events"
) -> int:
    """Init rclpy, build the nodes, spin them on one executor until SIGINT/SIGTERM or a node is done.

    Returns the process exit code: the largest ``node.exit_code`` (0 on a clean stop).
    Used by every node's ``main`` (one factory) and by the launcher's ``--compose`` (several).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    rclpy.init(args=list(args) if args is not None else None)
    # SIGTERM behaves like SIGINT: shut rclpy down and leave the spin loop.
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    nodes: list[Any] = []
    ex = None
    try:
        for factory in node_factories:
            try:
                nodes.append(factory())
            except Exception:
                if rclpy.ok():
                    raise
                return 0  # SIGINT/SIGTERM arrived while the node was being built: a clean stop
        ex = make_executor(executor)
        for n in nodes:
            ex.add_node(n)
        _spin_profiled(ex, nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for n in nodes:
            close = getattr(n, "close", None)
            if callable(close):
                close()
        if ex is not None:
            ex.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
    return max([int(getattr(n, "exit_code", 0) or 0) for n in nodes] or [0])


def run_node(
    node_factory: Callable[[], Any], args: Sequence[str] | None = None, executor: str = "events"
) -> int:
    """Run one node in its own process (see ``run_nodes``); return the exit code."""
    return run_nodes([node_factory], args=args, executor=executor)
