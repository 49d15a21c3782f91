"""Real-time scheduling for the 500 Hz processes (Linux SCHED_FIFO), opt-in.

Under the ordinary scheduler a woken thread can wait a few milliseconds for
a core that another busy process holds; that wait, not the work, is the tail
of the latency from a frame's read to its fit (docs/BENCHMARKS.md). A
SCHED_FIFO thread runs as soon as it wakes. The Panda's control PC already
grants this (libfranka needs it): ``rtprio`` in /etc/security/limits.conf or
CAP_SYS_NICE. The nodes' ``realtime_priority`` parameter calls this after
they have started their threads; 0 leaves the process alone. No rclpy here.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from .errors import RealtimeError

MAX_PRIORITY = 99
HOW_TO_ALLOW = (
    "allow it with a line '<user> - rtprio 99' in /etc/security/limits.conf (log in again), "
    "or give the process CAP_SYS_NICE, or set realtime_priority to 0"
)


def set_realtime_priority(priority: int, task_dir: Path = Path("/proc/self/task")) -> int:
    """Put every thread of this process under SCHED_FIFO at ``priority`` (1 to 99); 0 does nothing.

    Threads started later inherit the policy of the thread that starts them,
    so calling this once the DDS threads exist covers them too. Returns the
    number of threads changed. Raises RealtimeError when the system refuses
    (the message says how to allow it) or the priority is out of range.
    """
    if priority == 0:
        return 0
    if not 1 <= priority <= MAX_PRIORITY:
        raise RealtimeError(f"real-time priority {priority} is outside 1 to {MAX_PRIORITY} (0: off)")
    if not hasattr(os, "sched_setscheduler") or not task_dir.is_dir():
        raise RealtimeError("real-time priorities need Linux (SCHED_FIFO); set realtime_priority to 0")
    return _each_thread(
        task_dir,
        lambda tid: os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority)),
        f"SCHED_FIFO priority {priority}",
        HOW_TO_ALLOW,
    )


def _each_thread(task_dir: Path, apply: Callable[[int], None], what: str, how_to_allow: str) -> int:
    """``apply`` to every thread id of ``task_dir``; the number changed. RealtimeError when one is refused."""
    changed = 0
    for entry in sorted(task_dir.iterdir()):
        try:
            apply(int(entry.name))
        except ProcessLookupError:
            continue  # the thread ended meanwhile
        except PermissionError as exc:
            raise RealtimeError(f"{what} refused ({exc.strerror}): {how_to_allow}") from exc
        changed += 1
    return changed


MAX_NICENESS = 19


def set_niceness(niceness: int, task_dir: Path = Path("/proc/self/task")) -> int:
    """Set the nice value of every thread of this process to ``niceness`` (0 to 19); 0 does nothing.

    The ordinary scheduler's other lever, and one that needs no rights when it only raises the value: a
    process doing work that can wait (the refined wire estimate) yields the cores to the one on the
    frame's path (read_sensor_node fitting Algorithm 1) when both are ready. Threads started later
    inherit it. Returns the number of threads changed; RealtimeError when out of range or refused.
    """
    if niceness == 0:
        return 0
    if not 0 <= niceness <= MAX_NICENESS:
        raise RealtimeError(f"niceness {niceness} is outside 0 to {MAX_NICENESS} (0: unchanged)")
    if not hasattr(os, "setpriority") or not task_dir.is_dir():
        raise RealtimeError("per-thread nice values need Linux; set niceness to 0")
    # On Linux PRIO_PROCESS with a thread's id sets that thread alone.
    return _each_thread(
        task_dir,
        lambda tid: os.setpriority(os.PRIO_PROCESS, tid, niceness),
        f"nice value {niceness}",
        "lowering it needs CAP_SYS_NICE",
    )
