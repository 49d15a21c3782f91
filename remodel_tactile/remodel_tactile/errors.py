"""Exception hierarchy of remodel_tactile: every error the package raises is a TactileError."""

from __future__ import annotations


class TactileError(Exception):
    """Base class of every error raised by remodel_tactile."""


class ConfigurationError(TactileError):
    """A parameter or option has an invalid value; the message names it."""

    def __init__(self, parameter: str, message: str) -> None:
        super().__init__(f"parameter '{parameter}': {message}")
        self.parameter = parameter


class FrameDecodeError(TactileError):
    """Bytes received from a finger do not form a valid frame (documented decode error)."""


class LinkError(TactileError):
    """The serial link failed: the port vanished, a read failed, or the device stopped answering."""


class NoFingerFoundError(TactileError):
    """No compatible tactile finger answered on any scanned port."""


class FingerSelectionError(TactileError):
    """Several fingers were found and none was chosen; the message lists them."""

    def __init__(self, message: str, candidates: list[str]) -> None:
        super().__init__(message)
        self.candidates = candidates


class RealtimeError(TactileError):
    """A real-time scheduling priority was asked for and the system refused it (no rights, not Linux)."""
