"""GraspClient against an in-process grasp_cable server that answers as told: outcomes, feedback, refusals."""

from __future__ import annotations

import math

import pytest
from rclpy.action import ActionServer, GoalResponse
from rclpy.node import Node
from remodel_grasp.grasp_client import GraspClient, GraspClientError, GraspReport
from remodel_grasp.regrasp_policy import Outcome

from remodel_msgs.action import GraspCable


class FakeCoordinator:
    """Answers each goal with ``outcome`` after one feedback message; refuses goals when ``accept`` is False."""

    def __init__(self, node: Node) -> None:
        self.accept = True
        self.outcome = GraspCable.Result.SUCCESS
        self.goals: list[GraspCable.Goal] = []
        self.server = ActionServer(
            node, GraspCable, "grasp_cable", execute_callback=self._execute, goal_callback=self._on_goal
        )

    def _on_goal(self, goal: GraspCable.Goal) -> GoalResponse:
        return GoalResponse.ACCEPT if self.accept else GoalResponse.REJECT

    def _execute(self, handle):  # type: ignore[no-untyped-def]
        self.goals.append(handle.request)
        handle.publish_feedback(GraspCable.Feedback(phase=GraspCable.Feedback.PHASE_CLOSE, phase_name="close"))
        result = GraspCable.Result(outcome=self.outcome, message="as told", regrasps=2)
        result.first_pos_err_mm, result.final_pos_err_mm = 3.5, 0.2
        result.first_ang_err_rad, result.final_ang_err_rad = 0.3, math.nan
        if self.outcome == GraspCable.Result.SUCCESS:
            handle.succeed()
        else:
            handle.abort()
        return result


@pytest.fixture
def setup(ros_context, executor):
    node = Node("grasp_client_test", context=ros_context)
    executor.add_node(node)
    server = FakeCoordinator(node)
    client = GraspClient(node, executor)
    assert client.wait_until_ready(10.0)
    yield client, server
    client.destroy()
    server.server.destroy()
    node.destroy_node()


def test_a_goal_is_sent_as_asked_and_its_result_read_as_an_outcome(setup):
    client, server = setup
    seen: list[GraspCable.Feedback] = []
    report = client.grasp_and_wait(
        10.0, max_regrasps=3, cable_index=1, recompute_camera_pose=True, on_feedback=seen.append
    )
    goal = server.goals[-1]
    assert (goal.max_regrasps, goal.cable_index, goal.recompute_camera_pose) == (3, 1, True)
    assert report.outcome is Outcome.SUCCESS and report.succeeded and report.regrasps == 2
    assert report.first_pos_err_mm == pytest.approx(3.5) and math.isnan(report.final_ang_err_rad)
    assert [f.phase_name for f in seen] == ["close"] and client.get_feedback() is not None


def test_a_failure_comes_back_as_its_outcome(setup):
    client, server = setup
    server.outcome = GraspCable.Result.NO_CONTACT
    report = client.grasp_and_wait(10.0)
    assert report.outcome is Outcome.NO_CONTACT and not report.succeeded and report.message == "as told"


def test_a_refused_goal_and_a_result_asked_too_early_are_errors(setup):
    client, server = setup
    server.accept = False
    assert client.grasp() is False
    with pytest.raises(GraspClientError, match="refused"):
        client.grasp_and_wait(5.0)
    with pytest.raises(GraspClientError, match="no finished goal"):
        client.get_result()


def test_an_unknown_outcome_is_reported_as_an_internal_error():
    report = GraspReport.from_result(GraspCable.Result(outcome=42, message="new"))
    assert report.outcome is Outcome.INTERNAL_ERROR and "unknown outcome 42" in report.message
