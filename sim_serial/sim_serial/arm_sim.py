"""A simulated Panda arm that follows joint trajectories: validation and real-time sampling.

Pure and clocked from outside. :func:`validate_trajectory` turns a received
trajectory into one in the arm's joint order or raises
:class:`TrajectoryRejectedError` with the ExecuteTrajectory error code;
:class:`TrajectoryFollower` gives the arm's state at any time of it, by cubic
Hermite interpolation between the samples (positions and velocities), and
holds the last point at the end. The arm is ideal: it tracks exactly what it
was given, which is why the limits are checked before it moves.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from remodel_grasp.planning.trajectory import JointTrajectory, check_limits

from .errors import TrajectoryRejectedError

FloatArray = npt.NDArray[np.float64]

# ExecuteTrajectory.Result codes (remodel_msgs/action/ExecuteTrajectory.action).
SUCCESSFUL = 0
INVALID_JOINTS = -2
LIMITS_VIOLATED = -6
START_STATE_MISMATCH = -7
CANCELED = -8


@dataclass(frozen=True)
class ArmLimits:
    """Joint limits in the arm's joint order: positions (rad), velocities (rad/s), accelerations (rad/s^2)."""

    joint_names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray
    velocity: FloatArray
    acceleration: FloatArray


def validate_trajectory(
    trajectory: JointTrajectory,
    limits: ArmLimits,
    q_current: FloatArray,
    start_tolerance_rad: float = 0.01,
) -> JointTrajectory:
    """The trajectory in the arm's joint order, or TrajectoryRejectedError saying what is wrong."""
    names = trajectory.joint_names
    if sorted(names) != sorted(limits.joint_names) or len(set(names)) != len(names):
        raise TrajectoryRejectedError(
            INVALID_JOINTS, f"joints {list(names)} are not the arm's {list(limits.joint_names)} (in any order)"
        )
    if len(trajectory.times_s) == 0:
        raise TrajectoryRejectedError(INVALID_JOINTS, "the trajectory has no points")
    order = [names.index(name) for name in limits.joint_names]
    positions = trajectory.positions[:, order]
    if not np.all(np.isfinite(positions)):
        raise TrajectoryRejectedError(INVALID_JOINTS, "a point lacks positions for every joint (or holds NaN)")
    velocities = trajectory.velocities[:, order]
    if not np.all(np.isfinite(velocities)):
        raise TrajectoryRejectedError(INVALID_JOINTS, "a point lacks velocities for every joint: give them all")
    times = np.asarray(trajectory.times_s, dtype=float)
    if times[0] < 0.0 or np.any(np.diff(times) <= 0.0):
        raise TrajectoryRejectedError(
            LIMITS_VIOLATED, "times_from_start must start at 0 or later and strictly increase"
        )
    ordered = JointTrajectory(limits.joint_names, times, positions, velocities, trajectory.accelerations[:, order])
    mismatch = float(np.max(np.abs(positions[0] - q_current)))
    if mismatch > start_tolerance_rad:
        raise TrajectoryRejectedError(
            START_STATE_MISMATCH,
            f"the first point is {mismatch:.4f} rad from the arm's state (tolerance {start_tolerance_rad} rad): "
            "plan from the current /joint_states",
        )
    if times[0] > 0.0:  # the arm rests at its state until the first point, and must reach it in time
        ordered = JointTrajectory(
            limits.joint_names,
            np.concatenate([[0.0], times]),
            np.vstack([q_current, positions]),
            np.vstack([np.zeros_like(q_current), velocities]),
            np.vstack([np.zeros_like(q_current), ordered.accelerations]),
        )
    violations = check_limits(ordered, limits.lower, limits.upper, limits.velocity, limits.acceleration)
    if violations:
        v = violations[0]
        raise TrajectoryRejectedError(
            LIMITS_VIOLATED,
            f"{len(violations)} limit violations, first: {v.kind} of {v.joint or 'time'} at point {v.index}: "
            f"{v.value:.4g} (limit {v.limit:.4g})",
        )
    return ordered


class TrajectoryFollower:
    """The state along a validated trajectory started at ``start_time_s``."""

    def __init__(self, trajectory: JointTrajectory, start_time_s: float) -> None:
        self.trajectory = trajectory
        self.start_time_s = start_time_s

    @property
    def end_time_s(self) -> float:
        return self.start_time_s + self.trajectory.duration_s

    def done(self, now_s: float) -> bool:
        return now_s >= self.end_time_s

    def sample(self, now_s: float) -> tuple[FloatArray, FloatArray]:
        """Positions (rad) and velocities (rad/s) at ``now_s``."""
        traj = self.trajectory
        t = now_s - self.start_time_s
        times = traj.times_s
        if t <= times[0]:
            return traj.positions[0].copy(), np.zeros(traj.positions.shape[1])
        if t >= times[-1]:
            return traj.positions[-1].copy(), np.zeros(traj.positions.shape[1])
        k = int(np.searchsorted(times, t, side="right")) - 1
        h = times[k + 1] - times[k]
        u = (t - times[k]) / h
        p0, p1 = traj.positions[k], traj.positions[k + 1]
        m0, m1 = traj.velocities[k] * h, traj.velocities[k + 1] * h
        h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
        position = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1
        d00, d10, d01, d11 = 6 * u**2 - 6 * u, 3 * u**2 - 4 * u + 1, -6 * u**2 + 6 * u, 3 * u**2 - 2 * u
        velocity = (d00 * p0 + d10 * m0 + d01 * p1 + d11 * m1) / h
        return position, velocity


def finger_positions_m(opening_mm: float) -> tuple[float, float]:
    """Each finger joint's position for a gripper opening (the model's fingers travel 0 to 0.04 m each)."""
    half = min(max(opening_mm / 2000.0, 0.0), 0.04)
    return half, half


def parse_configuration(values: Sequence[float], dof: int) -> FloatArray:
    q = np.asarray(list(values), dtype=float)
    if q.shape != (dof,):
        raise TrajectoryRejectedError(INVALID_JOINTS, f"{len(q)} joint values given, {dof} needed")
    return q
