"""sim_arm: a simulated Panda arm controller.

Accepts joint trajectories on the action ``arm/execute_trajectory``
(remodel_msgs/ExecuteTrajectory), rejects those that break the Panda's joint,
velocity or acceleration limits (from its URDF and Franka's documented
accelerations) or start away from the arm's state, follows the rest in real
time and publishes ``/joint_states`` for the 7 arm joints and the two finger
joints (from the PG70's opening on ``gripper/state``).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node
from rclpy.task import Future
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_grasp.planning.panda_model import FINGER_JOINTS, READY_CONFIGURATION, PandaModel
from remodel_grasp.planning.ros_conversions import from_msg
from sensor_msgs.msg import JointState

from remodel_msgs.action import ExecuteTrajectory
from remodel_msgs.msg import GripperState

from .arm_sim import (
    CANCELED,
    SUCCESSFUL,
    ArmLimits,
    TrajectoryFollower,
    finger_positions_m,
    parse_configuration,
    validate_trajectory,
)
from .errors import DeviceConfigError, TrajectoryRejectedError


@dataclass(frozen=True)
class SimArmConfig:
    """sim_arm's parameters, typed (``sim_arm --help`` lists them)."""

    rate_hz: float = param(100.0, "Rate of /joint_states and of the control loop, Hz", 100.0, 1000.0)
    initial_positions: tuple[float, ...] = param(
        tuple(float(v) for v in READY_CONFIGURATION), "Arm joint positions at start-up, rad (panda_joint1..7)"
    )
    start_tolerance_rad: float = param(
        0.01, "Largest allowed gap between a trajectory's start and the state, rad", 1e-5, 1.0, writable=True
    )
    feedback_rate_hz: float = param(20.0, "Rate of action feedback, Hz", 1.0, 1000.0)
    initial_opening_mm: float = param(60.0, "Finger opening until gripper/state says otherwise, mm", 0.0, 80.0)


PARAMS = param_specs(SimArmConfig)


class SimArmNode(Node):
    """The ROS shell around :mod:`sim_serial.arm_sim`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("sim_arm", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, SimArmConfig, self._on_config)
        panda = PandaModel()
        self.limits = ArmLimits(
            panda.joint_names, panda.lower_limits, panda.upper_limits, panda.velocity_limits, panda.acceleration_limits
        )
        try:
            self.q = parse_configuration(self.config.initial_positions, panda.dof)
        except TrajectoryRejectedError as exc:
            raise DeviceConfigError("initial_positions", str(exc)) from exc
        if not panda.within_limits(self.q):
            raise DeviceConfigError("initial_positions", f"{self.q.tolist()} is outside the joint limits")
        self.v = np.zeros_like(self.q)
        self.opening_mm = self.config.initial_opening_mm
        self.follower: TrajectoryFollower | None = None
        self._done: Future | None = None
        self._goal: ServerGoalHandle | None = None
        self._feedback_period_s = 1.0 / self.config.feedback_rate_hz
        self._next_feedback_s = 0.0
        self.joint_pub = self.create_publisher(JointState, "joint_states", 10)
        self.create_subscription(GripperState, "gripper/state", self._on_gripper, 10)
        self.action = ActionServer(
            self,
            ExecuteTrajectory,
            "arm/execute_trajectory",
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
        )
        self.create_timer(1.0 / self.config.rate_hz, self._on_tick)
        self.get_logger().info(
            f"simulated Panda at {np.round(self.q, 3).tolist()}, /joint_states at {self.config.rate_hz} Hz"
        )

    def _on_config(self, config: SimArmConfig) -> None:
        """A writable parameter was set: each goal reads the config."""
        self.config = config

    def _on_gripper(self, msg: GripperState) -> None:
        if msg.connected:
            self.opening_mm = float(msg.position_mm)

    def _on_goal(self, _request: ExecuteTrajectory.Goal) -> GoalResponse:
        if self.follower is not None:
            self.get_logger().warning("trajectory refused: the arm is still following another one")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def _execute(self, goal: ServerGoalHandle) -> ExecuteTrajectory.Result:
        result = ExecuteTrajectory.Result()
        try:
            trajectory = validate_trajectory(
                from_msg(goal.request.trajectory),
                self.limits,
                self.q,
                self.config.start_tolerance_rad,
            )
        except TrajectoryRejectedError as exc:
            self.get_logger().warning(f"trajectory rejected: {exc}")
            goal.abort()
            result.error_code, result.message = exc.error_code, str(exc)
            return result
        self._done = Future()
        self._goal = goal
        self.follower = TrajectoryFollower(trajectory, time.monotonic())
        self.get_logger().info(f"following {len(trajectory.times_s)} points over {trajectory.duration_s:.2f} s")
        code = await self._done
        self.follower, self._goal = None, None
        result.error_code = int(code)
        if code == CANCELED:
            goal.canceled()
            result.message = "canceled: the arm stopped where it was"
        else:
            goal.succeed()
            result.message = "ok"
        return result

    def _on_tick(self) -> None:
        now = time.monotonic()
        follower, goal = self.follower, self._goal
        if follower is not None and goal is not None and self._done is not None and not self._done.done():
            if goal.is_cancel_requested:
                self.v[:] = 0.0  # the ideal arm stops at once
                self._done.set_result(CANCELED)
            else:
                self.q, self.v = follower.sample(now)
                if follower.done(now):
                    self._done.set_result(SUCCESSFUL)
                elif now >= self._next_feedback_s:
                    self._next_feedback_s = now + self._feedback_period_s
                    goal.publish_feedback(
                        ExecuteTrajectory.Feedback(
                            time_from_start_s=now - follower.start_time_s, positions=self.q.tolist()
                        )
                    )
        msg = JointState(name=list(self.limits.joint_names) + list(FINGER_JOINTS))
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.position = self.q.tolist() + list(finger_positions_m(self.opening_mm))
        msg.velocity = [*self.v.tolist(), 0.0, 0.0]
        self.joint_pub.publish(msg)

    def destroy_node(self) -> None:
        action = getattr(self, "action", None)
        if action is not None:
            action.destroy()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:

    return run_node(SimArmNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "sim_arm", argv)


if __name__ == "__main__":
    sys.exit(main())
