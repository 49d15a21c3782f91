"""Geometry of the cell's 3-D view, in the world frame: the cable seen by the camera, the pad and its wire line.

Plain numpy, no ROS (cell_markers_node turns these into visualization_msgs markers). Frames as in
remodel_grasp.grasp_geometry; ``transform_a_to_b`` maps a's coordinates into b; metres unless ``_mm``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from remodel_grasp.grasp_geometry import TRANSFORM_PAD_TO_TCP

FloatArray = npt.NDArray[np.float64]
PAD_HALF_LENGTH_MM = 12.5  # the 25 mm pad: the drawn wire line spans it


def cable_points_in_world(
    u_px: FloatArray, v_px: FloatArray, depth_m: float, camera_matrix: FloatArray, transform_camera_to_world: FloatArray
) -> FloatArray:
    """(n, 3) world points of image points on the cable, each at ``depth_m`` along the optical axis.

    (dlo_detector_node's grasp frame lies at that depth; the cable lies in the plane parallel to the image
    at it, as the deliverable's set-up has it.)
    """
    rays = np.linalg.solve(camera_matrix, np.vstack([u_px, v_px, np.ones_like(u_px)]))  # z = 1 in the camera
    points_camera = rays * depth_m
    return (transform_camera_to_world[:3, :3] @ points_camera + transform_camera_to_world[:3, 3:4]).T


def pad_transform_in_world(transform_tcp_to_world: FloatArray) -> FloatArray:
    """transform_pad_to_world of the sensing finger's pad at this TCP pose."""
    return transform_tcp_to_world @ TRANSFORM_PAD_TO_TCP


def pad_cells_in_world(cell_x_mm: FloatArray, cell_y_mm: FloatArray, transform_pad_to_world: FloatArray) -> FloatArray:
    """(n, 3) world positions of the pad's cells."""
    local = np.vstack([cell_x_mm * 1e-3, cell_y_mm * 1e-3, np.zeros_like(cell_x_mm)])
    return (transform_pad_to_world[:3, :3] @ local + transform_pad_to_world[:3, 3:4]).T


def wire_line_in_world(offset_mm: float, angle_rad: float, transform_pad_to_world: FloatArray) -> FloatArray:
    """(2, 3) ends of the wire's line on the pad (remodel_common.pad_line's convention), across the pad."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    centre = np.array([-offset_mm * s, offset_mm * c])
    ends_mm = np.array([centre - PAD_HALF_LENGTH_MM * np.array([c, s]), centre + PAD_HALF_LENGTH_MM * np.array([c, s])])
    local = np.vstack([ends_mm.T * 1e-3, np.zeros(2)])
    return (transform_pad_to_world[:3, :3] @ local + transform_pad_to_world[:3, 3:4]).T


def voltage_colours(volts: FloatArray, full_scale_v: float) -> FloatArray:
    """(n, 4) RGBA per cell: dark blue at 0 V, through red, to yellow at ``full_scale_v`` and above."""
    level = np.clip(np.asarray(volts, dtype=float) / max(full_scale_v, 1e-9), 0.0, 1.0)
    red = np.clip(2.0 * level, 0.0, 1.0)
    green = np.clip(2.0 * level - 1.0, 0.0, 1.0)
    blue = 0.4 * (1.0 - level)
    return np.column_stack([red, green, blue, np.ones_like(level)])
