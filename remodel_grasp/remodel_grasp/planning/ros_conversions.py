"""Conversions between the pure trajectory type and trajectory_msgs (messages only, no node)."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint

from .trajectory import JointTrajectory


def _duration(seconds: float) -> Duration:
    nanoseconds = round(seconds * 1e9)
    return Duration(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def to_msg(trajectory: JointTrajectory, frame_id: str = "") -> JointTrajectoryMsg:
    msg = JointTrajectoryMsg(joint_names=list(trajectory.joint_names))
    msg.header.frame_id = frame_id
    for t, q, v, a in zip(
        trajectory.times_s, trajectory.positions, trajectory.velocities, trajectory.accelerations, strict=True
    ):
        msg.points.append(
            JointTrajectoryPoint(
                positions=q.tolist(), velocities=v.tolist(), accelerations=a.tolist(), time_from_start=_duration(t)
            )
        )
    return msg


def from_msg(msg: JointTrajectoryMsg) -> JointTrajectory:
    """A message's points as arrays; missing velocities or accelerations become NaN (to be rejected)."""
    n, dof = len(msg.points), len(msg.joint_names)

    def column(field: str) -> np.ndarray:
        out = np.full((n, dof), np.nan)
        for k, point in enumerate(msg.points):
            values = getattr(point, field)
            if len(values) == dof:
                out[k] = values
        return out

    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points])
    return JointTrajectory(
        tuple(msg.joint_names), times, column("positions"), column("velocities"), column("accelerations")
    )
