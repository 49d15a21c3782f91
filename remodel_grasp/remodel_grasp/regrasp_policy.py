"""The grasp / re-grasp policy of deliverable Section 3.6 as a pure state machine.

The policy decides, the coordinator acts. :meth:`RegraspPolicy.first_step`
gives the first grasp; after carrying a step out, the coordinator reports what
happened (:class:`Felt`, :class:`Missed`, :class:`NotReachable`, :class:`Moved`)
and :meth:`RegraspPolicy.next` returns the next step, until a :class:`Finished`
with an :class:`Outcome`. No ROS, no motion, no clock: every branch is tested
on its own (tests/grasp/test_regrasp_policy.py).

The steps:

- :class:`GraspAt`: (after letting go, if ``release_first``) open, pre-grasp,
  straight approach to ``target``, close, read the pad. The first grasp, the
  search along the approach after a miss, and the restart from the camera.
- :class:`CorrectTo`: open to the re-grasp opening (the cable stays between
  the fingers), move the TCP to the corrected ``target``, close, read.
- :class:`ReturnTo`: open to the re-grasp opening and move back to where the
  pad last felt the cable (after a correction that lost it); no reading.

What it decides (unchanged from the node it came out of):

- a first grasp that feels nothing is retried along the approach at each of
  ``search_offsets_mm``, then ends with NO_CONTACT;
- a reading inside the tolerance ends with SUCCESS; after ``max_regrasps``
  re-grasps with none inside, TOLERANCE_NOT_MET;
- each correction turns the TCP by the wire's angle and shifts it by its
  offset (clamped to ``max_correction_mm`` / ``_rad``), scaled by
  :class:`~remodel_grasp.grasp_sequence.CorrectionPolicy`'s step: halved after
  a corrected pose that was unreachable or lost the cable;
- when the corrections go wrong (two failures in a row, or a reading worse
  than the last by 2 mm or 0.2 rad) it re-grasps once where the camera saw the
  cable, then, if the pad feels nothing there, where it last felt it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from .errors import RegraspPolicyError
from .grasp_geometry import corrected_tcp, offset_along
from .grasp_sequence import CorrectionPolicy, GraspTolerance, WireReading

FloatArray = npt.NDArray[np.float64]


class Outcome(IntEnum):
    """How a grasp_cable goal ended; the values are remodel_msgs/GraspCable's result codes."""

    SUCCESS = 0
    NO_CABLE_SEEN = 1
    CAMERA_POSE_FAILED = 2
    UNREACHABLE = 3
    PLANNING_FAILED = 4
    MOTION_FAILED = 5
    GRIPPER_ERROR = 6
    NO_CONTACT = 7
    TOLERANCE_NOT_MET = 8
    CANCELED = 9
    INTERNAL_ERROR = 10


@dataclass(frozen=True)
class RegraspOptions:
    """The policy's settings (the coordinator's parameters and the goal's)."""

    tolerance: GraspTolerance = field(default_factory=GraspTolerance)
    max_regrasps: int = 5
    search_offsets_mm: tuple[float, ...] = ()  # shifts along the approach tried after a missed first grasp
    max_correction_mm: float = 8.0  # largest shift of one re-grasp
    max_correction_rad: float = 0.5  # largest turn of one re-grasp
    restart_from_camera: bool = True  # once per goal, when the touch corrections go wrong


# -- steps: what the coordinator is to do next -------------------------------------------------------


@dataclass(frozen=True)
class GraspAt:
    """Open, pre-grasp, approach ``target`` (transform_tcp_to_world) in a straight line, close, read."""

    target: FloatArray
    attempt: int  # 0: the first grasp and its search; k: the k-th re-grasp
    release_first: bool  # let go, back off and go home first (the fingers hold or touch the cable)
    shown: WireReading | None = None  # the reading that led here, for the feedback; None: nothing to show
    why: str = ""  # a line for the log when this step is not the expected next one


@dataclass(frozen=True)
class CorrectTo:
    """Open to the re-grasp opening, move the TCP to ``target`` (no twin: it would sweep the fingers through
    the cable), close, read."""

    target: FloatArray
    attempt: int
    shown: WireReading
    why: str = ""


@dataclass(frozen=True)
class ReturnTo:
    """Open to the re-grasp opening and move the TCP back to ``target``, where the pad last felt the cable."""

    target: FloatArray
    attempt: int
    why: str = ""


@dataclass(frozen=True)
class Finished:
    """The goal's end: its outcome, message, first and final readings (None: none made) and re-grasps."""

    outcome: Outcome
    message: str
    first: WireReading | None
    final: WireReading | None
    regrasps: int
    why: str = ""


Step = GraspAt | CorrectTo | ReturnTo | Finished


# -- results: what happened when a step was carried out ------------------------------------------------


@dataclass(frozen=True)
class Felt:
    """The pad felt the cable: the reading, and where the TCP ended (transform_tcp_to_world)."""

    reading: WireReading
    transform_tcp_to_world: FloatArray


@dataclass(frozen=True)
class Missed:
    """The fingers closed on nothing, or the pad felt nothing."""


@dataclass(frozen=True)
class NotReachable:
    """No motion to the step's pose: ``outcome`` is UNREACHABLE (no IK) or PLANNING_FAILED (no path)."""

    outcome: Outcome
    message: str


@dataclass(frozen=True)
class Moved:
    """A :class:`ReturnTo` got there."""

    transform_tcp_to_world: FloatArray


StepResult = Felt | Missed | NotReachable | Moved


def clamp_correction(offset_mm: float, angle_rad: float, max_mm: float, max_rad: float) -> tuple[float, float]:
    """Limit one re-grasp's correction: estimates of a wire near the pad's edge are the least reliable."""
    return float(np.clip(offset_mm, -max_mm, max_mm)), float(np.clip(angle_rad, -max_rad, max_rad))


def _noted(step: Step, why: str) -> Step:
    return dataclasses.replace(step, why=f"{why}; {step.why}" if step.why else why) if why else step


class RegraspPolicy:
    """One goal's grasp and re-grasps, from the camera's grasp target and the perturbed first target.

    ``camera_target`` is where the camera saw the cable (transform_tcp_to_world); ``first_target`` the
    first grasp's pose (the camera's plus the experiment's random offsets, or the same).
    """

    def __init__(self, options: RegraspOptions, camera_target: FloatArray, first_target: FloatArray) -> None:
        self.options = options
        self.camera_target = np.asarray(camera_target, dtype=np.float64)
        self.first_target = np.asarray(first_target, dtype=np.float64)
        self.correction = CorrectionPolicy(restart_allowed=options.restart_from_camera)
        self.first: WireReading | None = None
        self.reading: WireReading | None = None
        self.last_good: FloatArray | None = None  # the last TCP pose at which the pad felt the cable
        self.attempt = 0
        self._searches: list[float] = list(options.search_offsets_mm)
        self._restart_fallbacks: list[FloatArray] = []
        self._step: Step | None = None

    # -- the machine -------------------------------------------------------------------------------------
    def first_step(self) -> Step:
        """The first grasp (the fingers are already open)."""
        return self._go(GraspAt(self.first_target, 0, release_first=False))

    def next(self, result: StepResult) -> Step:
        """The step after ``result`` of the last step."""
        step = self._step
        if isinstance(step, GraspAt) and step.attempt == 0:
            return self._go(self._after_first_grasp(result))
        if isinstance(step, GraspAt):
            return self._go(self._after_restart_grasp(result))
        if isinstance(step, CorrectTo):
            return self._go(self._after_correction(result))
        if isinstance(step, ReturnTo):
            return self._go(self._after_return(result))
        raise RegraspPolicyError(f"no step is running (last: {type(step).__name__}); call first_step() first")

    def _go(self, step: Step) -> Step:
        self._step = step
        return step

    def _after_first_grasp(self, result: StepResult) -> Step:
        if isinstance(result, Felt):
            self.first = self.reading = result.reading
            self.last_good = result.transform_tcp_to_world
            return self._judge()
        if isinstance(result, Missed):
            if self._searches:
                shift_mm = self._searches.pop(0)
                target = offset_along(self.first_target, shift_mm / 1000.0)
                return GraspAt(
                    target, 0, release_first=True, why=f"cable missed: searching {shift_mm:+.0f} mm along the approach"
                )
            return self._finish(
                Outcome.NO_CONTACT, "the fingers found no cable, even after searching along the approach"
            )
        if isinstance(result, NotReachable):
            return self._finish(result.outcome, result.message)
        raise self._unexpected(result)

    def _after_restart_grasp(self, result: StepResult) -> Step:
        if isinstance(result, Felt):
            self.reading = result.reading
            self.last_good = result.transform_tcp_to_world
            self.correction.restarted()
            return self._judge()
        if isinstance(result, Missed | NotReachable):
            why = f"re-grasp target not reachable ({result.message})" if isinstance(result, NotReachable) else ""
            if self._restart_fallbacks:
                return GraspAt(self._restart_fallbacks.pop(0), self.attempt, release_first=True, why=why)
            lost = "the cable was lost: neither the camera's grasp nor the last one felt it"
            return _noted(self._finish(Outcome.NO_CONTACT, lost), why)
        raise self._unexpected(result)

    def _after_correction(self, result: StepResult) -> Step:
        if isinstance(result, Felt):
            assert self.reading is not None
            self.correction.new_reading(self.reading, result.reading)
            self.reading = result.reading
            self.last_good = result.transform_tcp_to_world
            return self._judge()
        if isinstance(result, NotReachable):
            self.correction.correction_failed()
            why = f"corrected pose not reachable ({result.message}); trying half the correction"
            return _noted(self._judge(), why)
        if isinstance(result, Missed):
            # The estimate was poor (the cable near the pad's edge): back to where the pad felt the cable,
            # and half the correction next time.
            self.correction.correction_failed()
            assert self.last_good is not None
            return ReturnTo(
                self.last_good, self.attempt, why="the cable slipped out during a re-grasp: back, half the correction"
            )
        raise self._unexpected(result)

    def _after_return(self, result: StepResult) -> Step:
        if isinstance(result, Moved):
            return self._judge()
        if isinstance(result, NotReachable):
            return self._finish(result.outcome, result.message)
        raise self._unexpected(result)

    # -- decisions ---------------------------------------------------------------------------------------
    def _judge(self) -> Step:
        """After a reading (or a correction that could not be made): done, or the next re-grasp."""
        reading = self.reading
        assert reading is not None and self.last_good is not None
        position, angle = reading.errors
        tolerance = self.options.tolerance
        if reading.within(tolerance):
            return self._finish(
                Outcome.SUCCESS,
                f"holding the cable after {self.attempt} re-grasps: |n| = {position:.3f} mm, "
                f"|atan m| = {angle:.4f} rad",
            )
        if self.attempt >= self.options.max_regrasps:
            return self._finish(
                Outcome.TOLERANCE_NOT_MET,
                f"after {self.attempt} re-grasps |n| = {position:.3f} mm, |atan m| = {angle:.4f} rad, outside "
                f"{tolerance.position_mm} mm / {tolerance.angle_rad} rad",
            )
        self.attempt += 1
        if self.correction.wants_restart:
            self._restart_fallbacks = [self.last_good]
            return GraspAt(
                self.camera_target,
                self.attempt,
                release_first=True,
                shown=reading,
                why="the touch corrections went wrong: re-grasping where the camera saw the cable",
            )
        offset_mm, angle_rad = clamp_correction(
            reading.offset_mm * self.correction.step,
            reading.angle_rad * self.correction.step,
            self.options.max_correction_mm,
            self.options.max_correction_rad,
        )
        return CorrectTo(corrected_tcp(self.last_good, offset_mm, angle_rad), self.attempt, shown=reading)

    def _finish(self, outcome: Outcome, message: str) -> Finished:
        final = self.reading if outcome in (Outcome.SUCCESS, Outcome.TOLERANCE_NOT_MET) else None
        return Finished(outcome, message, self.first, final, self.attempt)

    def _unexpected(self, result: StepResult) -> RegraspPolicyError:
        return RegraspPolicyError(f"{type(result).__name__} cannot be the result of {type(self._step).__name__}")
