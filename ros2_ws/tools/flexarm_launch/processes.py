# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Child-process management for the launcher: start, watch, stop by pid, always clean up.

Children run in their own sessions (a Ctrl-C on the terminal reaches the launcher only; it
stops them in order) and die with the launcher: each child asks the kernel for a parent-death
signal (``prctl(PR_SET_PDEATHSIG)``, set between fork and exec) and, because the launcher may
have died before that call, checks that its parent is still the launcher right after it (else
it signals itself). The signal is SIGINT (:data:`PARENT_DEATH_SIGNAL`): what rclpy's own
handler turns into a clean shutdown of the nodes, and what the recorder answers by finishing
its bag (``metadata.yaml`` included), so even a SIGKILL of the launcher leaves a complete bag.

:meth:`ProcessGroup.hurry` (the launcher's second Ctrl-C) shortens every wait of a stop in
progress: the next signal goes out at once and SIGKILL follows after ``HURRY_TIMEOUT_S``.
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from flexarm_tools.shm import held_segments, remove_orphan_segments

#: Signal a child receives when the launcher dies (also by SIGKILL).
PARENT_DEATH_SIGNAL = signal.SIGINT
PR_SET_PDEATHSIG = 1
#: After :meth:`ProcessGroup.hurry`: seconds per signal before the next (SIGKILL last).
HURRY_TIMEOUT_S = 1.0


def _load_prctl() -> Callable[..., int] | None:
    try:
        libc = ctypes.CDLL(None, use_errno=True)  # the process's own symbols (libc): no ldconfig run
        fn = libc.prctl
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong, ctypes.c_ulong]
    fn.restype = ctypes.c_int
    return fn


#: libc's prctl, resolved once in the launcher (the child only calls it: no library loading
#: between fork and exec).
_PRCTL = _load_prctl()


def die_with_parent(parent_pid: int, sig: int = PARENT_DEATH_SIGNAL) -> Callable[[], None]:
    """Return a ``preexec_fn``: the child gets ``sig`` when ``parent_pid`` dies (race handled)."""
    prctl = _PRCTL

    def _preexec() -> None:
        # An ignored signal stays ignored across exec: a launcher started in the background of
        # a non-interactive shell (``cmd &``, SIGINT ignored there) would give children that never
        # die with it, nor stop on the launcher's SIGINT. The child starts with the default.
        signal.signal(int(sig), signal.SIG_DFL)
        if prctl is not None:
            prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0)
        # the parent may have died between fork and prctl: then nobody would ever signal us
        if os.getppid() != parent_pid:
            os.kill(os.getpid(), int(sig))
            os._exit(128 + int(sig))

    return _preexec


@dataclass
class Child:
    """One started process with its log file."""

    name: str
    argv: list[str]
    log_path: Path
    proc: subprocess.Popen | None = None
    _log: object | None = field(default=None, repr=False)

    @property
    def pid(self) -> int | None:
        """Process id, or None before start."""
        return self.proc.pid if self.proc else None

    def poll(self) -> int | None:
        """Exit code if the process has ended, else None."""
        return self.proc.poll() if self.proc else None

    def log_tail(self, lines: int = 15) -> str:
        """Last lines of the child's log (stdout and stderr together)."""
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(text[-lines:])


class ProcessGroup:
    """Starts children in their own sessions and guarantees they are stopped, by pid."""

    def __init__(self, env: dict[str, str], log_dir: Path) -> None:
        self.env = env
        self.log_dir = log_dir
        self.children: list[Child] = []
        self._hurry_at: float | None = None

    def hurry(self) -> None:
        """Shorten the waits of a stop in progress (a second Ctrl-C): SIGKILL within a few seconds."""
        if self._hurry_at is None:
            self._hurry_at = time.monotonic()

    def _wait(self, proc: subprocess.Popen, timeout_s: float) -> bool:
        """Wait until ``proc`` exits (True) or ``timeout_s`` passed (HURRY_TIMEOUT_S once hurried)."""
        start = time.monotonic()
        while proc.poll() is None:
            end = start + timeout_s
            if self._hurry_at is not None:
                end = min(end, max(start, self._hurry_at) + HURRY_TIMEOUT_S)
            if time.monotonic() >= end:
                return False
            time.sleep(0.01)
        return True

    def start(self, name: str, argv: list[str]) -> Child:
        """Start ``argv`` with stdout+stderr to ``log_dir/name.log``."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        child = Child(name=name, argv=argv, log_path=self.log_dir / f"{name}.log")
        child._log = open(child.log_path, "wb")  # noqa: SIM115 - closed in stop_all
        child.proc = subprocess.Popen(
            argv,
            env=self.env,
            stdout=child._log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # Ctrl-C reaches the launcher only; it stops the children in order
            preexec_fn=die_with_parent(os.getpid()),  # prctl only (module docstring)
        )
        self.children.append(child)
        return child

    def dead(self) -> list[Child]:
        """Children that have exited."""
        return [c for c in self.children if c.poll() is not None]

    def stop(self, child: Child, timeout_s: float = 5.0) -> int | None:
        """SIGINT, then SIGTERM, then SIGKILL after ``timeout_s`` each; return the exit code."""
        if child.proc is None:
            return None
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if child.proc.poll() is not None:
                break
            if sig == signal.SIGKILL:
                segments = held_segments(child.proc.pid)  # a killed participant leaves them in /dev/shm
            try:
                os.kill(child.proc.pid, sig)
            except ProcessLookupError:
                break
            if not self._wait(child.proc, timeout_s if sig != signal.SIGKILL else 10.0):
                continue
            if sig == signal.SIGKILL:
                remove_orphan_segments(segments)
        return child.proc.poll()

    def stop_all(self, order: list[str] | None = None, timeout_s: float = 5.0) -> dict[str, int | None]:
        """Stop every child (in ``order`` first, then the rest); close logs; return exit codes."""
        names = list(order or []) + [c.name for c in self.children if c.name not in (order or [])]
        codes: dict[str, int | None] = {}
        for name in names:
            for c in self.children:
                if c.name == name:
                    codes[name] = self.stop(c, timeout_s)
        for c in self.children:
            if c._log is not None:
                c._log.close()
                c._log = None
        return codes

    def wait_any(self, timeout_s: float) -> Child | None:
        """Wait up to ``timeout_s`` for any child to exit; return it (or None)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            d = self.dead()
            if d:
                return d[0]
            time.sleep(0.02)
        return None
