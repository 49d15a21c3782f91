"""The simulated Panda controller: trajectory validation, following in real time, /joint_states."""

from __future__ import annotations

import time

import numpy as np
import pytest
from rclpy.action import ActionClient
from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_grasp.planning.panda_model import ARM_JOINTS, FINGER_JOINTS, READY_CONFIGURATION, PandaModel
from remodel_grasp.planning.ros_conversions import to_msg
from remodel_grasp.planning.trajectory import JointTrajectory, time_parametrize
from sensor_msgs.msg import JointState
from sim_serial.arm_sim import ArmLimits, TrajectoryFollower, TrajectoryRejectedError, validate_trajectory
from sim_serial.sim_arm_node import SimArmNode

from remodel_msgs.action import ExecuteTrajectory
from remodel_msgs.msg import GripperState
from sim_serial import arm_sim
from tests.conftest import set_parameters_through_service, spin_until


@pytest.fixture(scope="module")
def limits() -> ArmLimits:
    panda = PandaModel()
    return ArmLimits(
        panda.joint_names, panda.lower_limits, panda.upper_limits, panda.velocity_limits, panda.acceleration_limits
    )


def move(limits: ArmLimits, delta: float = 0.3, scale: float = 0.5) -> JointTrajectory:
    goal = READY_CONFIGURATION + delta
    goal[3] = min(goal[3], -0.1)
    return time_parametrize(
        np.stack([READY_CONFIGURATION, goal]), ARM_JOINTS, limits.velocity, limits.acceleration, scale, scale
    )


def test_valid_trajectory_is_reordered_to_the_arm_and_followed(limits):
    trajectory = move(limits)
    order = list(reversed(range(7)))
    shuffled = JointTrajectory(
        tuple(ARM_JOINTS[k] for k in order),
        trajectory.times_s,
        trajectory.positions[:, order],
        trajectory.velocities[:, order],
        trajectory.accelerations[:, order],
    )
    ordered = validate_trajectory(shuffled, limits, READY_CONFIGURATION)
    np.testing.assert_allclose(ordered.positions, trajectory.positions)
    follower = TrajectoryFollower(ordered, start_time_s=10.0)
    q_mid, v_mid = follower.sample(10.0 + trajectory.duration_s / 2)
    assert np.all(np.abs(v_mid) > 0) and np.all(np.abs(v_mid) <= limits.velocity)
    q_end, v_end = follower.sample(10.0 + trajectory.duration_s + 1.0)
    np.testing.assert_allclose(q_end, trajectory.positions[-1])
    assert follower.done(10.0 + trajectory.duration_s) and np.all(v_end == 0.0)
    # Between samples the interpolation stays on the straight segment.
    direction = trajectory.positions[-1] - trajectory.positions[0]
    offset = q_mid - trajectory.positions[0]
    assert np.linalg.norm(offset - direction * (offset @ direction) / (direction @ direction)) < 1e-6


def test_bad_trajectories_are_rejected_with_the_right_code(limits):
    good = move(limits)
    wrong_names = JointTrajectory(("a",) * 7, good.times_s, good.positions, good.velocities, good.accelerations)
    too_fast = move(limits, delta=0.3, scale=1.0)
    too_fast = JointTrajectory(
        ARM_JOINTS, too_fast.times_s * 0.5, too_fast.positions, too_fast.velocities * 2, too_fast.accelerations * 4
    )
    away = move(limits)
    cases = [
        (wrong_names, READY_CONFIGURATION, arm_sim.INVALID_JOINTS, "joints"),
        (too_fast, READY_CONFIGURATION, arm_sim.LIMITS_VIOLATED, "velocity"),
        (away, READY_CONFIGURATION + 0.05, arm_sim.START_STATE_MISMATCH, "plan from the current"),
    ]
    beyond = good.positions.copy()
    beyond[:, 0] = np.linspace(READY_CONFIGURATION[0], 3.2, len(beyond))
    cases.append(
        (
            JointTrajectory(ARM_JOINTS, good.times_s * 10, beyond, good.velocities * 0, good.accelerations),
            READY_CONFIGURATION,
            arm_sim.LIMITS_VIOLATED,
            "position of panda_joint1",
        )
    )
    for trajectory, q_now, code, text in cases:
        with pytest.raises(TrajectoryRejectedError, match=text) as info:
            validate_trajectory(trajectory, limits, q_now)
        assert info.value.error_code == code


def test_sim_arm_node_follows_a_trajectory_and_publishes_joint_states(ros_context, executor):
    node = SimArmNode(context=ros_context, parameter_overrides=[Parameter("rate_hz", value=200.0)])
    client = Node("arm_client", context=ros_context)
    states: list[tuple[float, JointState]] = []
    client.create_subscription(JointState, "joint_states", lambda m: states.append((time.monotonic(), m)), 1000)
    gripper = client.create_publisher(GripperState, "gripper/state", 10)
    action = ActionClient(client, ExecuteTrajectory, "arm/execute_trajectory")
    for n in (node, client):
        executor.add_node(n)
    try:
        assert spin_until(executor, lambda: len(states) > 50, 5)
        first = states[-1][1]
        assert list(first.name) == list(ARM_JOINTS) + list(FINGER_JOINTS)
        np.testing.assert_allclose(first.position[:7], READY_CONFIGURATION)
        span = states[-1][0] - states[-51][0]
        assert 50 / span >= 100.0  # at least 100 Hz
        gripper.publish(GripperState(connected=True, position_mm=20.0))
        assert spin_until(executor, lambda: abs(states[-1][1].position[7] - 0.01) < 1e-9, 5)

        limits = node.limits
        trajectory = move(limits, delta=0.2)
        assert action.wait_for_server(timeout_sec=5)
        feedback: list = []
        sent = action.send_goal_async(ExecuteTrajectory.Goal(trajectory=to_msg(trajectory)), feedback.append)
        assert spin_until(executor, sent.done, 5) and sent.result().accepted
        t0 = time.monotonic()
        result = sent.result().get_result_async()
        assert spin_until(executor, result.done, 10)
        elapsed = time.monotonic() - t0
        assert result.result().result.error_code == ExecuteTrajectory.Result.SUCCESSFUL
        assert elapsed == pytest.approx(trajectory.duration_s, abs=0.15)  # real time
        assert feedback
        spin_until(executor, lambda: False, 0.1)
        np.testing.assert_allclose(states[-1][1].position[:7], trajectory.positions[-1], atol=1e-9)

        # A trajectory from the old start is now away from the arm: rejected, the arm does not move.
        sent = action.send_goal_async(ExecuteTrajectory.Goal(trajectory=to_msg(trajectory)))
        assert spin_until(executor, sent.done, 5)
        result = sent.result().get_result_async()
        assert spin_until(executor, result.done, 5)
        assert result.result().result.error_code == ExecuteTrajectory.Result.START_STATE_MISMATCH
        np.testing.assert_allclose(states[-1][1].position[:7], trajectory.positions[-1], atol=1e-9)

        # With the start tolerance set wider than that gap (through the parameter service), it is taken.
        assert set_parameters_through_service(executor, client, "sim_arm", start_tolerance_rad=0.5)[0].successful
        sent = action.send_goal_async(ExecuteTrajectory.Goal(trajectory=to_msg(trajectory)))
        assert spin_until(executor, sent.done, 5) and sent.result().accepted
        result = sent.result().get_result_async()
        assert spin_until(executor, result.done, 10)
        assert result.result().result.error_code == ExecuteTrajectory.Result.SUCCESSFUL
    finally:
        action.destroy()
        node.destroy_node()
        client.destroy_node()
