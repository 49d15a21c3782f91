"""Motion, brake, errors and contact of a simulated Schunk PG70 parallel gripper.

Pure and clocked from outside: every method takes the time ``now_s`` it acts
at, and :meth:`PG70Physics.advance` integrates the fingers up to it. The
position is the finger opening in mm (0 closed, 69 fully open).

Model (the limits are the PG70's as used by its ROS 1 driver, devices.md; the
current and force constants are this simulation's assumptions, not datasheet
values):

- a move accelerates at most at the commanded acceleration up to the
  commanded velocity and brakes so as to stop on the target
  (``v <= sqrt(2 a d)``), integrated in steps of at most 1 ms;
- referencing drives the fingers open to 69 mm at the reference speed, after
  which the module counts as referenced; moves before that are refused;
- the holding brake is engaged whenever the fingers are still;
- an object of width ``object_width_mm`` between the fingers (the cable)
  stops a closing motion: the pads press it with ``force_n = current_a *
  FORCE_PER_AMP_N`` and the opening settles at ``width - force / stiffness``
  (the pads' compliance); the motion then ends "blocked", not "reached";
- a fast stop halts at once and latches the emergency-stop error, as does an
  injected fault; both need an acknowledge.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

from remodel_grasp.pg70 import smp

FORCE_PER_AMP_N = 10.0  # grip force per ampere of motor current (assumed)
CONTACT_STIFFNESS_N_PER_MM = 10.0  # pads and cable together (assumed)
MOVING_CURRENT_A = 0.3  # current drawn while moving freely (assumed)
MAX_CURRENT_A = 3.0
DEFAULT_CURRENT_A = 0.5  # grip current when a move gives none: 5 N on the cable
REFERENCE_VELOCITY_MM_S = 40.0
REFERENCE_ACCELERATION_MM_S2 = 200.0
MAX_STEP_S = 1e-3
ARRIVAL_TOLERANCE_MM = 1e-3
BRAKING_MARGIN = 0.95


class MotionEnd(Enum):
    """How a motion ended (the module tells the host with an unsolicited message)."""

    REACHED = "reached"
    BLOCKED = "blocked"


@dataclass
class PG70Physics:
    """The state of one simulated PG70 and the rules that change it."""

    position_mm: float = 30.0  # where the fingers were left at power-off
    velocity_mm_s: float = 0.0
    referenced: bool = False
    error_code: int = 0
    object_width_mm: float | None = None  # the cable between the pads, None when there is nothing
    target_mm: float = 30.0
    max_velocity_mm_s: float = 0.0
    acceleration_mm_s2: float = 0.0
    current_limit_a: float = DEFAULT_CURRENT_A
    moving: bool = False
    move_end: bool = False
    position_reached: bool = False
    in_contact: bool = False
    referencing: bool = False
    time_s: float | None = None
    motion_ends: list[MotionEnd] = field(default_factory=list)  # not yet reported to the host

    # -- derived -------------------------------------------------------------
    @property
    def brake(self) -> bool:
        return not self.moving

    @property
    def current_a(self) -> float:
        if self.in_contact:
            return self.current_limit_a
        return MOVING_CURRENT_A if self.moving else 0.0

    @property
    def grip_force_n(self) -> float:
        """Force of the pads on the object, N (0 when not in contact)."""
        return self.force_limit_n if self.in_contact else 0.0

    @property
    def status(self) -> smp.Status:
        s = smp.Status(0)
        for flag, on in (
            (smp.Status.REFERENCED, self.referenced),
            (smp.Status.MOVING, self.moving),
            (smp.Status.ERROR, self.error_code != 0),
            (smp.Status.BRAKE, self.brake),
            (smp.Status.MOVE_END, self.move_end),
            (smp.Status.POSITION_REACHED, self.position_reached),
        ):
            if on:
                s |= flag
        return s

    @property
    def force_limit_n(self) -> float:
        """The force the pads press an object with once they touch it, N (the grip current's)."""
        return self.current_limit_a * FORCE_PER_AMP_N

    @property
    def closing(self) -> bool:
        return self.moving and self.target_mm < self.position_mm

    def stop_on_object(self, position_mm: float) -> bool:
        """A physics engine found the closing pads stopped by an object ``position_mm`` apart: block there.

        For a world that decides contact itself (sim_serial.physics_cell) instead of giving an
        object width. Returns whether a closing motion was blocked.
        """
        if not self.closing:
            return False
        self.position_mm = min(max(position_mm, 0.0), smp.POSITION_MAX_MM)
        self.object_width_mm = self.position_mm + self.force_limit_n / CONTACT_STIFFNESS_N_PER_MM
        self.in_contact = True
        self._halt()
        self.motion_ends.append(MotionEnd.BLOCKED)
        return True

    def pressed_at(self, position_mm: float) -> None:
        """While pressing an object, the pads are where the physics engine holds them (the encoder reads it)."""
        if self.in_contact and not self.moving:
            self.position_mm = min(max(position_mm, 0.0), smp.POSITION_MAX_MM)
            self.object_width_mm = self.position_mm + self.force_limit_n / CONTACT_STIFFNESS_N_PER_MM

    def _contact_position_mm(self) -> float | None:
        if self.object_width_mm is None:
            return None
        return max(self.object_width_mm - self.current_limit_a * FORCE_PER_AMP_N / CONTACT_STIFFNESS_N_PER_MM, 0.0)

    # -- commands (each returns an SMP error code, 0 when accepted) -------------
    def move(
        self,
        now_s: float,
        target_mm: float,
        velocity_mm_s: float,
        acceleration_mm_s2: float,
        current_a: float | None = None,
    ) -> int:
        """Start a move to ``target_mm``. The module answers at once; the motion runs on."""
        self.advance(now_s)
        if self.error_code:
            return self.error_code
        if not self.referenced:
            return smp.ERROR_NOT_REFERENCED
        if not (
            0.0 <= target_mm <= smp.POSITION_MAX_MM
            and 0.0 < velocity_mm_s <= smp.VELOCITY_MAX_MM_S
            and 0.0 < acceleration_mm_s2 <= smp.ACCELERATION_MAX_MM_S2
        ):
            return smp.ERROR_VALUE_OUT_OF_RANGE
        if current_a is not None and not 0.0 < current_a <= MAX_CURRENT_A:
            return smp.ERROR_VALUE_OUT_OF_RANGE
        if current_a is not None:
            self.current_limit_a = current_a
        self._start(target_mm, velocity_mm_s, acceleration_mm_s2)
        return 0

    def reference(self, now_s: float) -> int:
        self.advance(now_s)
        if self.error_code:
            return self.error_code
        self.referenced = False
        self.referencing = True
        self._start(smp.POSITION_MAX_MM, REFERENCE_VELOCITY_MM_S, REFERENCE_ACCELERATION_MM_S2)
        return 0

    def stop(self, now_s: float) -> int:
        """Brake to a halt at the current acceleration (a moving finger cannot stop in zero time)."""
        self.advance(now_s)
        if self.moving:
            a = max(self.acceleration_mm_s2, 1e-9)
            braking = math.copysign(self.velocity_mm_s**2 / (2.0 * a), self.velocity_mm_s)
            self.target_mm = min(max(self.position_mm + braking, 0.0), smp.POSITION_MAX_MM)
            self.referencing = False
        return 0

    def fast_stop(self, now_s: float) -> int:
        self.advance(now_s)
        self._halt()
        self.error_code = smp.ERROR_EMERGENCY_STOP
        return 0

    def acknowledge(self, now_s: float) -> int:
        self.advance(now_s)
        self.error_code = 0
        return 0

    def inject_error(self, now_s: float, code: int) -> None:
        """A fault such as 0xDE (current too high): the motion halts and the error latches."""
        self.advance(now_s)
        self._halt()
        self.error_code = code

    def estimated_time_s(self) -> float:
        """Time of the current move from rest with a trapezoidal profile, s."""
        d = abs(self.target_mm - self.position_mm)
        v, a = self.max_velocity_mm_s, self.acceleration_mm_s2
        if d == 0.0 or v <= 0.0 or a <= 0.0:
            return 0.0
        if d > v * v / a:
            return d / v + v / a
        return 2.0 * math.sqrt(d / a)

    # -- time --------------------------------------------------------------------
    def advance(self, now_s: float) -> None:
        """Integrate up to ``now_s``; how any motion ended is queued in :attr:`motion_ends`."""
        if self.time_s is None or now_s <= self.time_s:
            self.time_s = now_s if self.time_s is None else self.time_s
            return
        remaining_s = now_s - self.time_s
        self.time_s = now_s
        while self.moving and remaining_s > 0.0:
            h = min(MAX_STEP_S, remaining_s)
            remaining_s -= h
            end = self._step(h)
            if end is not None:
                self.motion_ends.append(end)

    def take_motion_ends(self) -> list[MotionEnd]:
        ends, self.motion_ends = self.motion_ends, []
        return ends

    def _step(self, h: float) -> MotionEnd | None:
        to_go = self.target_mm - self.position_mm
        a = self.acceleration_mm_s2
        # Braking planned at 95 % of the limit so the 1 ms steps can follow it without overshooting.
        wanted = math.copysign(min(self.max_velocity_mm_s, math.sqrt(2.0 * BRAKING_MARGIN * a * abs(to_go))), to_go)
        self.velocity_mm_s += min(max(wanted - self.velocity_mm_s, -a * h), a * h)
        new_position = self.position_mm + self.velocity_mm_s * h
        contact = self._contact_position_mm()
        if contact is not None and self.velocity_mm_s < 0.0 and new_position <= contact < self.position_mm + 1e-12:
            self.position_mm = contact
            self.in_contact = True
            self._halt()
            return MotionEnd.BLOCKED
        if contact is not None and new_position > contact + 1e-9:
            self.in_contact = False
        overshoot = (new_position - self.target_mm) * math.copysign(1.0, to_go) if to_go else 0.0
        if abs(self.target_mm - new_position) < ARRIVAL_TOLERANCE_MM or overshoot > 0.0:
            self.position_mm = self.target_mm
            self._halt()
            self.position_reached = True
            if self.referencing:
                self.referencing = False
                self.referenced = True
            return MotionEnd.REACHED
        self.position_mm = new_position
        return None

    def _start(self, target_mm: float, velocity_mm_s: float, acceleration_mm_s2: float) -> None:
        self.target_mm = target_mm
        self.max_velocity_mm_s = velocity_mm_s
        self.acceleration_mm_s2 = acceleration_mm_s2
        self.move_end = self.position_reached = False
        contact = self._contact_position_mm()
        if self.in_contact and contact is not None and target_mm <= self.position_mm:
            # Already pressing the cable and asked to close further: blocked at once.
            self.move_end = True
            self.motion_ends.append(MotionEnd.BLOCKED)
            return
        self.moving = True

    def _halt(self) -> None:
        self.velocity_mm_s = 0.0
        self.moving = False
        self.move_end = True
