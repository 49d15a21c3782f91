"""Host side of a Schunk PG70 over SMP: commands, replies, state. No rclpy here.

The port sits behind :class:`remodel_tactile.link.Transport` (a pyserial port,
a pseudo-terminal, ``loop://``) and the clock is passed in. Every reply's CRC
is checked by :class:`~remodel_grasp.pg70.smp.StreamDecoder`; a corrupt reply is
counted and never used, and an idempotent command is sent again. No call
waits for a motion: ``move_position`` returns once the module has accepted
the goal, and the motion's end shows in later states and in
:attr:`PG70Driver.last_motion_end`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

from remodel_common.errors import SerialLinkError
from remodel_common.serial_transport import Transport

from remodel_grasp.errors import (
    GripperLinkError,
    GripperRejectedError,
    GripperRequestError,
    GripperTimeoutError,
    SmpError,
)

from . import smp

Clock = Callable[[], float]
STATE_ALL = smp.StateMode.POSITION | smp.StateMode.VELOCITY | smp.StateMode.CURRENT
_EVENTS = (smp.Command.POS_REACHED, smp.Command.MOVE_BLOCKED)


@dataclass
class PG70Stats:
    commands: int = 0
    replies: int = 0
    retries: int = 0
    timeouts: int = 0
    error_replies: int = 0
    motion_events: int = 0  # POS_REACHED / MOVE_BLOCKED received
    foreign_frames: int = 0  # valid frames from another module id, or master frames (echo)

    def as_dict(self, decoder: smp.DecoderStats) -> dict[str, int]:
        return {**self.__dict__, "corrupt_replies": decoder.crc_errors, "bytes_skipped": decoder.bytes_skipped}


@dataclass(frozen=True)
class MotionEnd:
    """An unsolicited end-of-motion message: reached the target, or blocked (an object between the fingers)."""

    blocked: bool
    position_mm: float
    time_s: float


class PG70Driver:
    """One PG70 module on a transport. Thread-safe: one command on the wire at a time."""

    def __init__(
        self,
        transport: Transport,
        clock: Clock,
        module_id: int = smp.DEFAULT_MODULE_ID,
        reply_timeout_s: float = 0.2,
        retries: int = 3,
        inter_byte_timeout_s: float = 0.02,
    ) -> None:
        """``inter_byte_timeout_s``: silence inside a frame after which it counts as corrupt (at 9600 baud a
        byte takes about 1 ms, so 20 ms is a long pause)."""
        if not 0 <= module_id <= 0xFF:
            raise GripperRequestError(f"module id {module_id} does not fit a byte")
        self.transport = transport
        self.clock = clock
        self.module_id = module_id
        self.reply_timeout_s = reply_timeout_s
        self.retries = retries
        self.inter_byte_timeout_s = inter_byte_timeout_s
        self.stats = PG70Stats()
        self.decoder = smp.StreamDecoder(accept_headers=(smp.HEADER_REPLY, smp.HEADER_ERROR, smp.HEADER_MASTER))
        self.last_motion_end: MotionEnd | None = None
        self._lock = threading.Lock()

    # -- commands ------------------------------------------------------------------
    def reference(self) -> None:
        """Start referencing (homing); the module references on its own and reports the end."""
        self.request(smp.Command.REFERENCE)

    def stop(self) -> None:
        self.request(smp.Command.STOP)

    def fast_stop(self) -> None:
        """Emergency stop: latches error 0xD9 on the module until :meth:`acknowledge`."""
        self.request(smp.Command.FAST_STOP)

    def acknowledge(self) -> None:
        """Clear a latched error (CMD_ACK)."""
        self.request(smp.Command.ACK)

    def move_position(self, position_mm: float, velocity_mm_s: float, acceleration_mm_s2: float) -> float:
        """Start a move to an opening; returns the module's estimated motion time, s (0 if it gave none).

        Raises GripperRequestError before sending anything when a value is outside the PG70's limits.
        """
        checks = (
            ("position_mm", position_mm, 0.0, smp.POSITION_MAX_MM, True),
            ("velocity_mm_s", velocity_mm_s, 0.0, smp.VELOCITY_MAX_MM_S, False),
            ("acceleration_mm_s2", acceleration_mm_s2, 0.0, smp.ACCELERATION_MAX_MM_S2, False),
        )
        for name, value, low, high, low_inclusive in checks:
            if not (low <= value <= high if low_inclusive else low < value <= high):
                bound = "[" if low_inclusive else "("
                raise GripperRequestError(f"{name} = {value} is outside {bound}{low:g}, {high:g}]")
        self.last_motion_end = None
        reply = self.request(smp.Command.MOVE_POS, smp.encode_floats(position_mm, velocity_mm_s, acceleration_mm_s2))
        return smp.decode_floats(reply.data, 1)[0] if len(reply.data) == 4 else 0.0

    def read_state(self, mode: smp.StateMode = STATE_ALL) -> smp.StateReply:
        """One GET_STATE (period 0): the requested quantities, the status byte and the error byte."""
        reply = self.request(smp.Command.GET_STATE, smp.encode_floats(0.0) + bytes((int(mode),)))
        try:
            return smp.decode_state_data(reply.data, mode)
        except SmpError as exc:
            raise GripperTimeoutError(f"malformed GET_STATE reply: {exc}") from exc

    # -- the exchange ----------------------------------------------------------------
    def request(self, command: int, data: bytes = b"", retry: bool = True) -> smp.Message:
        """Send one command and wait for its reply; error replies raise GripperRejectedError."""
        frame = smp.encode_request(self.module_id, command, data)
        attempts = 1 + (self.retries if retry else 0)
        corrupt_before = self.decoder.stats.crc_errors
        with self._lock:
            for attempt in range(attempts):
                if attempt:
                    self.stats.retries += 1
                self._drain()
                self._write(frame)
                self.stats.commands += 1
                reply = self._await_reply(command)
                if reply is None:
                    continue
                if reply.is_error:
                    self.stats.error_replies += 1
                    raise GripperRejectedError(command, reply.error_code, smp.error_text(reply.error_code))
                return reply
        self.stats.timeouts += 1
        corrupt = self.decoder.stats.crc_errors - corrupt_before
        raise GripperTimeoutError(
            f"no valid reply to command 0x{command:02X} from module {self.module_id} after {attempts} tries "
            f"({corrupt} corrupt replies): check the port, baud rate and module id",
            corrupt_replies=corrupt,
        )

    def _write(self, frame: bytes) -> None:
        try:
            self.transport.write(frame)
        except SerialLinkError as exc:
            raise GripperLinkError(str(exc)) from exc

    def _read(self, timeout_s: float) -> bytes:
        try:
            return bytes(self.transport.read(timeout_s))
        except SerialLinkError as exc:
            raise GripperLinkError(str(exc)) from exc

    def _drain(self) -> None:
        """Take in what arrived between commands (motion events, late replies) before a new request."""
        for message in self.decoder.feed(self._read(0.0)):
            self._classify(message)
        self.decoder.clear()

    def _await_reply(self, command: int) -> smp.Message | None:
        """The reply to ``command``, or None when none valid came (timeout, or a corrupt reply)."""
        deadline = self.clock() + self.reply_timeout_s
        while (remaining := deadline - self.clock()) > 0.0:
            corrupt_before = self.decoder.stats.crc_errors
            data = self._read(min(remaining, self.inter_byte_timeout_s))
            if not data and self.decoder.pending:
                # A frame started and then the line went quiet: a damaged length byte promised
                # more bytes than came. Count it as corrupt and ask again.
                self.decoder.stats.crc_errors += 1
                self.decoder.clear()
                return None
            for message in self.decoder.feed(data):
                if self._classify(message) and (message.command == command or message.is_error):
                    self.stats.replies += 1
                    return message
            if self.decoder.stats.crc_errors > corrupt_before:
                return None  # the reply was damaged: ask again at once rather than wait out the timeout
        return None

    def _classify(self, message: smp.Message) -> bool:
        """True for a reply from our module; events are recorded, foreign frames counted."""
        if message.module_id != self.module_id or message.header == smp.HEADER_MASTER:
            self.stats.foreign_frames += 1
            return False
        if message.header == smp.HEADER_REPLY and message.command in _EVENTS:
            self.stats.motion_events += 1
            position = smp.decode_floats(message.data, 1)[0] if len(message.data) >= 4 else float("nan")
            self.last_motion_end = MotionEnd(message.command == smp.Command.MOVE_BLOCKED, position, self.clock())
            return False
        return True

    def close(self) -> None:
        self.transport.close()
