"""The coordinator's motions end when the arm's state shows the end, not merely when the action answers.

An arm controller may answer an ExecuteTrajectory goal before its last joint_states reach the
coordinator (topic and action are separate channels). This arm answers at once and publishes the
final state 0.3 s later; the next plan must not start from the stale state.
"""

from __future__ import annotations

import os
import threading
import time
from typing import Any

import numpy as np
import rclpy
from rclpy.action import ActionServer
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from remodel_grasp.grasp_coordinator_node import GraspCoordinatorNode
from remodel_grasp.planning.panda_model import ARM_JOINTS
from remodel_grasp.planning.trajectory import JointTrajectory
from sensor_msgs.msg import JointState

from remodel_msgs.action import ExecuteTrajectory

START = np.array([0.0, -0.6, 0.0, -2.2, 0.0, 1.6, 0.8])
FINAL = START + 0.05


class LateStateArm(Node):
    """Says SUCCESSFUL at once; the arm's state moves to the last point only ``delay_s`` later."""

    def __init__(self, context: Context, delay_s: float) -> None:
        super().__init__("late_state_arm", context=context)
        self.delay_s = delay_s
        self.q = START.copy()
        self.state_pub = self.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
        self.create_timer(0.01, self._publish)
        ActionServer(self, ExecuteTrajectory, "arm/execute_trajectory", execute_callback=self._execute)

    def _publish(self) -> None:
        self.state_pub.publish(JointState(name=list(ARM_JOINTS), position=[float(v) for v in self.q]))

    def _execute(self, goal: Any) -> ExecuteTrajectory.Result:
        last = np.array(goal.request.trajectory.points[-1].positions)
        threading.Timer(self.delay_s, lambda: setattr(self, "q", last)).start()
        goal.succeed()
        return ExecuteTrajectory.Result(error_code=ExecuteTrajectory.Result.SUCCESSFUL)


def test_a_motion_returns_once_joint_states_show_its_last_point():
    context = Context()
    # A domain of its own: this fake arm's joint_states and this coordinator's grasp_cable server
    # must never meet the whole cell's processes that other tests start.
    rclpy.init(context=context, domain_id=(int(os.environ["ROS_DOMAIN_ID"]) + 1) % 100)
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    arm = LateStateArm(context, delay_s=0.3)
    coordinator = GraspCoordinatorNode(context=context)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    try:
        executor.add_node(arm)
        executor.add_node(coordinator)
        spinner.start()
        deadline = time.monotonic() + 10.0
        while coordinator.q is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert coordinator.q is not None and np.allclose(coordinator.q, START)
        samples = np.linspace(0.0, 1.0, 5)[:, None]
        trajectory = JointTrajectory(
            joint_names=ARM_JOINTS,
            times_s=np.linspace(0.0, 0.2, 5),
            positions=START + samples * (FINAL - START),
            velocities=np.zeros((5, 7)),
            accelerations=np.zeros((5, 7)),
        )
        sent = time.monotonic()
        task = executor.create_task(coordinator.execute(trajectory, None))
        while not task.done() and time.monotonic() < sent + 10.0:
            time.sleep(0.01)
        assert task.done() and task.exception() is None
        assert time.monotonic() - sent >= 0.25  # it waited for the state, which came 0.3 s after the answer
        assert np.max(np.abs(coordinator.current_q() - FINAL)) < 1e-3
    finally:
        executor.shutdown()
        if spinner.is_alive():  # let spin() return before its nodes go: else it trips on a destroyed handle
            spinner.join(5.0)
        coordinator.destroy_node()
        arm.destroy_node()
        rclpy.shutdown(context=context)
