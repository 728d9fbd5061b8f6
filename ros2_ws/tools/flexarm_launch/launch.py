# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""``flexarm launch``: start plant, ukf, smc and the recorder, run a scenario, summarise.

There is no ``ros2 launch`` on PyPI, so this is the project's own launcher. It
1. validates the scenario and every node's parameters (:mod:`flexarm_launch.preflight`: an
   unknown or ill-typed key is exit 2 naming it; nothing starts if anything is invalid),
2. writes one ROS parameter file for all nodes and starts each node as a process
   (or, with ``--compose``, plant, ukf and smc in one process on one executor),
3. waits until every publisher/subscriber pair of the contract is matched and, with
   ``--record``, until the recorder's own subscriptions have matched the publisher of every
   topic of the graph (its ``--status-file``), then calls ``plant/start`` (simulated time
   starts only then, so the bag holds every sample from k = 0),
4. shows progress (simulated time / duration), stops everything cleanly at the
   end or on SIGINT / SIGTERM (the nodes in order, then the recorder, which closes the bag:
   SIGINT, then SIGTERM, then SIGKILL, by pid; a second signal shortens every wait to 1 s).
   Children get SIGINT from the kernel when the launcher dies, even by SIGKILL
   (:mod:`flexarm_launch.processes`), so none outlives it and the recorder still closes its bag
   (``flexarm info --recover BAG`` rebuilds ``metadata.yaml`` from the MCAP file if not),
5. prints a summary (detection time and delay against the ground-truth impact, tracking RMS, the
   hold error against the true impact point and against the controller's hold point, the model's
   range figures with warnings, the controller's modes and any safety stop, the bag's path,
   and what the recording lost: messages each publisher sent that are not in the bag, per
   topic, from the publishers' sequence numbers, also in the bag's ``custom_data``
   ``flexarm.messages_lost`` and ``summary.json`` ``recording``).

``--overwrite`` replaces only a directory that is a flexarm bag (``metadata.yaml`` of a rosbag2
bag and/or ``.mcap`` files the recorder wrote, with nothing but the files a run puts there); it
refuses ``.`` or any directory holding the current one, the home directory, ``/``, and any other
non-empty directory.

Exit codes (``flexarm_sim.exit_codes``): 0 done; 2 invalid scenario or bad option (nothing
started); 3 a node died; 4 the graph did not match or the plant did not start; 5 a node exited
non-zero at shutdown; 6 the plant stopped the run at its range check (the state left the
model's range: the reason is printed and written to ``summary.json`` as
``stopped_by_range_check``); 130 interrupted by
SIGINT, 143 by SIGTERM (128 + the signal).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from flexarm_sim.plant_config import EXIT_OUT_OF_RANGE
from flexarm_sim.realtime import (
    CpuLatencyRequest,
    allowed_cpus,
    move_process,
    parse_cpu_latency,
    plan_loop_cpu,
)

from flexarm_launch.graph_monitor import CLOSE_TIMEOUT_S, GraphMonitor, Progress, graph_needs
from flexarm_launch.node_params import node_parameters, resolve_scenario, write_params_file
from flexarm_launch.preflight import PreflightError, check_parameters
from flexarm_launch.processes import ProcessGroup
from flexarm_launch.recording import (
    check_record_dir,
    container_record_options,
    lockstep_expected,
    log_dir_problem,
    recorder_status,
    recorder_unmatched,
    recording_line,
    recording_report,
    settle_recording,
)
from flexarm_launch.report_lines import summary_lines
from flexarm_launch.scenario import Scenario, ScenarioError, load
from flexarm_sim import exit_codes

NODE_EXECUTABLES = {
    "plant": ("flexarm_sim", "plant"),
    "driver": ("flexarm_sim", "driver"),
    "ukf": ("flexarm_estimator", "ukf"),
    "smc": ("flexarm_controller", "smc"),
}


def _exe(pkg: str, exe: str) -> str:
    """Resolve an executable exactly as ``ros2 run`` does."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(pkg)) / "lib" / pkg / exe
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"{pkg} {exe}: no executable at {path} (run 'make setup')")
    return str(path)


class Interrupted(BaseException):
    """SIGINT or SIGTERM reached the launcher (raised from its signal handler, like KeyboardInterrupt)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _SignalState:
    """The launcher's SIGINT/SIGTERM handler: first signal stops the run, a second hurries the stop."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.stopping = False
        self.group: ProcessGroup | None = None
        self._old: dict[int, Any] = {}

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def _handle(self, signum: int, _frame: Any) -> None:
        if self.signum is None:
            self.signum = signum
            if not self.stopping:
                self.stopping = True
                raise Interrupted(signum)
            return
        if self.group is not None:
            self.group.hurry()
            os.write(2, b"\nflexarm launch: second signal: stopping the nodes now\n")

    @property
    def exit_code(self) -> int | None:
        return None if self.signum is None else exit_codes.of_signal(self.signum)


def run(args: argparse.Namespace) -> int:
    """Run ``flexarm launch``; return the exit code (SIGINT/SIGTERM: 130/143 after a clean stop)."""
    sig = _SignalState()
    sig.install()
    try:
        return _run(args, sig)
    except Interrupted as exc:  # before any process started
        print(f"\nflexarm launch: {exc}, nothing started", file=sys.stderr)
        return exit_codes.of_signal(exc.signum)
    finally:
        sig.restore()


def _run(args: argparse.Namespace, sig: _SignalState) -> int:
    if args.container and (args.compose or args.no_sim):
        print(
            "flexarm launch: --container runs the simulator's loop itself: not with --compose or --no-sim",
            file=sys.stderr,
        )
        return exit_codes.BAD_PARAMETER
    hardware = getattr(args, "hardware", None)
    if hardware is not None and (args.container or args.compose or args.no_sim):
        print(
            "flexarm launch: --hardware runs the generic driver node: not with --container (flexarm "
            "container --hardware), --compose or --no-sim",
            file=sys.stderr,
        )
        return exit_codes.BAD_PARAMETER
    if getattr(args, "hardware_params", None) is not None and hardware is None:
        print("flexarm launch: --hardware-params needs --hardware", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    path = resolve_scenario(args.scenario)
    try:
        sc = load(path, args.set or [])
        if args.mode:
            from flexarm_launch.scenario import validate

            sc = validate({**sc.data, "mode": args.mode}, source=sc.source)
    except ScenarioError as exc:
        print(f"flexarm launch: invalid scenario: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    loop_cpu = None  # the realtime container's loop: a CPU alone (the launcher keeps off it too)
    launcher_cpus: set[int] | None = None  # the launcher's own CPUs before it moved off the loop's
    if args.container and sc["mode"] == "realtime":
        try:
            loop_cpu = plan_loop_cpu(args.loop_cpu, key="--loop-cpu")
        except ValueError as exc:
            print(f"flexarm launch: {exc}", file=sys.stderr)
            return exit_codes.BAD_PARAMETER
    try:
        latency = cpu_latency_for(args.cpu_latency_us, container=args.container)
    except ValueError as exc:
        print(f"flexarm launch: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    record_dir = Path(args.record) if args.record else None
    min_subs = 1 + (1 if record_dir else 0)
    params = node_parameters(sc, autostart=False, min_subscribers=min_subs)
    sim = not args.no_sim  # the launcher starts the node that owns time (plant, or driver)
    truth = sim  # ... and it reports ground truth and /clock (the simulator, whatever node runs it)
    if hardware is not None:
        from flexarm_sim.hardware.loading import (
            HardwareLoadError,
            is_simulator,
            load_hardware,
            read_hardware_params,
        )

        try:
            load_hardware(hardware)  # refused here, before anything starts, naming the spec
        except HardwareLoadError as exc:
            print(f"flexarm launch: {exc}", file=sys.stderr)
            return exit_codes.BAD_PARAMETER
        truth = is_simulator(hardware)
    try:  # every node's parameters, as the nodes check them, before anything starts
        checked = check_parameters(
            {k: v for k, v in params.items() if sim or k != "plant"},
            sc.data["parameters"].get("recorder", {}),
        )
    except PreflightError as exc:
        print(f"flexarm launch: invalid parameter: {exc}", file=sys.stderr)
        return exit_codes.BAD_PARAMETER
    recorder_options: list[str] = checked["recorder"]
    logs_problem = None
    if record_dir is not None:
        problem = check_record_dir(record_dir, args.overwrite)
        logs_problem = log_dir_problem(record_dir.parent / f"{record_dir.name}.logs")
        if problem or logs_problem:
            print(f"flexarm launch: {problem or logs_problem}", file=sys.stderr)
            return exit_codes.BAD_PARAMETER
        if record_dir.exists():
            shutil.rmtree(record_dir)
    work = Path(tempfile.mkdtemp(prefix="flexarm-launch-"))
    log_dir = (record_dir.parent / f"{record_dir.name}.logs") if record_dir else work / "logs"
    if log_dir.exists():
        shutil.rmtree(log_dir)
    # what the bag records as the plant (flexarm_tools.run_metadata): the simulator's parameters
    plant_params = (
        dict(params["plant"]) if "plant" in params and sim and (hardware is None or truth) else None
    )
    hw_params = None
    driver_file = None  # the file the driver node's configure() reads
    if hardware is not None:
        hw_params = driver_file = args.hardware_params
        if truth:  # the simulator's driver: the scenario's plant, then the keys of the user's file
            try:
                plant_params = dict(params["plant"]) | read_hardware_params(hw_params)
            except HardwareLoadError as exc:
                print(f"flexarm launch: {exc}", file=sys.stderr)
                return exit_codes.BAD_PARAMETER
            driver_file = str(write_plant_mapping(plant_params, work / "sim_driver.yaml"))
        params["driver"] = driver_parameters(params["plant"], hardware, driver_file or "", sc)
        del params["plant"]
        try:
            check_parameters({"driver": params["driver"]})
        except PreflightError as exc:
            print(f"flexarm launch: invalid parameter: {exc}", file=sys.stderr)
            return exit_codes.BAD_PARAMETER
    params_file = write_params_file(params, work / "params.yaml")
    status_file = work / "recorder_status.json"
    metadata_file = None
    if record_dir is not None:
        from flexarm_tools.run_metadata import run_metadata, write_metadata_json

        entries = run_metadata(
            sc.data, plant_params, hardware=hardware, hardware_params=hw_params, truth_model=truth
        )
        metadata_file = write_metadata_json(work / "run_metadata.json", entries)
    if record_dir is not None:
        record_dir.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(params_file, record_dir.parent / f"{record_dir.name}.params.yaml")
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    ns = args.namespace
    ros_args = ["--ros-args", "--params-file", str(params_file), "-r", f"__ns:={ns}"]
    group = ProcessGroup(env, log_dir)
    sig.group = group
    mon: GraphMonitor | None = None
    print(
        f"flexarm launch: {sc['name']} ({sc.source}), {sc['mode']}, {sc['duration']} s, "
        f"{'loop container' if args.container else 'composed' if args.compose else 'separate processes'}"
        f"{'' if sim else ', no simulator'}",
        file=sys.stderr,
    )
    wakeup = CpuLatencyRequest(latency).acquire()  # released in the finally below
    if latency is not None:
        print(f"flexarm launch: {wakeup.note}", file=sys.stderr)
    stop_order = ["container", "composed", "plant", "driver", "smc", "ukf", "recorder"]
    # the loop container records in its own process (flexarm_tools.inprocess_recorder): a separate
    # recorder takes 4-12 kmsg/s here, the recorded lockstep loop makes 16 kmsg/s and more
    in_process = args.container and record_dir is not None
    try:
        try:
            if record_dir is not None and not in_process:
                group.start(
                    "recorder",
                    [
                        sys.executable,
                        "-m",
                        "flexarm_tools.recorder",
                        "--out",
                        str(record_dir),
                        "--namespace",
                        ns,
                        "--status-file",
                        str(status_file),
                        "--metadata",
                        str(metadata_file),
                        *recorder_options,
                    ],
                )
            if args.container:
                rec = (
                    ["--record", str(record_dir), "--record-status-file", str(status_file)]
                    + ["--record-metadata", str(metadata_file)]
                    + container_record_options(recorder_options)
                    if in_process
                    else []
                )
                if loop_cpu is not None:
                    rec += ["--loop-cpu", str(loop_cpu.cpu) if loop_cpu.pinned else "none"]
                group.start("container", [sys.executable, "-m", "flexarm_launch.container", *rec, *ros_args])
                if loop_cpu is not None and loop_cpu.pinned:  # the launcher's threads, and those to come
                    launcher_cpus = allowed_cpus()
                    move_process(os.getpid(), loop_cpu.others)
            elif args.compose:
                nodes = ["plant", "ukf", "smc"] if sim else ["ukf", "smc"]
                group.start(
                    "composed", [sys.executable, "-m", "flexarm_launch.compose", ",".join(nodes), *ros_args]
                )
            else:
                owner = "driver" if hardware is not None else "plant"
                for name in ["ukf", "smc", owner] if sim else ["ukf", "smc"]:
                    group.start(name, [_exe(*NODE_EXECUTABLES[name]), *ros_args])
        except FileNotFoundError as exc:
            print(f"flexarm launch: {exc}", file=sys.stderr)
            return exit_codes.BAD_PARAMETER
        mon = GraphMonitor(ns, "loop_status" if args.container else "/clock" if truth else "strain")
        # 1. wait until all pairs are matched (and the recorder has matched every publisher)
        needs = graph_needs(sim, container=args.container, truth=truth)  # the recorder's: from its status
        rec_topics = [mon.topic(t) for t, (npub, _) in needs.items() if npub >= 1]

        def missing_now() -> list[str]:
            out = mon.unmatched(needs)
            if record_dir is not None and not in_process:
                out += [
                    f"{t} (not yet matched by the recorder)"
                    for t in recorder_unmatched(recorder_status(status_file), rec_topics)
                ]
            return out

        end = time.monotonic() + args.match_timeout
        missing = missing_now()
        while missing and time.monotonic() < end:
            dead = group.dead()
            if dead:
                return _died(dead[0])
            mon.spin(0.1)
            missing = missing_now()
        if missing:
            print(
                f"flexarm launch: graph not matched after {args.match_timeout} s: " + "; ".join(missing),
                file=sys.stderr,
            )
            return exit_codes.LAUNCH_GRAPH_NOT_READY
        mon.spin(0.3)  # let the last discovered pairs finish matching on the writers' side
        # 2. start time
        if sim:
            ok, msg = mon.call_start(10.0)
            if not ok:
                print(f"flexarm launch: plant did not start: {msg}", file=sys.stderr)
                return exit_codes.LAUNCH_GRAPH_NOT_READY
        else:
            print(
                f"flexarm launch: waiting for a driver to publish {mon.topic('strain')} "
                f"and {mon.topic('potentiometer')} (Ctrl-C to stop)",
                file=sys.stderr,
            )
        progress = Progress(float(sc["duration"]))
        t_wall0 = time.monotonic()
        last_k = int(round(sc["duration"] / sc["dt"]))
        rc = 0
        range_stop: str | None = None  # the plant's "out of range:" line if its range check ended the run
        # 3. run until the plant exits (done, or stopped by its range check) / the driver's data end
        while True:
            mon.spin(0.05)
            progress.update(mon.sim_time)
            dead = group.dead()
            if sim:
                plant = next(
                    c for c in group.children if c.name in ("plant", "driver", "composed", "container")
                )
                if plant in dead:
                    outcome = plant_exit_outcome(plant.poll())
                    if outcome == "crash":
                        return _died(plant)
                    if outcome == "range":
                        range_stop = range_stop_reason(plant.log_tail(400), plant.log_path)
                    break
            if [c for c in dead if c.name not in ("plant", "driver")]:
                return _died([c for c in dead if c.name not in ("plant", "driver")][0])
            if not sim:
                if int(round(mon.sim_time / sc["dt"])) >= last_k:
                    break
                if (
                    mon.last_data_wall is not None
                    and time.monotonic() - mon.last_data_wall > args.idle_timeout
                ):
                    print(
                        f"\nflexarm launch: no sensor data for {args.idle_timeout} s, stopping",
                        file=sys.stderr,
                    )
                    break
        wall = time.monotonic() - t_wall0
        if sim and plant.poll() == 0:
            # the progress reader is best effort, depth 1: it can miss the last samples (CI once:
            # 6.8 s of a 7 s run, the writers waiting for a paused recorder); the plant's own count
            k_done = samples_done(plant.log_tail(400))
            if k_done is not None:
                mon.sim_time = max(mon.sim_time, k_done * float(sc["dt"]))
        # the recorder took everything (the container's own finishes its bag when it exits)
        settle_recording(status_file if record_dir and not in_process else None, mon.spin)
        progress.update(mon.sim_time, final=True)
        sig.stopping = True  # from here a signal no longer aborts: the stop below is the clean one
        codes = group.stop_all(order=["container", "composed", "smc", "ukf", "plant", "driver", "recorder"])
        if range_stop is not None:
            codes.pop(plant.name, None)  # its code 4 is the range stop, reported below
        bad = {k: v for k, v in codes.items() if v not in (0, None)}
        if bad:
            print(f"flexarm launch: non-zero exit codes at shutdown: {bad}", file=sys.stderr)
            rc = exit_codes.LAUNCH_SHUTDOWN_ERROR
        if range_stop is not None:
            print(f"flexarm launch: run stopped by the plant's range check: {range_stop}", file=sys.stderr)
            rc = EXIT_RANGE_STOP
        # a lockstep run of the simulator that ended by itself has every sample k = 0..K on each
        # per-sample topic: what is missing at the end leaves no sequence gap, so count it here
        complete = truth and sc["mode"] == "lockstep" and range_stop is None and rc == 0
        expected = lockstep_expected(ns, last_k) if complete else None
        recording = (
            recording_report(record_dir, recorder_status(status_file), expected) if record_dir else None
        )
        loop_line = None
        if args.container:  # the container's closing line: latency, overruns, real-time factor
            lines = [ln for ln in plant.log_tail(60).splitlines() if "loop: " in ln]
            loop_line = lines[-1][lines[-1].index("loop: ") :] if lines else None
        elif (
            hardware is not None and not truth
        ):  # a driver: no ground truth carries its counters, its line does
            loop_line = driver_line(plant.log_tail(60), sc["mode"])
        _summary(
            sc,
            record_dir,
            mon,
            wall,
            args,
            stopped_by_range_check=range_stop,
            recording=recording,
            loop=loop_line,
        )
        if sig.exit_code is not None:
            return sig.exit_code
        return rc
    except Interrupted as exc:
        sig.stopping = True
        print(f"\nflexarm launch: {exc}, stopping nodes", file=sys.stderr)
        group.stop_all(order=stop_order)
        if record_dir is not None:
            rep = recording_report(record_dir, recorder_status(status_file))
            if rep is not None:
                print(recording_line(rep), file=sys.stderr)
            print(f"bag: {record_dir}", file=sys.stderr)
        return exit_codes.of_signal(exc.signum)
    finally:
        sig.stopping = True
        group.stop_all(order=stop_order)
        if mon is not None and not mon.close():
            print(
                f"flexarm launch: the launcher's DDS node had not shut down after {CLOSE_TIMEOUT_S:.0f} s "
                "(the nodes are stopped, the summary above is complete): exiting without it",
                file=sys.stderr,
            )
        if launcher_cpus is not None:  # this process's CPUs as they were (launch.run called in-process)
            move_process(os.getpid(), launcher_cpus)
        wakeup.release()
        if (
            log_dir.is_relative_to(work)
            and group.dead()
            and any(c.poll() not in (0, None) for c in group.children)
        ):
            print(f"flexarm launch: node logs kept in {log_dir}", file=sys.stderr)
            shutil.rmtree(work / "params.yaml", ignore_errors=True)
        else:
            shutil.rmtree(work, ignore_errors=True)


def write_plant_mapping(plant: dict[str, Any], path: Path) -> Path:
    """The plant node's parameters as the plain mapping ``SimDriver.configure`` takes (hardware_params)."""
    import yaml

    path.write_text(yaml.safe_dump(dict(plant), sort_keys=True))
    return path


def driver_parameters(
    plant: dict[str, Any], hardware: str, hardware_params: str, sc: Scenario
) -> dict[str, Any]:
    """The generic driver node's parameters for a scenario: the plant's loop keys, the hardware."""
    out = {
        "hardware": hardware,
        "hardware_params": hardware_params,
        "mode": sc["mode"],
        "duration": float(sc["duration"]),
    }
    for key in ("command_timeout", "autostart", "min_subscribers", "realtime_priority", "deflection_limit"):
        if key in plant:
            out[key] = plant[key]
    return out


PLANT_EXIT_OUT_OF_RANGE = EXIT_OUT_OF_RANGE
#: The launcher's exit code when the plant's range check ended the run (summary printed).
EXIT_RANGE_STOP = exit_codes.RANGE_STOP
#: The plant logs the reason of a range stop on one line starting with this.
RANGE_MARKER = "out of range:"


def cpu_latency_for(request: str, container: bool) -> int | None:
    """The CPU wake-up latency (us) the launcher holds for the run, None for none (``--cpu-latency-us``).

    ``auto``: 0 for separate processes and ``--compose``, where each sample wakes sleeping
    processes in turn (recorded lockstep, this 2-core VM, A/B pairs: separate 0.25-0.34 -> 0.38-0.49,
    composed 0.59-0.64 -> 0.63-0.72); none for the container, whose loop does not sleep between
    the samples (lockstep: back to back; realtime: a busy wait on a CPU of its own), where it
    measured no better and would only keep the idle CPUs polling.
    """
    if str(request).strip().lower() == "auto":
        return None if container else 0
    return parse_cpu_latency(request, key="--cpu-latency-us")


def plant_exit_outcome(code: int | None) -> str:
    """What the plant's (or the composed process's) exit code means for the run.

    ``"done"`` (0: the last sample), ``"range"`` (4: its range check stopped the run, which
    ends like a finished one: the others are stopped, the bag closed, the summary printed),
    ``"crash"`` (anything else).
    """
    if code == 0:
        return "done"
    if code == PLANT_EXIT_OUT_OF_RANGE:
        return "range"
    return "crash"


def range_stop_reason(log_text: str, log_path: Any = None) -> str:
    """The last ``out of range: ...`` text of the plant's log, from the marker on.

    The log line carries the logger's prefix (``[ERROR] [t] [plant]: out of range: ...``);
    without such a line, say where the log is.
    """
    for line in reversed(log_text.splitlines()):
        i = line.find(RANGE_MARKER)
        if i >= 0:
            return line[i:].strip()
    where = f" in {log_path}" if log_path is not None else ""
    return f"{RANGE_MARKER} (exit code {PLANT_EXIT_OUT_OF_RANGE}; no '{RANGE_MARKER}' line{where})"


def driver_line(log_text: str, mode: str) -> str | None:
    """What a driver's closing log line says (samples, commands late / missing, lateness), for the summary.

    The simulator's counters reach the bag with its ground truth; a hardware driver's do not, so
    the launcher prints the driver node's ``done: ...`` line, and in realtime the same warning as
    for the simulator when more than 1 % of the intervals began without their command.
    """
    lines = [ln for ln in log_text.splitlines() if "done: samples" in ln]
    if not lines:
        return None
    text = "driver: " + lines[-1][lines[-1].index("done: samples") :]
    m = re.search(r"samples 0\.\.(\d+).*missing (\d+)", text)
    if mode == "realtime" and m and int(m[1]) > 0 and int(m[2]) / int(m[1]) > 0.01:
        text += (
            f"\nwarning: {int(m[2])} of {int(m[1])} intervals began without their command: the loop was "
            "not closed in real time on this machine (the driver held stale torques); use the loop "
            "container (--container) for a 1 kHz loop on hardware (README: Graph speed)"
        )
    return text


def samples_done(log_text: str) -> int | None:
    """The last sample k the plant's log says it finished; None without such a line.

    The plant's ``done: samples 0..K`` (separate or composed), the container's
    ``container finished: N samples`` (k = N - 1).
    """
    found = re.findall(r"done: samples 0\.\.(\d+)|container finished: (\d+) samples", log_text)
    if not found:
        return None
    k, n = found[-1]
    return int(k) if k else int(n) - 1


def _died(child: Any) -> int:
    print(
        f"flexarm launch: node '{child.name}' (pid {child.pid}) exited with code {child.poll()}; "
        f"last lines of {child.log_path}:\n{child.log_tail()}",
        file=sys.stderr,
    )
    return exit_codes.LAUNCH_NODE_DIED


def _summary(
    sc: Scenario,
    record_dir: Path | None,
    mon: GraphMonitor,
    wall: float,
    args: argparse.Namespace,
    *,
    stopped_by_range_check: str | None = None,
    recording: dict[str, Any] | None = None,
    loop: str | None = None,
) -> None:
    lines = [
        f"simulated {mon.sim_time:.3f} s in {wall:.2f} s wall (real-time factor {mon.sim_time / wall:.2f})"
        if wall > 0
        else ""
    ]
    summary: dict[str, Any] = {}
    if record_dir is not None:
        try:
            from flexarm_tools.plot import summarize

            summary = summarize(record_dir)
            if stopped_by_range_check is not None:
                summary["stopped_by_range_check"] = stopped_by_range_check
            if recording is not None:
                summary["recording"] = recording
            (record_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
        except Exception as exc:  # the run itself succeeded; say why the summary is missing
            lines.append(f"(no summary: {type(exc).__name__}: {exc})")
    col = sc["collision"]
    lines += summary_lines(
        summary,
        event=mon.collisions[0] if mon.collisions else None,
        scheduled_impact_s=None if col is None else float(col["time"]),
        mode=sc["mode"],
        origin_s=None if summary else getattr(mon, "t0", None),
    )
    if loop is not None:
        lines.append(loop)
    if recording is not None:
        lines.append(recording_line(recording))
    if record_dir is not None:
        lines.append(f"bag: {record_dir}")
    else:
        lines.append("(tracking RMS and hold error are computed from the bag: add --record DIR)")
    print("\n".join(x for x in lines if x))


def add_parser(sub: Any) -> None:
    """Register ``flexarm launch`` on an argparse subparsers object."""
    p = sub.add_parser("launch", help="run a scenario: plant, ukf, smc (and the recorder)")
    p.add_argument(
        "scenario",
        nargs="?",
        help="scenario YAML or name in ros2_ws/config/scenarios (default paper_collision)",
    )
    p.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a scenario key (dotted), e.g. collision.time=1.6",
    )
    p.add_argument("--record", metavar="DIR", help="record every contract topic to a rosbag2 MCAP bag in DIR")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --record DIR")
    p.add_argument("--mode", choices=("lockstep", "realtime"), help="override the scenario's timing mode")
    p.add_argument(
        "--compose", action="store_true", help="run plant, ukf and smc in one process on one executor"
    )
    p.add_argument(
        "--container",
        action="store_true",
        help="the loop container: read -> ukf -> smc -> write in one thread, topics after the write",
    )
    p.add_argument(
        "--loop-cpu",
        default="auto",
        help="--container, realtime: the loop thread's CPU, alone (auto: the last of two or more; none; N)",
    )
    p.add_argument(
        "--cpu-latency-us",
        default="auto",
        help="CPU wake-up latency to hold while the run lasts (/dev/cpu_dma_latency, root): "
        "auto (0 for separate processes and --compose, none for --container), none, or N us",
    )
    p.add_argument(
        "--no-sim",
        action="store_true",
        help="start everything but the plant (a driver or replay supplies the sensors)",
    )
    p.add_argument(
        "--hardware",
        metavar="SPEC",
        help="run this HardwareInterface in the generic driver node (ros2 run flexarm_sim driver) "
        "instead of the plant: sim, package.module:Class or path/file.py:Class",
    )
    p.add_argument(
        "--hardware-params",
        metavar="FILE",
        help="YAML mapping for the driver's configure(); for sim: plant parameters on top of the "
        "scenario's (e.g. modes: 6, arm.youngs_modulus: 1.2e11: an arm the filter does not know)",
    )
    p.add_argument("--namespace", default="/flexarm", help="graph namespace (default /flexarm)")
    p.add_argument("--match-timeout", type=float, default=30.0, help="s to wait for all topics to match")
    p.add_argument(
        "--idle-timeout", type=float, default=3.0, help="--no-sim: stop after this many s without sensor data"
    )
    p.set_defaults(func=run)
