"""keep_freed_memory: freed multi-megabyte buffers are reused without fresh page faults (glibc)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from remodel_common.errors import ConfigurationError

from remodel_common import memory

# A frame's pattern, as a network's layers make it: buffers of 3.7 to 7.4 MB (a 640x480 frame's
# tensors) alive together, then all freed; 40 rounds, every page written, the minor page faults per
# round printed (after a first round that faults the heap in).
ROUNDS = """
import resource, sys
import numpy as np
from remodel_common import memory
from remodel_common.errors import ConfigurationError
if sys.argv[1] == "keep":
    assert memory.keep_freed_memory()
for k in range(41):
    if k == 1:
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    buffers = [np.ones(int(mb * 1024 * 1024) // 8) for mb in (3.7, 4.9, 7.4, 4.9, 1.2)]
    del buffers
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 40)
"""


def faults_per_round(mode: str) -> float:
    out = subprocess.run([sys.executable, "-c", ROUNDS, mode], capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


@pytest.mark.skipif(memory._glibc() is None, reason="the C library is not glibc: keep_freed_memory does nothing")
def test_freed_buffers_are_reused_without_page_faults():
    plain, kept = faults_per_round("plain"), faults_per_round("keep")
    assert plain > 1000  # 22 MB is about 5,600 pages of 4 kB, most faulted in again every round
    assert kept < 50


def test_thresholds_are_checked():
    with pytest.raises(ConfigurationError, match=r"trim_threshold_bytes.*at least"):
        memory.keep_freed_memory(64 * 1024 * 1024, 1024)
    with pytest.raises(ConfigurationError, match=r"mmap_threshold_bytes.*positive"):
        memory.keep_freed_memory(0)
