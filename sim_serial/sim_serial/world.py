"""The simulated cable-grasping cell: one source of truth for the cable, the pads and the camera.

Pure numpy. The cable hangs between two support tops with a parabolic sag.
From the TCP's pose (forward kinematics of the arm's joint states) and the
gripper's opening, :func:`pad_contact` says whether the cable lies between the
fingers, whether it touches the sensing pad, and where and at what angle it
crosses the pad (the :class:`~sim_serial.tactile_physics.WireContact` that
drives the virtual finger). The cable does not move: the coordinator opens the
gripper before every move, so the simulation does not drag it (a known
simplification).

Frames and units: world = the robot base, metres; pad quantities in mm, as in
remodel_grasp.grasp_geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from remodel_common.frames import inverse, transform
from remodel_grasp.grasp_geometry import TRANSFORM_PAD_TO_TCP
from remodel_tactile.layout import PAD_SIDE_MM

from .errors import DeviceConfigError

FloatArray = npt.NDArray[np.float64]

# How far the fingers reach behind the pad centre toward the palm, mm: a cable there is gripped but
# does not touch the pad.
FINGER_DEPTH_BEHIND_PAD_MM = 30.0


@dataclass(frozen=True)
class CableSpec:
    """The suspended cable: support tops (m, world), sag at mid-span (m), diameter (m)."""

    end_a_m: tuple[float, float, float] = (0.55, -0.23, 0.40)
    end_b_m: tuple[float, float, float] = (0.55, 0.23, 0.40)
    sag_m: float = 0.02
    diameter_m: float = 0.0025
    samples: int = 400

    def validated(self) -> CableSpec:
        if not 0.0005 <= self.diameter_m <= 0.01:
            raise DeviceConfigError("cable_diameter_m", f"{self.diameter_m} is outside 0.0005..0.01 m")
        if not 0.0 <= self.sag_m <= 0.3:
            raise DeviceConfigError("cable_sag_m", f"{self.sag_m} is outside 0..0.3 m")
        if np.linalg.norm(np.subtract(self.end_b_m, self.end_a_m)) < 0.05:
            raise DeviceConfigError("cable_ends", "the supports are less than 5 cm apart")
        return self

    def points_world(self) -> FloatArray:
        """(samples, 3) points from end a to end b."""
        t = np.linspace(0.0, 1.0, self.samples)[:, None]
        a, b = np.asarray(self.end_a_m), np.asarray(self.end_b_m)
        points = (1 - t) * a + t * b
        points[:, 2] -= 4.0 * self.sag_m * t[:, 0] * (1 - t[:, 0])
        return np.asarray(points, dtype=np.float64)

    def point_and_tangent(self, s: float) -> tuple[FloatArray, FloatArray]:
        """Point (m) and unit tangent at s in [0, 1] from end a."""
        a, b = np.asarray(self.end_a_m, dtype=float), np.asarray(self.end_b_m, dtype=float)
        point = a + (b - a) * s
        point[2] -= 4.0 * self.sag_m * s * (1 - s)
        tangent = b - a
        tangent[2] -= 4.0 * self.sag_m * (1 - 2 * s)
        return point, tangent / np.linalg.norm(tangent)


@dataclass(frozen=True)
class PadContact:
    """The cable seen from the gripper at one instant."""

    between_fingers: bool  # the fingers close on it (the PG70 is blocked at its diameter)
    on_pad: bool  # it lies across the sensing pad
    offset_mm: float = 0.0  # in the pad frame, tactile_physics' convention
    angle_rad: float = 0.0
    curvature_per_mm: float = 0.0
    n_mm: float = float("nan")  # the same line as y = m x + n
    m: float = float("nan")


def pad_contact(
    cable_world: FloatArray, transform_tcp_to_world: FloatArray, opening_m: float, diameter_m: float
) -> PadContact:
    """Where the cable crosses the gripper with the fingers ``opening_m`` apart."""
    transform_world_to_pad = inverse(transform_tcp_to_world @ TRANSFORM_PAD_TO_TCP)
    pad = (cable_world @ transform_world_to_pad[:3, :3].T + transform_world_to_pad[:3, 3]) * 1000.0  # mm
    half = PAD_SIDE_MM / 2.0
    gap = (opening_m / 2.0 + diameter_m / 2.0) * 1000.0
    # The pad's z is the closing axis: the cable must lie between the fingers, across their width.
    between = (np.abs(pad[:, 2]) <= gap) & (np.abs(pad[:, 0]) <= half)
    gripped = between & (pad[:, 1] >= -half) & (pad[:, 1] <= half + FINGER_DEPTH_BEHIND_PAD_MM)
    on_pad = gripped & (pad[:, 1] <= half)
    if np.count_nonzero(gripped) < 2:
        return PadContact(False, False)
    if np.count_nonzero(on_pad) < 3:
        return PadContact(True, False)
    xy = pad[on_pad, :2]
    centre = xy.mean(axis=0)
    _, _, vt = np.linalg.svd(xy - centre)
    direction = vt[0] if vt[0, 0] >= 0 else -vt[0]
    angle = math.atan2(direction[1], direction[0])  # in (-pi/2, pi/2]
    offset = float(centre @ np.array([-math.sin(angle), math.cos(angle)]))
    # Curvature: a parabola w = k/2 u^2 in the wire's frame.
    local = (xy - centre) @ np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    curvature = float(2.0 * np.polyfit(local[:, 0], local[:, 1], 2)[0]) if len(local) > 5 else 0.0
    m = math.tan(angle)
    n = offset / math.cos(angle)
    return PadContact(True, True, offset, angle, float(np.clip(curvature, -1.0, 1.0)), n, m)


MAX_LOAD_TILT = 0.9  # a linear load along the chord cannot go negative: at most this much more at one end


def load_tilt_along_chord(
    points_world: FloatArray,
    forces_n: FloatArray,
    transform_tcp_to_world: FloatArray,
    offset_mm: float,
    angle_rad: float,
) -> float:
    """How the load along the chord of the line (``offset_mm``, ``angle_rad``, pad frame) that lies over
    the pad varies, from the contacts at ``points_world`` (m) with normal forces ``forces_n`` (N).

    The load is taken as linear along the chord, ``q(u) = q_mid (1 + tilt (u - u_mid) / h)`` over the
    chord's half length h, u along the wire's direction (cos a, sin a). Each contact's force samples the
    load where it is (an engine's contact force follows the local penetration, and a rod's contacts sit
    where its segments end, unevenly spaced: equal forces at uneven points are an even load, not one
    heavier where the points crowd); a straight line fitted to force over u gives the tilt. 0 with fewer
    than two contacts apart on the chord; clipped to +-MAX_LOAD_TILT.
    """
    if len(forces_n) < 2 or float(np.sum(forces_n)) <= 0.0:
        return 0.0
    transform_world_to_pad = inverse(transform_tcp_to_world @ TRANSFORM_PAD_TO_TCP)
    pad_mm = (points_world @ transform_world_to_pad[:3, :3].T + transform_world_to_pad[:3, 3]) * 1000.0
    direction = np.array([math.cos(angle_rad), math.sin(angle_rad)])
    foot = offset_mm * np.array([-math.sin(angle_rad), math.cos(angle_rad)])
    # The chord: where the line is inside the pad's square (u measured from the foot of the normal).
    half = PAD_SIDE_MM / 2.0
    u = np.linspace(-PAD_SIDE_MM, PAD_SIDE_MM, 1001)
    inside = np.all(np.abs(foot[None, :] + u[:, None] * direction[None, :]) <= half, axis=1)
    if not inside.any():
        return 0.0
    low, high = float(u[inside][0]), float(u[inside][-1])
    middle, half_chord = 0.5 * (low + high), 0.5 * (high - low)
    along = np.clip((pad_mm[:, :2] - foot) @ direction, low, high) - middle
    if half_chord <= 0.0 or float(np.ptp(along)) < 1e-3:
        return 0.0
    slope, at_middle = np.polyfit(along, np.asarray(forces_n, dtype=float), 1)
    if at_middle <= 0.0:
        return 0.0
    return float(np.clip(slope * half_chord / at_middle, -MAX_LOAD_TILT, MAX_LOAD_TILT))


@dataclass(frozen=True)
class CameraRig:
    """The installed camera: its optical frame (x right, y down, z forward) in the world."""

    position_m: tuple[float, float, float] = (0.55, 0.0, 1.0)

    def transform_camera_to_world(self) -> FloatArray:
        # Looking straight down, image rows along -x (toward the robot is up in the image),
        # columns along -y, so the cable between the supports runs across the image.
        rotation = np.column_stack([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
        return transform(rotation, np.asarray(self.position_m, dtype=float))
