"""Exception hierarchy of remodel_bringup: every error the package raises is a BringupError."""

from __future__ import annotations

from remodel_common.errors import RemodelError


class BringupError(RemodelError):
    """Base class of every error raised by remodel_bringup: the cell did not come up or a run failed."""


class NodeExitedError(BringupError):
    """A node of the cell exited while it should have been running; the message holds its log's tail."""
