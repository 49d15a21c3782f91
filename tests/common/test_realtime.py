"""realtime_priority: SCHED_FIFO for every thread of a process, or a refusal that says how to allow it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from remodel_common.errors import RealtimeError
from remodel_common.realtime import set_realtime_priority

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_setscheduler"), reason="SCHED_FIFO is Linux-only")

# Runs in a child process: this test process must keep the ordinary scheduler.
CHILD = """
import json, os, sys, threading
from remodel_common.errors import RealtimeError
from remodel_common.realtime import set_realtime_priority
if len(sys.argv) > 1:
    os.setuid(int(sys.argv[1]))  # drop root (and CAP_SYS_NICE): the kernel must refuse
before = threading.Thread(target=threading.Event().wait, args=(5,), daemon=True)
before.start()
try:
    changed = set_realtime_priority(3)
except RealtimeError as exc:
    print(json.dumps({"refused": str(exc)}))
    sys.exit(0)
later = {}
def report():
    later["policy"] = os.sched_getscheduler(0)
after = threading.Thread(target=report)
after.start(); after.join()
policies = []
for tid in os.listdir("/proc/self/task"):
    try:
        policies.append(os.sched_getscheduler(int(tid)))
    except ProcessLookupError:
        pass  # the joined thread's OS thread can outlive join() for a moment
print(json.dumps({"changed": changed, "policies": policies, "later": later["policy"],
                  "priority": os.sched_getparam(0).sched_priority, "fifo": os.SCHED_FIFO}))
"""


def run_child(*args: str) -> dict[str, object]:
    out = subprocess.run([sys.executable, "-c", CHILD, *args], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    result: dict[str, object] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def test_zero_leaves_the_scheduler_alone():
    before = os.sched_getscheduler(0)
    assert set_realtime_priority(0) == 0
    assert os.sched_getscheduler(0) == before


@pytest.mark.parametrize("priority", [-1, 100])
def test_out_of_range_is_refused(priority):
    with pytest.raises(RealtimeError, match="outside 1 to 99"):
        set_realtime_priority(priority)


def test_without_a_task_directory_the_error_says_linux(tmp_path: Path):
    with pytest.raises(RealtimeError, match="Linux"):
        set_realtime_priority(5, task_dir=tmp_path / "missing")


def test_every_thread_and_later_ones_run_fifo_or_the_refusal_says_how():
    result = run_child()
    if "refused" in result:  # no rtprio rights here: the message must tell the user what to change
        assert "rtprio" in str(result["refused"]) and "limits.conf" in str(result["refused"])
        return
    assert result["changed"] == 2  # the main thread and the one started before the call
    assert set(result["policies"]) == {result["fifo"]}  # type: ignore[arg-type]
    assert result["later"] == result["fifo"]  # a thread started afterwards inherits it
    assert result["priority"] == 3


@pytest.mark.skipif(os.geteuid() != 0, reason="needs root to drop to an unprivileged user")
def test_an_unprivileged_process_is_refused_with_advice():
    result = run_child("65534")  # nobody
    assert "refused" in result, result
    assert "rtprio" in str(result["refused"]) and "realtime_priority to 0" in str(result["refused"])


NICE_CHILD = """
import json, os, threading
from remodel_common.realtime import set_niceness
before = threading.Thread(target=threading.Event().wait, args=(5,), daemon=True)
before.start()
changed = set_niceness(7)
later = {}
def report():
    later["nice"] = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
after = threading.Thread(target=report)
after.start(); after.join()
values = {}
for tid in os.listdir("/proc/self/task"):
    try:
        values[tid] = os.getpriority(os.PRIO_PROCESS, int(tid))
    except ProcessLookupError:
        pass
print(json.dumps({"changed": changed, "values": sorted(values.values()), "later": later["nice"],
                  "before": os.getpriority(os.PRIO_PROCESS, before.native_id)}))
"""


def test_niceness_reaches_every_thread_and_those_started_later():
    out = subprocess.run([sys.executable, "-c", NICE_CHILD], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["changed"] >= 2  # the main thread and the one started before
    assert set(result["values"]) == {7} and result["later"] == 7 and result["before"] == 7


@pytest.mark.parametrize("niceness", [-1, 20])
def test_a_niceness_out_of_range_is_refused(niceness):
    from remodel_common.realtime import set_niceness

    with pytest.raises(RealtimeError, match="outside 0 to 19"):
        set_niceness(niceness)
    assert set_niceness(0) == 0
