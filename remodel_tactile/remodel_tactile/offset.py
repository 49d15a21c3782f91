"""Per-cell offset: the mean voltage of the first N samples (deliverable, Section 3.2)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .errors import InvalidValueError


class OffsetEstimator:
    """Accumulates the first ``sample_count`` frames, then holds their per-cell mean until :meth:`reset`."""

    def __init__(self, sample_count: int = 50, cells: int = 25) -> None:
        if sample_count < 1:
            raise InvalidValueError("sample_count must be at least 1")
        self.sample_count = sample_count
        self._sum = np.zeros(cells, dtype=np.float64)
        self._seen = 0
        self.offset_v: npt.NDArray[np.float32] | None = None

    @property
    def ready(self) -> bool:
        return self.offset_v is not None

    def reset(self) -> None:
        """Start a new offset from the next samples (re-zero)."""
        self._sum[:] = 0.0
        self._seen = 0
        self.offset_v = None

    def update(self, volts: npt.ArrayLike) -> npt.NDArray[np.float32] | None:
        """Feed one raw frame; return it with the offset removed once the offset is known, else None."""
        frame = np.asarray(volts, dtype=np.float32)
        if self.offset_v is None:
            self._sum += frame
            self._seen += 1
            if self._seen >= self.sample_count:
                self.offset_v = (self._sum / self._seen).astype(np.float32)
            return None
        return frame - self.offset_v
