"""The wire's diameter from the gripper that holds it, not from the pad.

Under force control the pad's voltage map hardly changes with the wire's
diameter (bench/wire_accuracy.py: the refined fit's diameter is worse than a
constant guess on every mechanical finger model), but a parallel gripper closed
on the wire stops at its diameter, less the squeeze of pads and insulation.
:class:`GripperDiameter` turns the PG70's reported opening into a diameter when,
and only when, the fingers are closed and still on the wire.

Plain code (no rclpy): wire_params_node feeds it ``gripper/state`` and asks it
for the diameter at each frame's time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import TactileError


@dataclass(frozen=True)
class GripperReading:
    """What :class:`GripperDiameter` needs of one ``gripper/state`` message."""

    stamp_s: float  # when the state was read, s (the message's header stamp)
    position_mm: float  # finger opening, mm
    connected: bool
    referenced: bool
    moving: bool
    move_end: bool  # the last motion has ended ...
    position_reached: bool  # ... at its target (true) or blocked by what the fingers hold (false)
    error: bool


@dataclass(frozen=True)
class GripperDiameterOptions:
    """How the opening becomes a diameter.

    ``offset_mm`` is added to the opening: the squeeze of pads and insulation at the grip
    force, plus any difference between the PG70's zero and the pads' gap. Calibrate it by
    closing on a gauge pin (or a wire) of known diameter d at the usual grip force:
    ``offset_mm = d - position_mm``.
    """

    offset_mm: float = 0.0
    max_diameter_mm: float = 10.0  # a stop at a wider opening is not a wire
    max_age_s: float = 0.5  # a state older than this, at the frame's time, says nothing


class GripperDiameter:
    """The latest gripper state, and the wire diameter it shows at a given time."""

    def __init__(self, options: GripperDiameterOptions | None = None) -> None:
        self.options = options or GripperDiameterOptions()
        if not 0.0 < self.options.max_diameter_mm <= 69.0:
            raise TactileError(f"max_diameter_mm {self.options.max_diameter_mm} is outside (0, 69] mm")
        if self.options.max_age_s <= 0.0:
            raise TactileError(f"max_age_s must be positive, got {self.options.max_age_s}")
        self._latest: GripperReading | None = None

    @property
    def latest(self) -> GripperReading | None:
        """The state kept, None before the first."""
        return self._latest

    def update(self, reading: GripperReading) -> None:
        """Keep ``reading`` if it is not older than the one kept."""
        if self._latest is None or reading.stamp_s >= self._latest.stamp_s:
            self._latest = reading

    def closed_on_wire(self, now_s: float) -> bool:
        """True when the latest state, read at most ``max_age_s`` before ``now_s``, shows fingers stopped
        by something narrower than ``max_diameter_mm``: still, the motion ended but not at its target."""
        r = self._latest
        if r is None or not math.isfinite(r.position_mm) or now_s - r.stamp_s > self.options.max_age_s:
            return False
        blocked = r.move_end and not r.position_reached and not r.moving
        healthy = r.connected and r.referenced and not r.error
        return healthy and blocked and r.position_mm <= self.options.max_diameter_mm

    def diameter_mm(self, now_s: float) -> float | None:
        """The wire's diameter at ``now_s``, mm, or None when the gripper does not show it."""
        if not self.closed_on_wire(now_s):
            return None
        assert self._latest is not None
        return max(self._latest.position_mm + self.options.offset_mm, 0.0)
