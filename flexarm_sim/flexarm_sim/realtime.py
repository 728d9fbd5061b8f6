# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Real-time scheduling of a loop thread where the OS permits it (pure: no rclpy).

Used by the plant's realtime scheduler (``scheduler.RealtimeScheduler``) and the loop container
(``flexarm_launch.container``): SCHED_FIFO at a priority and a 1 ns timer slack for the calling
thread, normal scheduling where the OS refuses (no CAP_SYS_NICE, an rtprio limit of 0); never an
error, and the caller logs which it got.

A CPU of the loop's own (:func:`plan_loop_cpu`, :func:`pin_loop_thread`, :func:`move_process`):
the loop thread alone on one CPU, every other thread of the run (its process's, the telemetry
process's, the launcher's) on the others, and the loop waiting for its deadline busily instead of
sleeping. Measured on this 2-core VM (realtime container, recorded): a cycle that follows a sleep
runs about 2x slower than one that follows a busy wait (the vCPU halts while the thread sleeps and
comes back cold: 700-830 us against 400-550 us per cycle), and periods written in time went from
26-81 % to medians of 98.9-99.8 % over five benchmarks. A thread that never sleeps must not be
SCHED_FIFO where the kernel limits real-time threads (``/proc/sys/kernel/sched_rt_runtime_us``
950000 of 1000000 by default): it is throttled for the remaining 50 ms of every second, which
showed as 50 ms stalls about once a second; :func:`rt_runtime_limited` says whether that limit is
set.

A CPU wake-up latency request (:class:`CpuLatencyRequest`): the PM QoS request of
``/dev/cpu_dma_latency``, held while a run lasts (what ``cyclictest`` does by default). At 0 us the
idle CPUs poll instead of halting, so a thread woken by a message or a timer finds its CPU running:
the separate-process lockstep graph, where every sample wakes three sleeping processes in turn, went
from a real-time factor of 0.25-0.34 to 0.38-0.49 recorded (three A/B pairs) on this 2-core VM, whose
cpuidle driver (haltpoll, ``guest_halt_poll_ns`` 0) otherwise halts the vCPU at once.
"""

from __future__ import annotations

import os
import struct
import threading
from dataclasses import dataclass

__all__ = [
    "CPU_LATENCY_DEVICE",
    "CpuLatencyRequest",
    "LoopCpu",
    "allowed_cpus",
    "move_process",
    "parse_cpu_latency",
    "pin_loop_thread",
    "plan_loop_cpu",
    "realtime_scheduling",
    "rt_runtime_limited",
]

#: PR_SET_TIMERSLACK of prctl(2): the kernel may defer a sleeping thread's wake-up by this
#: much (default 50 µs) to batch timers; 1 ns asks for no slack.
_PR_SET_TIMERSLACK = 29


def realtime_scheduling(priority: int) -> tuple[bool, str]:
    """Ask for SCHED_FIFO at ``priority`` (1-99) and minimal timer slack for the calling thread.

    Returns (SCHED_FIFO granted, a line for the log). 0 asks for the timer slack only.
    Never raises: without the privilege (no CAP_SYS_NICE / rtprio limit) the thread keeps
    normal scheduling.
    """
    notes = []
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0:
            notes.append("timer slack 1 ns")
    except (OSError, AttributeError):  # not Linux
        pass
    granted = False
    if priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
            granted = True
            notes.append(f"SCHED_FIFO priority {priority}")
        except (PermissionError, OSError, AttributeError) as exc:
            notes.append(f"normal scheduling (SCHED_FIFO {priority} refused: {exc.__class__.__name__})")
    else:
        notes.append("normal scheduling")
    return granted, ", ".join(notes)


@dataclass(frozen=True)
class LoopCpu:
    """Where the loop thread runs: ``cpu`` alone (None: wherever the OS puts it), the rest on ``others``."""

    cpu: int | None
    others: frozenset[int]

    @property
    def pinned(self) -> bool:
        """The loop has a CPU of its own (and may wait for its deadlines busily)."""
        return self.cpu is not None


def plan_loop_cpu(
    request: str | int = "auto", allowed: set[int] | None = None, key: str = "loop_cpu"
) -> LoopCpu:
    """The loop's CPU for ``request``: ``auto``, ``none`` or a CPU number.

    ``auto``: the last of ``allowed`` if there are two or more, else none; a number must be in
    ``allowed``, with another beside it (ValueError otherwise, naming ``key``: the setting as the
    caller's user spells it).
    ``allowed``: the CPUs this process may run on (default: ``os.sched_getaffinity(0)``).
    """
    cpus = set(allowed) if allowed is not None else allowed_cpus()
    text = str(request).strip().lower()
    if text in ("none", "off", "-1"):
        return LoopCpu(None, frozenset(cpus))
    if text == "auto":
        if len(cpus) < 2:  # one CPU: the loop cannot have it alone (the telemetry needs it too)
            return LoopCpu(None, frozenset(cpus))
        cpu = max(cpus)
    else:
        try:
            cpu = int(text)
        except ValueError:
            raise ValueError(f"{key}: {request!r} is not auto, none or a CPU number") from None
        if cpu not in cpus:
            raise ValueError(f"{key}: CPU {cpu} is not one this process may use ({sorted(cpus)})")
        if len(cpus) < 2:
            raise ValueError(f"{key}: CPU {cpu} is the only one: nothing would be left for the rest")
    return LoopCpu(cpu, frozenset(cpus - {cpu}))


def allowed_cpus() -> set[int]:
    """The CPUs the calling thread may run on (all of them where the OS cannot say)."""
    try:
        return set(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return set(range(os.cpu_count() or 1))


def move_process(pid: int, cpus: frozenset[int] | set[int], skip: set[int] = frozenset()) -> int:
    """Set the CPU affinity of every thread of process ``pid`` (but ``skip``) to ``cpus``.

    Returns how many threads were moved; threads that end meanwhile, or a process that is gone,
    are not an error (0). Linux only (``/proc``); elsewhere 0.
    """
    moved = 0
    try:
        tids = [int(t) for t in os.listdir(f"/proc/{int(pid)}/task")]
    except OSError:
        return 0
    for tid in tids:
        if tid in skip:
            continue
        try:
            os.sched_setaffinity(tid, cpus)
            moved += 1
        except OSError:  # the thread ended (ESRCH), or the CPUs are not permitted
            pass
    return moved


def pin_loop_thread(placement: LoopCpu) -> str:
    """Pin the calling thread to ``placement.cpu`` and move this process's other threads off it.

    Returns a line for the log; never raises (an OS that refuses leaves the loop where it was).
    Threads created later inherit their creator's CPUs: call this once everything is set up.
    """
    if not placement.pinned:
        return "loop thread not pinned"
    try:
        me = threading.get_native_id()  # its /proc/self/task entry
        others = move_process(os.getpid(), placement.others, skip={me})
        os.sched_setaffinity(0, {placement.cpu})
    except (AttributeError, OSError) as exc:
        return f"loop thread not pinned ({exc.__class__.__name__}: {exc})"
    return f"loop thread alone on CPU {placement.cpu}, {others} other threads on {sorted(placement.others)}"


def rt_runtime_limited() -> bool:
    """True where the kernel throttles real-time threads (``sched_rt_runtime_us`` is not -1).

    A SCHED_FIFO thread that never sleeps is then stopped for the rest of every period once it
    has used its share (by default 50 ms of every second).
    """
    try:
        with open("/proc/sys/kernel/sched_rt_runtime_us", encoding="ascii") as f:
            return int(f.read().strip()) != -1
    except (OSError, ValueError):  # not Linux: assume the limit (the safe choice)
        return True


#: The kernel's PM QoS CPU latency device: a request (a 32-bit integer, us) holds while its file
#: descriptor stays open; the CPUs' idle states keep their exit latency at or below the smallest
#: request held (0: the idle loop polls). Root only by default (mode 0600).
CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"


def parse_cpu_latency(request: str | int | None, key: str = "cpu_latency_us") -> int | None:
    """A CPU wake-up latency request: ``none`` (None: no request) or whole microseconds >= 0.

    ValueError names ``key`` (the setting as the caller's user spells it). ``auto`` is the
    caller's to resolve first.
    """
    text = str(request).strip().lower() if request is not None else "none"
    if text in ("none", "off"):
        return None
    try:
        us = int(text)
    except ValueError:
        raise ValueError(f"{key}: {request!r} is not none or whole microseconds (e.g. 0)") from None
    if us < 0:
        raise ValueError(f"{key}: {us} us is negative")
    return us


class CpuLatencyRequest:
    """Hold a CPU wake-up latency request (PM QoS, :data:`CPU_LATENCY_DEVICE`) while in use.

    Parameters
    ----------
    latency_us : the wake-up latency to ask for, us (0: idle CPUs poll); None asks for nothing.
    path : the device (a test passes a file of its own).

    ``with CpuLatencyRequest(0) as req: ...`` (or :meth:`acquire` / :meth:`release`); ``req.held``
    says whether the kernel took it, ``req.note`` a line for the log. Never raises: without the
    permission (not root, no udev rule) or without the device (not Linux, most containers) the
    CPUs keep their idle states. The kernel drops the request when the descriptor closes, also
    when the process dies, so nothing outlives the run.

    References
    ----------
    Linux ``Documentation/power/pm_qos_interface.rst`` (the CPU latency QoS interface);
    rt-tests ``cyclictest --latency`` (the same request, 0 by default).
    """

    def __init__(self, latency_us: int | None, path: str = CPU_LATENCY_DEVICE) -> None:
        self.latency_us = latency_us
        self.path = path
        self._fd: int | None = None
        self.note = "CPU wake-up latency: not requested"

    @property
    def held(self) -> bool:
        """The request is open (the kernel applies it)."""
        return self._fd is not None

    def acquire(self) -> CpuLatencyRequest:
        """Open the device and write the request; ``note`` says what happened."""
        if self.latency_us is None or self._fd is not None:
            return self
        try:
            fd = os.open(self.path, os.O_WRONLY)
        except OSError as exc:
            self.note = (
                f"CPU wake-up latency: not held ({self.path}: {exc.strerror or exc.__class__.__name__}; "
                "root or a udev rule grants it): idle CPUs halt, wake-ups are slower"
            )
            return self
        try:
            os.write(fd, struct.pack("=i", int(self.latency_us)))
        except OSError as exc:
            os.close(fd)
            self.note = (
                f"CPU wake-up latency: not held ({self.path} refused {self.latency_us} us: {exc.strerror})"
            )
            return self
        self._fd = fd
        self.note = f"CPU wake-up latency held at {self.latency_us} us while the run lasts ({self.path}" + (
            "; idle CPUs poll instead of halting)" if self.latency_us == 0 else ")"
        )
        return self

    def release(self) -> None:
        """Close the descriptor: the kernel drops the request."""
        if self._fd is not None:
            try:
                os.close(self._fd)
            finally:
                self._fd = None

    def __enter__(self) -> CpuLatencyRequest:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
