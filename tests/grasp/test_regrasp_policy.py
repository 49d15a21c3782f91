"""Every branch of the re-grasp policy, without ROS: the steps it asks for after each result."""

from __future__ import annotations

import numpy as np
import pytest
from remodel_common.frames import transform
from remodel_grasp.grasp_geometry import corrected_tcp, offset_along
from remodel_grasp.grasp_sequence import GraspTolerance, WireReading
from remodel_grasp.regrasp_policy import (
    CorrectTo,
    Felt,
    Finished,
    GraspAt,
    Missed,
    Moved,
    NotReachable,
    Outcome,
    RegraspOptions,
    RegraspPolicy,
    RegraspPolicyError,
    ReturnTo,
    clamp_correction,
)

CAMERA = transform(translation=np.array([0.5, 0.0, 0.3]))
FIRST = transform(translation=np.array([0.5, 0.0, 0.305]))  # the camera's target plus the experiment's offset
GOOD = WireReading(0.1, 0.005, 25)  # inside the default 0.5 mm / 0.02 rad
OFF = WireReading(3.0, 0.2, 25)


def pose(x_m: float) -> np.ndarray:
    """A TCP pose, told apart by its x."""
    return transform(translation=np.array([x_m, 0.0, 0.3]))


def policy(**options: object) -> RegraspPolicy:
    return RegraspPolicy(RegraspOptions(**options), CAMERA, FIRST)  # type: ignore[arg-type]


def test_a_first_grasp_inside_the_tolerance_is_done_without_a_regrasp():
    p = policy()
    first = p.first_step()
    assert isinstance(first, GraspAt) and first.attempt == 0 and not first.release_first
    np.testing.assert_array_equal(first.target, FIRST)
    done = p.next(Felt(GOOD, pose(0.5)))
    assert isinstance(done, Finished) and done.outcome is Outcome.SUCCESS
    assert done.first == GOOD and done.final == GOOD and done.regrasps == 0
    assert "after 0 re-grasps" in done.message


def test_a_reading_outside_the_tolerance_is_corrected_from_where_the_pad_felt_it():
    p = policy()
    p.first_step()
    step = p.next(Felt(OFF, pose(0.51)))
    assert isinstance(step, CorrectTo) and step.attempt == 1 and step.shown == OFF
    np.testing.assert_allclose(step.target, corrected_tcp(pose(0.51), OFF.offset_mm, OFF.angle_rad))
    done = p.next(Felt(GOOD, pose(0.52)))
    assert isinstance(done, Finished) and done.outcome is Outcome.SUCCESS
    assert done.first == OFF and done.final == GOOD and done.regrasps == 1


def test_a_correction_is_clamped():
    assert clamp_correction(12.0, -0.9, 8.0, 0.5) == (8.0, -0.5)
    p = policy(max_correction_mm=1.0, max_correction_rad=0.05)
    p.first_step()
    step = p.next(Felt(OFF, pose(0.5)))
    assert isinstance(step, CorrectTo)
    np.testing.assert_allclose(step.target, corrected_tcp(pose(0.5), 1.0, 0.05))


def test_the_goal_tolerance_decides():
    p = RegraspPolicy(RegraspOptions(tolerance=GraspTolerance(4.0, 0.3)), CAMERA, FIRST)
    p.first_step()
    assert p.next(Felt(OFF, pose(0.5))).outcome is Outcome.SUCCESS  # type: ignore[union-attr]


def test_after_max_regrasps_the_goal_ends_outside_the_tolerance_with_the_last_reading():
    p = policy(max_regrasps=1)
    p.first_step()
    assert isinstance(p.next(Felt(OFF, pose(0.5))), CorrectTo)
    still = WireReading(1.0, 0.1, 25)
    done = p.next(Felt(still, pose(0.5)))
    assert isinstance(done, Finished) and done.outcome is Outcome.TOLERANCE_NOT_MET
    assert done.final == still and done.regrasps == 1 and "after 1 re-grasps" in done.message
    p0 = policy(max_regrasps=0)
    p0.first_step()
    assert p0.next(Felt(OFF, pose(0.5))).outcome is Outcome.TOLERANCE_NOT_MET  # type: ignore[union-attr]


def test_a_missed_first_grasp_is_searched_along_the_approach_in_order_then_given_up():
    p = policy(search_offsets_mm=(6.0, -6.0))
    p.first_step()
    first_search = p.next(Missed())
    assert isinstance(first_search, GraspAt) and first_search.release_first and first_search.attempt == 0
    np.testing.assert_allclose(first_search.target, offset_along(FIRST, 0.006))
    assert "+6 mm" in first_search.why
    second = p.next(Missed())
    assert isinstance(second, GraspAt)
    np.testing.assert_allclose(second.target, offset_along(FIRST, -0.006))
    done = p.next(Missed())
    assert isinstance(done, Finished) and done.outcome is Outcome.NO_CONTACT
    assert done.first is None and done.final is None


def test_a_search_that_feels_the_cable_goes_on_to_the_corrections():
    p = policy(search_offsets_mm=(6.0,))
    p.first_step()
    p.next(Missed())
    step = p.next(Felt(OFF, pose(0.5)))
    assert isinstance(step, CorrectTo) and step.attempt == 1


@pytest.mark.parametrize("outcome", [Outcome.UNREACHABLE, Outcome.PLANNING_FAILED])
def test_an_unreachable_first_grasp_ends_the_goal_with_that_outcome(outcome):
    p = policy(search_offsets_mm=(6.0,))
    p.first_step()
    done = p.next(NotReachable(outcome, "no IK"))
    assert isinstance(done, Finished) and done.outcome is outcome and done.message == "no IK"


def test_an_unreachable_correction_halves_the_next_one_and_two_in_a_row_restart_from_the_camera():
    p = policy()
    p.first_step()
    p.next(Felt(OFF, pose(0.5)))
    half = p.next(NotReachable(Outcome.UNREACHABLE, "out of reach"))
    assert isinstance(half, CorrectTo) and half.attempt == 2 and "half the correction" in half.why
    np.testing.assert_allclose(half.target, corrected_tcp(pose(0.5), OFF.offset_mm / 2, OFF.angle_rad / 2))
    restart = p.next(NotReachable(Outcome.PLANNING_FAILED, "no path"))
    assert isinstance(restart, GraspAt) and restart.release_first and restart.attempt == 3
    np.testing.assert_array_equal(restart.target, CAMERA)
    assert restart.shown == OFF and "camera" in restart.why


def test_a_correction_that_loses_the_cable_returns_to_where_it_was_felt_and_halves_the_next():
    p = policy()
    p.first_step()
    p.next(Felt(OFF, pose(0.5)))
    back = p.next(Missed())
    assert isinstance(back, ReturnTo) and "slipped" in back.why
    np.testing.assert_array_equal(back.target, pose(0.5))
    again = p.next(Moved(pose(0.5)))
    assert isinstance(again, CorrectTo) and again.attempt == 2
    np.testing.assert_allclose(again.target, corrected_tcp(pose(0.5), OFF.offset_mm / 2, OFF.angle_rad / 2))


def test_a_return_that_cannot_be_made_ends_the_goal():
    p = policy()
    p.first_step()
    p.next(Felt(OFF, pose(0.5)))
    p.next(Missed())
    done = p.next(NotReachable(Outcome.PLANNING_FAILED, "no path back"))
    assert isinstance(done, Finished) and done.outcome is Outcome.PLANNING_FAILED and done.first == OFF


def test_a_reading_that_got_worse_restarts_from_the_camera_once_then_falls_back_to_the_last_good_pose():
    p = policy()
    p.first_step()
    p.next(Felt(OFF, pose(0.5)))
    worse = WireReading(6.0, 0.25, 25)  # 3 mm worse: the pad misread a wire near its edge
    restart = p.next(Felt(worse, pose(0.51)))
    assert isinstance(restart, GraspAt)
    np.testing.assert_array_equal(restart.target, CAMERA)
    fallback = p.next(Missed())  # nothing where the camera saw it: back where the pad last felt it
    assert isinstance(fallback, GraspAt) and fallback.release_first and fallback.shown is None
    np.testing.assert_array_equal(fallback.target, pose(0.51))
    lost = p.next(NotReachable(Outcome.UNREACHABLE, "no IK"))
    assert isinstance(lost, Finished) and lost.outcome is Outcome.NO_CONTACT and "no IK" in lost.why


def test_after_the_restart_corrections_go_on_at_full_step_and_no_second_restart_comes():
    p = policy(max_regrasps=10)
    p.first_step()
    p.next(Felt(OFF, pose(0.5)))
    p.next(NotReachable(Outcome.UNREACHABLE, "a"))
    p.next(NotReachable(Outcome.UNREACHABLE, "b"))  # the restart
    full = p.next(Felt(OFF, pose(0.52)))
    assert isinstance(full, CorrectTo)
    np.testing.assert_allclose(full.target, corrected_tcp(pose(0.52), OFF.offset_mm, OFF.angle_rad))
    p.next(NotReachable(Outcome.UNREACHABLE, "c"))
    no_restart = p.next(NotReachable(Outcome.UNREACHABLE, "d"))
    assert isinstance(no_restart, CorrectTo)  # two failures again, but the restart was used


def test_without_restarts_the_corrections_only_shrink():
    p = policy(restart_from_camera=False)
    p.first_step()
    p.next(Felt(OFF, pose(0.5)))
    p.next(NotReachable(Outcome.UNREACHABLE, "a"))
    step = p.next(NotReachable(Outcome.UNREACHABLE, "b"))
    assert isinstance(step, CorrectTo)
    np.testing.assert_allclose(step.target, corrected_tcp(pose(0.5), OFF.offset_mm / 4, OFF.angle_rad / 4))


def test_a_result_that_the_step_cannot_have_is_refused():
    p = policy()
    with pytest.raises(RegraspPolicyError, match="first_step"):
        p.next(Missed())
    p.first_step()
    with pytest.raises(RegraspPolicyError, match="Moved cannot be the result of GraspAt"):
        p.next(Moved(pose(0.5)))


def test_the_outcomes_are_the_actions_result_codes():
    from remodel_msgs.action import GraspCable

    for outcome in Outcome:
        assert getattr(GraspCable.Result, outcome.name) == outcome.value
