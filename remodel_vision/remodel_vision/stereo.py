"""The grasp point's depth by triangulation from a second camera (the deliverable's proposed stereo set-up).

One camera gives the grasp frame only at a known distance (the cable in a
plane parallel to the image). With a second, calibrated camera, each grasp
point (s = 0.45 and s = 0.55 on the left camera's spline) is matched on the
right camera's spline where the point's epipolar line crosses it, and the
two rays are triangulated. The match is only well defined where the
epipolar line crosses the cable at an angle: put the second camera *across*
the cable from the first (for a horizontal cable, one camera above the
other), not along it. Frames: the left camera's optical frame (x right,
y down, z forward), metres. No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from .cable_model import AXIS_S, GRASP_S, CableSpline, GraspFrameImage, PinholeCamera, grasp_pose_from_points
from .errors import InvalidValueError, StereoError

FloatArray = npt.NDArray[np.float64]


def _skew(v: FloatArray) -> FloatArray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class StereoRig:
    """Two calibrated pinhole cameras; ``transform_right_to_left`` is the right camera's pose in the left frame."""

    left: PinholeCamera
    right: PinholeCamera
    transform_right_to_left: FloatArray  # 4x4

    def __post_init__(self) -> None:
        t = np.asarray(self.transform_right_to_left, dtype=np.float64)
        if t.shape != (4, 4) or not np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3), atol=1e-6):
            raise InvalidValueError("transform_right_to_left must be a 4x4 rigid transform")
        if float(np.linalg.norm(t[:3, 3])) < 1e-6:
            raise InvalidValueError("the two cameras are at the same place: a stereo rig needs a baseline")

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.transform_right_to_left[:3, 3]))

    def projections(self) -> tuple[FloatArray, FloatArray]:
        """3x4 projection matrices of the left and right camera for points in the left frame."""
        rotation, position = self.transform_right_to_left[:3, :3], self.transform_right_to_left[:3, 3]
        left = self.left.matrix @ np.hstack((np.eye(3), np.zeros((3, 1))))
        right = self.right.matrix @ np.hstack((rotation.T, (-rotation.T @ position)[:, None]))
        return left, right

    def fundamental(self) -> FloatArray:
        """F with x_right^T F x_left = 0 for homogeneous pixels of one 3D point."""
        rotation, position = self.transform_right_to_left[:3, :3], self.transform_right_to_left[:3, 3]
        # A left-frame point X is R^T (X - t) in the right frame: essential matrix [-R^T t]x R^T.
        essential = _skew(-rotation.T @ position) @ rotation.T
        fundamental: FloatArray = np.linalg.inv(self.right.matrix).T @ essential @ np.linalg.inv(self.left.matrix)
        return fundamental


def stereo_camera_above(baseline_m: float, distance_m: float) -> FloatArray:
    """Pose (4x4, in the first camera's frame) of a second camera ``baseline_m`` above, tilted down to ``distance_m``.

    Above, because the deliverable's cable runs left to right: the epipolar
    lines then cross it. The tilt is about the optical x axis (roll in
    dlo_detector_node's ``right_camera_rpy_rad``).
    """
    if baseline_m <= 0 or distance_m <= 0:
        raise InvalidValueError("baseline and distance must be positive")
    tilt = -math.atan2(baseline_m, distance_m)
    transform = np.eye(4)
    c, s = math.cos(tilt), math.sin(tilt)
    transform[:3, :3] = [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
    transform[:3, 3] = [0.0, -baseline_m, 0.0]  # optical y points down
    return transform


@dataclass(frozen=True)
class StereoMatch:
    """Where the epipolar line of a left pixel crosses the right spline."""

    right_px: FloatArray
    s_right: float
    crossing_angle_rad: float  # between the epipolar line and the cable, pi/2 is best


def match_on_spline(
    rig: StereoRig,
    left_px: npt.ArrayLike,
    right_spline: CableSpline,
    s_hint: float,
    min_crossing_angle_rad: float = math.radians(20.0),
    samples: int = 800,
) -> StereoMatch:
    """The right-image point of the cable seen at ``left_px``: its epipolar line's crossing with the spline.

    With several crossings the one whose s is nearest ``s_hint`` (the left
    point's s) is taken. Raises StereoError when the line misses the cable
    or runs along it (closer than ``min_crossing_angle_rad``).
    """
    u, v = np.asarray(left_px, dtype=np.float64)
    line = rig.fundamental() @ np.array([u, v, 1.0])
    norm = math.hypot(line[0], line[1])
    if norm < 1e-12:
        raise StereoError("the left point is the epipole: no epipolar line")
    line /= norm
    s, points = right_spline.sample(samples)
    signed = points @ line[:2] + line[2]
    crossings = np.nonzero(np.signbit(signed[:-1]) != np.signbit(signed[1:]))[0]
    if len(crossings) == 0:
        raise StereoError("the epipolar line of the grasp point does not cross the cable in the second image")
    best = min(crossings, key=lambda k: abs(float(s[k]) - s_hint))
    fraction = signed[best] / (signed[best] - signed[best + 1])
    point = points[best] + fraction * (points[best + 1] - points[best])
    tangent = points[best + 1] - points[best]
    sin_angle = abs(float(tangent @ line[:2])) / max(float(np.hypot(*tangent)), 1e-12)
    angle = math.asin(min(sin_angle, 1.0))
    if angle < min_crossing_angle_rad:
        raise StereoError(
            f"the epipolar line meets the cable at {math.degrees(angle):.0f} deg: the depth is ill-defined; "
            "place the second camera across the cable, not along it"
        )
    return StereoMatch(point, float(s[best] + fraction * (s[best + 1] - s[best])), angle)


def triangulate(rig: StereoRig, left_px: npt.ArrayLike, right_px: npt.ArrayLike) -> FloatArray:
    """The 3D point (left optical frame, metres) seen at ``left_px`` and ``right_px``."""
    left, right = rig.projections()
    a = np.asarray(left_px, dtype=np.float64).reshape(2, 1)
    b = np.asarray(right_px, dtype=np.float64).reshape(2, 1)
    homogeneous = cv2.triangulatePoints(left, right, a, b)[:, 0]
    if abs(homogeneous[3]) < 1e-12:
        raise StereoError("the two rays are parallel: the point is at infinity")
    point = homogeneous[:3] / homogeneous[3]
    rotation, position = rig.transform_right_to_left[:3, :3], rig.transform_right_to_left[:3, 3]
    if point[2] <= 0 or (rotation.T @ (point - position))[2] <= 0:
        raise StereoError("the triangulated point is behind a camera: wrong match or wrong rig calibration")
    return np.asarray(point, dtype=np.float64)


@dataclass(frozen=True)
class StereoGrasp:
    position_m: FloatArray  # (3,) grasp origin, left camera frame
    rotation: FloatArray  # (3, 3) grasp axes as columns, left camera frame
    axis_point_m: FloatArray  # (3,) the point at s = 0.55
    matches: tuple[StereoMatch, StereoMatch]


def grasp_pose_stereo(
    frame: GraspFrameImage,
    right_spline: CableSpline,
    rig: StereoRig,
    s_origin: float = GRASP_S,
    s_axis: float = AXIS_S,
    min_crossing_angle_rad: float = math.radians(20.0),
) -> StereoGrasp:
    """The grasp frame with both grasp points triangulated (left camera frame)."""
    origin_match = match_on_spline(rig, frame.origin_px, right_spline, s_origin, min_crossing_angle_rad)
    axis_match = match_on_spline(rig, frame.axis_point_px, right_spline, s_axis, min_crossing_angle_rad)
    origin = triangulate(rig, frame.origin_px, origin_match.right_px)
    axis_point = triangulate(rig, frame.axis_point_px, axis_match.right_px)
    position, rotation = grasp_pose_from_points(origin, axis_point)
    return StereoGrasp(position, rotation, axis_point, (origin_match, axis_match))
