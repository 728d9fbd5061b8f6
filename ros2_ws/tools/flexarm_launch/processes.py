# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Child-process management for the launcher: start, watch, stop by pid, always clean up."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

from flexarm_tools.shm import held_segments, remove_orphan_segments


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
            try:
                child.proc.wait(timeout=timeout_s if sig != signal.SIGKILL else 10.0)
            except subprocess.TimeoutExpired:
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
