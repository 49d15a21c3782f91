"""The camera's pose from the ArUco marker on the finger (deliverable D5.2, Section 2.1, Figures 2-3).

The camera sees the marker and gives its pose in the camera frame (PnP on the
four corners); the robot's kinematics give the marker's pose in the world;
together, equation (1):

    transform_camera_to_world = transform_marker_to_world @ inverse(transform_marker_to_camera)

Transforms are 4x4 homogeneous matrices, ``transform_a_to_b`` mapping
coordinates in frame a to frame b (the pose of a in b), as everywhere in this
project (remodel_common.frames). Metres. No rclpy.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from .cable_model import PinholeCamera
from .errors import InvalidValueError, MarkerNotFoundError, VisionError

FloatArray = npt.NDArray[np.float64]

# The marker on the finger is an ArUco marker of this dictionary (4x4 bits, ids 0 to 49).
ARUCO_DICTIONARY = cv2.aruco.DICT_4X4_50


def marker_object_points(size_m: float) -> FloatArray:
    """The marker's corners in its own frame, ArUco order (top-left, top-right, bottom-right, bottom-left)."""
    h = size_m / 2
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


@dataclass(frozen=True)
class MarkerObservation:
    marker_id: int
    corners_px: FloatArray  # (4, 2), ArUco order
    transform_marker_to_camera: FloatArray  # 4x4, the chosen solution
    reprojection_error_px: float
    # The other pose of the planar ambiguity (IPPE) and its error: for a small marker seen
    # nearly face-on both fit the corners almost equally well.
    alternative_transform: FloatArray | None = None
    alternative_error_px: float = float("inf")


def detect_marker(
    image_rgb: npt.NDArray[np.uint8],
    camera: PinholeCamera,
    marker_id: int,
    marker_size_m: float,
    distortion: Sequence[float] = (0.0, 0.0, 0.0, 0.0, 0.0),
    prior_rotation: FloatArray | None = None,
) -> MarkerObservation:
    """Find marker ``marker_id`` and solve its pose. Raises MarkerNotFoundError.

    ``prior_rotation`` (3x3, marker in camera), e.g. from the robot's kinematics and a rough
    camera pose, picks between the two poses of the planar ambiguity; without it the one with
    the smaller reprojection error is taken.
    """
    grey = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2GRAY)
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(ARUCO_DICTIONARY), params)
    corners, ids, _ = detector.detectMarkers(grey)
    if ids is None or marker_id not in ids.ravel():
        seen = [] if ids is None else sorted(int(i) for i in ids.ravel())
        raise MarkerNotFoundError(f"marker {marker_id} not found (seen: {seen or 'none'})")
    found = np.asarray(corners[int(np.nonzero(ids.ravel() == marker_id)[0][0])], dtype=np.float64).reshape(4, 2)
    object_points = marker_object_points(marker_size_m)
    dist = np.asarray(distortion, dtype=np.float64)
    count, rvecs, tvecs, _ = cv2.solvePnPGeneric(
        object_points, found, camera.matrix, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    if count == 0:
        raise MarkerNotFoundError(f"marker {marker_id}: PnP found no pose")
    solutions = []
    for rvec, tvec in zip(rvecs, tvecs, strict=True):
        rvec, tvec = cv2.solvePnPRefineLM(object_points, found, camera.matrix, dist, rvec, tvec)
        projected, _ = cv2.projectPoints(object_points, rvec, tvec, camera.matrix, dist)
        error = float(np.sqrt(np.mean(np.sum((projected.reshape(4, 2) - found) ** 2, axis=1))))
        transform = np.eye(4)
        transform[:3, :3] = cv2.Rodrigues(rvec)[0]
        transform[:3, 3] = tvec.ravel()
        solutions.append((error, transform))
    if prior_rotation is not None:
        # The robot knows roughly how the finger faces the camera: take the nearer solution.
        solutions.sort(key=lambda sol: transform_error(_with_rotation(prior_rotation), sol[1])[1])
    else:
        solutions.sort(key=lambda sol: sol[0])
    (error, transform), *others = solutions
    alternative = others[0] if others else (float("inf"), None)
    return MarkerObservation(marker_id, found, transform, error, alternative[1], alternative[0])


def _with_rotation(rotation: FloatArray) -> FloatArray:
    out = np.eye(4)
    out[:3, :3] = rotation
    return out


def invert_transform(transform: FloatArray) -> FloatArray:
    """Inverse of a rigid 4x4 transform."""
    inverse = np.eye(4)
    inverse[:3, :3] = transform[:3, :3].T
    inverse[:3, 3] = -transform[:3, :3].T @ transform[:3, 3]
    return inverse


def camera_in_world(transform_marker_to_world: FloatArray, transform_marker_to_camera: FloatArray) -> FloatArray:
    """Equation (1) solved for the camera: its pose in the world frame."""
    return transform_marker_to_world @ invert_transform(transform_marker_to_camera)


def average_transforms(transforms: Sequence[FloatArray]) -> FloatArray:
    """Mean of rigid transforms: mean translation, chordal mean rotation (SVD projection of the mean matrix)."""
    if not transforms:
        raise InvalidValueError("nothing to average")
    stack = np.asarray(transforms, dtype=np.float64)
    u, _, vt = np.linalg.svd(stack[:, :3, :3].mean(axis=0))
    rotation = u @ vt
    if np.linalg.det(rotation) < 0:  # keep a proper rotation
        u[:, -1] *= -1
        rotation = u @ vt
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = stack[:, :3, 3].mean(axis=0)
    return out


def camera_from_world_points(
    points_world_m: FloatArray,
    points_px: FloatArray,
    camera: PinholeCamera,
    distortion: Sequence[float] = (0.0, 0.0, 0.0, 0.0, 0.0),
) -> tuple[FloatArray, float]:
    """The camera's pose in the world (transform_camera_to_world) from points known in both, and the RMS
    reprojection error in pixels.

    With the marker's corners from several arm poses (their world positions from the robot's kinematics)
    this solves equation (1) once over all of them: the corners spread over the arm poses condition the
    pose far better than averaging per-frame poses of one small, nearly face-on marker.
    """
    world = np.asarray(points_world_m, dtype=np.float64).reshape(-1, 3)
    image = np.asarray(points_px, dtype=np.float64).reshape(-1, 2)
    if len(world) < 4 or len(world) != len(image):
        raise VisionError(f"camera pose needs at least 4 matching points, got {len(world)} and {len(image)}")
    dist = np.asarray(distortion, dtype=np.float64)
    ok, rvec, tvec = cv2.solvePnP(world, image, camera.matrix, dist, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise VisionError("PnP found no camera pose for the marker corners")
    rvec, tvec = cv2.solvePnPRefineLM(world, image, camera.matrix, dist, rvec, tvec)
    projected, _ = cv2.projectPoints(world, rvec, tvec, camera.matrix, dist)
    rms = float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - image) ** 2, axis=1))))
    world_in_camera = np.eye(4)  # maps world coordinates into the camera frame
    world_in_camera[:3, :3] = cv2.Rodrigues(rvec)[0]
    world_in_camera[:3, 3] = tvec.ravel()
    return invert_transform(world_in_camera), rms


def transform_error(a: FloatArray, b: FloatArray) -> tuple[float, float]:
    """(translation difference in metres, rotation difference in radians) between two transforms."""
    delta = invert_transform(a) @ b
    angle = float(np.arccos(np.clip((np.trace(delta[:3, :3]) - 1) / 2, -1.0, 1.0)))
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), angle
