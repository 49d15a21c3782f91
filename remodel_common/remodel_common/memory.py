"""Keep freed memory in the process for the next frame (glibc's malloc thresholds), opt-in per process.

A network run on a 640x480 frame allocates and frees buffers of a few megabytes each. By default
glibc gives such buffers back to the kernel when they are freed (large ones are mapped on their own,
and the heap's free top is trimmed), so the next frame touches fresh pages: about 3,000 page faults a
frame in the segmenter (its largest upsample took 5.7 ms instead of 0.9), 7 to 16 ms a frame on
machine B (docs/BENCHMARKS.md). Raising both thresholds above the buffers' sizes keeps that memory in the
process's heap, where the next frame reuses it. The price: the process holds on to its peak heap
(the segmenter's: some tens of megabytes more than its working set) instead of returning it.

Process-wide, as malloc is: call it from the process that runs the frames (CableSegmenter does, unless
told not to). Elsewhere than glibc (macOS, musl) it does nothing and says so. No rclpy here.
"""

from __future__ import annotations

import ctypes
import ctypes.util
from functools import cache

from .errors import ConfigurationError

# mallopt's parameter numbers (glibc's malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
# Above the largest buffer of a frame (a 640x480 network's biggest tensor is 7.4 MB) and the peak of
# what a frame frees, with room for a larger image; glibc accepts thresholds up to half its heap size.
MMAP_THRESHOLD_BYTES = 64 * 1024 * 1024
TRIM_THRESHOLD_BYTES = 256 * 1024 * 1024


@cache
def _glibc() -> ctypes.CDLL | None:
    name = ctypes.util.find_library("c")
    if name is None:
        return None
    try:
        libc = ctypes.CDLL(name)
    except OSError:
        return None
    return libc if hasattr(libc, "mallopt") and hasattr(libc, "gnu_get_libc_version") else None


def keep_freed_memory(
    mmap_threshold_bytes: int = MMAP_THRESHOLD_BYTES, trim_threshold_bytes: int = TRIM_THRESHOLD_BYTES
) -> bool:
    """Have glibc keep freed buffers below ``mmap_threshold_bytes`` in the heap, and give the heap's free
    top back only beyond ``trim_threshold_bytes``. True where set; False where the C library is not glibc
    or refused the values (nothing changed then, or only the first). ConfigurationError for thresholds
    that are not positive, or a trim threshold below the mmap one."""
    if mmap_threshold_bytes <= 0:
        raise ConfigurationError("mmap_threshold_bytes", f"must be positive, got {mmap_threshold_bytes}")
    if trim_threshold_bytes < mmap_threshold_bytes:
        raise ConfigurationError(
            "trim_threshold_bytes",
            f"must be at least mmap_threshold_bytes ({mmap_threshold_bytes}), got {trim_threshold_bytes}",
        )
    libc = _glibc()
    if libc is None:
        return False
    # Both or the gain is lost: a fixed mmap threshold alone turns off glibc's own raising of it, and a
    # trim threshold alone leaves large buffers mapped on their own (each a fresh set of pages).
    return bool(
        libc.mallopt(_M_MMAP_THRESHOLD, int(mmap_threshold_bytes))
        and libc.mallopt(_M_TRIM_THRESHOLD, int(trim_threshold_bytes))
    )
