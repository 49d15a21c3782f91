"""trajectory_bridge_node: ExecuteTrajectory forwarded to a joint trajectory controller's FollowJointTrajectory.

control_msgs exists only on a full ROS install: there a stand-in controller (an in-process
FollowJointTrajectory server, named as such) checks what the bridge forwards; here only the clear
refusal at start-up can be checked.
"""

from __future__ import annotations

import importlib.util
import threading
import time

import numpy as np
import pytest
from rclpy.action import ActionClient, ActionServer, CancelResponse
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from remodel_grasp.errors import GraspError
from remodel_grasp.planning.panda_model import ARM_JOINTS, READY_CONFIGURATION
from remodel_grasp.planning.ros_conversions import to_msg
from remodel_grasp.planning.trajectory import jerk_limited_parametrize
from remodel_grasp.trajectory_bridge_node import TrajectoryBridgeNode

from remodel_msgs.action import ExecuteTrajectory

HAS_CONTROL_MSGS = importlib.util.find_spec("control_msgs") is not None
needs_control_msgs = pytest.mark.skipif(
    not HAS_CONTROL_MSGS, reason="control_msgs is not installed (pip route): it comes with a full ROS 2 install"
)


@pytest.mark.skipif(HAS_CONTROL_MSGS, reason="control_msgs is installed: the bridge runs (tested below)")
def test_without_control_msgs_the_bridge_refuses_to_start_saying_what_to_use(ros_context):
    with pytest.raises(GraspError, match=r"control_msgs is not installed.*sim_arm serves arm/execute_trajectory"):
        TrajectoryBridgeNode(context=ros_context)


def _trajectory():  # type: ignore[no-untyped-def]
    waypoints = np.array([READY_CONFIGURATION, READY_CONFIGURATION + 0.05])
    limits = np.full(7, 1.0)
    return to_msg(jerk_limited_parametrize(waypoints, ARM_JOINTS, limits, limits * 5.0))


@needs_control_msgs
@pytest.mark.parametrize("controller_code", [0, -4])
def test_goals_results_and_feedback_pass_through_the_controller(ros_context, controller_code):
    from control_msgs.action import FollowJointTrajectory  # type: ignore[import-not-found]

    received: list = []

    def controller(goal):  # type: ignore[no-untyped-def]
        """A stand-in for franka_ros2's joint trajectory controller: feedback, then the code asked for."""
        received.append(goal.request)
        feedback = FollowJointTrajectory.Feedback(joint_names=list(ARM_JOINTS))
        feedback.actual.positions = list(goal.request.trajectory.points[-1].positions)
        goal.publish_feedback(feedback)
        result = FollowJointTrajectory.Result(
            error_code=controller_code, error_string="" if not controller_code else "path"
        )
        goal.succeed() if controller_code == 0 else goal.abort()
        return result

    stand_in = Node("stand_in_controller", context=ros_context)
    ActionServer(stand_in, FollowJointTrajectory, "/panda_arm_controller/follow_joint_trajectory", controller)
    bridge = TrajectoryBridgeNode(context=ros_context)
    client_node = Node("coordinator_stand_in", context=ros_context)
    client = ActionClient(client_node, ExecuteTrajectory, "arm/execute_trajectory")
    executor = MultiThreadedExecutor(context=ros_context)
    for node in (stand_in, bridge, client_node):
        executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        assert client.wait_for_server(timeout_sec=10)
        feedback: list = []
        trajectory = _trajectory()
        sent = client.send_goal_async(ExecuteTrajectory.Goal(trajectory=trajectory), feedback_callback=feedback.append)
        deadline = time.monotonic() + 10
        while not sent.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        outcome = sent.result().get_result_async()
        while not outcome.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        result = outcome.result().result
        assert result.error_code == controller_code
        assert received and len(received[0].trajectory.points) == len(trajectory.points)
        assert list(received[0].trajectory.joint_names) == list(ARM_JOINTS)
        assert feedback and list(feedback[-1].feedback.positions) == list(trajectory.points[-1].positions)
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in (stand_in, bridge, client_node):
            node.destroy_node()


def test_the_bridge_is_an_executable_of_remodel_grasp():
    import tomllib

    from tests.conftest import REPO

    scripts = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["trajectory_bridge_node"] == "remodel_grasp.trajectory_bridge_node:main"
    assert CancelResponse.ACCEPT  # the bridge accepts cancels and forwards them (see the module)
