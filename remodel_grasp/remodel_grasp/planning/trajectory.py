"""Time parametrisation of joint paths within the Panda's limits.

:func:`jerk_limited_parametrize` (what the coordinator uses): jerk-limited segments from the ruckig
library, within the Panda's published position, velocity, acceleration and jerk limits, with the
acceleration continuous everywhere (libfranka refuses steps) and the arm passing through inner
waypoints without stopping where that stays collision-free. A segment between two waypoints that are
both passed at rest is one jerk-limited profile of the path parameter along the straight joint-space
segment that the planner checked (its limits those of the joint that binds), so it stays on it
exactly; where the arm keeps moving through a waypoint, all joints get their own profiles (ruckig,
time-synchronised), which leave that segment a little, so every such segment is checked again
(``is_path_valid``) and a waypoint whose blend collides is passed at rest instead.

:func:`spline_parametrize` (the straight approach and retreat): many close waypoints that lie on a
smooth curve, passed without stopping along a cubic spline through them (continuous acceleration), the
spline's parameter on one jerk-limited profile; None where the waypoints do not lie on a smooth curve.

:func:`time_parametrize` (the older one, kept for comparison in bench/planning.py): synchronised
trapezoids, at rest at every waypoint, with steps in the acceleration.

A :class:`JointTrajectory` here is plain numpy; ``remodel_grasp.planning.ros_conversions``
turns it into a ``trajectory_msgs/JointTrajectory``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from ruckig import InputParameter, Result, Ruckig
from ruckig import Trajectory as RuckigTrajectory
from scipy.interpolate import CubicSpline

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


# Franka Emika Panda, "Robot and interface specifications" (Franka Control Interface documentation):
# the joint jerk limits, rad/s^3, which libfranka enforces (the velocity and acceleration limits are
# the URDF's and PANDA_ACCELERATION_LIMITS_RAD_S2 of panda_model).
PANDA_JERK_LIMITS_RAD_S3 = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
CONTROLLER_PERIOD_S = 0.001  # the Panda's 1 kHz control loop


@dataclass(frozen=True)
class SmoothingOptions:
    """How :func:`jerk_limited_parametrize` shapes a trajectory."""

    velocity_scale: float = 1.0  # of the velocity limits, in (0, 1]
    acceleration_scale: float = 1.0  # of the acceleration limits, in (0, 1]
    jerk_scale: float = 0.1  # of the jerk limits: the published ones are the hardware's edge
    sample_period_s: float = 0.02  # spacing of the samples sent to the arm
    blend_fraction: float = 0.7  # inner waypoints are passed at up to this fraction of the slower neighbour's speed
    check_resolution_rad: float = 0.01  # collision checks between samples of a blended segment, at most this apart


@dataclass
class _Segment:
    """One segment's motion: joint-space ruckig profiles, or (``straight``) one profile of s in [0, 1]."""

    start: FloatArray
    end: FloatArray
    trajectory: RuckigTrajectory = field(repr=False)
    straight: bool = False
    samples: tuple[float, tuple[FloatArray, FloatArray, FloatArray, FloatArray]] | None = field(
        default=None, repr=False
    )

    @property
    def duration_s(self) -> float:
        return float(self.trajectory.duration)

    def at_time(self, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Positions, velocities and accelerations at ``t`` after the segment's start."""
        p, v, a = self.trajectory.at_time(t)
        if not self.straight:
            return np.asarray(p), np.asarray(v), np.asarray(a)
        delta = self.end - self.start
        return self.start + delta * p[0], delta * v[0], delta * a[0]


def _rest_to_rest_speed(delta: FloatArray, v_max: FloatArray, a_max: FloatArray) -> FloatArray:
    """Each joint's mean speed over a rest-to-rest trapezoid of this segment (rad/s)."""
    _, _, duration = _segment_profile(np.abs(delta), v_max, a_max)
    return np.abs(delta) / duration if duration > 0 else np.zeros_like(delta)


def _waypoint_velocities(waypoints: FloatArray, v_max: FloatArray, a_max: FloatArray, fraction: float) -> FloatArray:
    """A velocity at each waypoint: zero at the ends and where a joint turns back, else along the motion,
    at ``fraction`` of the slower neighbouring segment's mean speed (a joint never speeds past it)."""
    velocities = np.zeros_like(waypoints)
    for i in range(1, len(waypoints) - 1):
        before, after = waypoints[i] - waypoints[i - 1], waypoints[i + 1] - waypoints[i]
        speed = np.minimum(_rest_to_rest_speed(before, v_max, a_max), _rest_to_rest_speed(after, v_max, a_max))
        same_way = np.sign(before) == np.sign(after)
        velocities[i] = np.where(same_way, np.sign(after) * fraction * speed, 0.0)
    return velocities


def _ruckig(
    start: FloatArray, end: FloatArray, v_start: FloatArray, v_end: FloatArray, limits: tuple[FloatArray, ...]
) -> RuckigTrajectory | None:
    """The time-optimal jerk-limited motion from (start, v_start, 0) to (end, v_end, 0); None if ruckig has none."""
    v_max, a_max, j_max = limits
    dof = len(start)
    inp = InputParameter(dof)
    inp.current_position, inp.current_velocity, inp.current_acceleration = start, v_start, np.zeros(dof)
    inp.target_position, inp.target_velocity, inp.target_acceleration = end, v_end, np.zeros(dof)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = v_max, a_max, j_max
    trajectory = RuckigTrajectory(dof)
    result = Ruckig(dof).calculate(inp, trajectory)
    return trajectory if result in (Result.Working, Result.Finished) else None


def _segment(
    start: FloatArray, end: FloatArray, v_start: FloatArray, v_end: FloatArray, limits: tuple[FloatArray, ...]
) -> _Segment | None:
    """The segment's motion (module docstring); None if ruckig finds none."""
    if not np.any(v_start) and not np.any(v_end):
        # At rest at both ends: s from 0 to 1 along the straight segment, with the binding joint's limits.
        distance = np.abs(end - start)
        moving = distance > 1e-12
        s_limits = tuple(np.array([float(np.min(limit[moving] / distance[moving]))]) for limit in limits)
        path = _ruckig(np.zeros(1), np.ones(1), np.zeros(1), np.zeros(1), s_limits)
        return None if path is None else _Segment(start, end, path, straight=True)
    trajectory = _ruckig(start, end, v_start, v_end, limits)
    return None if trajectory is None else _Segment(start, end, trajectory)


def _sample_segment(segment: _Segment, period_s: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Times (after the segment's start) and states at every ``period_s`` and at its end (kept on the segment:
    a blended segment is sampled for its collision check and again for the trajectory)."""
    if segment.samples is None or segment.samples[0] != period_s:
        segment.samples = (period_s, _sample_states(segment, period_s))
    return segment.samples[1]


def _sample_states(segment: _Segment, period_s: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    duration = segment.duration_s
    times = np.append(np.arange(period_s, duration, period_s), duration) if duration > 0 else np.zeros(0)
    dof = len(segment.start)
    if len(times) == 0:
        return times, np.zeros((0, dof)), np.zeros((0, dof)), np.zeros((0, dof))
    at_time = segment.trajectory.at_time
    # (sample, position / velocity / acceleration, profile dof): one array, not three per sample.
    raw = np.array([at_time(t) for t in times.tolist()], dtype=float).reshape(len(times), 3, -1)
    if not segment.straight:
        return times, raw[:, 0], raw[:, 1], raw[:, 2]
    delta = segment.end - segment.start  # the one profile is of s in [0, 1] along the segment
    return times, segment.start + raw[:, 0, :1] * delta, raw[:, 1, :1] * delta, raw[:, 2, :1] * delta


def _scaled_limits(
    velocity_limits: FloatArray, acceleration_limits: FloatArray, jerk_limits: FloatArray, options: SmoothingOptions
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(velocity, acceleration, jerk) limits at the options' scales."""
    return (
        np.asarray(velocity_limits, dtype=float) * options.velocity_scale,
        np.asarray(acceleration_limits, dtype=float) * options.acceleration_scale,
        np.asarray(jerk_limits, dtype=float) * options.jerk_scale,
    )


def _without_repeats(waypoints: FloatArray) -> FloatArray:
    """The waypoints without repeats: a zero-length segment has no motion to shape."""
    keep = [0] + [i for i in range(1, len(waypoints)) if np.max(np.abs(waypoints[i] - waypoints[i - 1])) > 1e-9]
    return waypoints[keep]


def jerk_limited_parametrize(
    waypoints: FloatArray,
    joint_names: Sequence[str],
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray,
    jerk_limits: FloatArray = PANDA_JERK_LIMITS_RAD_S3,
    options: SmoothingOptions = SmoothingOptions(),
    is_path_valid: Callable[[FloatArray, float], bool] | None = None,
) -> JointTrajectory:
    """A jerk-limited trajectory through ``waypoints`` (rows, rad), at rest at both ends (module docstring).

    ``is_path_valid(samples, resolution_rad)``: whether the straight pieces between consecutive
    configurations are collision-free (PandaModel.path_valid); without it, every inner waypoint is passed
    at rest (the segments then are exactly the straight ones given). TrajectoryError if ruckig finds no
    motion for a segment, even at rest.
    """
    waypoints = np.asarray(waypoints, dtype=float)
    if waypoints.ndim != 2 or waypoints.shape[0] < 1 or waypoints.shape[1] != len(joint_names):
        raise TrajectoryError(f"waypoints of shape {waypoints.shape} do not match {len(joint_names)} joints")
    for name in ("velocity_scale", "acceleration_scale", "jerk_scale", "blend_fraction"):
        value = getattr(options, name)
        if not 0.0 < value <= 1.0:
            raise TrajectoryError(f"{name} = {value} is outside (0, 1]")
    if not 0.0 < options.sample_period_s <= 0.1:
        raise TrajectoryError(f"sample_period_s = {options.sample_period_s} is outside (0, 0.1] s")
    waypoints = _without_repeats(waypoints)
    dof = waypoints.shape[1]
    limits = _scaled_limits(velocity_limits, acceleration_limits, jerk_limits, options)
    velocities = (
        _waypoint_velocities(waypoints, limits[0], limits[1], options.blend_fraction)
        if is_path_valid is not None
        else np.zeros_like(waypoints)
    )
    segments: list[_Segment | None] = [None] * (len(waypoints) - 1)
    for _ in range(len(waypoints) + 1):  # each pass can only bring more waypoints to rest
        changed = False
        for k in range(len(waypoints) - 1):
            if segments[k] is not None:
                continue
            segment = _segment(waypoints[k], waypoints[k + 1], velocities[k], velocities[k + 1], limits)
            if segment is None and (np.any(velocities[k]) or np.any(velocities[k + 1])):
                velocities[k] = velocities[k + 1] = 0.0
                segments[max(k - 1, 0)] = segments[min(k + 1, len(segments) - 1)] = None
                segment = _segment(waypoints[k], waypoints[k + 1], velocities[k], velocities[k + 1], limits)
                changed = True
            if segment is None:
                raise TrajectoryError(f"no jerk-limited motion from waypoint {k} to {k + 1}, even at rest")
            segments[k] = segment
            if not segment.straight and is_path_valid is not None:
                _, q, _, _ = _sample_segment(segment, options.sample_period_s)
                if not is_path_valid(np.vstack([waypoints[k], q]), options.check_resolution_rad):
                    # Pass both of its waypoints at rest: the segment is then the straight, checked one.
                    velocities[k] = velocities[k + 1] = 0.0
                    for j in (k - 1, k, k + 1):
                        if 0 <= j < len(segments):
                            segments[j] = None
                    changed = True
        if not changed and all(s is not None for s in segments):
            break
    times, positions, vels, accs = [0.0], [waypoints[0]], [np.zeros(dof)], [np.zeros(dof)]
    offset = 0.0
    for segment in segments:
        assert segment is not None
        t, q, v, a = _sample_segment(segment, options.sample_period_s)
        times += list(offset + t)
        positions += list(q)
        vels += list(v)
        accs += list(a)
        offset += segment.duration_s
    return JointTrajectory(tuple(joint_names), np.asarray(times), np.asarray(positions), np.asarray(vels),
                           np.asarray(accs))  # fmt: skip


SPLINE_LIMIT_RETRIES = 12  # shrinks of the path parameter's limits before a spline path gives up
SPLINE_LIMIT_SHRINK = 0.85  # each shrink, of the limits before


def _spline_profile(spline: CubicSpline, limits: tuple[FloatArray, ...], factor: float) -> RuckigTrajectory | None:
    """A rest-to-rest jerk-limited profile of u in [0, 1] whose first-order joint rates keep ``factor`` of the
    limits (the path's bends add to the acceleration and jerk: the caller checks them)."""
    rate = np.max(np.abs(spline(np.linspace(0.0, 1.0, 201), 1)), axis=0)  # the largest |dq/du| of each joint
    moving = rate > 1e-12
    u_limits = tuple(np.array([factor * float(np.min(limit[moving] / rate[moving]))]) for limit in limits)
    return _ruckig(np.zeros(1), np.ones(1), np.zeros(1), np.zeros(1), u_limits)


def _spline_samples(
    spline: CubicSpline, profile: RuckigTrajectory, period_s: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Times from 0, and q, dq/dt, d2q/dt2 at every ``period_s`` and at the end, by the chain rule."""
    duration = float(profile.duration)
    grid = np.arange(0.0, duration, period_s)
    # No sample a rounding error before the end: the step to it would divide by almost nothing.
    times = np.append(grid[grid < duration - period_s / 2], duration)
    states = np.array([profile.at_time(float(t)) for t in times])[:, :, 0]  # (u, du/dt, d2u/dt2)
    u = np.clip(states[:, 0], 0.0, 1.0)
    u_dot, u_ddot = states[:, 1:2], states[:, 2:3]
    q = spline(u)
    velocity = spline(u, 1) * u_dot
    acceleration = spline(u, 2) * u_dot**2 + spline(u, 1) * u_ddot
    q[0], q[-1] = spline(0.0), spline(1.0)  # the first and last waypoint, where the profile's u may round
    velocity[[0, -1]] = acceleration[[0, -1]] = 0.0
    return times, q, velocity, acceleration


def spline_parametrize(
    waypoints: FloatArray,
    joint_names: Sequence[str],
    velocity_limits: FloatArray,
    acceleration_limits: FloatArray,
    jerk_limits: FloatArray = PANDA_JERK_LIMITS_RAD_S3,
    options: SmoothingOptions = SmoothingOptions(),
    is_path_valid: Callable[[FloatArray, float], bool] | None = None,
    max_deviation_rad: float = 1e-3,
) -> JointTrajectory | None:
    """One jerk-limited motion through many close waypoints that lie on a smooth curve (a straight TCP line
    solved by IK every few millimetres), without stopping at any of them.

    The path is a cubic spline through the waypoints (continuous acceleration), parametrised by the
    waypoints' cumulative joint-space distance; the path parameter follows one rest-to-rest jerk-limited
    profile whose limits shrink until every sample at the controller's 1 kHz keeps the scaled velocity,
    acceleration and jerk limits; the result is sampled every ``options.sample_period_s``. Returns None
    (pass the waypoints at rest instead) when the spline leaves the polyline through the waypoints by
    more than ``max_deviation_rad`` at any joint (the waypoints do not lie on a smooth curve), when
    ``is_path_valid`` refuses its samples, or when no shrink keeps the limits.
    """
    waypoints = np.asarray(waypoints, dtype=float)
    if waypoints.ndim != 2 or waypoints.shape[1] != len(joint_names):
        raise TrajectoryError(f"waypoints of shape {waypoints.shape} do not match {len(joint_names)} joints")
    waypoints = _without_repeats(waypoints)
    if len(waypoints) < 3:
        return None  # a straight segment: the rest-to-rest profile along it is already the whole motion
    lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
    knots = np.concatenate([[0.0], np.cumsum(lengths)]) / float(np.sum(lengths))
    spline = CubicSpline(knots, waypoints, bc_type="not-a-knot")
    middles = (knots[:-1] + knots[1:]) / 2
    chords = (waypoints[:-1] + waypoints[1:]) / 2
    if float(np.max(np.abs(spline(middles) - chords))) > max_deviation_rad:
        return None
    limits = _scaled_limits(velocity_limits, acceleration_limits, jerk_limits, options)
    factor = 1.0
    for _ in range(SPLINE_LIMIT_RETRIES):
        profile = _spline_profile(spline, limits, factor)
        if profile is None:
            return None
        times, q, velocity, acceleration = _spline_samples(spline, profile, CONTROLLER_PERIOD_S)
        jerk = np.diff(acceleration, axis=0) / np.diff(times)[:, None]
        implied = np.diff(velocity, axis=0) / np.diff(times)[:, None]
        if (
            np.all(np.abs(velocity) <= limits[0])
            and np.all(np.abs(implied) <= limits[1])
            and np.all(np.abs(acceleration) <= limits[1])
            and np.all(np.abs(jerk) <= limits[2])
        ):
            break
        factor *= SPLINE_LIMIT_SHRINK
    else:
        return None
    if is_path_valid is not None and not is_path_valid(q, options.check_resolution_rad):
        return None
    times, q, velocity, acceleration = _spline_samples(spline, profile, options.sample_period_s)
    return JointTrajectory(tuple(joint_names), times, q, velocity, acceleration)


@dataclass(frozen=True)
class LimitViolation:
    kind: str  # "position", "velocity", "acceleration", "jerk", "time", or "inconsistent" (samples disagree)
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
    jerk_limits: FloatArray | None = None,
) -> list[LimitViolation]:
    """Every sample at which a trajectory breaks a limit (empty when it keeps them all).

    Accelerations are those the samples imply (finite differences of the velocities), so a
    trajectory whose given accelerations lie cannot pass. With ``jerk_limits``, the jerk is the change
    of the given accelerations between samples (which must then agree with the velocities): sampled at
    the controller's 1 kHz, a step in the acceleration breaks any jerk limit a real arm has.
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
        if jerk_limits is not None:
            a = trajectory.accelerations
            jerk = np.diff(a, axis=0) / np.diff(t)[:, None]
            for j, name in enumerate(names):
                for i in np.flatnonzero(np.abs(jerk[:, j]) > jerk_limits[j] * (1 + 1e-3) + tolerance):
                    found.append(LimitViolation("jerk", name, int(i) + 1, float(jerk[i, j]), float(jerk_limits[j])))
            # The given accelerations must be the velocities' (a lie would hide a step).
            mean_a = np.diff(v, axis=0) / np.diff(t)[:, None]
            slack = jerk_limits * np.diff(t)[:, None] + 1e-6
            off = (mean_a < np.minimum(a[:-1], a[1:]) - slack) | (mean_a > np.maximum(a[:-1], a[1:]) + slack)
            for i, j in zip(*np.nonzero(off), strict=True):
                found.append(LimitViolation("inconsistent", names[j], int(i) + 1, float(mean_a[i, j]), float(a[i, j])))
    return found
