"""Jerk-limited trajectories: what the coordinator sends keeps Franka's published limits at the Panda's 1 kHz,
passes inner waypoints without stopping where that is safe, and stays on the checked segments where not."""

from __future__ import annotations

import itertools

import numpy as np
import pinocchio as pin
import pytest
from remodel_common.frames import transform
from remodel_grasp.errors import TrajectoryError
from remodel_grasp.grasp_geometry import tcp_for_grasp
from remodel_grasp.grasp_sequence import MotionPlanner
from remodel_grasp.planning.panda_model import DEFAULT_SCENE, READY_CONFIGURATION, PandaModel, load_scene
from remodel_grasp.planning.planner import JointPlanner, PlannerOptions, cartesian_segment
from remodel_grasp.planning.trajectory import (
    CONTROLLER_PERIOD_S,
    PANDA_JERK_LIMITS_RAD_S3,
    SmoothingOptions,
    check_limits,
    jerk_limited_parametrize,
    spline_parametrize,
    time_parametrize,
)

FINE = SmoothingOptions(sample_period_s=CONTROLLER_PERIOD_S)


@pytest.fixture(scope="module")
def panda() -> PandaModel:
    return PandaModel(load_scene(DEFAULT_SCENE), tcp_offset_m=-0.0125)


def franka_violations(panda: PandaModel, trajectory) -> list:  # type: ignore[no-untyped-def]
    return check_limits(
        trajectory, panda.lower_limits, panda.upper_limits, panda.velocity_limits, panda.acceleration_limits,
        jerk_limits=PANDA_JERK_LIMITS_RAD_S3,
    )  # fmt: skip


def at_rest(trajectory, index: int) -> bool:  # type: ignore[no-untyped-def]
    return bool(np.allclose(trajectory.velocities[index], 0) and np.allclose(trajectory.accelerations[index], 0))


def test_every_motion_the_coordinator_plans_keeps_frankas_limits_at_1_khz(panda):
    motion = MotionPlanner(panda, JointPlanner(panda, PlannerOptions(), seed=0), np.random.default_rng(0), 0.7, 0.5)
    motion.sample_period_s = CONTROLLER_PERIOD_S
    rng = np.random.default_rng(4)
    motions = []
    while len(motions) < 4:
        goal = panda.random_configuration(rng)
        if panda.is_valid(goal):
            motions.append(motion.to_configuration(READY_CONFIGURATION, goal))
    grasp = tcp_for_grasp(transform(translation=np.array([0.55, 0.0, 0.40])))
    reach = motion.to_pose(READY_CONFIGURATION, grasp @ transform(translation=np.array([0.0, 0.0, -0.05])))
    motions += [reach, motion.straight_to(reach.goal, grasp)]  # the approach: many close waypoints
    assert len(motions[-1].trajectory.times_s) > 10
    for planned in motions:
        trajectory = planned.trajectory
        assert np.allclose(np.diff(trajectory.times_s), CONTROLLER_PERIOD_S, atol=CONTROLLER_PERIOD_S)
        assert franka_violations(panda, trajectory) == []
        assert at_rest(trajectory, 0) and at_rest(trajectory, -1)
        np.testing.assert_allclose(trajectory.positions[-1], planned.goal, atol=1e-9)
        assert panda.path_valid(trajectory.positions, 0.01)  # collision-free everywhere, not only at waypoints


def test_the_rest_to_rest_trapezoids_would_be_refused_at_1_khz(panda):
    waypoints = np.array([READY_CONFIGURATION, READY_CONFIGURATION + 0.4])
    old = time_parametrize(waypoints, panda.joint_names, panda.velocity_limits, panda.acceleration_limits,
                           sample_period_s=CONTROLLER_PERIOD_S)  # fmt: skip
    assert {v.kind for v in franka_violations(panda, old)} >= {"jerk"}  # its acceleration steps


def _waypoints(rng: np.random.Generator, panda: PandaModel) -> np.ndarray:
    steps = rng.normal(0.0, 0.3, (5, 7))
    steps[:, 0] = np.abs(steps[:, 0]) + 0.1  # joint 1 keeps turning one way: something to blend through
    waypoints = np.vstack([READY_CONFIGURATION, READY_CONFIGURATION + np.cumsum(steps, axis=0)])
    return np.clip(waypoints, panda.lower_limits + 0.2, panda.upper_limits - 0.2)


def _waypoint_indices(trajectory, waypoints) -> list[int]:  # type: ignore[no-untyped-def]
    return [int(np.argmin(np.max(np.abs(trajectory.positions - w), axis=1))) for w in waypoints]


def test_inner_waypoints_are_passed_moving_where_the_blend_is_safe(panda):
    waypoints = _waypoints(np.random.default_rng(5), panda)
    args = (waypoints, panda.joint_names, panda.velocity_limits * 0.7, panda.acceleration_limits * 0.5)
    blended = jerk_limited_parametrize(*args, options=FINE, is_path_valid=lambda path, res: True)
    rest = jerk_limited_parametrize(*args, options=FINE)
    assert blended.duration_s < rest.duration_s
    indices = _waypoint_indices(blended, waypoints)
    np.testing.assert_allclose(blended.positions[indices], waypoints, atol=1e-9)  # it passes every waypoint
    moving = [np.linalg.norm(blended.velocities[i]) > 0.05 for i in indices[1:-1]]
    assert all(moving)
    assert [at_rest(rest, i) for i in _waypoint_indices(rest, waypoints)] == [True] * len(waypoints)
    assert franka_violations(panda, blended) == []


def test_a_blend_that_would_collide_is_passed_at_rest_on_the_checked_straight_segments(panda):
    waypoints = _waypoints(np.random.default_rng(6), panda)
    checked: list[int] = []

    def nothing_but_straight(path: np.ndarray, resolution_rad: float) -> bool:
        checked.append(len(path))
        return False  # every blend "collides"

    trajectory = jerk_limited_parametrize(
        waypoints, panda.joint_names, panda.velocity_limits, panda.acceleration_limits, options=FINE,
        is_path_valid=nothing_but_straight,
    )  # fmt: skip
    assert checked  # blends were tried and refused
    for i in _waypoint_indices(trajectory, waypoints):
        assert at_rest(trajectory, i)
    # Every sample lies on the straight segment between two waypoints.
    for q in trajectory.positions:
        distances = []
        for a, b in itertools.pairwise(waypoints):
            s = np.clip(np.dot(q - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
            distances.append(np.max(np.abs(a + s * (b - a) - q)))
        assert min(distances) < 1e-9


def test_bad_options_are_refused():
    waypoints = np.array([READY_CONFIGURATION, READY_CONFIGURATION + 0.1])
    names = tuple(f"j{k}" for k in range(7))
    with pytest.raises(TrajectoryError, match="jerk_scale"):
        jerk_limited_parametrize(waypoints, names, np.ones(7), np.ones(7), options=SmoothingOptions(jerk_scale=0.0))
    with pytest.raises(TrajectoryError, match="do not match"):
        jerk_limited_parametrize(waypoints[:, :3], names, np.ones(7), np.ones(7))


def _approach(panda: PandaModel, motion: MotionPlanner) -> tuple[np.ndarray, np.ndarray]:
    """The coordinator's last 6 cm to a grasp: (joint waypoints every 5 mm, the grasp pose)."""
    grasp = tcp_for_grasp(transform(translation=np.array([0.55, 0.0, 0.40])))
    reach = motion.to_pose(READY_CONFIGURATION, grasp @ transform(translation=np.array([0.0, 0.0, -0.06])))
    target = pin.SE3(grasp[:3, :3], grasp[:3, 3])
    return cartesian_segment(panda, reach.goal, target), grasp


def _off_line_mm(panda: PandaModel, positions: np.ndarray, start: np.ndarray, end: np.ndarray) -> float:
    direction = (end - start) / np.linalg.norm(end - start)
    offsets = np.array([panda.tcp_pose(q).translation - start for q in positions])
    return float(np.max(np.linalg.norm(offsets - np.outer(offsets @ direction, direction), axis=1)) * 1000.0)


def test_the_approach_runs_through_its_waypoints_on_the_line_without_stopping(panda):
    motion = MotionPlanner(panda, JointPlanner(panda, PlannerOptions(), seed=0), np.random.default_rng(0), 0.7, 0.5)
    motion.sample_period_s = CONTROLLER_PERIOD_S
    waypoints, grasp = _approach(panda, motion)
    assert len(waypoints) > 10
    options = SmoothingOptions(velocity_scale=0.3, acceleration_scale=0.3, sample_period_s=CONTROLLER_PERIOD_S)
    args = (waypoints, panda.joint_names, panda.velocity_limits, panda.acceleration_limits)
    through = spline_parametrize(*args, options=options, is_path_valid=motion.planner.path_valid)
    assert through is not None
    at_each = jerk_limited_parametrize(*args, options=options)
    assert through.duration_s < 0.5 * at_each.duration_s
    assert franka_violations(panda, through) == []
    assert at_rest(through, 0) and at_rest(through, -1)
    np.testing.assert_allclose(through.positions[[0, -1]], waypoints[[0, -1]], atol=1e-9)
    inner = _waypoint_indices(through, waypoints)[1:-1]
    assert all(np.linalg.norm(through.velocities[i]) > 0.01 for i in inner)  # it never stops on the way
    start, end = panda.tcp_pose(waypoints[0]).translation, grasp[:3, 3]
    # The TCP keeps to the line as closely as the IK waypoints themselves do (within a hundredth of a mm).
    assert _off_line_mm(panda, through.positions, start, end) <= _off_line_mm(panda, waypoints, start, end) + 0.01
    assert motion.straight_to(waypoints[0], grasp).trajectory.duration_s < 0.5 * at_each.duration_s


def test_waypoints_off_a_smooth_curve_or_a_refused_path_fall_back_to_rest(panda):
    zigzag = _waypoints(np.random.default_rng(5), panda)
    args = (panda.joint_names, panda.velocity_limits, panda.acceleration_limits)
    assert spline_parametrize(zigzag, *args, options=FINE) is None  # the spline would leave the segments
    motion = MotionPlanner(panda, JointPlanner(panda, PlannerOptions(), seed=0), np.random.default_rng(0), 0.7, 0.5)
    waypoints, _ = _approach(panda, motion)
    assert spline_parametrize(waypoints, *args, options=FINE, is_path_valid=lambda path, res: False) is None
    assert spline_parametrize(waypoints[[0, -1]], *args, options=FINE) is None  # one segment: nothing to pass
    with pytest.raises(TrajectoryError, match="do not match"):
        spline_parametrize(waypoints[:, :3], *args)
