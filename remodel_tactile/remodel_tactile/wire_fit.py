"""Wire shape on the tactile pad: Algorithm 1 of deliverable D5.2 (equations 5 to 8).

Input: the offset-removed cell voltages Δv (volts, cell order of
:mod:`remodel_tactile.layout`). Output: the main direction, the column or row
centroids (mm, finger frame), and least-squares fits of a line and a parabola.

* HORIZONTAL (h > v): column centroids y_j^c (7); y = m x + n and y = a x^2 + b x + c.
* VERTICAL (h <= v): row centroids x_i^c (8); x = m y + n and x = a y^2 + b y + c (4).

The deliverable says h > v is horizontal and h < v vertical; a tie is
reported as VERTICAL (it only happens for degenerate maps).

The sums, centroids and fits run in one compiled pass (numba): a frame is a few microseconds, so a
reader at 500 Hz per finger spends its time on the link, not here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from remodel_common.compiled import compiled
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


# What _algorithm_1 found, besides a contact.
_NON_FINITE, _UNDER_THRESHOLD, _TOO_FEW_POINTS = 1, 2, 3


@compiled
def _fit_points(
    abscissae: FloatArray, values: FloatArray, valid: npt.NDArray[np.bool_], count: int, line_pinv: FloatArray,
    parabola_pinv: FloatArray,
) -> tuple[float, float, float, float, float]:  # fmt: skip
    """(m, n, a, b, c): least-squares line and parabola through the valid points; with every point present a
    fixed product with the precomputed pseudo-inverses."""
    if count == abscissae.shape[0]:
        m = n = a = b = c = 0.0
        for k in range(count):
            m += line_pinv[0, k] * values[k]
            n += line_pinv[1, k] * values[k]
            a += parabola_pinv[0, k] * values[k]
            b += parabola_pinv[1, k] * values[k]
            c += parabola_pinv[2, k] * values[k]
        return m, n, a, b, c
    line, parabola, y = np.empty((count, 2)), np.empty((count, 3)), np.empty(count)
    row = 0
    for k in range(abscissae.shape[0]):
        if valid[k]:
            t = abscissae[k]
            line[row, 0], line[row, 1] = t, 1.0
            parabola[row, 0], parabola[row, 1], parabola[row, 2] = t * t, t, 1.0
            y[row] = values[k]
            row += 1
    mn = np.linalg.lstsq(line, y)[0]
    if count >= 3:
        abc = np.linalg.lstsq(parabola, y)[0]
        return mn[0], mn[1], abc[0], abc[1], abc[2]
    return mn[0], mn[1], 0.0, mn[0], mn[1]  # two points: the parabola degenerates to the line


@compiled
def _algorithm_1(
    dv: npt.NDArray[np.floating], rows: int, cols: int, row_y_mm: FloatArray, column_x_mm: FloatArray,
    threshold_v: float, min_sum_v: float, column_line_pinv: FloatArray, column_parabola_pinv: FloatArray,
    row_line_pinv: FloatArray, row_parabola_pinv: FloatArray,
) -> tuple[int, bool, float, float, FloatArray, FloatArray, float, float, float, float, float]:  # fmt: skip
    """Equations (5) to (8) and the fits in one pass over the frame (volts, cell order, row-major):
    (status, horizontal, h, v, centroid_x_mm, centroid_y_mm, m, n, a, b, c); status 0 is a contact."""
    empty = np.empty(0)
    peak = 0.0
    column_sums, row_sums = np.zeros(cols), np.zeros(rows)
    for i in range(rows):
        for j in range(cols):
            value = np.float64(dv[i * cols + j])
            if not math.isfinite(value):
                return _NON_FINITE, True, 0.0, 0.0, empty, empty, 0.0, 0.0, 0.0, 0.0, 0.0
            peak = max(peak, abs(value))
            column_sums[j] += value
            row_sums[i] += value
    if peak < threshold_v:
        return _UNDER_THRESHOLD, True, 0.0, 0.0, empty, empty, 0.0, 0.0, 0.0, 0.0, 0.0
    h, v = column_sums.min(), row_sums.min()  # (5), (6)
    horizontal = h > v
    points = cols if horizontal else rows
    sums = column_sums if horizontal else row_sums
    valid = sums > min_sum_v
    count = int(valid.sum())
    if count < 2:
        return _TOO_FEW_POINTS, horizontal, h, v, empty, empty, 0.0, 0.0, 0.0, 0.0, 0.0
    # (7) y_j^c = sum_i y_i dv_ij / sum_i dv_ij, or (8) x_i^c = sum_j x_j dv_ij / sum_j dv_ij
    centroids = np.zeros(points)
    for i in range(rows):
        for j in range(cols):
            value = np.float64(dv[i * cols + j])
            if horizontal:
                centroids[j] += row_y_mm[i] * value
            else:
                centroids[i] += column_x_mm[j] * value
    for k in range(points):
        centroids[k] /= sums[k] if valid[k] else 1.0
    if horizontal:
        m, n, a, b, c = _fit_points(column_x_mm, centroids, valid, count, column_line_pinv, column_parabola_pinv)
        return 0, horizontal, h, v, column_x_mm[valid], centroids[valid], m, n, a, b, c
    m, n, a, b, c = _fit_points(row_y_mm, centroids, valid, count, row_line_pinv, row_parabola_pinv)
    return 0, horizontal, h, v, centroids[valid], row_y_mm[valid], m, n, a, b, c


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
        # The kernel's arguments after the frame: the pad's shape and the fits' pseudo-inverses.
        self._geometry: tuple[Any, ...] = (
            layout.rows,
            layout.cols,
            np.ascontiguousarray(layout.row_y_mm, dtype=np.float64),
            np.ascontiguousarray(layout.column_x_mm, dtype=np.float64),
            self.contact_threshold_v,
            self.min_sum_v,
            *(np.linalg.pinv(np.vander(layout.column_x_mm, d)) for d in (2, 3)),
            *(np.linalg.pinv(np.vander(layout.row_y_mm, d)) for d in (2, 3)),
        )

    def estimate(self, delta_v: npt.ArrayLike) -> WireFit:
        """Run Algorithm 1 on one frame of offset-removed voltages (volts, cell order)."""
        dv = delta_v if isinstance(delta_v, np.ndarray) else np.asarray(delta_v, dtype=np.float64)
        if dv.dtype not in (np.float32, np.float64):
            dv = dv.astype(np.float64)
        if dv.shape != (self.layout.cell_count,):
            raise InvalidValueError(f"expected {self.layout.cell_count} cell values, got shape {dv.shape}")
        status, horizontal, h, v, centroid_x, centroid_y, m, n, a, b, c = _algorithm_1(
            np.ascontiguousarray(dv), *self._geometry
        )
        if status == _NON_FINITE:
            return no_contact("non-finite voltages in the frame")
        if status == _UNDER_THRESHOLD:
            return no_contact(f"all variations under {self.contact_threshold_v:g} V")
        if status == _TOO_FEW_POINTS:
            return no_contact(f"fewer than 2 {'columns' if horizontal else 'rows'} with a positive sum", h, v)
        return WireFit(
            in_contact=True,
            main_direction=MainDirection.HORIZONTAL if horizontal else MainDirection.VERTICAL,
            h=h,
            v=v,
            centroid_x_mm=centroid_x,
            centroid_y_mm=centroid_y,
            m=m,
            n=n,
            a=a,
            b=b,
            c=c,
        )


def warm_up() -> None:
    """Compile Algorithm 1 for frames of both float widths (numba caches it on disk; `make setup` calls this)."""
    estimator = SeedWireEstimator()
    frame = np.zeros(DEFAULT_LAYOUT.cell_count)
    frame[10:15] = 0.5
    for dtype in (np.float64, np.float32):
        estimator.estimate(frame.astype(dtype))
