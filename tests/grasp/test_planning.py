"""Panda model, IK, planning (spheres, OMPL) and time parametrisation on fixed cases, including ones that must fail."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from remodel_common.errors import ConfigurationError
from remodel_grasp.errors import (
    GoalInCollisionError,
    NoCollisionFreeIKError,
    PlanningError,
    PlanningTimeoutError,
    StartInCollisionError,
    TrajectoryError,
    UnreachablePoseError,
)
from remodel_grasp.grasp_sequence import MotionPlanner, marker_view_poses
from remodel_grasp.planning.ik import FLIP_ABOUT_APPROACH, solve_grasp_ik, solve_ik
from remodel_grasp.planning.panda_model import ARM_JOINTS, READY_CONFIGURATION, PandaModel, load_scene
from remodel_grasp.planning.planner import JointPlanner, PlannerOptions, cartesian_segment
from remodel_grasp.planning.ros_conversions import from_msg, to_msg
from remodel_grasp.planning.trajectory import check_limits, time_parametrize

# The TCP pointing down with its x-axis along the cable (world y): the closing axis crosses the cable.
DOWN_ALONG_Y = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@pytest.fixture(scope="module")
def panda() -> PandaModel:
    return PandaModel(load_scene())


@pytest.fixture(scope="module")
def planner(panda) -> JointPlanner:
    return JointPlanner(panda, PlannerOptions(timeout_s=2.0), seed=3)


def grasp_pose(y: float, z: float = 0.36, yaw: float = 0.0) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("z", yaw) @ DOWN_ALONG_Y, np.array([0.55, y, z]))


def test_model_is_the_seven_joint_arm_with_urdf_limits(panda):
    assert panda.joint_names == ARM_JOINTS and panda.dof == 7
    assert panda.upper_limits[3] == pytest.approx(-0.0698) and panda.velocity_limits[0] == pytest.approx(2.175)
    assert not panda.in_collision(READY_CONFIGURATION)
    # The hand points down in the ready pose, about 0.49 m above the base.
    tcp = panda.tcp_pose(READY_CONFIGURATION)
    assert tcp.rotation[:, 2] @ np.array([0.0, 0.0, -1.0]) > 0.99 and tcp.translation[2] == pytest.approx(
        0.487, abs=0.01
    )


def test_scene_objects_are_obstacles(panda):
    # Fold the arm down onto the table: the hand hits it.
    q = READY_CONFIGURATION.copy()
    q[1], q[3] = 1.2, -1.5
    pairs = panda.colliding_pairs(q)
    assert panda.in_collision(q) and any("table" in pair for pair in pairs)


def test_the_cables_keep_out_region_is_an_obstacle_only_where_asked_for(panda):
    scene = load_scene()
    assert [o.name for o in scene if o.keep_out] == ["cable_keep_out"]
    assert "cable_keep_out" not in {o.name for o in panda.scene}  # the grasp's own motions may enter it
    far = PandaModel(scene, with_keep_out=True)
    at_the_cable = solve_ik(panda, grasp_pose(0.0, z=0.39), READY_CONFIGURATION, np.random.default_rng(0)).q
    assert not panda.in_collision(at_the_cable)
    assert any("cable_keep_out" in pair for pair in far.colliding_pairs(at_the_cable))


def camera_pose_moves(motion: MotionPlanner) -> list[np.ndarray]:
    """The joint samples of the camera-pose phase's motions: home, the four marker views, home."""
    q, samples = READY_CONFIGURATION.copy(), []
    for view in marker_view_poses((0.55, 0.0, 1.0)):
        trajectory = motion.to_pose(q, view, allow_twin=False).trajectory
        samples += list(trajectory.positions)
        q = trajectory.positions[-1]
    return samples + list(motion.to_configuration(q, READY_CONFIGURATION).trajectory.positions)


def test_free_space_motions_keep_out_of_the_region_unless_they_end_in_it(panda):
    far = PandaModel(load_scene(), with_keep_out=True)
    options = PlannerOptions(timeout_s=2.0)

    def motion_planner(keep_out: bool) -> MotionPlanner:
        return MotionPlanner(
            panda, JointPlanner(panda, options, seed=2), np.random.default_rng(2), 0.7, 0.7, 0.3,
            keep_out_planner=JointPlanner(far, options, seed=2) if keep_out else None,
        )  # fmt: skip

    # Seed 2's plain paths sweep through where the cable hangs; kept out, none does (blends included).
    assert any(far.in_collision(q) for q in camera_pose_moves(motion_planner(keep_out=False)))
    motion = motion_planner(keep_out=True)
    assert not any(far.in_collision(q) for q in camera_pose_moves(motion))
    # A motion that ends at the cable (a correction) is planned as before, into the region.
    correction = motion.to_pose(READY_CONFIGURATION, grasp_pose(0.0, z=0.39).homogeneous, allow_twin=False)
    assert far.in_collision(correction.goal) and not panda.in_collision(correction.goal)


def test_bad_scene_file_names_the_problem(tmp_path):
    path = tmp_path / "scene.yaml"
    path.write_text("objects:\n  - {name: post, shape: cone, size: [1, 2], xyz: [0, 0, 0]}\n")
    with pytest.raises(ConfigurationError, match="cone"):
        load_scene(path)


def test_ik_reaches_a_grasp_pose_near_the_current_configuration(panda):
    rng = np.random.default_rng(0)
    target = grasp_pose(0.05, yaw=0.2)
    solution = solve_ik(panda, target, READY_CONFIGURATION, rng)
    reached = panda.tcp_pose(solution.q)
    assert np.linalg.norm(reached.translation - target.translation) < 2e-4
    assert np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation)) < 2e-3
    assert solution.restarts == 0 and panda.within_limits(solution.q) and not panda.in_collision(solution.q)
    assert np.max(np.abs(solution.q - READY_CONFIGURATION)) < 2.0  # joint 7 turns the hand by about 90 deg


def test_grasp_ik_uses_the_twin_when_it_is_nearer(panda):
    rng = np.random.default_rng(1)
    # Yaw near pi: turning the hand back by pi is the shorter way for joint 7.
    target = grasp_pose(0.0, yaw=np.pi - 0.1)
    solution = solve_grasp_ik(panda, target, READY_CONFIGURATION, rng)
    assert solution.flipped
    reached = panda.tcp_pose(solution.q)
    twin = target * FLIP_ABOUT_APPROACH
    assert np.linalg.norm(pin.log3(reached.rotation.T @ twin.rotation)) < 2e-3
    direct = solve_ik(panda, target, READY_CONFIGURATION, rng)
    assert np.max(np.abs(solution.q - READY_CONFIGURATION)) < np.max(np.abs(direct.q - READY_CONFIGURATION))


def test_ik_out_of_reach_is_unreachable(panda):
    with pytest.raises(UnreachablePoseError, match="out of reach") as info:
        solve_ik(panda, grasp_pose(0.0, z=1.6), READY_CONFIGURATION, np.random.default_rng(0))
    assert info.value.best_error_m > 0.3


def test_ik_inside_the_table_has_no_collision_free_solution(panda):
    with pytest.raises(NoCollisionFreeIKError, match="table") as info:
        solve_ik(panda, grasp_pose(0.0, z=0.0), READY_CONFIGURATION, np.random.default_rng(0))
    assert any("table" in pair for pair in info.value.pairs)


def test_open_move_is_a_checked_straight_line(panda, planner):
    goal = solve_ik(panda, grasp_pose(0.1), READY_CONFIGURATION, np.random.default_rng(0)).q
    path = planner.plan(READY_CONFIGURATION, goal)
    assert path.planner == "straight_line" and len(path.waypoints) == 2
    assert panda.path_valid(path.waypoints, 0.005)


@pytest.mark.parametrize(("collision_model", "name"), [("spheres", "SphereRRTConnect"), ("meshes", "RRTConnect")])
def test_move_around_a_support_needs_the_planner_and_stays_clear(panda, collision_model, name):
    q_a, q_b = around_the_support(panda)
    assert not panda.segment_valid(q_a, q_b, 0.005)
    planner = JointPlanner(panda, PlannerOptions(timeout_s=2.0, collision_model=collision_model), seed=3)
    path = planner.plan(q_a, q_b)
    assert path.planner == name and len(path.waypoints) > 2
    np.testing.assert_allclose(path.waypoints[0], q_a)
    np.testing.assert_allclose(path.waypoints[-1], q_b)
    assert panda.path_valid(path.waypoints, 0.005)


def test_start_and_goal_in_collision_are_refused_with_the_contacts(panda, planner):
    q_bad = READY_CONFIGURATION.copy()
    q_bad[1], q_bad[3] = 1.2, -1.5
    with pytest.raises(StartInCollisionError, match="table"):
        planner.plan(q_bad, READY_CONFIGURATION)
    with pytest.raises(GoalInCollisionError, match="table"):
        planner.plan(READY_CONFIGURATION, q_bad)
    beyond = READY_CONFIGURATION.copy()
    beyond[0] = 3.0
    with pytest.raises(GoalInCollisionError, match="joint limits"):
        planner.plan(READY_CONFIGURATION, beyond)


def around_the_support(panda: PandaModel) -> tuple[np.ndarray, np.ndarray]:
    """Low on one side of the right-hand support to low on the other: the straight line goes through it."""
    rng = np.random.default_rng(2)
    q_a = solve_ik(panda, pin.SE3(DOWN_ALONG_Y, np.array([0.55, -0.17, 0.12])), READY_CONFIGURATION, rng).q
    q_b = solve_ik(panda, pin.SE3(DOWN_ALONG_Y, np.array([0.55, -0.33, 0.12])), q_a, rng).q
    return q_a, q_b


@pytest.mark.parametrize("collision_model", ["spheres", "meshes"])
def test_planning_out_of_time_is_a_timeout(panda, collision_model):
    q_a, q_b = around_the_support(panda)
    with pytest.raises(PlanningTimeoutError, match="no path"):
        JointPlanner(panda, PlannerOptions(timeout_s=1e-5, collision_model=collision_model)).plan(q_a, q_b)


def test_unknown_planner_or_collision_model_is_a_configuration_error(panda):
    with pytest.raises(ConfigurationError, match="planner"):
        JointPlanner(panda, PlannerOptions(planner="AStar"))
    with pytest.raises(ConfigurationError, match=r"collision_model.*spheres, meshes"):
        JointPlanner(panda, PlannerOptions(collision_model="voxels"))


def test_cartesian_approach_moves_the_tcp_in_a_straight_line(panda):
    rng = np.random.default_rng(0)
    grasp = grasp_pose(-0.05)
    pre = grasp * pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.06]))  # 6 cm back along the approach axis
    q_pre = solve_ik(panda, pre, READY_CONFIGURATION, rng).q
    waypoints = cartesian_segment(panda, q_pre, grasp)
    points = np.array([panda.tcp_pose(q).translation for q in waypoints])
    line = grasp.translation - pre.translation
    off_line = np.linalg.norm(np.cross(points - pre.translation, line / np.linalg.norm(line)), axis=1)
    assert off_line.max() < 1e-3 and np.linalg.norm(points[-1] - grasp.translation) < 2e-4
    with pytest.raises(PlanningError, match="straight TCP line"):
        cartesian_segment(panda, q_pre, grasp_pose(-0.05, z=-0.05))  # into the table


def test_time_parametrisation_respects_the_limits_and_passes_the_waypoints(panda):
    waypoints = np.stack([READY_CONFIGURATION, READY_CONFIGURATION + 0.6, READY_CONFIGURATION - [0.3] * 7])
    waypoints[:, 3] = np.clip(waypoints[:, 3], -3.0, -0.1)
    trajectory = time_parametrize(
        waypoints, ARM_JOINTS, panda.velocity_limits, panda.acceleration_limits, velocity_scale=0.5
    )
    assert (
        check_limits(
            trajectory, panda.lower_limits, panda.upper_limits, panda.velocity_limits * 0.5, panda.acceleration_limits
        )
        == []
    )
    for q in waypoints:  # it rests at every waypoint
        k = int(np.argmin(np.linalg.norm(trajectory.positions - q, axis=1)))
        assert np.linalg.norm(trajectory.positions[k] - q) < 1e-9 and np.all(trajectory.velocities[k] == 0.0)
    peak = np.max(np.abs(trajectory.velocities), axis=0)
    assert np.any(peak > 0.45 * panda.velocity_limits)  # not needlessly slow
    # The same trajectory breaks tighter limits, and check_limits says where.
    violations = check_limits(
        trajectory, panda.lower_limits, panda.upper_limits, panda.velocity_limits * 0.25, panda.acceleration_limits
    )
    assert violations and {v.kind for v in violations} == {"velocity"}


def test_trajectory_message_round_trip(panda):
    trajectory = time_parametrize(
        np.stack([READY_CONFIGURATION, READY_CONFIGURATION + 0.2]),
        ARM_JOINTS,
        panda.velocity_limits,
        panda.acceleration_limits,
    )
    back = from_msg(to_msg(trajectory))
    assert back.joint_names == ARM_JOINTS
    np.testing.assert_allclose(back.times_s, trajectory.times_s, atol=1e-9)
    np.testing.assert_allclose(back.positions, trajectory.positions)
    np.testing.assert_allclose(back.velocities, trajectory.velocities)


def test_time_parametrisation_rejects_bad_input():
    with pytest.raises(TrajectoryError, match="joints"):
        time_parametrize(np.zeros((2, 6)), ARM_JOINTS, np.ones(7), np.ones(7))
    with pytest.raises(TrajectoryError, match="velocity_scale"):
        time_parametrize(np.zeros((2, 7)), ARM_JOINTS, np.ones(7), np.ones(7), velocity_scale=1.5)
