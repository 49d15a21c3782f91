"""Wire shape on the tactile pad: Algorithm 1 of deliverable D5.2 (equations 5 to 8).

Input: the offset-removed cell voltages Δv (volts, cell order of
:mod:`remodel_tactile.layout`). Output: the main direction, the column or row
centroids (mm, finger frame), and least-squares fits of a line and a parabola.

* HORIZONTAL (h > v): column centroids y_j^c (7); y = m x + n and y = a x^2 + b x + c.
* VERTICAL (h <= v): row centroids x_i^c (8); x = m y + n and x = a y^2 + b y + c (4).

The deliverable says h > v is horizontal and h < v vertical; a tie is
reported as VERTICAL (it only happens for degenerate maps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from remodel_common.pad_line import MainDirection, line_offset_angle

from .errors import InvalidValueError
from .layout import DEFAULT_LAYOUT, FloatArray, PadLayout


@dataclass(frozen=True)
class WireFit:
    """Result of Algorithm 1 for one tactile frame.

    ``in_contact`` False means no wire: then every number is 0 and the
    centroid arrays are empty, and ``reason`` says why.
    """

    in_contact: bool
    main_direction: MainDirection
    h: float  # equation (5), volts
    v: float  # equation (6), volts
    centroid_x_mm: FloatArray
    centroid_y_mm: FloatArray
    m: float  # slope of (2): dy/dx (HORIZONTAL) or dx/dy (VERTICAL)
    n: float  # intercept of (2), mm
    a: float  # parabola (3)/(4), 1/mm
    b: float
    c: float  # mm
    reason: str = ""

    @property
    def angle_rad(self) -> float:
        """Angle of the fitted line from the pad's x-axis, rad, in (-pi/2, pi/2]."""
        return line_offset_angle(self.main_direction, self.m, self.n)[1] if self.in_contact else 0.0

    @property
    def offset_mm(self) -> float:
        """Signed perpendicular distance from the pad centre to the fitted line, mm."""
        return line_offset_angle(self.main_direction, self.m, self.n)[0] if self.in_contact else 0.0


_EMPTY = np.zeros(0)


def no_contact(reason: str, h: float = 0.0, v: float = 0.0) -> WireFit:
    """The 'no wire on the pad' result."""
    return WireFit(
        in_contact=False,
        main_direction=MainDirection.HORIZONTAL,
        h=h,
        v=v,
        centroid_x_mm=_EMPTY,
        centroid_y_mm=_EMPTY,
        m=0.0,
        n=0.0,
        a=0.0,
        b=0.0,
        c=0.0,
        reason=reason,
    )


class _Fitter:
    """Least-squares line and parabola through points at fixed abscissae.

    With all abscissae present the solution is a fixed matrix product
    (precomputed pseudo-inverses), which keeps a frame well under 50 us.
    """

    def __init__(self, abscissae: FloatArray) -> None:
        self._t = np.asarray(abscissae, dtype=np.float64)
        self._line_pinv = np.linalg.pinv(np.vander(self._t, 2))
        self._parabola_pinv = np.linalg.pinv(np.vander(self._t, 3))

    def fit(self, valid: npt.NDArray[np.bool_], values: FloatArray) -> tuple[float, float, float, float, float]:
        """(m, n, a, b, c) for the points (t[valid], values[valid]); needs at least 2 points."""
        if valid.all():
            m, n = self._line_pinv @ values
            a, b, c = self._parabola_pinv @ values
            return float(m), float(n), float(a), float(b), float(c)
        t, y = self._t[valid], values[valid]
        m, n = np.linalg.lstsq(np.vander(t, 2), y, rcond=None)[0]
        if t.size >= 3:
            a, b, c = np.linalg.lstsq(np.vander(t, 3), y, rcond=None)[0]
        else:  # two points: the parabola degenerates to the line
            a, b, c = 0.0, m, n
        return float(m), float(n), float(a), float(b), float(c)


class SeedWireEstimator:
    """Algorithm 1 of the deliverable, exactly: main direction from (5)-(6), centroids (7)-(8), least squares.

    Parameters
    ----------
    contact_threshold_v:
        A frame is "no contact" when every |Δv| is below this (volts).
    min_sum_v:
        A column (row) whose Δv sum is at or below this has no centroid
        (avoids dividing by zero or by noise).
    """

    def __init__(
        self,
        layout: PadLayout = DEFAULT_LAYOUT,
        contact_threshold_v: float = 0.05,
        min_sum_v: float = 1e-6,
    ) -> None:
        if contact_threshold_v <= 0:
            raise InvalidValueError("contact_threshold_v must be positive")
        self.layout = layout
        self.contact_threshold_v = float(contact_threshold_v)
        self.min_sum_v = float(min_sum_v)
        self._col_fitter = _Fitter(layout.column_x_mm)
        self._row_fitter = _Fitter(layout.row_y_mm)

    def estimate(self, delta_v: npt.ArrayLike) -> WireFit:
        """Run Algorithm 1 on one frame of offset-removed voltages (volts, cell order)."""
        layout = self.layout
        dv = (
            delta_v
            if isinstance(delta_v, np.ndarray) and delta_v.dtype == np.float64
            else np.asarray(delta_v, dtype=np.float64)
        )
        if dv.shape != (layout.cell_count,):
            raise InvalidValueError(f"expected {layout.cell_count} cell values, got shape {dv.shape}")
        grid = dv.reshape(layout.rows, layout.cols)
        peak = float(np.abs(dv).max())  # NaN propagates: one pass checks both
        if not math.isfinite(peak):
            return no_contact("non-finite voltages in the frame")
        if peak < self.contact_threshold_v:
            return no_contact(f"all variations under {self.contact_threshold_v:g} V")
        column_sums = grid.sum(axis=0)  # sum over rows i for each column j
        row_sums = grid.sum(axis=1)  # sum over columns j for each row i
        h = float(column_sums.min())  # (5)
        v = float(row_sums.min())  # (6)
        if h > v:
            direction = MainDirection.HORIZONTAL
            valid = column_sums > self.min_sum_v
            # (7): y_j^c = sum_i y_i dv_ij / sum_i dv_ij
            safe = np.where(valid, column_sums, 1.0)
            centroid_y = (layout.row_y_mm @ grid) / safe
            centroid_x = layout.column_x_mm.copy()
            fitter, ordinates = self._col_fitter, centroid_y
        else:
            direction = MainDirection.VERTICAL
            valid = row_sums > self.min_sum_v
            # (8): x_i^c = sum_j x_j dv_ij / sum_j dv_ij
            safe = np.where(valid, row_sums, 1.0)
            centroid_x = (grid @ layout.column_x_mm) / safe
            centroid_y = layout.row_y_mm.copy()
            fitter, ordinates = self._row_fitter, centroid_x
        if int(valid.sum()) < 2:
            return no_contact(
                f"fewer than 2 {'columns' if direction is MainDirection.HORIZONTAL else 'rows'} with a positive sum",
                h,
                v,
            )
        m, n, a, b, c = fitter.fit(valid, ordinates)
        return WireFit(
            in_contact=True,
            main_direction=direction,
            h=h,
            v=v,
            centroid_x_mm=centroid_x[valid],
            centroid_y_mm=centroid_y[valid],
            m=m,
            n=n,
            a=a,
            b=b,
            c=c,
        )
