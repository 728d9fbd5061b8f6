# Copyright 2026 flexarm developers
# SPDX-License-Identifier: Apache-2.0
"""Real-time scheduling of a loop thread where the OS permits it (pure: no rclpy).

Used by the plant's realtime scheduler (``scheduler.RealtimeScheduler``) and the loop container
(``flexarm_launch.container``): SCHED_FIFO at a priority and a 1 ns timer slack for the calling
thread, normal scheduling where the OS refuses (no CAP_SYS_NICE, an rtprio limit of 0); never an
error, and the caller logs which it got.
"""

from __future__ import annotations

import os

__all__ = ["realtime_scheduling"]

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
