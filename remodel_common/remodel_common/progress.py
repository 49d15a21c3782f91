"""Progress where people wait: done / total, the time left, on one line of a stream.

Plain code, with the clock passed in (tests give their own): the trainers, the demo and the benchmarks
use it instead of each printing its own.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO


def time_left_s(done: int, total: int, elapsed_s: float) -> float:
    """The time left at the pace so far, s (NaN before the first step is done)."""
    if done <= 0:
        return float("nan")
    return elapsed_s / done * max(total - done, 0)


def format_time_left(seconds: float) -> str:
    """``ETA 42 s``, ``ETA 3 min 05 s``, or ``ETA ?`` before anything is known."""
    if seconds != seconds:  # NaN
        return "ETA ?"
    whole = round(seconds)
    return f"ETA {whole} s" if whole < 120 else f"ETA {whole // 60} min {whole % 60:02d} s"


class ProgressBar:
    """A bar redrawn in place on ``stream`` (stderr by default): ``label: [####....] 3/10 ETA 12 s extra``."""

    def __init__(
        self,
        label: str,
        total: int,
        stream: TextIO | None = None,
        clock: Callable[[], float] = time.monotonic,
        width: int = 30,
    ) -> None:
        self.label, self.total, self.width = label, max(total, 1), width
        self.stream = stream if stream is not None else sys.stderr
        self.clock = clock
        self.start_s = clock()

    def update(self, done: int, extra: str = "") -> None:
        filled = int(self.width * min(done, self.total) / self.total)
        left = format_time_left(time_left_s(done, self.total, self.clock() - self.start_s))
        bar = "#" * filled + "." * (self.width - filled)
        self.stream.write(f"\r{self.label}: [{bar}] {done}/{self.total} {left} {extra}".rstrip())
        if done >= self.total:
            self.stream.write("\n")
        self.stream.flush()
