"""trajectory_bridge_node: the coordinator's arm motions to a real Panda's joint trajectory controller.

On a real cell the Panda is driven by franka_ros2's joint trajectory controller through
``control_msgs/action/FollowJointTrajectory``. This node serves ``arm/execute_trajectory``
(remodel_msgs/ExecuteTrajectory, what the coordinator sends, and what sim_arm serves in simulation)
and forwards each goal to the controller's action (``controller_action``): the same trajectory, the
controller's feedback (its actual positions) passed back, a cancel passed on, the controller's error
code and text returned (ExecuteTrajectory's codes are FollowJointTrajectory's). Where the controller
publishes its state (``controller_state_topic``, control_msgs/JointTrajectoryControllerState) the
node logs the largest tracking error of each motion.

control_msgs is not on the pip route: there this node stops at start-up saying so, and sim_arm
serves the action instead. docs/real_cell.md has the real cell's launch.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Any

from builtin_interfaces.msg import Duration
from rclpy.action import ActionClient, ActionServer, CancelResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.task import Future
from remodel_common.ros_cli import declare_config, param, param_specs, run_node

from remodel_msgs.action import ExecuteTrajectory

from .errors import GraspError

FollowJointTrajectory: Any = None
JointTrajectoryControllerState: Any = None
try:  # a full ROS install (ros-jazzy-control-msgs); not on the pip route
    from control_msgs.action import FollowJointTrajectory  # type: ignore[import-not-found, no-redef, unused-ignore]
    from control_msgs.msg import JointTrajectoryControllerState  # type: ignore[import-not-found, no-redef, unused-ignore]
except ImportError:  # pragma: no cover - depends on the install
    pass

R = ExecuteTrajectory.Result


@dataclass(frozen=True)
class TrajectoryBridgeConfig:
    """trajectory_bridge_node's parameters, typed (``trajectory_bridge_node --help`` lists them)."""

    controller_action: str = param(
        "/panda_arm_controller/follow_joint_trajectory",
        "The joint trajectory controller's FollowJointTrajectory action",
    )
    controller_state_topic: str = param(
        "/panda_arm_controller/controller_state", "The controller's state topic (empty: not read)"
    )
    server_timeout_s: float = param(10.0, "How long a goal waits for the controller's action server, s", 0.1, 600.0)
    goal_time_tolerance_s: float = param(
        0.5, "How long past the trajectory's end the controller may take to reach its goal, s", 0.0, 30.0
    )


PARAMS = param_specs(TrajectoryBridgeConfig)


def seconds(duration: Any) -> float:
    return float(duration.sec) + float(duration.nanosec) * 1e-9


class TrajectoryBridgeNode(Node):
    """See the module docstring. GraspError at start-up where control_msgs is not installed."""

    def __init__(self, **kwargs: Any) -> None:
        if FollowJointTrajectory is None:
            raise GraspError(
                "control_msgs is not installed (it comes with a full ROS install: ros-jazzy-control-msgs); "
                "on the pip route sim_arm serves arm/execute_trajectory"
            )
        super().__init__("trajectory_bridge_node", **kwargs)
        self.config = declare_config(self, TrajectoryBridgeConfig)
        group = ReentrantCallbackGroup()
        self.controller = ActionClient(self, FollowJointTrajectory, self.config.controller_action, callback_group=group)
        self.largest_error_rad = 0.0
        if self.config.controller_state_topic:
            self.create_subscription(
                JointTrajectoryControllerState, self.config.controller_state_topic, self._on_state, 10
            )
        self.server = ActionServer(
            self,
            ExecuteTrajectory,
            "arm/execute_trajectory",
            execute_callback=self._execute,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=group,
        )
        self.get_logger().info(f"arm/execute_trajectory -> {self.config.controller_action}")

    def _on_state(self, msg: Any) -> None:
        errors = [abs(e) for e in msg.error.positions]
        if errors:
            self.largest_error_rad = max(self.largest_error_rad, max(errors))

    async def _sleep(self, seconds_: float) -> None:
        done = Future()
        timer = self.create_timer(seconds_, lambda: done.done() or done.set_result(True))
        await done
        self.destroy_timer(timer)

    async def _wait(self, future: Any, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > deadline:
                return False
            await self._sleep(0.01)
        return True

    async def _execute(self, goal: ServerGoalHandle) -> ExecuteTrajectory.Result:
        result = ExecuteTrajectory.Result()
        if not self.controller.wait_for_server(timeout_sec=self.config.server_timeout_s):
            result.error_code = R.INVALID_JOINTS
            result.message = f"no controller action {self.config.controller_action}: is the controller loaded?"
            goal.abort()
            return result
        request = FollowJointTrajectory.Goal(trajectory=goal.request.trajectory)
        tolerance_ns = round(self.config.goal_time_tolerance_s * 1e9)
        request.goal_time_tolerance = Duration(sec=tolerance_ns // 1_000_000_000, nanosec=tolerance_ns % 1_000_000_000)

        def forward(feedback: Any) -> None:
            actual = feedback.feedback.actual
            goal.publish_feedback(
                ExecuteTrajectory.Feedback(
                    time_from_start_s=seconds(actual.time_from_start), positions=list(actual.positions)
                )
            )

        self.largest_error_rad = 0.0
        sent = self.controller.send_goal_async(request, feedback_callback=forward)
        if not await self._wait(sent, self.config.server_timeout_s) or not sent.result().accepted:
            result.error_code = R.INVALID_JOINTS
            result.message = "the controller refused the trajectory (its log says why)"
            goal.abort()
            return result
        handle = sent.result()
        outcome = handle.get_result_async()
        while not outcome.done():
            if goal.is_cancel_requested:
                cancel = handle.cancel_goal_async()
                await self._wait(cancel, 2.0)
                goal.canceled()
                result.error_code, result.message = R.CANCELED, "canceled: the controller was told to stop"
                return result
            await self._sleep(0.01)
        answer = outcome.result().result
        result.error_code = int(answer.error_code)
        result.message = answer.error_string or ("ok" if answer.error_code == 0 else "the controller failed")
        if self.config.controller_state_topic:
            self.get_logger().info(f"motion done; largest tracking error {self.largest_error_rad:.4f} rad")
        if answer.error_code == 0:
            goal.succeed()
        else:
            goal.abort()
        return result


def main(argv: list[str] | None = None) -> int:
    return run_node(
        TrajectoryBridgeNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "trajectory_bridge_node", argv
    )


if __name__ == "__main__":
    sys.exit(main())
