"""Time parametrisation of joint paths within the Panda's velocity and acceleration limits.

Each straight segment between waypoints gets a synchronised trapezoidal
profile (all joints start and stop together) that rests at the waypoints. The
arm so follows exactly the segments that were collision-checked: blending the
corners would leave them. Segments are short and few after simplification, so
the stops cost little time.

A :class:`JointTrajectory` here is plain numpy; ``remodel_grasp.planning.ros_conversions``
turns it into a ``trajectory_msgs/JointTrajectory``.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from remodel_grasp.errors import TrajectoryError

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class JointTrajectory:
    """Samples of a trajectory: times (s, from its start) and per-joint positions (rad), velocities, accelerations."""

    joint_names: tuple[str, ...]
    times_s: FloatArray  # (n,)
    positions: FloatArray  # (n, dof)
    velocities: FloatArray  # (n, dof)
    accelerations: FloatArray  # (n, dof)

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])


def _segment_profile(distance: FloatArray, v_max: FloatArray, a_max: FloatArray) -> tuple[float, float, float]:
    """Peak speed (path units/s), acceleration (/s^2) and duration of s in [0, 1] for one segment."""
    nonzero = distance > 1e-12
    if not np.any(nonzero):
        return 0.0, 0.0, 0.0
    # s'' <= a_j / |d_j| and s' <= v_j / |d_j| for every moving joint.
    speed = float(np.min(v_max[nonzero] / distance[nonzero]))
    accel = float(np.min(a_max[nonzero] / distance[nonzero]))
    if speed * speed / accel >= 1.0:  # triangular: the peak speed is never reached
        speed = float(np.sqrt(accel))
        return speed, accel, 2.0 * speed / accel
    return speed, accel, 1.0 / speed + speed / accel


def _profile_at(t: float, speed: float, accel: float, duration: float) -> tuple[float, float, float]:
    """s, s', s'' at time t of a trapezoid (or triangle) of s from 0 to 1."""
    t_ramp = speed / accel
    if t <= 0.0:
        return 0.0, 0.0, accel
    if t >= duration:
        return 1.0, 0.0, 0.0
    if t < t_ramp:
        return 0.5 * accel * t * t, accel * t, accel
    if t <= duration - t_ramp:
        return 0.5 * accel * t_ramp * t_ramp + speed * (t - t_ramp), speed, 0.0
    rest = duration - t
    return 1.0 - 0.5 * accel * rest * rest, accel * rest, -accel


def time_parametrize(
    waypoints: FloatArray,
    joint_names: Sequence[str],
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray,
    velocity_scale: float = 1.0,
    acceleration_scale: float = 1.0,
    sample_period_s: float = 0.02,
) -> JointTrajectory:
    """Sample a rest-to-rest trajectory through ``waypoints`` (rows, rad) every ``sample_period_s``.

    ``velocity_scale`` / ``acceleration_scale`` in (0, 1] slow it down from the limits.
    """
    waypoints = np.asarray(waypoints, dtype=float)
    if waypoints.ndim != 2 or waypoints.shape[0] < 1 or waypoints.shape[1] != len(joint_names):
        raise TrajectoryError(f"waypoints of shape {waypoints.shape} do not match {len(joint_names)} joints")
    for name, scale in (("velocity_scale", velocity_scale), ("acceleration_scale", acceleration_scale)):
        if not 0.0 < scale <= 1.0:
            raise TrajectoryError(f"{name} = {scale} is outside (0, 1]")
    v_max = np.asarray(velocity_limits, dtype=float) * velocity_scale
    a_max = np.asarray(acceleration_limits, dtype=float) * acceleration_scale
    times, positions, velocities, accelerations = [0.0], [waypoints[0]], [np.zeros_like(waypoints[0])], []
    accelerations.append(np.zeros_like(waypoints[0]))
    t_offset = 0.0
    for a, b in itertools.pairwise(waypoints):
        delta = b - a
        speed, accel, duration = _segment_profile(np.abs(delta), v_max, a_max)
        if duration == 0.0:
            continue
        count = max(int(np.ceil(duration / sample_period_s)), 2)
        for t in np.linspace(0.0, duration, count + 1)[1:]:
            s, ds, dds = _profile_at(float(t), speed, accel, duration)
            times.append(t_offset + float(t))
            positions.append(a + delta * s)
            velocities.append(delta * ds)
            accelerations.append(delta * dds)
        t_offset += duration
    return JointTrajectory(
        tuple(joint_names),
        np.asarray(times),
        np.asarray(positions),
        np.asarray(velocities),
        np.asarray(accelerations),
    )


@dataclass(frozen=True)
class LimitViolation:
    kind: str  # "position", "velocity", "acceleration", "time", or "inconsistent" (positions disagree with velocities)
    joint: str
    index: int  # sample index
    value: float
    limit: float


def check_limits(
    trajectory: JointTrajectory,
    lower_limits: FloatArray,
    upper_limits: FloatArray,
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray,
    tolerance: float = 1e-6,
) -> list[LimitViolation]:
    """Every sample at which a trajectory breaks a limit (empty when it keeps them all).

    Accelerations are those the samples imply (finite differences of the velocities), so a
    trajectory whose given accelerations lie cannot pass.
    """
    found: list[LimitViolation] = []
    names = trajectory.joint_names
    t, q, v = trajectory.times_s, trajectory.positions, trajectory.velocities
    if len(t) > 1 and np.any(np.diff(t) <= 0.0):
        k = int(np.argmax(np.diff(t) <= 0.0)) + 1
        found.append(LimitViolation("time", "", k, float(t[k]), float(t[k - 1])))
        return found
    for j, name in enumerate(names):
        for i in np.flatnonzero((q[:, j] < lower_limits[j] - tolerance) | (q[:, j] > upper_limits[j] + tolerance)):
            found.append(LimitViolation("position", name, int(i), float(q[i, j]), float(upper_limits[j])))
        for i in np.flatnonzero(np.abs(v[:, j]) > velocity_limits[j] * (1 + tolerance) + tolerance):
            found.append(LimitViolation("velocity", name, int(i), float(v[i, j]), float(velocity_limits[j])))
    if len(t) > 1:
        implied = np.diff(v, axis=0) / np.diff(t)[:, None]
        for j, name in enumerate(names):
            over = np.abs(implied[:, j]) > acceleration_limits[j] * (1 + 1e-3) + tolerance
            for i in np.flatnonzero(over):
                found.append(
                    LimitViolation(
                        "acceleration", name, int(i) + 1, float(implied[i, j]), float(acceleration_limits[j])
                    )
                )
        # Positions must agree with the velocities: the mean velocity over each step lies between its ends.
        mean_v = np.diff(q, axis=0) / np.diff(t)[:, None]
        low, high = np.minimum(v[:-1], v[1:]), np.maximum(v[:-1], v[1:])
        margin = acceleration_limits * np.diff(t)[:, None] * 0.5 + 1e-6
        bad = (mean_v < low - margin) | (mean_v > high + margin)
        for i, j in zip(*np.nonzero(bad), strict=True):
            found.append(LimitViolation("inconsistent", names[j], int(i) + 1, float(mean_v[i, j]), float(high[i, j])))
    return found
