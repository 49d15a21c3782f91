"""Drawing the tactile map (deliverable, Section 3.4 and Figure 18). Matplotlib only, no rclpy.

Dots at the cell centres sized by voltage, the fitted wire as a red line
(first order) or curve (second order), the centroids as green dots, and,
with the simulator, the true wire as a dashed blue line.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from remodel_common.pad_line import MainDirection

from .errors import InvalidValueError
from .layout import DEFAULT_LAYOUT, PAD_SIDE_MM, PadLayout

MAP, LINE, PARABOLA = "map", "line", "parabola"
MODES = (MAP, LINE, PARABOLA)


@dataclass(frozen=True)
class ShapeOverlay:
    """What to draw over the dots; every field optional. Lengths in mm, finger frame."""

    in_contact: bool = False
    main_direction: int = int(MainDirection.HORIZONTAL)
    m: float = 0.0
    n: float = 0.0
    a: float = 0.0
    b: float = 0.0
    c: float = 0.0
    centroid_x_mm: tuple[float, ...] = ()
    centroid_y_mm: tuple[float, ...] = ()


@dataclass(frozen=True)
class TrueWire:
    """A line given as offset and angle (WireContact / WireEstimate convention)."""

    offset_mm: float
    angle_rad: float
    curvature_per_mm: float = 0.0


def _line_points(wire: TrueWire, half: float) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    u = np.linspace(-2 * half, 2 * half, 200)
    c, s = math.cos(wire.angle_rad), math.sin(wire.angle_rad)
    w = 0.5 * wire.curvature_per_mm * u * u
    x = -wire.offset_mm * s + u * c - w * s
    y = wire.offset_mm * c + u * s + w * c
    return x, y


def draw_tactile_map(
    ax: Any,
    volts: npt.ArrayLike,
    *,
    layout: PadLayout = DEFAULT_LAYOUT,
    mode: str = MAP,
    overlay: ShapeOverlay | None = None,
    truth: TrueWire | None = None,
    refined: TrueWire | None = None,
    full_scale_v: float = 1.0,
    title: str = "",
) -> None:
    """Draw one tactile frame on a matplotlib Axes."""
    if mode not in MODES:
        raise InvalidValueError(f"mode must be one of {MODES}, got {mode!r}")
    values = np.asarray(volts, dtype=np.float64)
    x, y = layout.cell_xy_mm()
    half = PAD_SIDE_MM / 2
    ax.clear()
    ax.add_patch(_pad_patch(half))
    sizes = 20 + 900 * np.clip(np.abs(values) / max(full_scale_v, 1e-9), 0, 1.5)
    ax.scatter(x, y, s=sizes, c="0.25", alpha=0.8, zorder=2, label="cells (size: voltage)")
    ax.scatter(x, y, s=6, c="k", zorder=3)
    if truth is not None:
        tx, ty = _line_points(truth, half)
        ax.plot(tx, ty, "--", color="tab:blue", lw=2, zorder=4, label="true wire")
    if refined is not None:
        rx, ry = _line_points(refined, half)
        ax.plot(rx, ry, "-", color="tab:orange", lw=1.5, zorder=5, label="refined estimate")
    if overlay is not None and overlay.in_contact and mode != MAP:
        t = np.linspace(-half, half, 100)
        other = overlay.m * t + overlay.n if mode == LINE else overlay.a * t * t + overlay.b * t + overlay.c
        if overlay.main_direction == int(MainDirection.HORIZONTAL):
            ax.plot(t, other, "-", color="red", lw=2.5, zorder=6, label=f"fit ({mode})")
        else:
            ax.plot(other, t, "-", color="red", lw=2.5, zorder=6, label=f"fit ({mode})")
        if overlay.centroid_x_mm:
            ax.scatter(
                overlay.centroid_x_mm,
                overlay.centroid_y_mm,
                s=60,
                c="limegreen",
                edgecolors="darkgreen",
                zorder=7,
                label="centroids",
            )
    ax.set_xlim(-half - 1, half + 1)
    ax.set_ylim(-half - 1, half + 1)
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper right", fontsize="x-small", framealpha=0.8)


def _pad_patch(half: float) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle((-half, -half), 2 * half, 2 * half, facecolor="#f3e9d2", edgecolor="0.4", zorder=1)
