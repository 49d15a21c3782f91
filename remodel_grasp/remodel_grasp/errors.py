"""Exception hierarchy of remodel_grasp: every error the package raises is a GraspError."""

from __future__ import annotations


class GraspError(Exception):
    """Base class of every error raised by remodel_grasp."""


class ConfigurationError(GraspError):
    """A parameter has an invalid value; the message names it."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"parameter '{parameter}': {message}")
        self.parameter = parameter
