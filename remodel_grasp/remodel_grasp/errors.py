"""Exception hierarchy of remodel_grasp: every error the package raises is a GraspError.

GraspError derives from remodel_common's RemodelError, the suite's one base; invalid
parameters raise remodel_common's ConfigurationError.
"""

from __future__ import annotations

from remodel_common.errors import RemodelError


class GraspError(RemodelError):
    """Base class of every error raised by remodel_grasp."""


class GripperError(GraspError):
    """The PG70 could not carry out a command."""


class GripperLinkError(GripperError):
    """The serial port to the PG70 is closed, vanished or failed; the driver reconnects."""


class GripperTimeoutError(GripperError):
    """The PG70 did not answer a command in time (no valid reply: silent, or every reply corrupt)."""

    def __init__(self, message: str, corrupt_replies: int = 0) -> None:
        super().__init__(message)
        self.corrupt_replies = corrupt_replies


class GripperRejectedError(GripperError):
    """The PG70 answered a command with an error reply; ``error_code`` is the SMP code."""

    def __init__(self, command: int, error_code: int, text: str) -> None:
        super().__init__(f"PG70 refused command 0x{command:02X}: {text} (code 0x{error_code:02X})")
        self.command = command
        self.error_code = error_code


class GripperRequestError(GripperError):
    """A gripper request lies outside the PG70's limits; nothing was sent."""


class RobotModelError(GraspError):
    """The Panda model could not be found or loaded."""


class PlanningError(GraspError):
    """No motion could be planned; subclasses say why."""


class UnreachablePoseError(PlanningError):
    """No joint configuration puts the TCP at the pose (out of reach or past the joint limits)."""

    def __init__(self, message: str, best_error_m: float, best_error_rad: float) -> None:
        super().__init__(message)
        self.best_error_m = best_error_m
        self.best_error_rad = best_error_rad


class NoCollisionFreeIKError(PlanningError):
    """The pose is reachable, but every configuration that reaches it collides; ``pairs`` lists the contacts."""

    def __init__(self, message: str, pairs: list[tuple[str, str]]) -> None:
        super().__init__(message)
        self.pairs = pairs


class StartInCollisionError(PlanningError):
    """The start configuration collides or breaks a joint limit; nothing can be planned from it."""

    def __init__(self, message: str, pairs: list[tuple[str, str]]) -> None:
        super().__init__(message)
        self.pairs = pairs


class GoalInCollisionError(StartInCollisionError):
    """The goal configuration collides or breaks a joint limit."""


class PlanningTimeoutError(PlanningError):
    """The planner found no path within its time budget."""


class TrajectoryError(GraspError):
    """A trajectory breaks a limit, or cannot be followed (bad joints, times, or start)."""


class InvalidValueError(GraspError, ValueError):
    """A function was given a value it cannot work with; the message says which and why.

    Also a ValueError, as Python code expects of a bad argument.
    """


class SmpError(GraspError):
    """A frame could not be built or decoded."""


class GraspClientError(GraspError):
    """The grasp_cable server is missing, refused the goal, or a call came out of order."""


class GraspAbortedError(GraspError):
    """Ends a goal with an outcome code and a message."""

    def __init__(self, outcome: int, message: str) -> None:
        super().__init__(message)
        self.outcome = outcome


class RegraspPolicyError(GraspError):
    """The policy was told of a result that its last step cannot have (a bug in the caller)."""
