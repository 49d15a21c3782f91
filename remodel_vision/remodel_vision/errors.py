"""Exception hierarchy of remodel_vision: every error the package raises is a VisionError."""

from __future__ import annotations

from remodel_common.errors import RemodelError


class VisionError(RemodelError):
    """Base class of every error raised by remodel_vision."""


class ImageFormatError(VisionError):
    """An image message or array cannot be converted: unknown encoding, wrong size or dtype."""


class NoCableError(VisionError):
    """No cable was found in the image; the message says why."""
