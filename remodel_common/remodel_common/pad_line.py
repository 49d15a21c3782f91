"""The line of ``FirstOrderParams`` (equation 2 of D5.2) as an offset and an angle on the pad.

The message carries Algorithm 1's line in one of two forms, chosen by its main
direction; every consumer (the coordinator, the demos, the estimator's own
seed) reads it the same way through :func:`line_offset_angle`. Pad frame: origin
at the pad centre, x along the pad's rows, mm.
"""

from __future__ import annotations

import math
from enum import IntEnum


class MainDirection(IntEnum):
    """Main direction of the wire on the pad; values match the remodel_msgs constants."""

    HORIZONTAL = 0
    VERTICAL = 1


def line_offset_angle(main_direction: int, m: float, n: float) -> tuple[float, float]:
    """(offset_mm, angle_rad) of the line of equation (2), in the WireContact / WireEstimate convention.

    HORIZONTAL: y = m x + n. VERTICAL: x = m y + n. The angle is from the
    pad's x-axis in (-pi/2, pi/2]; the offset is the signed distance from the
    pad centre along the normal (-sin, cos) of that angle.
    """
    if main_direction == MainDirection.HORIZONTAL:
        theta = math.atan(m)
        return n * math.cos(theta), theta  # the point (0, n) lies on the line
    theta = math.atan2(1.0, m)  # direction (m, 1)
    if theta > math.pi / 2:
        theta -= math.pi
    return -n * math.sin(theta), theta  # the point (n, 0) lies on the line
