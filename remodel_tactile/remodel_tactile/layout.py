"""Geometry of the 5x5 tactile pad (deliverable D5.2, Figures 14 and 17).

Finger frame: origin at the pad centre, x along the rows (left to right as
seen looking at the pad), y along the columns (bottom to top), z out of the
pad. Cell k (1-based, Figure 14) sits in row i = (k-1)//5 + 1 (row 1 on top)
and column j = (k-1)%5 + 1 (column 1 on the left). All lengths in millimetres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from .errors import InvalidValueError

FloatArray = npt.NDArray[np.float64]

PITCH_MM = 3.55
"""Distance between adjoining photo-reflectors, mm."""

PAD_SIDE_MM = 25.0
"""Side of the silicone pad, mm."""


@dataclass(frozen=True)
class PadLayout:
    """Cell coordinates of a rows x cols pad with a regular pitch, centred on the pad."""

    rows: int = 5
    cols: int = 5
    pitch_mm: float = PITCH_MM
    # Derived, filled in __post_init__.
    column_x_mm: FloatArray = field(init=False, repr=False, compare=False)
    row_y_mm: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.rows < 2 or self.cols < 2:
            raise InvalidValueError(f"a pad needs at least 2x2 cells, got {self.rows}x{self.cols}")
        col_x = (np.arange(self.cols) - (self.cols - 1) / 2.0) * self.pitch_mm
        row_y = ((self.rows - 1) / 2.0 - np.arange(self.rows)) * self.pitch_mm
        col_x.setflags(write=False)
        row_y.setflags(write=False)
        object.__setattr__(self, "column_x_mm", col_x)
        object.__setattr__(self, "row_y_mm", row_y)

    @property
    def cell_count(self) -> int:
        return self.rows * self.cols

    def cell_xy_mm(self) -> tuple[FloatArray, FloatArray]:
        """x and y of every cell in cell order (k = 0 .. rows*cols-1), each shape (rows*cols,)."""
        x = np.tile(self.column_x_mm, self.rows)
        y = np.repeat(self.row_y_mm, self.cols)
        return x, y


DEFAULT_LAYOUT = PadLayout()
