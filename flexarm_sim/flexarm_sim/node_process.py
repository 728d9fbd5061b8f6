# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The life of a node process: rclpy up with the stop handlers, the spin loop, the orderly end.

Every flexarm executable (the three nodes, the recorder, ``flexarm launch --compose``) runs its
nodes with :func:`run_nodes`; the loop container (``flexarm_launch.container``) uses the same
pieces around its own loop: :func:`init_with_stop_handlers`, :func:`running`, :func:`close_nodes`.
This is adapter code (it imports rclpy lazily); the nodes themselves are in each package.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Sequence
from typing import Any

__all__ = [
    "STOP_SIGNALLED",
    "close_nodes",
    "init_with_stop_handlers",
    "make_executor",
    "run_node",
    "run_nodes",
    "running",
    "spin_until_done",
]

#: Set once SIGINT or SIGTERM stops this process: its publishers then go without waiting for
#: acknowledgements (:meth:`DataPublisher.destroy`). rclpy shuts its context down from a signal
#: thread of its own, so the main thread can reach ``destroy`` while the context is still valid,
#: and readers in processes that the same signal ends (a launcher's children) never acknowledge.
STOP_SIGNALLED: _StopFlag  # defined below


class _StopFlag:
    """``set()`` / ``is_set()`` like a ``threading.Event``, without its lock (nobody waits on it).

    The stop handler sets it from a signal handler, which may interrupt itself: a
    ``threading.Event.set()`` takes a lock, and a second SIGINT arriving inside the first
    handler's ``set()`` ran the handler again, which waited for that lock forever (a node that
    outlived its SIGKILLed launcher, all threads in futex waits; py-spy showed ``_set_stop``
    nested four times in ``Event.set``). A plain attribute store cannot block.
    """

    __slots__ = ("_flag",)

    def __init__(self) -> None:
        self._flag = False

    def set(self) -> None:
        """Mark the process as stopping (safe in a signal handler, also re-entered)."""
        self._flag = True

    def is_set(self) -> bool:
        """True once a stop signal arrived."""
        return self._flag


STOP_SIGNALLED = _StopFlag()


def make_executor(kind: str = "events") -> Any:
    """Return an rclpy executor: ``"events"`` (EventsExecutor, lowest latency) or ``"single"``."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    if kind == "single":
        from rclpy.executors import SingleThreadedExecutor

        return SingleThreadedExecutor()
    raise ValueError(f"executor: unknown kind {kind!r} (use 'events' or 'single')")


def spin_until_done(executor: Any, nodes: Sequence[Any], poll_s: float = 0.1) -> None:
    """Spin ``executor`` until rclpy shuts down, a stop signal arrives or a node sets ``node.done = True``.

    ``EventsExecutor.spin()`` does not return when the context shuts down (rclpy
    9.1.2), so we loop on ``spin_once`` with a timeout; a node ends the process
    (e.g. the plant after its duration) by setting ``done``.
    """
    while running() and not any(getattr(n, "done", False) for n in nodes):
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

    init_with_stop_handlers(args)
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
        STOP_SIGNALLED.set()
    finally:
        close_nodes(nodes, ex)
    return max([int(getattr(n, "exit_code", 0) or 0) for n in nodes] or [0])


def close_nodes(nodes: Sequence[Any], executor: Any = None) -> None:
    """The end of a process: ``close()`` every node, shut the executor down, destroy the nodes, rclpy."""
    import rclpy

    for n in nodes:
        close = getattr(n, "close", None)
        if callable(close):
            close()
    if executor is not None:
        executor.shutdown()
    for n in nodes:
        n.destroy_node()
    rclpy.try_shutdown()
    if _STOP_HANDLERS and threading.current_thread() is threading.main_thread():
        # Nothing is left to stop. The interpreter's finalization (0.3-0.7 s here: numba, the
        # DDS libraries) resets Python-handled signals to SIG_DFL, and a second SIGINT then killed
        # the process (exit -2 after a clean stop); ignored ones stay ignored.
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)


def init_with_stop_handlers(args: Sequence[str] | None = None) -> None:
    """``rclpy.init(args)`` with SIGINT and SIGTERM handled here, the same way: they set a flag.

    Either signal sets :data:`STOP_SIGNALLED`, and nothing else happens in the handler: the spin
    loop (``spin_until_done``, the loop container) sees it within one poll (0.1 s) and the process
    closes its nodes (``close_nodes``: no acknowledgement waits) and shuts rclpy down, between
    callbacks. A publisher held back by a reader drops its sample once the flag is set.

    rclpy's own handler (``SignalHandlerOptions.NO``: not installed) chains to Python's, whose
    ``KeyboardInterrupt`` lands wherever the main thread is, and a process can get SIGINT twice.
    Measured with a launcher killed by SIGKILL (its children get their parent-death SIGINT): every
    child saw a second ``KeyboardInterrupt`` while it handled the first, in the middle of destroying
    its nodes; the plant aborted in a C++ destructor (``terminate called after throwing
    pybind11::error_already_set``), the others ended with tracebacks. Shutting rclpy down from the
    handler instead (as SIGTERM did) runs in the middle of a callback: its next publish failed
    ("destruction was requested"), and one held-back publisher never returned.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
    _install_stop_handlers()


#: True once :func:`init_with_stop_handlers` installed the handlers (``close_nodes`` then ignores
#: the signals: the process is ending).
_STOP_HANDLERS: list[bool] = []


def _install_stop_handlers() -> None:
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, _set_stop)
        _STOP_HANDLERS[:] = [True]


def _set_stop(*_: Any) -> None:
    STOP_SIGNALLED.set()


def running() -> bool:
    """True while rclpy is up and no stop signal arrived (what the spin loops test)."""
    import rclpy

    return rclpy.ok() and not STOP_SIGNALLED.is_set()


def run_node(
    node_factory: Callable[[], Any], args: Sequence[str] | None = None, executor: str = "events"
) -> int:
    """Run one node in its own process (see ``run_nodes``); return the exit code."""
    return run_nodes([node_factory], args=args, executor=executor)
