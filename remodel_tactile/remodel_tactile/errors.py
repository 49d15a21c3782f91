"""Exception hierarchy of remodel_tactile: every error the package raises is a TactileError.

TactileError derives from remodel_common's RemodelError, the suite's one base; invalid
parameters raise remodel_common's ConfigurationError.
"""

from __future__ import annotations

from remodel_common.errors import RemodelError, SerialLinkError


class TactileError(RemodelError):
    """Base class of every error raised by remodel_tactile."""


class FrameDecodeError(TactileError):
    """Bytes received from a finger do not form a valid frame (documented decode error)."""


class LinkError(TactileError, SerialLinkError):
    """The tactile link failed: a finger stopped answering or left its port (port failures: SerialLinkError)."""


class NoFingerFoundError(TactileError):
    """No compatible tactile finger answered on any scanned port."""


class FingerSelectionError(TactileError):
    """Several fingers were found and none was chosen; the message lists them."""

    def __init__(self, message: str, candidates: list[str]) -> None:
        super().__init__(message)
        self.candidates = candidates


class InvalidValueError(TactileError, ValueError):
    """A function was given a value it cannot work with; the message says which and why.

    Also a ValueError, as Python code expects of a bad argument.
    """


class RecordingError(TactileError):
    """A calibration recording (CSV) cannot be used; the message names the file and the line or column."""


class ReplayError(TactileError):
    """A recording cannot be replayed as asked (no such topic, no tactile topic, a type not importable here)."""
