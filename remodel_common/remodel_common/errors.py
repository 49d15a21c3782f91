"""The suite's one error base, and the errors that more than one package raises.

Every error a REMODEL package raises derives from :class:`RemodelError`, through
its package's own base (``TactileError``, ``VisionError``, ``GraspError``,
``SimSerialError``, ``BringupError``). A node's ``main()`` therefore catches
``RemodelError`` alone (see :func:`remodel_common.ros_cli.run_node`).
"""

from __future__ import annotations


class RemodelError(Exception):
    """Base class of every error raised by a REMODEL package."""


class ConfigurationError(RemodelError):
    """A parameter or option has an invalid value; the message names it."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"parameter '{parameter}': {message}")
        self.parameter = parameter


class SerialLinkError(RemodelError):
    """A serial port could not be opened, vanished, or failed a read or write."""


class RealtimeError(RemodelError):
    """A real-time scheduling priority was asked for and the system refused it (no rights, not Linux)."""


class BagError(RemodelError):
    """A recording could not be written or read, or a message type has no definition to record it with."""


class LifecycleError(RemodelError):
    """A managed node refused or did not finish a lifecycle transition, or offers no lifecycle."""
