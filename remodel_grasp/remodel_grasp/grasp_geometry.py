"""Frames of the grasp: vision's grasp frame, the TCP, the tactile pad, the marker; and the re-grasp correction.

Pure numpy (4x4 homogeneous transforms of remodel_common.frames, metres unless
named ``_mm``); shared by the coordinator and the simulated world, so that both
agree on every frame.

- Grasp frame (remodel_vision): origin on the cable at s = 0.45, x along the
  cable toward s = 0.55, z toward the camera.
- TCP (``grasp_tcp`` of :class:`~remodel_grasp.planning.panda_model.PandaModel`): z along
  the approach, y the closing axis, origin between the pads' centres. The TCP
  that grasps at a grasp frame is the grasp frame turned by pi about its x-axis
  (approach away from the camera, the cable along the TCP's x).
- Pad frame (remodel_tactile's finger frame, of the sensing finger on the
  TCP's +y side): origin at the pad centre, x along the TCP's x, y along the
  TCP's z (the approach), z out of the pad toward the other finger (the TCP's
  -y). The wire's line y = m x + n and its (offset, angle) are in this frame, so
  the desired grasp (cable through the pad centre along the pad's x) is
  m = 0, n = 0.
- Marker: on the sensing finger's outer face, facing the TCP's +y; its pose on
  the finger is a parameter (``transform_marker_to_finger``).
"""

from __future__ import annotations

import math

import numpy as np
from remodel_common.frames import FloatArray, inverse, rotation_about, transform

# The Franka hand's finger joint origin above panda_hand, m (URDF: panda_finger_joint1 xyz = 0 0 0.0584).
FINGER_BASE_IN_HAND_M = np.array([0.0, 0.0, 0.0584])


# Columns: the pad's x, y, z in TCP coordinates.
TRANSFORM_PAD_TO_TCP = transform(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]))
TRANSFORM_TCP_TO_GRASP = transform(rotation_about("x", math.pi))
# Marker on the finger's outer face: marker z = finger +y, marker x = finger x.
DEFAULT_TRANSFORM_MARKER_TO_FINGER = transform(
    np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]), np.array([0.0, 0.012, 0.03])
)


def tcp_for_grasp(transform_grasp_to_world: FloatArray) -> FloatArray:
    """transform_tcp_to_world that grasps the cable at vision's grasp frame."""
    return transform_grasp_to_world @ TRANSFORM_TCP_TO_GRASP


def offset_along(transform_tcp_to_world: FloatArray, approach_m: float) -> FloatArray:
    """The TCP moved by ``approach_m`` along its own z (negative: back, for a pre-grasp pose)."""
    return transform_tcp_to_world @ transform(translation=np.array([0.0, 0.0, approach_m]))


def corrected_tcp(transform_tcp_to_world: FloatArray, offset_mm: float, angle_rad: float) -> FloatArray:
    """The TCP that puts the wire, seen at (offset, angle) on the pad, through the pad centre along its x-axis.

    The new pad frame has its origin on the wire (at the wire's point nearest the old centre) and its x-axis
    along the wire: a rotation by the wire's angle about the pad normal and a shift by its offset.
    """
    offset_m = offset_mm / 1000.0
    new_pad_to_pad = transform(
        rotation_about("z", angle_rad), np.array([-math.sin(angle_rad) * offset_m, math.cos(angle_rad) * offset_m, 0])
    )
    return transform_tcp_to_world @ TRANSFORM_PAD_TO_TCP @ new_pad_to_pad @ inverse(TRANSFORM_PAD_TO_TCP)


def grasp_errors(offset_mm: float, angle_rad: float) -> tuple[float, float]:
    """The deliverable's grasp errors: |n| (mm) and |atan(m)| (rad), from the wire's offset and angle on the pad."""
    angle = math.atan(math.tan(angle_rad))  # a line's angle is defined modulo pi
    return abs(offset_mm / math.cos(angle)), abs(angle)


def marker_in_world(
    transform_hand_to_world: FloatArray, finger_opening_m: float, transform_marker_to_finger: FloatArray
) -> FloatArray:
    """transform_marker_to_world from the hand's pose (FK) and the gripper opening (the finger sits at +opening/2)."""
    finger = transform(translation=FINGER_BASE_IN_HAND_M + np.array([0.0, finger_opening_m / 2.0, 0.0]))
    return transform_hand_to_world @ finger @ transform_marker_to_finger
