# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The launcher's view of a running graph: its own rclpy node and the progress bar.

``GraphMonitor`` waits until the graph is matched (``needs``: the publishers and subscribers each
contract topic must have), calls ``plant/start``, follows the sample time (since the first sample,
whatever the driver's clock origin) and collects the collision events; ``Progress`` prints the
simulated time against the scenario's duration.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from typing import Any


def _stamp_s(stamp: Any) -> float:
    """A ``builtin_interfaces/Time`` in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


class Progress:
    """A one-line progress bar on a terminal, a line per 10 % otherwise."""

    def __init__(self, total_s: float, stream: Any = sys.stderr) -> None:
        self.total = total_s
        self.stream = stream
        self.tty = stream.isatty()
        self.t0 = time.monotonic()
        self._last_draw = 0.0
        self._last_decile = -1

    def update(self, sim_s: float, final: bool = False) -> None:
        """Show simulated time ``sim_s`` of ``total``."""
        now = time.monotonic()
        frac = min(1.0, max(0.0, sim_s / self.total)) if self.total > 0 else 1.0
        wall = now - self.t0
        rtf = sim_s / wall if wall > 0 else 0.0
        bar = "#" * int(frac * 30)
        line = f"[{bar:<30}] {sim_s:7.3f} / {self.total:.3f} s sim  {wall:6.1f} s wall  RTF {rtf:4.2f}"
        if self.tty:
            if final or now - self._last_draw > 0.2:
                self.stream.write("\r" + line + ("\n" if final else ""))
                self.stream.flush()
                self._last_draw = now
        else:
            decile = int(frac * 10)
            if decile > self._last_decile or final:
                self.stream.write(line + "\n")
                self.stream.flush()
                self._last_decile = decile


class GraphMonitor:
    """The launcher's own rclpy node: waits for matching, calls plant/start, follows time."""

    def __init__(self, namespace: str, progress_topic: str) -> None:
        import rclpy
        from rclpy.node import Node
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions

        from flexarm_msgs.msg import CollisionEvent

        # the launcher handles SIGINT/SIGTERM itself (Python handlers, run between spin_once calls)
        rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
        self.rclpy = rclpy
        self.ns = namespace.rstrip("/")
        self.node = Node("flexarm_launcher", namespace=self.ns or "/")
        self.sim_time = 0.0  # time of the newest sample since the first one (the driver's clock origin t0)
        self.t0: float | None = None  # stamp of the first sample seen (s, the driver's clock)
        self.last_data_wall = None
        self.collisions: list[Any] = []
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._origin_of: Any = None  # message -> its run's first sample stamp (s), where it says
        # The progress topic comes at 1 kHz: it is not run by the executor (a callback per
        # message cost the launcher about 0.4 ms of CPU per sample, taken from the loop on a
        # 2-core machine); ``spin`` takes the newest message of its depth-1 queue instead.
        from flexarm_sim.ros_common import polled_callback_group

        polled = polled_callback_group()
        if progress_topic == "/clock":
            from rosgraph_msgs.msg import Clock

            self._progress_sub = _clock_subscription(self.node, Clock, qos, polled)
            self._stamp_of = lambda m: m.clock
        else:  # a driver's strain, or the loop container's loop_status (10 Hz: far less to take)
            from flexarm_msgs.msg import LoopStatus, Strain

            typ = LoopStatus if progress_topic == "loop_status" else Strain
            if progress_topic == "loop_status":
                # reliable: its last message (the run's last sample) is sent as the container ends,
                # in a burst with the rest of its telemetry; a best-effort reader could miss it;
                # transient local: a writer that matches this reader late still hands its newest
                qos = QoSProfile(
                    depth=1,
                    reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.TRANSIENT_LOCAL,
                )
                # and its first sample's stamp is known from any message (samples since it): the
                # first message this depth-1 queue keeps need not be the k = 0 one
                self._origin_of = lambda m: _stamp_s(m.header.stamp) - (m.samples - 1) * m.period
            self._progress_sub = self.node.create_subscription(
                typ, progress_topic, _never_called, qos, callback_group=polled
            )
            self._stamp_of = lambda m: m.header.stamp
        from flexarm_sim.ros_common import DATA_QOS

        self.node.create_subscription(CollisionEvent, "collision", self.collisions.append, DATA_QOS)

    def _time(self, stamp: Any, origin: float | None = None) -> None:
        t = _stamp_s(stamp)
        if self.t0 is None:
            # a driver's clock need not start at 0 (docs/design.md, "Driver clock"): the first
            # sample's stamp, from the message (``origin``) or the first message seen
            self.t0 = t if origin is None else origin
        self.sim_time = t - self.t0
        self.last_data_wall = time.monotonic()

    def topic(self, name: str) -> str:
        """Absolute topic name in the graph namespace."""
        return name if name.startswith("/") else f"{self.ns}/{name}"

    def _take_progress(self) -> None:
        """Take the waiting progress message(s) of the polled subscription; the newest sets the time."""
        sub = self._progress_sub
        for _ in range(100):
            try:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, False)
            except Exception:  # noqa: BLE001 (context shut down while taking)
                return
            if taken is None:
                return
            origin = None if self._origin_of is None else self._origin_of(taken[0])
            self._time(self._stamp_of(taken[0]), origin)

    def spin(self, seconds: float) -> None:
        """Process callbacks for ``seconds`` (and take the progress messages every 50 ms at most)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and self.rclpy.ok():
            self._take_progress()
            self.rclpy.spin_once(self.node, timeout_sec=max(0.0, min(0.05, end - time.monotonic())))
        self._take_progress()

    def unmatched(self, needs: dict[str, tuple[int, int]]) -> list[str]:
        """Which topics lack publishers/subscribers: needs = {topic: (min_pubs, min_subs)}."""
        missing = []
        for topic, (npub, nsub) in needs.items():
            full = self.topic(topic)
            pubs = self.node.count_publishers(full)
            subs = self.node.count_subscribers(full)
            if pubs < npub or subs < nsub:
                missing.append(f"{full} (publishers {pubs}/{npub}, subscribers {subs}/{nsub})")
        return missing

    def call_start(self, timeout_s: float) -> tuple[bool, str]:
        """Call ``plant/start`` (std_srvs/Trigger)."""
        from std_srvs.srv import Trigger

        cli = self.node.create_client(Trigger, "plant/start")
        if not cli.wait_for_service(timeout_sec=timeout_s):
            return False, f"service {self.topic('plant/start')} did not appear in {timeout_s} s"
        fut = cli.call_async(Trigger.Request())
        end = time.monotonic() + timeout_s
        while not fut.done() and time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        if not fut.done():
            return False, "plant/start did not answer"
        res = fut.result()
        return bool(res.success), res.message

    def close(self, timeout_s: float | None = None) -> bool:
        """Destroy the node and shut rclpy down; False if that had not finished after ``timeout_s``.

        By then the launcher has stopped its nodes and printed its summary; a DDS teardown that
        hangs (a known failure class of participant deletion) must not keep it from exiting, so
        the caller goes on without it (default :data:`CLOSE_TIMEOUT_S`).
        """

        def close() -> None:
            self.node.destroy_node()
            self.rclpy.try_shutdown()

        return call_bounded(close, CLOSE_TIMEOUT_S if timeout_s is None else timeout_s)


#: How long the launcher waits for its own DDS node's teardown at the end (``GraphMonitor.close``).
CLOSE_TIMEOUT_S = 5.0


def call_bounded(fn: Callable[[], Any], timeout_s: float) -> bool:
    """Run ``fn`` in a daemon thread; True if it returned (or raised) within ``timeout_s`` s.

    An exception of ``fn`` is re-raised here; one that never returns is left behind (a daemon
    thread does not keep the process alive).
    """
    error: list[BaseException] = []

    def run() -> None:
        try:
            fn()
        except BaseException as exc:  # handed to the caller below
            error.append(exc)

    t = threading.Thread(target=run, name="bounded-call", daemon=True)
    t.start()
    t.join(timeout_s)
    if t.is_alive():
        return False
    if error:
        raise error[0]
    return True


#: Content filter of the launcher's /clock subscription: the first sample of every 0.1 s of
#: simulated time (nanosec in [j * 1e8, j * 1e8 + 1e6)), 10 messages per simulated second
#: instead of 1000. Fast DDS filters on the writer's side, so the other samples are not
#: even sent to the launcher (each delivery wakes threads in both processes).
CLOCK_FILTER = " OR ".join(
    f"(clock.nanosec >= {j * 100_000_000} AND clock.nanosec < {j * 100_000_000 + 1_000_000})"
    for j in range(10)
)


def _clock_subscription(node: Any, clock_type: Any, qos: Any, group: Any) -> Any:
    """The polled /clock subscription, content filtered (CLOCK_FILTER) where the RMW supports it."""
    try:
        from rclpy.subscription_content_filter_options import ContentFilterOptions

        sub = node.create_subscription(
            clock_type,
            "/clock",
            _never_called,
            qos,
            callback_group=group,
            content_filter_options=ContentFilterOptions(
                filter_expression=CLOCK_FILTER, expression_parameters=[]
            ),
        )
        if sub.is_cft_enabled:
            return sub
        node.destroy_subscription(sub)
    except Exception:  # noqa: BLE001 (an RMW without content filters: every sample, still polled)
        pass
    return node.create_subscription(clock_type, "/clock", _never_called, qos, callback_group=group)


def _never_called(_msg: Any) -> None:
    """Callback of a polled subscription (the executor never runs it)."""
    raise AssertionError("polled subscription callback called")


def graph_needs(sim: bool, container: bool = False, truth: bool | None = None) -> dict[str, tuple[int, int]]:
    """Publisher/subscriber counts that must be matched before time starts (the recorder's aside).

    The recorder's readers are not counted here: the launcher takes them from the recorder's own
    status file (``recording.recorder_unmatched``: each subscription's matched publishers), which
    says what this process's view of the graph can only infer. Counting them here too once held a
    run at the gate for 30 s: this process had not discovered the recorder's reader of
    ``reference`` although the recorder had matched its writer (``tests/test_contact_graph.py``).

    ``container``: ukf and smc take their inputs from the loop, not from topics: the readers
    are the launcher's only (and ``loop_status`` has its publisher). ``sim``: the launcher starts
    the node that owns time (plant or driver node); ``truth`` (default: ``sim``): it publishes
    ``ground_truth`` and ``/clock`` (the simulator; a hardware driver does not).
    """
    truth = sim if truth is None else truth
    if container:
        loop_topics = ("strain", "potentiometer", "state_estimate", "torque_command", "ground_truth")
        needs = {t: (1, 0) for t in (*loop_topics, "collision_isolation", "reference", "controller_status")}
        # the launcher follows loop_status, not /clock (3 kHz of deliveries cost it half a core)
        needs.update({"collision": (1, 1), "/clock": (1, 0), "loop_status": (1, 1)})
        return needs
    needs = {
        "strain": (1 if sim else 0, 1),
        "potentiometer": (1 if sim else 0, 1),
        "state_estimate": (1, 1),
        "torque_command": (1, 1 if sim else 0),
        "collision": (1, 2),  # smc and the launcher itself
        "collision_isolation": (1, 0),
        "reference": (1, 0),
        "controller_status": (1, 0),
    }
    if truth:
        needs["ground_truth"] = (1, 0)
        needs["/clock"] = (1, 1)  # the launcher's progress subscription
    return needs


#: Files a run puts in a bag directory (besides ``*.mcap``): what ``--overwrite`` may delete.
