"""Rigid transforms as 4x4 homogeneous numpy arrays (metres, radians).

Naming, everywhere in the suite: ``transform_a_to_b`` is the pose of frame a
in frame b, the matrix that maps a's coordinates into b's. So
``transform_b_to_c @ transform_a_to_b`` is ``transform_a_to_c``.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


def transform(rotation: FloatArray | None = None, translation: FloatArray | None = None) -> FloatArray:
    """The 4x4 transform with this rotation (3x3, default identity) and translation (3, m, default 0)."""
    out = np.eye(4)
    if rotation is not None:
        out[:3, :3] = rotation
    if translation is not None:
        out[:3, 3] = translation
    return out


def rotation_about(axis: str, angle_rad: float) -> FloatArray:
    """The 3x3 rotation by ``angle_rad`` about the coordinate axis ``'x'``, ``'y'`` or ``'z'``."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    if axis == "x":
        return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    if axis == "y":
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def inverse(transform_a_to_b: FloatArray) -> FloatArray:
    """transform_b_to_a, without a general matrix inverse."""
    out = np.eye(4)
    rotation = transform_a_to_b[:3, :3]
    out[:3, :3] = rotation.T
    out[:3, 3] = -rotation.T @ transform_a_to_b[:3, 3]
    return out
