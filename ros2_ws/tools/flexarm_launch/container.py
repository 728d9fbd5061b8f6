# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""The loop container: read -> ukf step -> smc step -> write in one thread, topics after the write.

``flexarm launch SCENARIO --container`` runs it; by hand::

    python -m flexarm_launch.container [--hardware sim|module:Class] [--status-period N]
        [--priority P] --ros-args --params-file F -r __ns:=/flexarm

ros2_control's answer to the paper's 1 ms period: the hardware is an in-process interface
(:class:`flexarm_sim.hardware.HardwareInterface`: ``read()`` / ``write()``) and the control chain
is called directly, in one thread, with no DDS hop on the loop path. The ukf and smc are the
same node classes that ``ros2 run`` starts (their parameters, services and topics), with their
subscriptions taken away: the loop calls their callbacks with the messages they would have
received (``_on_strain``, ``_on_potentiometer``, ``_on_collision``, ``_on_estimate``,
``_on_torque``), in the order a lockstep graph delivers them, so the container and the separate
graph compute the same thing. Each node queues what it publishes (``FlexarmNode.outbox``); the
loop publishes all of it after ``write``: every contract topic is still there for the recorder
and for telemetry, off the critical path. Its publishers are the telemetry link's proxies
(``telemetry.py``, ``--telemetry process``, the default): a publish serializes the message and
queues the bytes, written to the telemetry process once per cycle, which publishes them on DDS and,
with ``--record DIR``, records them (``flexarm launch --container --record`` passes that instead of
starting a recorder process). The simulator (``--hardware sim``, the default) is the
plant node's own ``SimDriver``, with the plant node publishing ``strain``, ``potentiometer``,
``ground_truth`` and ``/clock`` and serving ``inject_collision`` and ``plant/start``.

One thread, one executor: every :data:`SPIN_EVERY` cycles the loop runs the executor once
without waiting (services, the nodes' timers), so no lock is needed anywhere. Timing (``loop_timing.py``):

* ``lockstep`` (the plant's ``mode``): cycles back to back, as fast as the chain runs;
* ``realtime``: cycle k starts at T0 + k·dt of the wall clock (absolute deadlines); its write is
  on time when it comes before T0 + (k+1)·dt. Where there are two CPUs or more, the loop thread
  has one alone (``--loop-cpu``, default the last; its process's other threads and the telemetry
  process on the rest) and waits for each deadline busily: a sleeping vCPU came back cold here,
  each cycle ~2x slower, and periods in time rose from 56-80 % to 96-99 %. SCHED_FIFO at
  ``--priority`` (default: the plant's ``realtime_priority``) and 1 ns timer slack where the OS
  permits, normal scheduling otherwise, and always normal for a busy loop (the kernel throttles
  real-time threads: SCHED_FIFO stopped it 50 ms in every second). All logged
  (``loop_timing.prepare_loop_thread``).

Per cycle the read -> write latency, wake-up lateness and deadline overruns are measured,
published every ``--status-period`` samples on ``loop_status`` (``flexarm_msgs/LoopStatus``)
and logged at the end (the line ``loop:`` that ``flexarm launch`` prints in its summary).
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from flexarm_sim.realtime import move_process, plan_loop_cpu

from flexarm_launch.loop_timing import LoopStats, Schedule, prepare_loop_thread
from flexarm_sim import exit_codes

#: Cycles between two runs of the executor (services, timers): one costs ~150-250 µs here, as much
#: as the whole control chain, so not every cycle; a service waits at most this many periods
#: (50 ms in realtime), a timer as long past its period.
SPIN_EVERY = 50


class LoopContainer:
    """The loop of one process: driver, ukf and smc nodes, telemetry (the plant node).

    Parameters
    ----------
    plant : the plant node in container mode (``PlantNode(in_container=True)``): its ``driver``
        is the hardware, it publishes the sensor topics and holds the start and range logic.
    ukf, smc : the estimator and controller nodes (subscriptions removed by :meth:`detach`).
    status_pub : publisher of ``loop_status``; status_period : samples per ``loop_status``.
    link : the telemetry link (``telemetry.py``) the nodes' publishers hand their messages to;
        flushed after every cycle (None: the publishers publish themselves).
    """

    def __init__(
        self,
        plant: Any,
        ukf: Any,
        smc: Any,
        status_pub: Any,
        hardware: str,
        status_period: int = 100,
        link: Any = None,
    ):
        from flexarm_msgs.msg import LoopStatus

        self.spin_ns = 0  # realtime: the last part of each wait spent busily (Schedule; prepare_loop_thread)
        self.placement = ""  # realtime: where the loop thread runs and how it waits (the summary)
        self.plant, self.ukf, self.smc = plant, ukf, smc
        self.driver = plant.driver
        self.mode = plant.cfg.mode
        self.last_k = int(plant.cfg.samples)
        self.dt_ns = int(self.driver.dt_ns)
        self.status_pub = status_pub
        self.stats = LoopStats(window=max(1, int(status_period)))
        self.missing_commands = 0  # cycles whose chain gave no command (zero torque written)
        self.realtime_scheduling = False
        self._status = LoopStatus()
        self._status.mode = self.mode
        self._status.hardware = hardware
        self._status.period = self.dt_ns * 1e-9
        self._out: list[tuple[Any, Any]] = []
        self._sim = hasattr(self.driver, "snapshot")
        self.link = link  # telemetry.TelemetryLink / InlineLink: what the publishers queued goes out
        self._zero = np.zeros(2)
        self.wall_s = 0.0

    @staticmethod
    def detach(node: Any) -> None:
        """Remove a node's subscriptions: the loop hands it its inputs (no second copy over DDS)."""
        for sub in list(node.subscriptions):
            node.destroy_subscription(sub)

    # ------------------------------------------------------------------ one cycle
    def cycle(self, k: int, due_ns: int | None = None, wake_late_ns: int = 0) -> None:
        """Sample k: read -> ukf -> smc -> write; then publish everything the nodes queued."""
        out = self._out
        out.clear()
        nodes = (self.plant, self.ukf, self.smc)
        for n in nodes:
            n.outbox = out
        try:
            sample = self.driver.read()
            t_read = time.perf_counter_ns()
            # the simulator's truth of sample k, computed after the write (a real arm has none)
            snapshot = self.driver.snapshot() if self._sim else None
            self.plant.publish_sensors(sample)  # strain, potentiometer (queued)
            strain, joint = self.plant.sensor_messages
            self.ukf._on_strain(strain)  # noqa: SLF001 - the callbacks a subscription would call
            self.ukf._on_potentiometer(joint)  # noqa: SLF001
            n_ukf = len(out)
            est = [m for p, m in out if p is self.ukf.pub_est]
            for ev in [m for p, m in out if p is self.ukf.pub_col]:
                self.smc._on_collision(ev)  # noqa: SLF001 - the event first, as the smc waits for it
            for m in est:
                self.smc._on_estimate(m)  # noqa: SLF001
            if self.smc._deferred is not None:  # noqa: SLF001 - nothing more can arrive in-process
                self.smc._flush_deferred()  # noqa: SLF001
            cmd = [m for p, m in out[n_ukf:] if p is self.smc.pub_cmd]
            torque = np.asarray(cmd[-1].torque, dtype=float) if cmd else self._zero
            if not cmd:
                self.missing_commands += 1
            t_write = time.perf_counter_ns()
            if k < self.last_k and not self.plant.halted:
                self.driver.write(sample.stamp_ns, torque)
            for m in cmd:
                self.ukf._on_torque(m)  # noqa: SLF001 - the command, as the ukf receives it in the graph
            self.plant.publish_truth(sample, snapshot)  # ground_truth, /clock; the range check
        finally:
            for n in nodes:
                n.outbox = None
        overrun = due_ns is not None and time.monotonic_ns() >= due_ns + self.dt_ns
        try:
            for pub, msg in out:  # off the critical path
                pub.publish(msg)
            if self.link is not None:
                self.link.flush()
        except Exception:  # rclpy: InvalidHandle / RCLError once SIGINT/SIGTERM shut the context down
            if self.plant.context.ok():
                raise
            return
        # every window, and after the first cycle (its stamp is t0 for whoever follows loop_status)
        if self.stats.add(t_write - t_read, wake_late_ns, overrun) or self.stats.samples == 1:
            self.publish_status(sample.stamp_ns)

    def publish_status(self, stamp_ns: int) -> None:
        """``loop_status`` of the window that just ended."""
        s = self._status
        s.header.stamp.sec, s.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
        f = self.stats.window_figures()
        s.samples = self.stats.samples
        s.latency_p50_us, s.latency_p99_us = f["latency_p50_us"], f["latency_p99_us"]
        s.latency_max_us, s.wake_late_p99_us = f["latency_max_us"], f["wake_late_p99_us"]
        s.deadline_overruns = self.stats.overruns
        c = self.driver.counters
        s.late_writes, s.missed_writes, s.skipped_samples = c.late_writes, c.missed_writes, c.skipped_samples
        s.realtime_scheduling = self.realtime_scheduling
        self.status_pub.publish(s)

    # ------------------------------------------------------------------ the run
    def run(self, executor: Any, alive: Any) -> None:
        """All samples k = 0..K (or until the range check, a fault or shutdown).

        ``alive()`` (``node_process.running``: rclpy up, no stop signal) is asked every
        :data:`SPIN_EVERY` cycles, with the executor's run; in between, only the stop signals'
        flag, which takes no lock (``rclpy.ok()`` takes one: 2-3 % of a lockstep cycle).
        """
        from flexarm_sim.hardware import DriverError
        from flexarm_sim.node_process import STOP_SIGNALLED
        from rclpy.executors import ExternalShutdownException

        # A driver with a clock of its own paces the loop itself (its read waits for the next
        # sample; a late write is counted by the driver): no sleeping here.
        realtime = self.mode == "realtime" and self.driver.clock_ns() is None
        t0 = time.monotonic()
        k = 0  # sample
        j = 0  # wall-clock period (realtime): j >= k, the periods lost to stalls in between
        # What exists now is never scanned again: shorter collections in the loop. The full
        # collection before it (90 ms here: all the modules' objects) ran before the start (main).
        gc.freeze()
        sched = Schedule(self.dt_ns, spin_ns=self.spin_ns)
        try:
            stopped = STOP_SIGNALLED.is_set
            while k <= self.last_k and not stopped() and not self.plant.halted and not self.plant.done:
                if realtime:
                    late = sched.sleep_until(sched.due(j))
                    if late >= self.dt_ns:
                        # Woken after the whole period (a stall): those periods are lost, counted as
                        # overruns, and the loop goes on with the current one instead of running
                        # cycles back to back to catch up (which would make every later one late too).
                        lost = late // self.dt_ns
                        j += lost
                        self.stats.lose(lost)
                        late -= lost * self.dt_ns
                    self.cycle(k, sched.due(j), late)
                    j += 1
                else:
                    self.cycle(k)
                k += 1
                if k % SPIN_EVERY == 0:  # services, timers: between cycles, in the same thread
                    if not alive():
                        break
                    try:
                        executor.spin_once(timeout_sec=0)
                    except ExternalShutdownException:  # SIGINT/SIGTERM: a clean stop
                        break
        except DriverError as exc:
            self.plant._on_fault(exc)  # noqa: SLF001 - the plant's own fault handling (exit 1 or 4)
        finally:
            gc.unfreeze()
        self.wall_s = time.monotonic() - t0

    def summary(self) -> str:
        """The closing line: latency, overruns, on-time share, real-time factor."""
        f = self.stats.run_figures()
        n = self.stats.samples
        rtf = (n * self.dt_ns * 1e-9) / self.wall_s if self.wall_s > 0 else float("nan")
        c = self.driver.counters
        return (
            f"loop: {self.mode}, {n} cycles in {self.wall_s:.2f} s (real-time factor {rtf:.2f}); "
            f"read->write latency p50 {f['latency_p50_us']:.0f} us, p99 {f['latency_p99_us']:.0f} us, "
            f"max {f['latency_max_us']:.0f} us; deadline overruns {self.stats.overruns} "
            f"(periods lost {self.stats.periods_lost}) "
            f"({f['on_time_pct']:.2f} % on time); wake-up lateness p99 {f['wake_late_p99_us']:.0f} us; "
            f"missing commands {self.missing_commands}; driver late {c.late_writes}, "
            f"missed {c.missed_writes}, skipped {c.skipped_samples}; "
            f"SCHED_FIFO {'yes' if self.realtime_scheduling else 'no'}"
            + (f"; {self.placement}" if self.placement else "")
            + (
                f"; telemetry waiting at most {self.link.max_backlog_bytes / 1024:.0f} KiB"
                if getattr(self.link, "realtime", False)  # what the pipe could not take at once
                else ""
            )
        )


def main(argv: list[str] | None = None) -> int:
    """Entry point; exit codes as the plant's (0 done, 2 bad parameter, 4 range stop, 1 failure)."""
    from rclpy.executors import ExternalShutdownException

    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    p = argparse.ArgumentParser(prog="flexarm container", description=__doc__.split("\n")[0])
    p.add_argument("--hardware", default="sim", help="sim (default) or module:Class of a HardwareInterface")
    p.add_argument("--status-period", type=int, default=100, help="samples per loop_status (100)")
    p.add_argument(
        "--priority",
        type=int,
        default=None,
        help="SCHED_FIFO priority, 0: normal scheduling (default: the plant's realtime_priority, 50)",
    )
    p.add_argument(
        "--hardware-params", metavar="FILE", help="YAML mapping for the driver's configure() (not sim)"
    )
    p.add_argument(
        "--mode", choices=("lockstep", "realtime"), default="realtime", help="driver timing (not sim)"
    )
    p.add_argument(
        "--duration", type=float, default=None, help="s of samples of a driver (default: until stopped)"
    )
    p.add_argument(
        "--spin-us",
        type=int,
        default=None,
        help="realtime: wait the last N us before a deadline busily (0: sleep; default: the whole "
        "period with a CPU of its own, else 0)",
    )
    p.add_argument(
        "--loop-cpu",
        default="auto",
        help="realtime: the loop thread's CPU, alone (every other thread moved off it): auto (the "
        "last one, where there are two or more), none, or a number",
    )
    p.add_argument(
        "--telemetry",
        choices=("process", "inline"),
        default="process",
        help="who publishes (and records) the topics: a telemetry process (default) or the loop's thread",
    )
    p.add_argument(
        "--record",
        metavar="DIR",
        type=Path,
        default=None,
        help="record every contract topic where it is published (flexarm_tools.inprocess_recorder) to DIR",
    )
    p.add_argument(
        "--record-log-time", choices=("stamp", "receive"), default="stamp", help="--record: log_time"
    )
    p.add_argument("--record-chunk-size", type=int, default=32 * 1024, help="--record: bytes per chunk")
    p.add_argument(
        "--record-flush-interval", type=float, default=0.01, help="--record: s to a partial chunk's flush"
    )
    p.add_argument("--record-status-file", type=Path, default=None, help="--record: final counts (JSON)")
    p.add_argument(
        "--record-metadata", type=Path, default=None, help="--record: JSON of custom_data entries to add"
    )
    a = p.parse_args(argv[:cut])
    try:
        placement = plan_loop_cpu(a.loop_cpu, key="--loop-cpu")
    except ValueError as exc:
        print(f"flexarm container: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    from flexarm_tools.run_metadata import read_metadata_json

    try:
        read_metadata_json(a.record_metadata)
    except ValueError as exc:
        print(f"flexarm container: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    if a.record is not None and a.record.exists() and (not a.record.is_dir() or any(a.record.iterdir())):
        print(f"flexarm container: --record {a.record} exists and is not empty", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    record = (
        None
        if a.record is None
        else {
            "out": str(a.record),
            "log_time": a.record_log_time,
            "chunk_size": a.record_chunk_size,
            "flush_interval": a.record_flush_interval,
            "status_file": None if a.record_status_file is None else str(a.record_status_file),
            "metadata": read_metadata_json(a.record_metadata),
        }
    )
    from flexarm_sim.hardware.loading import (
        HardwareLoadError,
        is_simulator,
        load_hardware,
        read_hardware_params,
    )

    sim = is_simulator(a.hardware)
    driver = None
    if not sim:  # the simulator is configured by the plant node from its ROS parameters
        try:
            driver = load_hardware(a.hardware)()
            driver.configure(read_hardware_params(a.hardware_params))
        except (HardwareLoadError, ValueError, OSError, TypeError, KeyError) as exc:
            print(f"flexarm container: {exc}", file=sys.stderr)
            return exit_codes.BAD_PARAMETER
    from flexarm_sim.node_process import STOP_SIGNALLED, init_with_stop_handlers, running

    init_with_stop_handlers(["flexarm_container", *argv[cut:]])  # SIGINT, SIGTERM: running() false
    from flexarm_controller.smc_node import SmcNode
    from flexarm_estimator.ukf_node import UkfNode
    from flexarm_sim.node_process import close_nodes, make_executor
    from flexarm_sim.plant_node import PlantNode
    from flexarm_sim.ros_common import TOPICS, data_publisher

    from flexarm_msgs.msg import LoopStatus

    nodes: list[Any] = []
    ex = None
    loop = None
    link = None
    try:
        try:
            if sim:
                plant = PlantNode(in_container=True)
            else:
                from flexarm_launch.driver_telemetry import DriverRun, DriverTelemetry

                last = round(a.duration / (driver.dt_ns * 1e-9)) if a.duration else 2**62
                plant = DriverTelemetry(
                    driver, DriverRun(a.mode, last, 50 if a.priority is None else a.priority)
                )
            nodes.append(plant)
            if plant.done:  # a bad parameter, logged by the node
                return plant.exit_code
            nodes += [UkfNode(), SmcNode()]
        except ValueError as exc:  # ParameterError / ConfigError: the message names the key
            if getattr(exc, "key", None) is None:
                raise
            print(f"flexarm container: bad parameter: {exc}", file=sys.stderr)
            return exit_codes.BAD_PARAMETER
        _, ukf, smc = nodes
        for n in (ukf, smc):
            LoopContainer.detach(n)
        status_pub = data_publisher(plant, LoopStatus, TOPICS["loop_status"], plant.cfg.mode)
        link, status_pub = start_telemetry(a.telemetry, nodes, plant, status_pub, argv[cut:], record)
        loop = LoopContainer(plant, ukf, smc, status_pub, a.hardware, a.status_period, link=link)
        ex = make_executor("events")
        for n in nodes:
            ex.add_node(n)
        gc.collect()  # before the start, not in the run's time (run() then freezes what is left)
        log = plant.get_logger()
        log.info(f"loop container: hardware {a.hardware}, {plant.cfg.mode}; waiting for the start")
        while running() and not plant.started and not plant.done:
            ex.spin_once(timeout_sec=0.05)
            link.flush()
        if not running() or plant.done:
            return plant.exit_code
        if plant.cfg.mode == "realtime":
            prio = plant.cfg.realtime_priority if a.priority is None else a.priority
            if placement.pinned and getattr(link, "proc", None) is not None:  # the telemetry process
                move_process(link.proc.pid, placement.others)
            # a driver with a clock of its own paces the loop (its read waits): nothing to spin
            paced = loop.driver.clock_ns() is not None
            spin = 0 if paced else None if a.spin_us is None else a.spin_us * 1000
            setup = prepare_loop_thread(placement, prio, loop.dt_ns, spin)
            loop.realtime_scheduling, loop.spin_ns = setup.fifo, setup.spin_ns
            busy = setup.spin_ns >= loop.dt_ns
            waits = "the driver paces" if paced else "waits busily" if busy else "sleeps"
            loop.placement = f"loop CPU {placement.cpu} alone" if placement.pinned else "loop CPU shared"
            loop.placement += f"; {waits}"
            log.info(setup.note)
        from flexarm_launch.telemetry import TelemetryError

        try:
            loop.run(ex, running)
        except TelemetryError as exc:  # its process died: no topics, no recording; the loop stops
            where = (
                f"; {a.record} holds what was flushed (flexarm info --recover {a.record})" if a.record else ""
            )
            log.error(f"{exc}: the loop stops{where}")
            return exit_codes.FAILURE
        if loop.stats.pending and running():  # the last, partial window
            loop.publish_status(loop.driver.last_sample.stamp_ns)
        link.flush(force=True)
        log.info(loop.summary())
        if not plant.done and not plant.halted and running():
            plant._on_finished(f"container finished: {loop.stats.samples} samples")  # noqa: SLF001
        while running() and not plant.done:  # a range stop ends 0.3 s later (exit 4)
            ex.spin_once(timeout_sec=0.05)
            link.flush()
        return max(int(getattr(n, "exit_code", 0) or 0) for n in nodes)
    except (KeyboardInterrupt, ExternalShutdownException):  # SIGINT/SIGTERM while waiting: a clean stop
        STOP_SIGNALLED.set()
        return exit_codes.OK
    finally:
        if link is not None:  # every exit path: what the loop made is published and the bag finished
            done = link.close()
            if done.get("exit_code"):
                print(f"flexarm container: telemetry process exit {done['exit_code']}", file=sys.stderr)
        close_nodes(nodes, ex)


def start_telemetry(
    kind: str, nodes: list[Any], plant: Any, status_pub: Any, ros_args: list[str], record: dict | None
) -> tuple[Any, Any]:
    """The telemetry link (``telemetry.py``) with every node publisher adopted; (link, loop_status's)."""
    from flexarm_launch.telemetry import InlineLink, TelemetryLink

    if kind == "inline":
        recorder = None
        if record is not None:
            from flexarm_tools.inprocess_recorder import InProcessRecorder

            recorder = InProcessRecorder(**record, namespace=plant.get_namespace())
        link: Any = InlineLink(recorder)
    else:
        link = TelemetryLink(realtime=plant.cfg.mode == "realtime", ros_args=ros_args, record=record)
    adopted = link.adopt(nodes, extra=[(plant, status_pub)])
    if kind == "process":
        # The telemetry process's writers stand in for them; gone before those appear, so that
        # whoever waits for the graph (the launcher, before plant/start) matches the new writers
        # and not these, which would vanish under it.
        for node in nodes:
            for pub in list(node.publishers):
                if pub in adopted:
                    node.destroy_publisher(pub)
    link.start(graph_node=plant)
    where = "a telemetry process" if kind == "process" else "the loop's thread"
    what = f", recorded to {record['out']}" if record else ""
    plant.get_logger().info(f"{len(adopted)} topics published by {where}{what}")
    return link, adopted[status_pub]


if __name__ == "__main__":
    # Everything is finished when main returns (the bag closed by the telemetry process, the nodes
    # destroyed, rclpy shut down); the interpreter's own teardown (numba, llvmlite, the DDS
    # libraries) then takes 0.7 s more here, which every launch waited for: skip it.
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
