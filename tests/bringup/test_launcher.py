"""ProcessGroup: the nodes it started go when it goes, also when it is terminated by a signal."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

PARENT = textwrap.dedent(
    """
    import signal, sys, time
    from remodel_bringup.launcher import ProcessGroup

    # As from a terminal: a shell's background job starts with SIGINT ignored, and Python keeps it so.
    signal.signal(signal.SIGINT, signal.default_int_handler)

    with ProcessGroup(sys.argv[1]) as group:
        child = group.start("sleeper", "timeit", ["-n", "1", "import time; time.sleep(60)"])
        print(child.process.pid, flush=True)
        time.sleep(60)
    """
)


def _gone(pid: int, within_s: float) -> bool:
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT])
def test_nodes_stop_when_the_group_is_signalled(tmp_path, sig):
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        child_pid = int(parent.stdout.readline())
        assert not _gone(child_pid, 0.2)  # running
        parent.send_signal(sig)
        assert parent.wait(timeout=15) != 0
        assert _gone(child_pid, 10.0), "the node outlived its group"
    finally:
        parent.kill()
        parent.wait()
        parent.stdout.close()
