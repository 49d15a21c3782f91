"""geometry_msgs/Pose <-> 4x4 transforms (see :mod:`remodel_common.frames` for the naming)."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Pose
from scipy.spatial.transform import Rotation

from .frames import FloatArray


def pose_from(position: FloatArray, rotation: FloatArray) -> Pose:
    """A Pose with this position (3, m) and rotation (3x3)."""
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in position)
    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = (
        float(x),
        float(y),
        float(z),
        float(w),
    )
    return pose


def pose_from_transform(transform_a_to_b: FloatArray) -> Pose:
    """The pose of frame a in frame b as a Pose."""
    return pose_from(transform_a_to_b[:3, 3], transform_a_to_b[:3, :3])


def transform_from(pose: Pose) -> FloatArray:
    """The 4x4 transform of a Pose."""
    out = np.eye(4)
    q = pose.orientation
    out[:3, :3] = Rotation.from_quat([q.x, q.y, q.z, q.w]).as_matrix()
    out[:3, 3] = [pose.position.x, pose.position.y, pose.position.z]
    return out
