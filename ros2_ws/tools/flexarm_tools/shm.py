# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Fast DDS shared-memory segments left behind by killed processes: find them, remove the orphans.

A participant that exits cleanly removes its ``/dev/shm/fastdds_*`` segments; one
killed by SIGKILL leaves them (about 0.5 MB each). Whoever kills a process notes the
segments it held (``held_segments(pid)`` while it lives) and afterwards removes those
whose lock file nobody holds any more (``remove_orphan_segments``). A segment still
locked by a live participant (a port shared with another process) is left alone.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterable
from pathlib import Path

SHM_DIR = Path("/dev/shm")


def held_segments(pid: int) -> set[str]:
    """Names of the ``fastdds_*`` segments process ``pid`` holds open (through their ``_el`` lock files)."""
    names: set[str] = set()
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return names
    for fd in fds:
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        base = os.path.basename(target)
        if target.startswith(f"{SHM_DIR}/fastdds_") and base.endswith("_el"):
            names.add(base[: -len("_el")])
    return names


def _lock_is_free(lock: Path) -> bool:
    """True if nobody holds the Fast DDS lock file ``lock`` (its owner is gone)."""
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return True
    finally:
        os.close(fd)


def remove_orphan_segments(names: Iterable[str]) -> list[str]:
    """Remove the segments ``names`` (with lock and mutex files) whose owner has died; return what went."""
    removed = []
    for name in sorted(set(names)):
        lock = SHM_DIR / f"{name}_el"
        if not _lock_is_free(lock):
            continue  # still in use by a live participant
        for p in (SHM_DIR / name, lock, SHM_DIR / f"sem.{name}_mutex"):
            try:
                p.unlink()
                removed.append(p.name)
            except FileNotFoundError:
                pass
    return removed
