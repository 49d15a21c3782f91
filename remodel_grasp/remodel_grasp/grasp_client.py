"""GraspClient: the ``grasp_cable`` action from Python, the way nav2_simple_commander drives Nav2.

Send a goal, watch its feedback, read its result as an :class:`Outcome`::

    client = GraspClient(node, executor)
    client.wait_until_ready(60.0)
    report = client.grasp_and_wait(max_regrasps=5, timeout_s=120.0)
    if report.outcome is Outcome.SUCCESS: ...

or step by step: :meth:`grasp` (True when the goal was accepted), then
:meth:`is_task_complete` in a loop with :meth:`get_feedback`, then
:meth:`get_result`; :meth:`cancel_task` cancels. The client spins the
``executor`` it is given in the calling thread, never in a thread of its own:
rclpy's action client can drop a goal response that another thread's executor
takes before the sending thread has filed the request. The demo, the grasp
benchmark and the cell's tests all send their goals through it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from rclpy.action import ActionClient
from rclpy.executors import Executor
from rclpy.node import Node
from remodel_common.ros_cli import spin_until

from remodel_msgs.action import GraspCable

from .errors import GraspClientError
from .regrasp_policy import Outcome


@dataclass(frozen=True)
class GraspReport:
    """A goal's result: its outcome, the message, and the grasp errors (NaN where no grasp was made)."""

    outcome: Outcome
    message: str
    regrasps: int
    first_pos_err_mm: float
    first_ang_err_rad: float
    final_pos_err_mm: float
    final_ang_err_rad: float

    @property
    def succeeded(self) -> bool:
        return self.outcome is Outcome.SUCCESS

    @classmethod
    def from_result(cls, result: GraspCable.Result) -> GraspReport:
        try:
            outcome = Outcome(int(result.outcome))
        except ValueError:
            outcome = Outcome.INTERNAL_ERROR  # a server newer than this client: say so in the message
        return cls(
            outcome,
            str(result.message) if outcome == result.outcome else f"unknown outcome {result.outcome}: {result.message}",
            int(result.regrasps),
            float(result.first_pos_err_mm),
            float(result.first_ang_err_rad),
            float(result.final_pos_err_mm),
            float(result.final_ang_err_rad),
        )


class GraspClient:
    """Sends grasp_cable goals from ``node`` and spins ``executor`` (which must hold ``node``) while it waits."""

    def __init__(self, node: Node, executor: Executor, action_name: str = "grasp_cable") -> None:
        self.node = node
        self.executor = executor
        self.action = ActionClient(node, GraspCable, action_name)
        self._handle: Any = None
        self._result_future: Any = None
        self._feedback: GraspCable.Feedback | None = None
        self._on_feedback: Callable[[GraspCable.Feedback], None] | None = None

    def spin(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        """Spin the executor until ``condition`` holds or ``timeout_s`` passes; return whether it held."""
        return spin_until(self.executor, condition, timeout_s)

    def wait_until_ready(self, timeout_s: float) -> bool:
        """Whether the grasp_cable server appeared within ``timeout_s``."""
        return self.spin(self.action.server_is_ready, timeout_s)

    def grasp(
        self,
        max_regrasps: int = 5,
        cable_index: int = 0,
        position_tolerance_mm: float = 0.0,
        angle_tolerance_rad: float = 0.0,
        recompute_camera_pose: bool = False,
        on_feedback: Callable[[GraspCable.Feedback], None] | None = None,
        accept_timeout_s: float = 30.0,
        release_only: bool = False,
    ) -> bool:
        """Send a goal (tolerances 0: the coordinator's own); True when it was accepted.

        ``release_only``: grasp nothing, open the gripper, back off and go home (after a cancel, which
        leaves the arm where it stopped, or to end a session); see :meth:`release_and_wait`.
        """
        if self._result_future is not None and not self._result_future.done():
            raise GraspClientError("a goal is still running: wait for it or cancel_task() first")
        goal = GraspCable.Goal(
            max_regrasps=int(max_regrasps),
            cable_index=int(cable_index),
            position_tolerance_mm=float(position_tolerance_mm),
            angle_tolerance_rad=float(angle_tolerance_rad),
            recompute_camera_pose=bool(recompute_camera_pose),
            release_only=bool(release_only),
        )
        self._feedback, self._on_feedback = None, on_feedback
        sent = self.action.send_goal_async(goal, feedback_callback=self._keep_feedback)
        if not self.spin(sent.done, accept_timeout_s):
            raise GraspClientError(f"no answer to the goal within {accept_timeout_s} s: is the coordinator running?")
        handle = sent.result()
        if handle is None or not handle.accepted:
            self.node.get_logger().warning("grasp_cable refused the goal (another goal running?)")
            self._handle = self._result_future = None
            return False
        self._handle = handle
        self._result_future = handle.get_result_async()
        return True

    def _keep_feedback(self, message: Any) -> None:
        self._feedback = message.feedback
        if self._on_feedback is not None:
            self._on_feedback(message.feedback)

    def is_task_complete(self, spin_s: float = 0.05) -> bool:
        """Spin a little; whether the running goal has its result (True when none was sent)."""
        if self._result_future is None:
            return True
        self.spin(self._result_future.done, spin_s)
        return bool(self._result_future.done())

    def get_feedback(self) -> GraspCable.Feedback | None:
        """The latest feedback of the running goal (None before the first)."""
        return self._feedback

    def get_result(self) -> GraspReport:
        """The finished goal's result. Raises GraspClientError while it runs or when none was sent."""
        if self._result_future is None or not self._result_future.done():
            raise GraspClientError("no finished goal: call grasp() and wait until is_task_complete()")
        return GraspReport.from_result(self._result_future.result().result)

    def cancel_task(self, timeout_s: float = 5.0) -> bool:
        """Ask the coordinator to cancel the running goal; whether it answered in time."""
        if self._handle is None:
            return False
        cancel = self._handle.cancel_goal_async()
        return self.spin(cancel.done, timeout_s)

    def grasp_and_wait(self, timeout_s: float = 180.0, **goal: Any) -> GraspReport:
        """Send a goal (``grasp``'s arguments) and wait for its result. Raises GraspClientError when the
        goal is refused or does not end within ``timeout_s``."""
        if not self.grasp(**goal):
            raise GraspClientError("grasp_cable refused the goal; see the coordinator's log")
        assert self._result_future is not None
        if not self.spin(self._result_future.done, timeout_s):
            raise GraspClientError(f"the goal did not end within {timeout_s} s")
        return self.get_result()

    def release_and_wait(self, timeout_s: float = 60.0) -> GraspReport:
        """Open the gripper, back off along the approach and go home; the goal's result (SUCCESS once home)."""
        return self.grasp_and_wait(timeout_s, release_only=True)

    def destroy(self) -> None:
        self.action.destroy()
