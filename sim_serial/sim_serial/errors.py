"""Exception hierarchy of sim_serial: every error the package raises is a SimSerialError."""

from __future__ import annotations

from remodel_common.errors import RemodelError


class SimSerialError(RemodelError):
    """Base class of every error raised by sim_serial."""


class PortSetupError(SimSerialError):
    """The pseudo-terminal or its stable path could not be created."""


class DeviceConfigError(SimSerialError):
    """A virtual device was configured with an invalid value; the message names it."""

    def __init__(self, option: str, message: str) -> None:
        super().__init__(f"option '{option}': {message}")
        self.option = option


class InvalidValueError(SimSerialError, ValueError):
    """A function was given a value it cannot work with; the message says which and why.

    Also a ValueError, as Python code expects of a bad argument.
    """


class TrajectoryRejectedError(SimSerialError):
    """A trajectory the arm will not follow; ``error_code`` is the ExecuteTrajectory result code."""

    def __init__(self, error_code: int, message: str) -> None:
        super().__init__(message)
        self.error_code = error_code


class BackgroundsError(SimSerialError):
    """Photographic backgrounds could not be fetched or read; the message says what to do."""


class PretrainedWeightsError(SimSerialError):
    """The pretrained backbone's weights could not be fetched or read; the message says what to do."""
