"""Synthetic scenes of the deliverable's set-up (Figure 1), with their ground truth.

A pinhole camera looks at one or more cables suspended between two supports
at a known distance, sagging under their weight, over a cluttered background
(procedural drip painting like the Pollock print of the deliverable, noise
textures, printed patterns, surfaces ruled by straight seams), with lighting changes, blur and noise, and
optionally an ArUco marker on a finger at a known pose. Every render comes
with the instance masks, the centrelines (pixels, ordered from the left) and
the grasp frame of the target cable. Camera optical frame: x right, y down,
z forward, metres. No rclpy here; the caller owns the random generator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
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
BACKGROUNDS = ("drip", "texture", "pattern", "plain", "lattice")
PHOTO = "photo"  # a crop of a photograph passed to render_scene (training only: see sim_serial.backgrounds)
CABLE_LOOKS = ("flat", "shaded")
DISTRACTORS = ("profile", "panel_edge", "din_rail", "text", "stroke", "tool")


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
    # Domain randomisation for training (issue 15); the defaults draw nothing more, so that scenes of
    # earlier specs stay as they were for a given seed.
    cable_look: str = "flat"  # "shaded": a lit cylinder with a highlight, grey and black cables more often
    distractors: tuple[int, int] = (0, 0)  # hard negatives behind the cables (profiles, rails, text...)
    shadow_fraction: float = 0.0  # chance that a cable casts a soft shadow on the background
    bundle_fraction: float = 0.0  # chance that a cable comes as a bundle of 2 to 4 with ties
    camera_effects: bool = False  # white balance, glare, vignetting, motion blur, JPEG
    # Chance that everything behind the cables (background and distractors) lies far out of focus, as
    # behind a cable close to a camera with an open aperture: a Gaussian blur of this sigma range (px)
    # before the sharp cables are drawn. Blurred bars, posts and cables there are not cables to grasp.
    background_defocus_fraction: float = 0.0
    background_defocus_sigma_px: tuple[float, float] = (2.0, 10.0)

    def __post_init__(self) -> None:
        if self.background not in (*BACKGROUNDS, PHOTO):
            raise InvalidValueError(f"background must be one of {(*BACKGROUNDS, PHOTO)}, got {self.background!r}")
        if self.cable_look not in CABLE_LOOKS:
            raise InvalidValueError(f"cable_look must be one of {CABLE_LOOKS}, got {self.cable_look!r}")
        if self.cables < 1:
            raise InvalidValueError("a scene needs at least one cable")
        if not 0 <= self.distractors[0] <= self.distractors[1]:
            raise InvalidValueError(
                f"distractors must be a range (low, high) with 0 <= low <= high: {self.distractors}"
            )
        low, high = self.background_defocus_sigma_px
        if not 0.0 < low <= high:
            raise InvalidValueError(
                f"background_defocus_sigma_px must be a range (low, high) with 0 < low <= high: "
                f"{self.background_defocus_sigma_px}"
            )
        for name in ("shadow_fraction", "bundle_fraction", "loose_end_fraction", "background_defocus_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise InvalidValueError(f"{name} is a probability, between 0 and 1: {getattr(self, name)}")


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
    if kind == "lattice":
        return _lattice_background(height, width, rng)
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


def _lattice_background(height: int, width: int, rng: np.random.Generator) -> ImageRGB:
    """A surface ruled by straight seams, a hard negative for a cable detector: brick or tile walls (grout
    lines between textured cells, rows offset or not), a cutting mat or grid paper (thin ruled lines,
    every few a heavier one), a pegboard (rows of holes); seen at a slant (a random perspective)."""
    variant = int(rng.choice(3, p=(0.45, 0.35, 0.2)))  # seams between cells, ruled lines, holes
    # Drawn larger than the frame, so that the perspective warp leaves no empty corner.
    big_h, big_w = int(height * 1.6), int(width * 1.6)
    base = np.asarray(_random_colour(rng, 0.5))
    yy, xx = np.mgrid[0:big_h, 0:big_w]
    if variant == 0:  # bricks or tiles: cells with their own shade and texture, grout between them
        cell_w = rng.uniform(25, 140)
        cell_h = cell_w * rng.uniform(0.3, 1.0)
        row = np.floor(yy / cell_h)
        stagger = rng.choice([0.0, 0.5, rng.uniform(0.2, 0.8)])
        col = np.floor(xx / cell_w + stagger * (row % 2))
        cell_id = (row * 7919 + col).astype(np.int64)
        shades = rng.normal(0, rng.uniform(5, 35), (int(cell_id.max()) + 1, 3))
        image = base + shades[cell_id]
        grain = rng.normal(0, 1, (big_h // 4 + 1, big_w // 4 + 1))
        image += rng.uniform(3, 25) * np.asarray(cv2.resize(grain, (big_w, big_h)))[..., None]
        grout = rng.uniform(1, 7)
        in_x = (xx / cell_w + stagger * (row % 2)) % 1.0 * cell_w
        in_y = (yy / cell_h) % 1.0 * cell_h
        seam = (in_x < grout) | (in_y < grout)
        image[seam] = np.asarray(_random_colour(rng, 0.7)) + rng.normal(0, 8, (int(seam.sum()), 3))
    elif variant == 1:  # a cutting mat or grid paper: ruled lines, every n-th heavier
        image = np.broadcast_to(base, (big_h, big_w, 3)).astype(np.float64)
        pitch = rng.uniform(8, 45)
        every = int(rng.integers(2, 6))
        ink = np.asarray(_random_colour(rng, 0.6))
        strength = rng.uniform(0.4, 1.0)
        for coord in (xx, yy):
            phase = coord / pitch
            thin = np.abs(phase - np.round(phase)) * pitch < rng.uniform(0.5, 1.5)
            heavy = (np.abs(phase / every - np.round(phase / every)) * pitch * every) < rng.uniform(1.0, 3.0)
            for lines, weight in ((thin, 0.6 * strength), (heavy, strength)):
                image[lines] = (1 - weight) * image[lines] + weight * ink
    else:  # a pegboard or perforated panel: rows of dark holes
        image = np.broadcast_to(base, (big_h, big_w, 3)).astype(np.float64).copy()
        pitch = rng.uniform(12, 40)
        radius = max(int(pitch * rng.uniform(0.1, 0.3)), 1)
        hole = tuple(float(c) for c in np.clip(base * rng.uniform(0.05, 0.5), 0, 255))
        for y in np.arange(pitch / 2, big_h, pitch):
            for x in np.arange(pitch / 2, big_w, pitch):
                cv2.circle(image, (int(x), int(y)), radius, hole, -1)
    # A slant: the four corners of the frame taken from a jittered quadrilateral of the big drawing.
    margin = np.array([(big_w - width) / 2, (big_h - height) / 2])
    corners = np.array([[0, 0], [width, 0], [width, height], [0, height]], dtype=np.float64) + margin
    jitter = rng.uniform(-1, 1, (4, 2)) * margin * rng.uniform(0.2, 1.0)
    angle = rng.uniform(0, 2 * math.pi) if rng.random() < 0.5 else rng.normal(0, 0.1)
    rotation = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    centre = np.array([big_w / 2, big_h / 2])
    source = ((corners - centre) @ rotation.T * rng.uniform(0.6, 1.0) + centre + jitter).astype(np.float32)
    target = np.array([[0, 0], [width, 0], [width, height], [0, height]], dtype=np.float32)
    warp = cv2.getPerspectiveTransform(source, target)
    image8 = np.clip(image, 0, 255).astype(np.uint8)
    return np.asarray(cv2.warpPerspective(image8, warp, (width, height), borderMode=cv2.BORDER_REFLECT), dtype=np.uint8)


def photo_background(photos: Sequence[ImageRGB], height: int, width: int, rng: np.random.Generator) -> ImageRGB:
    """A random crop of one of ``photos`` (any size, RGB) at a random scale, maybe mirrored or defocused."""
    if not photos:
        raise InvalidValueError("background 'photo' needs photographs: pass backgrounds= (sim_serial.backgrounds)")
    photo = photos[int(rng.integers(len(photos)))]
    ph, pw = photo.shape[:2]
    fraction = rng.uniform(0.25, 1.0)  # of the largest crop with the image's aspect
    ch = max(int(min(ph, pw * height / width) * fraction), 8)
    cw = max(int(ch * width / height), 8)
    y0, x0 = int(rng.integers(0, ph - ch + 1)), int(rng.integers(0, pw - cw + 1))
    crop = np.asarray(cv2.resize(photo[y0 : y0 + ch, x0 : x0 + cw], (width, height)), dtype=np.uint8)
    if rng.random() < 0.5:
        crop = crop[:, ::-1]
    if rng.random() < 0.25:  # the background out of focus behind the cable
        crop = np.asarray(cv2.GaussianBlur(crop, (0, 0), rng.uniform(1.0, 4.0)), dtype=np.uint8)
    return np.ascontiguousarray(crop)


def _random_colour(rng: np.random.Generator, neutral_chance: float) -> tuple[float, float, float]:
    """A colour: with ``neutral_chance`` a grey from black to white (most cables are), else any hue."""
    if rng.random() < neutral_chance:
        value = rng.uniform(10, 235)
        tint = rng.uniform(-12, 12, 3)
        return tuple(float(c) for c in np.clip(value + tint, 0, 255))  # type: ignore[return-value]
    return tuple(float(c) for c in rng.uniform(0, 255, 3))  # type: ignore[return-value]


def _line_across(
    height: int, width: int, rng: np.random.Generator, axis_aligned: float
) -> tuple[FloatArray, FloatArray]:
    """A point and a unit direction of a straight line through the image (mostly near-horizontal or vertical)."""
    point = rng.uniform((0, 0), (width, height))
    if rng.random() < axis_aligned:
        angle = rng.choice([0.0, math.pi / 2]) + rng.normal(0, 0.08)
    else:
        angle = rng.uniform(0, math.pi)
    return point, np.array([math.cos(angle), math.sin(angle)])


def _band(height: int, width: int, point: FloatArray, direction: FloatArray) -> FloatArray:
    """Signed distance (pixels) of every pixel from the line through ``point`` along ``direction``."""
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    return np.asarray((xx - point[0]) * -direction[1] + (yy - point[1]) * direction[0], dtype=np.float64)


def _draw_distractor(image: ImageRGB, kind: str, rng: np.random.Generator) -> None:
    """One hard negative, drawn in place: things in cells and on desks that a cable detector mistakes for cables."""
    height, width = image.shape[:2]
    if kind == "profile":  # an aluminium extrusion: a metallic band with slot grooves and bright edges
        point, direction = _line_across(height, width, rng, 0.8)
        half = rng.uniform(10, 35)
        across = _band(height, width, point, direction)
        inside = np.abs(across) <= half
        base = rng.uniform(120, 215)
        shade = base + 35 * np.cos(across / half * math.pi / 2) * rng.uniform(-1, 1)
        shade -= rng.uniform(60, 110) * (np.abs(np.abs(across) - half * rng.uniform(0.15, 0.4)) < rng.uniform(1, 3))
        shade += 40 * (np.abs(np.abs(across) - half) < 1.5)
        image[inside] = np.clip(shade[inside, None] * rng.uniform(0.95, 1.05, 3), 0, 255).astype(np.uint8)
    elif kind == "panel_edge":  # a panel or table top in front of the wall: one straight step edge
        point, direction = _line_across(height, width, rng, 0.7)
        side = _band(height, width, point, direction) > 0
        image[side] = np.asarray(_random_colour(rng, 0.6), dtype=np.uint8)
        edge = np.abs(_band(height, width, point, direction)) < rng.uniform(0.5, 2.5)
        image[edge] = np.clip(image[edge].astype(np.float64) + rng.uniform(-80, 80), 0, 255).astype(np.uint8)
    elif kind == "din_rail":  # a DIN rail with a row of terminal blocks and their screws
        horizontal = rng.random() < 0.7
        along, across_size = (width, height) if horizontal else (height, width)
        centre = rng.uniform(0.1, 0.9) * across_size
        rail = int(rng.uniform(14, 30))
        block_w, block_h = int(rng.uniform(6, 14)), int(rail * rng.uniform(1.6, 3.0))
        start, stop = sorted(rng.uniform(0, along, 2))
        canvas = image if horizontal else np.ascontiguousarray(image.transpose(1, 0, 2))
        rail_colour = tuple(float(c) for c in np.full(3, rng.uniform(150, 220)))
        cv2.rectangle(canvas, (0, int(centre - rail / 2)), (along, int(centre + rail / 2)), rail_colour, -1)
        for x in range(0, along, int(rng.uniform(20, 40))):  # the rail's slots
            cv2.rectangle(canvas, (x, int(centre - 2)), (x + 8, int(centre + 2)), (60, 60, 60), -1)
        colour = _random_colour(rng, 0.5)
        for x in np.arange(start, stop, block_w + 1):
            top = int(centre - block_h / 2)
            cv2.rectangle(canvas, (int(x), top), (int(x) + block_w, top + block_h), colour, -1)
            cv2.circle(canvas, (int(x) + block_w // 2, top + block_h // 5), max(block_w // 3, 1), (90, 90, 90), -1)
        if not horizontal:
            image[:] = canvas.transpose(1, 0, 2)
    elif kind == "text":  # printed labels and notes
        letters = "ABCDEFGHKLMNPRSTUVXYZ0123456789-+/"
        for _ in range(int(rng.integers(1, 5))):
            text = "".join(rng.choice(list(letters), int(rng.integers(2, 10))))
            origin = (int(rng.integers(0, width - 40)), int(rng.integers(20, height)))
            font = int(rng.choice([cv2.FONT_HERSHEY_SIMPLEX, cv2.FONT_HERSHEY_DUPLEX, cv2.FONT_HERSHEY_PLAIN]))
            thickness = int(rng.integers(1, 4))
            cv2.putText(image, text, origin, font, rng.uniform(0.5, 2.5), _random_colour(rng, 0.7), thickness)
    elif kind == "stroke":  # a short painted brush stroke, wide and tapering, with a dry-brush edge
        steps = int(rng.integers(6, 20))
        start = rng.uniform((0, 0), (width, height))
        turns = np.cumsum(rng.normal(0, 0.15, steps)) + rng.uniform(0, 2 * math.pi)
        pts = start + np.cumsum(np.column_stack((np.cos(turns), np.sin(turns))) * rng.uniform(4, 10), axis=0)
        colour = _random_colour(rng, 0.3)
        widest = rng.uniform(6, 26)
        for k in range(steps - 1):
            w = max(int(widest * math.sin(math.pi * (k + 1) / steps)), 1)
            a, b = tuple(int(v) for v in pts[k]), tuple(int(v) for v in pts[k + 1])
            cv2.line(image, a, b, colour, w, cv2.LINE_AA)
    else:  # "tool": a screwdriver or pliers on the bench: a handle and a metal shaft
        centre = rng.uniform((0, 0), (width, height))
        angle = rng.uniform(0, 2 * math.pi)
        direction = np.array([math.cos(angle), math.sin(angle)])
        handle = rng.uniform(40, 90)
        shaft = rng.uniform(40, 120)
        grip_end = centre + direction * handle
        cv2.line(
            image,
            tuple(int(v) for v in centre),
            tuple(int(v) for v in grip_end),
            _random_colour(rng, 0.2),
            int(rng.uniform(12, 24)),
        )
        tip = grip_end + direction * shaft
        grey = tuple(float(v) for v in np.full(3, rng.uniform(120, 210)))
        cv2.line(
            image,
            tuple(int(v) for v in grip_end),
            tuple(int(v) for v in tip),
            grey,
            int(rng.uniform(3, 7)),
            cv2.LINE_AA,
        )


def add_distractors(image: ImageRGB, count: int, rng: np.random.Generator) -> None:
    """Draw ``count`` hard negatives (:data:`DISTRACTORS`, chosen at random) on ``image`` in place."""
    for _ in range(count):
        _draw_distractor(image, str(rng.choice(DISTRACTORS)), rng)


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


def _distance_to_polyline(shape: tuple[int, int], polyline: FloatArray) -> npt.NDArray[np.float32]:
    """Euclidean distance (pixels) of every pixel from the polyline (a 1 px line, then a distance transform),
    at most the image's diagonal: a polyline wholly outside the image (a highlight shifted off it) leaves
    no zero for the transform, which then answers a huge number that overflows float32 arithmetic."""
    canvas = np.full(shape, 255, np.uint8)
    cv2.polylines(canvas, [np.round(polyline * 16).astype(np.int32)], False, 0, 1, cv2.LINE_8, shift=4)
    distance = cv2.distanceTransform(canvas, cv2.DIST_L2, 5)
    return np.asarray(np.minimum(distance, math.hypot(*shape)), dtype=np.float32)


def _draw_cable_shaded(
    image: ImageRGB,
    mask: npt.NDArray[np.uint8],
    polyline: FloatArray,
    width_px: float,
    colour: tuple[float, float, float],
    rng: np.random.Generator,
) -> None:
    """A cable as a lit cylinder: darker toward its edges, a highlight toward the light, anti-aliased edges."""
    half = max(width_px / 2, 0.5)
    distance = _distance_to_polyline(mask.shape, polyline)
    r = np.clip(distance / half, 0.0, 1.0)
    lit = rng.uniform(0.25, 0.5) + rng.uniform(0.5, 0.75) * np.sqrt(1.0 - r**2)
    pixels = np.asarray(colour, dtype=np.float32) * lit[..., None]
    light_dir = rng.uniform(0, 2 * math.pi)
    shifted = polyline + half * 0.45 * np.array([math.cos(light_dir), math.sin(light_dir)])
    sheen = rng.uniform(0.0, 0.9) if width_px >= 3 else 0.0
    if sheen > 0:
        highlight = np.exp(-((_distance_to_polyline(mask.shape, shifted) / (0.2 * half + 0.5)) ** 2))
        pixels += (sheen * 230 * highlight)[..., None]
    if width_px >= 6 and rng.random() < 0.2:  # a tracer stripe along the sheath
        stripe = (r > 0.15) & (r < 0.45)
        pixels[stripe] = np.asarray(_random_colour(rng, 0.2), dtype=np.float32) * lit[stripe, None]
    alpha = np.clip(half + 0.5 - distance, 0.0, 1.0)[..., None]
    blended = image.astype(np.float32) * (1 - alpha) + np.clip(pixels, 0, 255) * alpha
    image[:] = np.clip(blended, 0, 255).astype(np.uint8)
    mask[distance <= half] = 255


def _draw_shadow(image: ImageRGB, polyline: FloatArray, width_px: float, rng: np.random.Generator) -> None:
    """The soft shadow a cable casts on the surface behind it, offset from the cable; not part of any mask."""
    offset = rng.uniform(3, 22, 2) * rng.choice([-1, 1], 2)
    shadow = np.zeros(image.shape[:2], np.float32)
    pts = np.round((polyline + offset) * 16).astype(np.int32)
    cv2.polylines(shadow, [pts], False, 1.0, max(round(width_px * rng.uniform(0.8, 1.5)), 1), cv2.LINE_AA, shift=4)
    shadow = np.asarray(cv2.GaussianBlur(shadow, (0, 0), rng.uniform(1.5, 6.0)), dtype=np.float32)
    image[:] = np.clip(image * (1 - rng.uniform(0.25, 0.6) * shadow[..., None]), 0, 255).astype(np.uint8)


def _bundle_members(points: FloatArray, diameter_m: float, rng: np.random.Generator) -> list[FloatArray]:
    """1 to 3 more cables that run beside ``points`` as a loose bundle (camera frame, metres)."""
    members = []
    t = np.linspace(0, 1, len(points))
    for k in range(1, int(rng.integers(2, 5))):
        spread = diameter_m * 1.05 * k * (1 + 0.3 * np.sin(2 * math.pi * rng.uniform(0.5, 2) * t + rng.uniform(0, 6)))
        member = points.copy()
        member[:, 1] += spread
        member[:, 2] += rng.uniform(-1, 1) * diameter_m * 0.5
        members.append(member)
    return members


def _draw_ties(
    image: ImageRGB, mask: npt.NDArray[np.uint8], polylines: list[FloatArray], width_px: float, rng: np.random.Generator
) -> None:
    """Zip ties around a bundle: short bands across it; they lie on the cables, so they are in the mask."""
    first, last = polylines[0], polylines[-1]
    count = min(len(first), len(last))
    colour = (20.0, 20.0, 20.0) if rng.random() < 0.6 else (235.0, 235.0, 230.0)
    for k in rng.integers(count // 8, max(count - count // 8, count // 8 + 1), int(rng.integers(1, 5))):
        a, b = first[int(k)], last[int(k)]
        direction = (b - a) / max(float(np.hypot(*(b - a))), 1e-6)
        a, b = a - direction * width_px, b + direction * width_px
        thickness = max(int(width_px * rng.uniform(0.4, 0.8)), 2)
        pa, pb = tuple(int(v) for v in a), tuple(int(v) for v in b)
        cv2.line(image, pa, pb, colour, thickness, cv2.LINE_AA)
        cv2.line(mask, pa, pb, 255, thickness, cv2.LINE_8)


def _camera_effects(image: FloatArray, rng: np.random.Generator) -> ImageRGB:
    """White balance, glare, vignetting, motion blur and JPEG, as a real camera adds them."""
    height, width = image.shape[:2]
    image = image * rng.uniform(0.8, 1.2, 3)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float64)
    for _ in range(int(rng.integers(0, 3))):  # specular glare: bright soft blobs
        cx, cy = rng.uniform(0, width), rng.uniform(0, height)
        sx, sy = rng.uniform(8, 80, 2)
        image += rng.uniform(60, 220) * np.exp(-(((xx - cx) / sx) ** 2 + ((yy - cy) / sy) ** 2))[..., None]
    if rng.random() < 0.5:
        r2 = ((xx - width / 2) ** 2 + (yy - height / 2) ** 2) / ((width / 2) ** 2 + (height / 2) ** 2)
        image *= (1 - rng.uniform(0.1, 0.45) * r2)[..., None]
    if rng.random() < 0.2:
        length = int(rng.integers(3, 10))
        kernel = np.zeros((length, length), np.float32)
        kernel[length // 2] = 1.0 / length
        rotation = cv2.getRotationMatrix2D((length / 2 - 0.5, length / 2 - 0.5), float(rng.uniform(0, 180)), 1.0)
        kernel = np.asarray(cv2.warpAffine(kernel, rotation, (length, length)), dtype=np.float32)
        image = np.asarray(cv2.filter2D(image, -1, kernel / max(float(kernel.sum()), 1e-6)), dtype=np.float64)
    out = np.clip(image, 0, 255).astype(np.uint8)
    if rng.random() < 0.7:
        ok, encoded = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(35, 96))])
        if ok:
            out = np.asarray(cv2.imdecode(encoded, cv2.IMREAD_UNCHANGED), dtype=np.uint8)
    return out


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


def _scene_background(spec: SceneSpec, rng: np.random.Generator, backgrounds: Sequence[ImageRGB]) -> ImageRGB:
    cam = spec.camera
    if spec.background == PHOTO:
        image = photo_background(backgrounds, cam.height, cam.width, rng)
    else:
        image = np.clip(_background(spec.background, cam.height, cam.width, rng), 0, 255).astype(np.uint8)
    if spec.distractors[1] > 0:
        add_distractors(image, int(rng.integers(spec.distractors[0], spec.distractors[1] + 1)), rng)
    # Drawn only when asked, so that scenes of specs without it stay as they were for a given seed.
    if spec.background_defocus_fraction > 0.0 and rng.random() < spec.background_defocus_fraction:
        sigma = rng.uniform(*spec.background_defocus_sigma_px)
        image = np.asarray(cv2.GaussianBlur(image, (0, 0), sigma), dtype=np.uint8)
    return image


def _finish(image8: ImageRGB, spec: SceneSpec, rng: np.random.Generator) -> ImageRGB:
    """Lighting gradient, blur and sensor noise (and, if asked, the camera's own effects) over a drawn scene."""
    cam = spec.camera
    image = image8.astype(np.float64)
    yy, xx = np.mgrid[0 : cam.height, 0 : cam.width]
    direction = rng.uniform(0, 2 * math.pi)
    gradient = (xx * math.cos(direction) + yy * math.sin(direction)) / max(cam.width, cam.height)
    image *= rng.uniform(0.7, 1.15) + rng.uniform(-0.25, 0.25) * gradient[..., None]
    sigma = rng.uniform(*spec.blur_sigma_px)
    if sigma > 0.1:
        image = np.asarray(cv2.GaussianBlur(image, (0, 0), sigma), dtype=np.float64)
    image += rng.normal(0, rng.uniform(*spec.noise_std), image.shape)
    return _camera_effects(image, rng) if spec.camera_effects else np.clip(image, 0, 255).astype(np.uint8)


def render_empty_scene(
    spec: SceneSpec,
    rng: np.random.Generator,
    backgrounds: Sequence[ImageRGB] = (),
    transform_marker_to_camera: FloatArray | None = None,
    draw_marker: bool = False,
    occluders: Callable[[ImageRGB], npt.NDArray[np.bool_]] | None = None,
) -> ImageRGB:
    """A frame of ``spec``'s background, distractors and camera with no cable at all: a hard negative, or
    what a simulated camera sends once the cable has left its view. With ``draw_marker`` (and
    ``spec.marker``) the marker at ``transform_marker_to_camera``, and ``occluders`` as
    :func:`render_scene` draws them (a scene without a cable has no grasp frame, so no :class:`Scene`)."""
    image8 = _scene_background(spec, rng, backgrounds)
    _draw_foreground(image8, spec, rng, [], transform_marker_to_camera, draw_marker, occluders)
    return _finish(image8, spec, rng)


def _draw_foreground(
    image8: ImageRGB,
    spec: SceneSpec,
    rng: np.random.Generator,
    masks: list[npt.NDArray[np.bool_]],
    transform_marker_to_camera: FloatArray | None,
    draw_marker: bool,
    occluders: Callable[[ImageRGB], npt.NDArray[np.bool_]] | None,
) -> tuple[list[npt.NDArray[np.bool_]], FloatArray | None, FloatArray | None]:
    """Draw what stands in front of the cables (occluders, then the marker) into ``image8``; the cables'
    masks without what it covers, the marker's pose and its corners (None when not drawn)."""
    transform = corners = None
    if occluders is not None:
        covered = occluders(image8)
        masks = [m & ~covered for m in masks]
    if spec.marker and draw_marker:  # the finger is in front of the cables and the background
        transform = (
            marker_transform(rng, spec.distance_m)
            if transform_marker_to_camera is None
            else (np.asarray(transform_marker_to_camera, dtype=np.float64))
        )
        corners = _draw_marker(image8, spec.camera, transform, spec)
        plate = _marker_plate_mask(spec.camera, transform, spec)
        masks = [m & ~plate for m in masks]
    return masks, transform, corners


def render_scene(
    spec: SceneSpec,
    rng: np.random.Generator,
    transform_marker_to_camera: FloatArray | None = None,
    cable_points_camera_m: Sequence[FloatArray] | None = None,
    cable_diameters_m: Sequence[float] | None = None,
    draw_marker: bool = True,
    backgrounds: Sequence[ImageRGB] = (),
    occluders: Callable[[ImageRGB], npt.NDArray[np.bool_]] | None = None,
) -> Scene:
    """Render one scene of ``spec`` with ``rng``; the marker at the given pose, or a random one.

    ``cable_points_camera_m`` (one (N, 3) array per cable, camera frame) replaces the random cables, as
    a simulated world does; ``cable_diameters_m`` gives their diameters. ``draw_marker`` False leaves a
    marker out of this frame (out of view, or turned away) while keeping ``spec.marker``'s bookkeeping.
    ``backgrounds`` are the photographs that background "photo" crops from. ``occluders`` draws what stands
    between the cables and the camera (a simulated world's arm: :func:`sim_serial.arm_view.draw_silhouettes`)
    into the image after the cables and before the marker, and returns the pixels it covered; the cables'
    masks leave those out.
    """
    cam = spec.camera
    image8 = _scene_background(spec, rng, backgrounds)
    masks, centrelines, points3d, diameters = [], [], [], []
    count = spec.cables if cable_points_camera_m is None else len(cable_points_camera_m)
    for index in range(count):
        if cable_points_camera_m is None:
            points = _cable_points(spec, index, rng)
            diameter = float(rng.uniform(*spec.diameter_m))
        else:
            points = np.asarray(cable_points_camera_m[index], dtype=np.float64)
            diameter = float(cable_diameters_m[index]) if cable_diameters_m else float(np.mean(spec.diameter_m))
        bundle = [points]
        if spec.bundle_fraction > 0 and rng.random() < spec.bundle_fraction:
            bundle += _bundle_members(points, diameter, rng)
        polylines = [cam.project(member) for member in bundle]
        colour = rng.uniform(0, 255, 3)
        depth = float(np.median(points[:, 2]))
        width_px = cam.fx * diameter / depth
        for k, (member, polyline) in enumerate(zip(bundle, polylines, strict=True)):
            mask = np.zeros((cam.height, cam.width), np.uint8)
            if spec.shadow_fraction > 0 and rng.random() < spec.shadow_fraction:
                _draw_shadow(image8, polyline, width_px, rng)
            if spec.cable_look == "shaded":
                shared = (float(colour[0]), float(colour[1]), float(colour[2]))  # a bundle: often one colour
                look = _random_colour(rng, 0.55) if k == 0 or rng.random() < 0.5 else shared
                colour = np.asarray(look, dtype=np.float64)
                _draw_cable_shaded(image8, mask, polyline, width_px * rng.uniform(0.9, 1.1), look, rng)
            else:
                _draw_cable(image8, mask, polyline, width_px, colour)
            if k == len(bundle) - 1 and len(bundle) > 1:
                _draw_ties(image8, mask, polylines, width_px, rng)
            visible = _longest_visible_run(polyline, cam)  # s spans the cable as the image shows it
            masks.append(mask > 0)
            centrelines.append(polyline[visible])
            points3d.append(member[visible])
            diameters.append(diameter)
    masks, transform, corners = _draw_foreground(
        image8, spec, rng, masks, transform_marker_to_camera, draw_marker, occluders
    )
    # A later cable drawn over an earlier one hides it there: keep masks exclusive, front-most wins.
    for k in range(len(masks) - 1):
        for later in masks[k + 1 :]:
            masks[k] &= ~later
    final = _finish(image8, spec, rng)
    spline = fit_cable_spline(centrelines[0], smoothing_px=0.2)
    grasp = grasp_frame_in_image(spline)
    grasp_point = point_on_cable_at_pixel(centrelines[0], points3d[0], grasp.origin_px)
    return Scene(
        image=final,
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
