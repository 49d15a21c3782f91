"""Exception hierarchy of remodel_vision: every error the package raises is a VisionError."""

from __future__ import annotations

from remodel_common.errors import RemodelError


class VisionError(RemodelError):
    """Base class of every error raised by remodel_vision."""


class ImageFormatError(VisionError):
    """An image message or array cannot be converted: unknown encoding, wrong size or dtype."""


class NoCableError(VisionError):
    """No cable was found in the image; the message says why."""


class InvalidValueError(VisionError, ValueError):
    """A function was given a value it cannot work with; the message says which and why.

    Also a ValueError, as Python code expects of a bad argument.
    """


class DatasetError(VisionError):
    """A dataset folder is missing or not laid out as expected."""


class StereoError(VisionError):
    """The second camera cannot give this point's depth (no or an ill-conditioned match)."""


class MarkerNotFoundError(VisionError):
    """The marker is not in the image (or not with the expected id)."""


class WeightsError(VisionError):
    """The segmentation weights are missing or do not fit the network."""
