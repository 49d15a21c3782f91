"""The detector's debug picture (deliverable, Figures 6 and 7): splines and the grasp frame over the image."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np
import numpy.typing as npt

from .ariadne import DetectedCable
from .cable_model import GraspFrameImage

ImageRGB = npt.NDArray[np.uint8]


def draw_detection(
    image_rgb: ImageRGB,
    cables: Sequence[DetectedCable],
    chosen: int | None,
    frame: GraspFrameImage | None,
    axis_px: float = 40.0,
) -> ImageRGB:
    """A copy of the image with every cable's spline (the chosen one thicker) and the grasp frame (x red, y green)."""
    out = np.ascontiguousarray(image_rgb.copy())
    for k, cable in enumerate(cables):
        _, pts = cable.spline.sample(100)
        colour = (255, 255, 0) if k == chosen else (0, 200, 255)
        cv2.polylines(out, [np.round(pts).astype(np.int32)], False, colour, 3 if k == chosen else 1, cv2.LINE_AA)
        start = tuple(int(v) for v in np.round(pts[0]))
        cv2.putText(out, f"{k}: s=0", start, cv2.FONT_HERSHEY_SIMPLEX, 0.4, colour, 1, cv2.LINE_AA)
    if frame is not None:
        origin = tuple(int(v) for v in np.round(frame.origin_px))
        for axis, colour in ((frame.x_axis, (255, 0, 0)), (frame.y_axis, (0, 255, 0))):
            tip = tuple(int(v) for v in np.round(frame.origin_px + axis_px * axis))
            cv2.arrowedLine(out, origin, tip, colour, 2, cv2.LINE_AA, tipLength=0.2)
        cv2.circle(out, origin, 4, (255, 255, 255), -1, cv2.LINE_AA)
    return out
