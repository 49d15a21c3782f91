"""Synthetic scenes of the deliverable's set-up (Figure 1), with their ground truth.

A pinhole camera looks at one or more cables suspended between two supports
at a known distance, sagging under their weight, over a cluttered background
(procedural drip painting like the Pollock print of the deliverable, noise
textures, printed patterns), with lighting changes, blur and noise, and
optionally an ArUco marker on a finger at a known pose. Every render comes
with the instance masks, the centrelines (pixels, ordered from the left) and
the grasp frame of the target cable. Camera optical frame: x right, y down,
z forward, metres. No rclpy here; the caller owns the random generator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import numpy.typing as npt
from remodel_vision.cable_model import GraspFrameImage, PinholeCamera, fit_cable_spline, grasp_frame_in_image
from remodel_vision.marker_pose import ARUCO_DICTIONARY, marker_object_points

from .errors import InvalidValueError

FloatArray = npt.NDArray[np.float64]
ImageRGB = npt.NDArray[np.uint8]

DEFAULT_CAMERA = PinholeCamera(fx=600.0, fy=600.0, cx=320.0, cy=240.0, width=640, height=480)
BACKGROUNDS = ("drip", "texture", "pattern", "plain")


@dataclass(frozen=True)
class SceneSpec:
    """What to render. Distances in metres, angles in radians."""

    camera: PinholeCamera = DEFAULT_CAMERA
    distance_m: float = 0.6  # camera to the cable supports
    span_m: float = 0.75  # between the supports
    cables: int = 1
    diameter_m: tuple[float, float] = (0.0015, 0.005)
    sag_m: tuple[float, float] = (0.0, 0.08)
    depth_spread_m: float = 0.0  # each support up to this much nearer or farther than distance_m
    background: str = "drip"
    blur_sigma_px: tuple[float, float] = (0.0, 1.2)
    noise_std: tuple[float, float] = (0.0, 8.0)
    curl_m: tuple[float, float] = (0.0, 0.0)  # amplitude of free bends in the image plane (loose cables)
    loose_end_fraction: float = 0.0  # chance that a cable ends inside the image instead of at a support
    marker: bool = False
    marker_id: int = 7
    marker_size_m: float = 0.04

    def __post_init__(self) -> None:
        if self.background not in BACKGROUNDS:
            raise InvalidValueError(f"background must be one of {BACKGROUNDS}, got {self.background!r}")
        if self.cables < 1:
            raise InvalidValueError("a scene needs at least one cable")


@dataclass
class Scene:
    """A render and its ground truth."""

    image: ImageRGB
    masks: list[npt.NDArray[np.bool_]]  # one per cable, in the order of the centrelines
    centrelines_px: list[FloatArray]  # (N, 2) each, ordered from the left end
    points_camera_m: list[FloatArray]  # (N, 3) each, the same samples in 3D
    diameters_m: list[float]
    grasp: GraspFrameImage  # of cable 0 (the target)
    grasp_point_camera_m: FloatArray  # the 3D point of cable 0 at the image's s = 0.45
    camera: PinholeCamera
    transform_marker_to_camera: FloatArray | None = None  # 4x4, the marker's pose in the camera frame
    marker_corners_px: FloatArray | None = None  # (4, 2), ArUco corner order
    spec: SceneSpec = field(default_factory=SceneSpec)

    @property
    def mask_all(self) -> npt.NDArray[np.bool_]:
        return np.asarray(np.logical_or.reduce(self.masks), dtype=bool)


def _background(kind: str, height: int, width: int, rng: np.random.Generator) -> ImageRGB:
    if kind == "plain":
        return np.full((height, width, 3), rng.integers(60, 200, 3), dtype=np.uint8)
    if kind == "texture":
        base = rng.normal(128, 40, (height // 8 + 1, width // 8 + 1, 3))
        smooth = np.asarray(cv2.resize(base, (width, height), interpolation=cv2.INTER_CUBIC), dtype=np.float64)
        return np.clip(smooth + rng.normal(0, 12, smooth.shape), 0, 255).astype(np.uint8)
    if kind == "pattern":
        img: ImageRGB = np.full((height, width, 3), rng.integers(150, 255, 3), dtype=np.uint8)
        period = int(rng.integers(12, 48))
        colour = tuple(int(c) for c in rng.integers(0, 120, 3))
        angle = rng.uniform(0, math.pi)
        yy, xx = np.mgrid[0:height, 0:width]
        stripes = ((xx * math.cos(angle) + yy * math.sin(angle)) // (period / 2)) % 2 == 0
        img[stripes] = colour
        for _ in range(int(rng.integers(5, 15))):  # printed shapes on top
            centre = (int(rng.integers(0, width)), int(rng.integers(0, height)))
            cv2.circle(img, centre, int(rng.integers(5, 40)), tuple(int(c) for c in rng.integers(0, 255, 3)), -1)
        return img
    # "drip": the Pollock-like print of the deliverable, random-walk drips and splatters.
    drip: ImageRGB = np.full((height, width, 3), rng.integers(170, 240, 3), dtype=np.uint8)
    img = drip
    for _ in range(int(rng.integers(40, 90))):
        steps = int(rng.integers(20, 120))
        start = rng.uniform((0, 0), (width, height))
        heading = rng.uniform(0, 2 * math.pi)
        turns = np.cumsum(rng.normal(0, 0.25, steps)) + heading
        lengths = rng.uniform(2, 12, steps)
        pts = start + np.cumsum(np.column_stack((np.cos(turns), np.sin(turns))) * lengths[:, None], axis=0)
        colour = tuple(int(c) for c in rng.integers(0, 256, 3))
        cv2.polylines(img, [pts.astype(np.int32)], False, colour, int(rng.integers(1, 7)), cv2.LINE_AA)
    for _ in range(int(rng.integers(50, 200))):
        centre = (int(rng.integers(0, width)), int(rng.integers(0, height)))
        cv2.circle(img, centre, int(rng.integers(1, 6)), tuple(int(c) for c in rng.integers(0, 256, 3)), -1)
    return img


def _cable_points(spec: SceneSpec, index: int, rng: np.random.Generator) -> FloatArray:
    """3D samples of one cable from its left support to its right one (camera frame, metres)."""
    half = spec.span_m / 2
    offset_y = rng.uniform(-0.08, 0.08) + 0.05 * index * (1 if index % 2 else -1)
    left = np.array([-half + rng.uniform(-0.05, 0.05), offset_y + rng.uniform(-0.05, 0.05), spec.distance_m])
    right = np.array([half + rng.uniform(-0.05, 0.05), offset_y + rng.uniform(-0.05, 0.05), spec.distance_m])
    if spec.depth_spread_m > 0:  # drawn only when asked, so that other scenes stay as they were
        left[2] += rng.uniform(-spec.depth_spread_m, spec.depth_spread_m)
        right[2] += rng.uniform(-spec.depth_spread_m, spec.depth_spread_m)
    if index > 0:  # other cables cross the first at an angle
        right[1] += rng.uniform(-0.15, 0.15)
    t = np.linspace(0.0, 1.0, 240)[:, None]
    sag = rng.uniform(*spec.sag_m)
    points = (1 - t) * left + t * right
    points[:, 1:2] += 4 * sag * t * (1 - t)  # sag downward (+y in the optical frame)
    wiggle = rng.uniform(0, 0.01)
    points[:, 1] += wiggle * np.sin(2 * math.pi * rng.uniform(1, 3) * t[:, 0] + rng.uniform(0, 2 * math.pi))
    curl = rng.uniform(*spec.curl_m)
    if curl > 0:  # free bends: a few smooth sinusoids across and along the cable
        for axis in (0, 1):
            for _ in range(2):
                freq = rng.uniform(0.5, 2.0)
                points[:, axis] += curl / 2 * np.sin(2 * math.pi * freq * t[:, 0] + rng.uniform(0, 2 * math.pi))
    if rng.random() < spec.loose_end_fraction:  # a loose cable: keep a random stretch of it
        start = int(rng.uniform(0, 0.4) * len(points))
        stop = int(rng.uniform(0.6, 1.0) * len(points))
        points = points[start:stop]
    return np.asarray(points, dtype=np.float64)


def _draw_cable(
    image: ImageRGB, mask: npt.NDArray[np.uint8], polyline: FloatArray, width_px: float, colour: FloatArray
) -> None:
    pts = np.round(polyline * 16).astype(np.int32)  # 4 fractional bits for sub-pixel lines
    thickness = max(round(width_px), 1)
    cv2.polylines(mask, [pts], False, 255, thickness, cv2.LINE_8, shift=4)
    dark = tuple(float(c) for c in np.clip(colour * 0.55, 0, 255))
    cv2.polylines(image, [pts], False, dark, thickness, cv2.LINE_AA, shift=4)
    core = max(round(width_px * 0.6), 1)
    cv2.polylines(image, [pts], False, tuple(float(c) for c in colour), core, cv2.LINE_AA, shift=4)
    if width_px >= 4:  # a specular highlight, off-centre toward the light (up)
        highlight = polyline + np.array([0.0, -width_px * 0.18])
        hl = np.round(highlight * 16).astype(np.int32)
        light = tuple(float(c) for c in np.clip(colour * 0.5 + 140, 0, 255))
        cv2.polylines(image, [hl], False, light, max(int(width_px * 0.2), 1), cv2.LINE_AA, shift=4)


def marker_transform(rng: np.random.Generator, distance_m: float) -> FloatArray:
    """A plausible pose of the finger's marker in the camera frame: below the cable, facing the camera."""
    roll, pitch, yaw = rng.uniform(-0.35, 0.35), rng.uniform(-0.35, 0.35), rng.uniform(-0.6, 0.6)
    rotation = cv2.Rodrigues(np.array([pitch, roll, yaw]))[0] @ np.diag([1.0, -1.0, -1.0])  # z toward the camera
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = [rng.uniform(-0.2, 0.2), rng.uniform(0.1, 0.16), distance_m * rng.uniform(0.8, 1.0)]
    return transform


def _draw_marker(image: ImageRGB, camera: PinholeCamera, transform: FloatArray, spec: SceneSpec) -> FloatArray:
    dictionary = cv2.aruco.getPredefinedDictionary(ARUCO_DICTIONARY)
    side = 200
    marker = cv2.aruco.generateImageMarker(dictionary, spec.marker_id, side)
    border = side // 4  # the white quiet zone a detector needs, on the finger's plate
    plate = cv2.copyMakeBorder(marker, border, border, border, border, cv2.BORDER_CONSTANT, value=255)
    scale = (side + 2 * border) / side
    plate_corners_3d = marker_object_points(spec.marker_size_m * scale)
    corners_3d = marker_object_points(spec.marker_size_m)

    def project(points: FloatArray) -> FloatArray:
        cam = points @ transform[:3, :3].T + transform[:3, 3]
        return camera.project(cam)

    plate_px = project(plate_corners_3d).astype(np.float32)
    src = np.array([[0, 0], [plate.shape[1], 0], [plate.shape[1], plate.shape[0]], [0, plate.shape[0]]], np.float32)
    homography = cv2.getPerspectiveTransform(src, plate_px)
    size = (camera.width, camera.height)
    warped = cv2.warpPerspective(cv2.cvtColor(plate, cv2.COLOR_GRAY2RGB), homography, size, flags=cv2.INTER_LINEAR)
    coverage = cv2.warpPerspective(np.full(plate.shape, 255, np.uint8), homography, size) > 127
    image[coverage] = warped[coverage]
    return project(corners_3d)


def with_sensor_noise(image: ImageRGB, std: float, rng: np.random.Generator) -> ImageRGB:
    """The image with fresh Gaussian sensor noise (std in grey levels): one camera frame of a still scene."""
    noisy = image.astype(np.float64) + rng.normal(0.0, std, image.shape)
    return np.clip(noisy, 0, 255).astype(np.uint8)


def _longest_visible_run(polyline: FloatArray, camera: PinholeCamera) -> slice:
    inside = (
        (polyline[:, 0] >= 0)
        & (polyline[:, 0] <= camera.width - 1)
        & (polyline[:, 1] >= 0)
        & (polyline[:, 1] <= camera.height - 1)
    )
    best, start = slice(0, 0), None
    for k, flag in enumerate([*inside, False]):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            if k - start > best.stop - best.start:
                best = slice(start, k)
            start = None
    if best.stop - best.start < 4:
        raise InvalidValueError("the cable is not visible in the image: move the supports or the camera")
    return best


def _marker_plate_mask(camera: PinholeCamera, transform: FloatArray, spec: SceneSpec) -> npt.NDArray[np.bool_]:
    corners = marker_object_points(spec.marker_size_m * 1.5) @ transform[:3, :3].T + transform[:3, 3]
    polygon = np.round(camera.project(corners)).astype(np.int32)
    plate = np.zeros((camera.height, camera.width), np.uint8)
    cv2.fillConvexPoly(plate, polygon, 1)
    return plate > 0


def point_on_cable_at_pixel(polyline_px: FloatArray, points_m: FloatArray, pixel: FloatArray) -> FloatArray:
    """The 3D cable point whose image is nearest ``pixel``: on the nearest projected segment, interpolated.

    (Linear in the image, so off by the perspective across one sample spacing, about 3 mm: far below a micron.)
    """
    a, b = polyline_px[:-1], polyline_px[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", pixel - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12), 0.0, 1.0)
    k = int(np.argmin(np.hypot(*(a + t[:, None] * ab - pixel).T)))
    return np.asarray(points_m[k] + t[k] * (points_m[k + 1] - points_m[k]), dtype=np.float64)


def render_scene(
    spec: SceneSpec,
    rng: np.random.Generator,
    transform_marker_to_camera: FloatArray | None = None,
    cable_points_camera_m: Sequence[FloatArray] | None = None,
    cable_diameters_m: Sequence[float] | None = None,
    draw_marker: bool = True,
) -> Scene:
    """Render one scene of ``spec`` with ``rng``; the marker at the given pose, or a random one.

    ``cable_points_camera_m`` (one (N, 3) array per cable, camera frame) replaces the random cables, as
    a simulated world does; ``cable_diameters_m`` gives their diameters. ``draw_marker`` False leaves a
    marker out of this frame (out of view, or turned away) while keeping ``spec.marker``'s bookkeeping.
    """
    cam = spec.camera
    image = _background(spec.background, cam.height, cam.width, rng).astype(np.float64)
    transform = corners = None
    masks, centrelines, points3d, diameters = [], [], [], []
    image8 = np.clip(image, 0, 255).astype(np.uint8)
    count = spec.cables if cable_points_camera_m is None else len(cable_points_camera_m)
    for index in range(count):
        if cable_points_camera_m is None:
            points = _cable_points(spec, index, rng)
            diameter = float(rng.uniform(*spec.diameter_m))
        else:
            points = np.asarray(cable_points_camera_m[index], dtype=np.float64)
            diameter = float(cable_diameters_m[index]) if cable_diameters_m else float(np.mean(spec.diameter_m))
        polyline = cam.project(points)
        mask = np.zeros((cam.height, cam.width), np.uint8)
        colour = rng.uniform(0, 255, 3)
        depth = float(np.median(points[:, 2]))
        _draw_cable(image8, mask, polyline, cam.fx * diameter / depth, colour)
        visible = _longest_visible_run(polyline, cam)  # s spans the cable as the image shows it
        masks.append(mask > 0)
        centrelines.append(polyline[visible])
        points3d.append(points[visible])
        diameters.append(diameter)
    if spec.marker and draw_marker:  # the finger is in front of the cables and the background
        transform = (
            marker_transform(rng, spec.distance_m)
            if transform_marker_to_camera is None
            else (np.asarray(transform_marker_to_camera, dtype=np.float64))
        )
        corners = _draw_marker(image8, cam, transform, spec)
        plate = _marker_plate_mask(cam, transform, spec)
        masks = [m & ~plate for m in masks]
    # A later cable drawn over an earlier one hides it there: keep masks exclusive, front-most wins.
    for k in range(len(masks) - 1):
        for later in masks[k + 1 :]:
            masks[k] &= ~later
    image = image8.astype(np.float64)
    yy, xx = np.mgrid[0 : cam.height, 0 : cam.width]
    direction = rng.uniform(0, 2 * math.pi)
    gradient = (xx * math.cos(direction) + yy * math.sin(direction)) / max(cam.width, cam.height)
    image *= rng.uniform(0.7, 1.15) + rng.uniform(-0.25, 0.25) * gradient[..., None]
    sigma = rng.uniform(*spec.blur_sigma_px)
    if sigma > 0.1:
        image = np.asarray(cv2.GaussianBlur(image, (0, 0), sigma), dtype=np.float64)
    image += rng.normal(0, rng.uniform(*spec.noise_std), image.shape)
    spline = fit_cable_spline(centrelines[0], smoothing_px=0.2)
    grasp = grasp_frame_in_image(spline)
    grasp_point = point_on_cable_at_pixel(centrelines[0], points3d[0], grasp.origin_px)
    return Scene(
        image=np.clip(image, 0, 255).astype(np.uint8),
        masks=masks,
        centrelines_px=centrelines,
        points_camera_m=points3d,
        diameters_m=diameters,
        grasp=grasp,
        grasp_point_camera_m=grasp_point,
        camera=cam,
        transform_marker_to_camera=transform,
        marker_corners_px=corners,
        spec=spec,
    )


def render_stereo_pair(
    spec: SceneSpec,
    rng: np.random.Generator,
    transform_right_to_left: FloatArray,
    right_camera: PinholeCamera | None = None,
) -> tuple[Scene, Scene]:
    """One scene seen by two cameras: the left as :func:`render_scene` draws it, the right at its pose.

    ``transform_right_to_left`` is the right camera's pose in the left optical
    frame (4x4). Both views show the same cables (the left scene's 3D
    samples); backgrounds, lighting and noise are drawn for each view.
    """
    left = render_scene(spec, rng)
    rotation, position = transform_right_to_left[:3, :3], transform_right_to_left[:3, 3]
    right_spec = spec if right_camera is None else replace(spec, camera=right_camera)
    right = render_scene(
        replace(right_spec, marker=False),
        rng,
        cable_points_camera_m=[(points - position) @ rotation for points in left.points_camera_m],
        cable_diameters_m=left.diameters_m,
    )
    return left, right
