"""A virtual Schunk PG70 on a real pseudo-terminal, speaking SMP byte for byte.

The protocol logic (:meth:`VirtualPG70.handle_bytes`, :meth:`VirtualPG70.tick`)
is pure of I/O and takes the time it acts at; :class:`~sim_serial.pty_device.PtyDevice`
serves it on the pty and injects faults. The module answers every request at
once (its commands do not block) and sends CMD_POS_REACHED or CMD_MOVE_BLOCKED
on its own when a motion ends, as the real module does; GET_STATE with a
period > 0 makes it send its state periodically until a GET_STATE with period 0.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from remodel_grasp.errors import SmpError
from remodel_grasp.pg70 import smp

from .errors import DeviceConfigError
from .pg70_physics import MotionEnd, PG70Physics
from .pty_device import PtyDevice

C = smp.Command


@dataclass
class PG70DeviceStats:
    requests: int = 0
    error_replies: int = 0
    ignored_frames: int = 0  # addressed to another module, or not from a master


class VirtualPG70(PtyDevice):
    """One PG70 (``module_id``) on the pty at ``port_path``."""

    tick_period_s = 0.005  # motion ends are reported within 5 ms

    def __init__(
        self, port_path: str, module_id: int = smp.DEFAULT_MODULE_ID, physics: PG70Physics | None = None, seed: int = 0
    ) -> None:
        if not 0 <= module_id <= 0xFF:
            raise DeviceConfigError("module_id", f"{module_id} does not fit a byte")
        super().__init__(port_path, fault_seed=seed + 29)
        self.module_id = module_id
        self.physics = physics or PG70Physics()
        self.stats = PG70DeviceStats()
        self._decoder = smp.StreamDecoder(accept_headers=(smp.HEADER_MASTER,))
        self.faults.fake_sync = bytes((smp.HEADER_REPLY, module_id))  # a reply's start, for fake_sync_prob
        self._state_period_s = 0.0
        self._state_mode = smp.StateMode.POSITION
        self._next_state_s = 0.0

    @property
    def decoder_stats(self) -> smp.DecoderStats:
        return self._decoder.stats

    # -- world side ------------------------------------------------------------
    def set_object_width(self, width_mm: float | None) -> None:
        """Put a cable of this width between the pads (None: take it away)."""
        if width_mm is not None and not 0.0 < width_mm <= smp.POSITION_MAX_MM:
            raise DeviceConfigError("object_width_mm", f"{width_mm} is outside (0, {smp.POSITION_MAX_MM}] mm")
        with self._lock:
            self.physics.object_width_mm = width_mm
            if width_mm is None:
                self.physics.in_contact = False

    def opening_mm(self, now_s: float) -> float:
        """Finger opening at ``now_s``, mm."""
        with self._lock:
            self.physics.advance(now_s)
            return self.physics.position_mm

    def grip_force_n(self, now_s: float) -> float:
        """Force of the pads on the object at ``now_s``, N (0 when not in contact)."""
        with self._lock:
            self.physics.advance(now_s)  # motion ends found here stay queued for tick() to report
            return self.physics.grip_force_n

    def jaw_command(self, now_s: float) -> tuple[float, float, bool]:
        """For a physics engine: the opening the drive holds at ``now_s`` (mm), its grip force (N), and
        whether it is pressing an object (then the pads push with that force wherever the object is)."""
        with self._lock:
            self.physics.advance(now_s)
            return self.physics.position_mm, self.physics.force_limit_n, self.physics.in_contact

    def stop_on_object(self, position_mm: float, now_s: float) -> bool:
        """The engine found the closing pads stopped ``position_mm`` apart: the motion ends blocked there."""
        with self._lock:
            self.physics.advance(now_s)
            return self.physics.stop_on_object(position_mm)

    def pressed_at(self, position_mm: float, now_s: float) -> None:
        """The engine holds the pressing pads ``position_mm`` apart (the cable moved, or gave)."""
        with self._lock:
            self.physics.advance(now_s)
            self.physics.pressed_at(position_mm)

    def release_object(self) -> None:
        """The engine found nothing between the pads: no object width is left for the next closing."""
        with self._lock:
            if not self.physics.in_contact:
                self.physics.object_width_mm = None

    def inject_error(self, code: int, now_s: float) -> None:
        with self._lock:
            self.physics.inject_error(now_s, code)

    # -- protocol ----------------------------------------------------------------
    def handle_bytes(self, data: bytes, now_s: float) -> list[bytes]:
        with self._lock:
            replies: list[bytes] = []
            for message in self._decoder.feed(data):
                if message.module_id != self.module_id:
                    self.stats.ignored_frames += 1
                    continue
                self.stats.requests += 1
                replies.append(self._answer(message, now_s))
            return replies

    def tick(self, now_s: float) -> list[bytes]:
        with self._lock:
            physics = self.physics
            physics.advance(now_s)
            out = [
                self._reply(
                    C.POS_REACHED if end is MotionEnd.REACHED else C.MOVE_BLOCKED,
                    smp.encode_floats(physics.position_mm),
                )
                for end in physics.take_motion_ends()
            ]
            if self._state_period_s > 0.0 and now_s >= self._next_state_s:
                self._next_state_s = now_s + self._state_period_s
                out.append(self._reply(C.GET_STATE, self._state_data(self._state_mode)))
            return out

    def _reply(self, command: int, data: bytes = b"") -> bytes:
        return smp.encode(smp.HEADER_REPLY, self.module_id, command, data)

    def _error(self, code: int) -> bytes:
        self.stats.error_replies += 1
        return smp.encode(smp.HEADER_ERROR, self.module_id, C.ERROR, bytes((code,)))

    def _state_data(self, mode: smp.StateMode) -> bytes:
        p = self.physics
        return smp.encode_state_data(mode, p.position_mm, p.velocity_mm_s, p.current_a, p.status, p.error_code)

    def _answer(self, message: smp.Message, now_s: float) -> bytes:
        p, cmd, data = self.physics, message.command, message.data
        try:
            if cmd == C.GET_STATE:
                (period_s,) = smp.decode_floats(data, 1)
                mode = smp.StateMode(data[4] & 0x07) if len(data) > 4 else smp.StateMode.POSITION
                p.advance(now_s)
                self._state_period_s, self._state_mode = max(period_s, 0.0), mode
                self._next_state_s = now_s + self._state_period_s
                return self._reply(C.GET_STATE, self._state_data(mode))
            if cmd in (C.MOVE_POS, C.MOVE_POS_REL):
                count = len(data) // 4
                if count < 1 or len(data) % 4:
                    return self._error(smp.ERROR_VALUE_OUT_OF_RANGE)
                values = smp.decode_floats(data, count)
                target = values[0] + (p.position_mm if cmd == C.MOVE_POS_REL else 0.0)
                velocity = values[1] if count > 1 else p.max_velocity_mm_s or smp.VELOCITY_MAX_MM_S / 2
                acceleration = values[2] if count > 2 else p.acceleration_mm_s2 or smp.ACCELERATION_MAX_MM_S2 / 2
                current = values[3] if count > 3 else None
                code = p.move(now_s, target, velocity, acceleration, current)
                return self._error(code) if code else self._reply(cmd, smp.encode_floats(p.estimated_time_s()))
            simple = {C.REFERENCE: p.reference, C.STOP: p.stop, C.FAST_STOP: p.fast_stop, C.ACK: p.acknowledge}
            if cmd in simple:
                code = simple[C(cmd)](now_s)
                return self._error(code) if code else self._reply(cmd, smp.OK_REPLY)
        except (SmpError, struct.error, ValueError):
            return self._error(smp.ERROR_VALUE_OUT_OF_RANGE)
        return self._error(smp.ERROR_UNKNOWN_COMMAND)
