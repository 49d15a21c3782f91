"""The cable as a B-spline in the image, and the grasp frame on it (deliverable D5.2, Section 2.1).

The spline is parametrised by normalised arc length s in [0, 1], s = 0 at the
left side of the image. The grasp frame has its origin at s = 0.45, its
x-axis toward the point at s = 0.55, y in the image plane normal to x, and z
normal to the image plane toward the camera. In the camera optical frame
(x right, y down, z forward) "toward the camera" is -z, so the frame is
right-handed with y = z x x. Pixels are (u, v) = (column, row); metres in 3D.
No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import interpolate

from .errors import InvalidValueError, NoCableError

FloatArray = npt.NDArray[np.float64]

GRASP_S = 0.45
AXIS_S = 0.55
# Points along the cable where the spline is re-parametrised by its own arc length (and so its control
# points): 200 moved the grasp points of 153 cables of real masks by at most 0.003 px against 400, in
# 0.31 instead of 0.51 ms a cable.
ARC_LENGTH_SAMPLES = 200


@dataclass(frozen=True)
class CableSpline:
    """A smoothing B-spline through ordered centreline points, by normalised arc length."""

    tck: tuple[FloatArray, list[FloatArray], int]
    length_px: float

    @property
    def control_points_px(self) -> FloatArray:
        """(N, 2) control points (u, v) of the B-spline, pixels."""
        return np.column_stack(self.tck[1])

    def points(self, s: npt.ArrayLike) -> FloatArray:
        """(N, 2) points (u, v) at parameters ``s`` in [0, 1], pixels."""
        u, v = interpolate.splev(np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0), self.tck)
        return np.column_stack((np.atleast_1d(u), np.atleast_1d(v)))

    def sample(self, count: int = 50) -> tuple[FloatArray, FloatArray]:
        """``count`` parameters evenly spaced in [0, 1] and their points."""
        s = np.linspace(0.0, 1.0, count)
        return s, self.points(s)


def splinable_centreline(points_px: npt.ArrayLike, degree: int = 3) -> tuple[FloatArray, FloatArray]:
    """The centreline points (u, v) a spline of ``degree`` is fitted through: repeated points dropped,
    left end first; and their cumulative chord length, pixels. Raises NoCableError where no spline can
    be fitted (fewer than ``degree + 1`` distinct points, zero length), so that a caller can tell
    before it fits."""
    pts = np.asarray(points_px, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InvalidValueError(f"points must be (N, 2), got {pts.shape}")
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(np.diff(pts, axis=0) != 0, axis=1)  # splprep fails on repeated points
    pts = pts[keep]
    if len(pts) < degree + 1:
        raise NoCableError(f"a cable needs at least {degree + 1} distinct centreline points, got {len(pts)}")
    if pts[0, 0] > pts[-1, 0]:  # s = 0 on the left side of the image
        pts = pts[::-1]
    chord = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))))
    if chord[-1] <= 0:
        raise NoCableError("the centreline has zero length")
    return pts, chord


def fit_cable_spline(points_px: npt.ArrayLike, smoothing_px: float = 1.0, degree: int = 3) -> CableSpline:
    """Fit a spline through ordered centreline points (u, v), pixels, with s = 0 at the left end.

    ``smoothing_px``: the RMS distance from the points that the spline may
    keep (scipy's s = N * smoothing^2). Raises NoCableError for fewer than
    ``degree + 1`` distinct points or a zero-length cable.
    """
    pts, chord = splinable_centreline(points_px, degree)
    length = float(chord[-1])
    tck, _ = interpolate.splprep(pts.T, u=chord / length, k=degree, s=len(pts) * smoothing_px**2)
    fine = np.linspace(0, 1, ARC_LENGTH_SAMPLES)
    u, v = interpolate.splev(fine, tck)
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(u), np.diff(v)))))
    # Re-parametrise by the spline's own arc length, so that s is exactly normalised length.
    resampled = np.column_stack(interpolate.splev(np.interp(np.linspace(0, arc[-1], len(fine)), arc, fine), tck))
    tck, _ = interpolate.splprep(resampled.T, u=np.linspace(0, 1, len(fine)), k=degree, s=0.0)
    return CableSpline(tck=tck, length_px=float(arc[-1]))


@dataclass(frozen=True)
class GraspFrameImage:
    """The grasp frame in the image: origin at s = 0.45, x toward s = 0.55 (pixels, unit vectors)."""

    origin_px: FloatArray
    axis_point_px: FloatArray
    x_axis: FloatArray
    y_axis: FloatArray  # in the image plane, normal to x, so that (x, y, z toward camera) is right-handed

    @property
    def angle_rad(self) -> float:
        """Angle of the x-axis from +u toward +v (image coordinates), rad."""
        return math.atan2(self.x_axis[1], self.x_axis[0])


def grasp_frame_in_image(spline: CableSpline, s_origin: float = GRASP_S, s_axis: float = AXIS_S) -> GraspFrameImage:
    """The deliverable's grasp frame on ``spline``."""
    origin, axis_point = spline.points([s_origin, s_axis])
    direction = axis_point - origin
    norm = float(np.hypot(*direction))
    if norm == 0:
        raise NoCableError("the grasp points at s = 0.45 and 0.55 coincide")
    x = direction / norm
    # z points toward the camera (out of the image); in (u, v) with v down, y = z x x is (x_v, -x_u).
    y = np.array([x[1], -x[0]])
    return GraspFrameImage(origin, axis_point, x, y)


@dataclass(frozen=True)
class PinholeCamera:
    """Intrinsics of a pinhole camera without distortion (pixels)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @property
    def matrix(self) -> FloatArray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def back_project(self, uv_px: npt.ArrayLike, depth_m: float) -> FloatArray:
        """The 3D point (camera optical frame, metres) at ``depth_m`` along the ray of pixel (u, v)."""
        u, v = np.asarray(uv_px, dtype=np.float64)
        return np.array([(u - self.cx) / self.fx * depth_m, (v - self.cy) / self.fy * depth_m, depth_m])

    def project(self, points_m: npt.ArrayLike) -> FloatArray:
        """(N, 2) pixels of (N, 3) points in the camera optical frame."""
        pts = np.atleast_2d(np.asarray(points_m, dtype=np.float64))
        return np.column_stack((self.fx * pts[:, 0] / pts[:, 2] + self.cx, self.fy * pts[:, 1] / pts[:, 2] + self.cy))


def grasp_pose_from_points(origin_m: npt.ArrayLike, axis_point_m: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(position, rotation with the frame's axes as columns) from the 3D points at s = 0.45 and 0.55.

    x toward the axis point; z toward the camera (-z of the optical frame)
    made normal to x; y = z x x.
    """
    origin = np.asarray(origin_m, dtype=np.float64)
    x = np.asarray(axis_point_m, dtype=np.float64) - origin
    norm = float(np.linalg.norm(x))
    if norm == 0:
        raise NoCableError("the grasp points at s = 0.45 and 0.55 coincide")
    x /= norm
    z = np.array([0.0, 0.0, -1.0])  # toward the camera
    z = z - x * float(z @ x)
    z_norm = float(np.linalg.norm(z))
    if z_norm < 1e-9:
        raise NoCableError("the cable points straight at the camera: no grasp frame")
    z /= z_norm
    y = np.cross(z, x)
    return origin, np.column_stack((x, y, z))


def grasp_pose_in_camera(
    frame: GraspFrameImage, camera: PinholeCamera, depth_m: float
) -> tuple[FloatArray, FloatArray]:
    """(position (3,), rotation (3, 3) with the frame's axes as columns) in the camera optical frame.

    Both grasp points are taken at the known camera distance ``depth_m``
    (the deliverable's set-up: the cable in a plane parallel to the image);
    :mod:`remodel_vision.stereo` triangulates them instead when a second
    camera is present.
    """
    if depth_m <= 0:
        raise InvalidValueError(f"depth must be positive, got {depth_m}")
    return grasp_pose_from_points(
        camera.back_project(frame.origin_px, depth_m), camera.back_project(frame.axis_point_px, depth_m)
    )
