"""Schunk Motion Protocol (SMP) over serial: frames, CRC-16 and the PG70 commands.

Pure functions and a stream decoder, no I/O and no rclpy: both the driver
(:mod:`remodel_grasp.pg70.driver`) and the virtual PG70 (:mod:`sim_serial.pg70_device`)
speak through this module, so the bytes on the wire are defined in one place.

Frame: ``[header][module id][D-len][cmd][data...][crc lo][crc hi]``, where
header is 0x05 from the master, 0x07 for a normal reply and 0x03 for an error
reply, D-len counts the command byte plus the data, floats are IEEE-754 little
endian, and the CRC is CRC-16/ARC over every byte from the header through the
data (facts: ``shared/reference/devices.md``).
"""

from __future__ import annotations

import enum
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field

from ..errors import SmpError

HEADER_MASTER = 0x05
HEADER_REPLY = 0x07
HEADER_ERROR = 0x03
HEADERS = (HEADER_MASTER, HEADER_REPLY, HEADER_ERROR)
DEFAULT_MODULE_ID = 12
MAX_DLEN = 64  # longer than any PG70 message; a larger D-len byte means we are out of sync

OK_REPLY = b"OK"

# PG70 limits used by the ROS 1 driver (devices.md).
POSITION_MAX_MM = 69.0
VELOCITY_MAX_MM_S = 83.0
ACCELERATION_MAX_MM_S2 = 320.0


class Command(enum.IntEnum):
    """SMP command codes used by the PG70."""

    FAST_STOP = 0x90
    STOP = 0x91
    REFERENCE = 0x92
    POS_REACHED = 0x94  # sent by the module when a motion ends at its target
    GET_STATE = 0x95
    GET_DETAILED_ERROR_INFO = 0x96
    MOVE_BLOCKED = 0x93  # sent by the module when a motion ends against an obstacle (a grasped cable)
    ACK = 0x8B
    GET_CONFIG = 0x80
    SET_CONFIG = 0x81
    ERROR = 0x88  # an error reply's command byte: 0x88 error, 0x89 warning, 0x8A info
    WARNING = 0x89
    INFO = 0x8A
    SET_TARGET_VEL = 0xA0
    SET_TARGET_ACC = 0xA1
    SET_TARGET_JERK = 0xA2
    SET_TARGET_CUR = 0xA3
    SET_TARGET_TIME = 0xA4
    MOVE_POS = 0xB0
    MOVE_POS_TIME = 0xB1
    MOVE_POS_REL = 0xB8


class StateMode(enum.IntFlag):
    """What GET_STATE reports, in this order, before the status and error bytes."""

    POSITION = 0x01
    VELOCITY = 0x02
    CURRENT = 0x04


class Status(enum.IntFlag):
    """The status byte of GET_STATE, bit 0 to 7."""

    REFERENCED = 0x01
    MOVING = 0x02
    PROGRAM_MODE = 0x04
    WARNING = 0x08
    ERROR = 0x10
    BRAKE = 0x20
    MOVE_END = 0x40
    POSITION_REACHED = 0x80


# Error codes (devices.md lists these ranges; texts for the ones it names, plus
# the info codes a driver meets in normal use).
ERROR_TEXT: dict[int, str] = {
    0x04: "no rights (command refused in this state)",
    0x05: "unknown command",
    0x06: "command failed",
    0x07: "module not referenced: call reference first",
    0x19: "checksum error in the request",
    0x1D: "value out of range",
    0xC8: "wrong ramp type",
    0xD5: "soft limit low",
    0xD6: "soft limit high",
    0xD9: "emergency stop: acknowledge to clear",
    0xDE: "current too high: acknowledge to clear",
    0xE2: "hard limit low",
    0xE3: "hard limit high",
    0xE4: "too fast",
}
ERROR_NOT_REFERENCED = 0x07
ERROR_VALUE_OUT_OF_RANGE = 0x1D
ERROR_UNKNOWN_COMMAND = 0x05
ERROR_NO_RIGHTS = 0x04
ERROR_EMERGENCY_STOP = 0xD9
ERROR_CURRENT_TOO_HIGH = 0xDE


def error_text(code: int) -> str:
    """Human-readable text of an SMP error code."""
    return ERROR_TEXT.get(code, f"SMP error 0x{code:02X}")


def crc16_arc(data: bytes) -> int:
    """CRC-16/ARC: reflected polynomial 0xA001, init 0, no final xor ("123456789" gives 0xBB3D)."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


@dataclass(frozen=True)
class Message:
    """One decoded SMP frame."""

    header: int
    module_id: int
    command: int
    data: bytes = b""

    @property
    def is_error(self) -> bool:
        return self.header == HEADER_ERROR

    @property
    def error_code(self) -> int:
        """The error code of an error reply (0 for other messages)."""
        return self.data[0] if self.is_error and self.data else 0


def encode(header: int, module_id: int, command: int, data: bytes = b"") -> bytes:
    """One frame with its CRC, low byte first."""
    if header not in HEADERS:
        raise SmpError(f"header 0x{header:02X} is none of 0x05, 0x07, 0x03")
    if not 0 <= module_id <= 0xFF or not 0 <= command <= 0xFF:
        raise SmpError(f"module id {module_id} or command {command} does not fit a byte")
    if len(data) + 1 > MAX_DLEN:
        raise SmpError(f"{len(data)} data bytes exceed the frame limit")
    body = bytes((header, module_id, len(data) + 1, command)) + data
    return body + struct.pack("<H", crc16_arc(body))


def encode_request(module_id: int, command: int, data: bytes = b"") -> bytes:
    return encode(HEADER_MASTER, module_id, command, data)


def encode_floats(*values: float) -> bytes:
    return struct.pack(f"<{len(values)}f", *values)


def decode_floats(data: bytes, count: int) -> tuple[float, ...]:
    if len(data) < 4 * count:
        raise SmpError(f"{len(data)} bytes hold fewer than {count} floats")
    return struct.unpack_from(f"<{count}f", data)


def move_pos_request(module_id: int, position_mm: float, velocity_mm_s: float, acceleration_mm_s2: float) -> bytes:
    """MOVE_POS with position, velocity and acceleration as floats (never truncated to int)."""
    return encode_request(module_id, Command.MOVE_POS, encode_floats(position_mm, velocity_mm_s, acceleration_mm_s2))


def get_state_request(module_id: int, period_s: float = 0.0, mode: StateMode = StateMode.POSITION) -> bytes:
    """GET_STATE once (period 0) reporting the quantities in ``mode``."""
    return encode_request(module_id, Command.GET_STATE, encode_floats(period_s) + bytes((int(mode),)))


@dataclass(frozen=True)
class StateReply:
    """A decoded GET_STATE reply. Quantities not requested are None."""

    position_mm: float | None
    velocity_mm_s: float | None
    current_a: float | None
    status: Status
    error_code: int


def encode_state_data(
    mode: StateMode, position_mm: float, velocity_mm_s: float, current_a: float, status: int, error_code: int
) -> bytes:
    values = [v for flag, v in zip(StateMode, (position_mm, velocity_mm_s, current_a), strict=True) if flag & mode]
    return encode_floats(*values) + bytes((status & 0xFF, error_code & 0xFF))


def decode_state_data(data: bytes, mode: StateMode) -> StateReply:
    """The data of a GET_STATE reply, for a request made with ``mode``."""
    flags = [flag for flag in StateMode if flag & mode]
    if len(data) != 4 * len(flags) + 2:
        raise SmpError(f"GET_STATE reply of {len(data)} data bytes, expected {4 * len(flags) + 2} for mode {mode!r}")
    values = dict(zip(flags, decode_floats(data, len(flags)), strict=True))
    return StateReply(
        position_mm=values.get(StateMode.POSITION),
        velocity_mm_s=values.get(StateMode.VELOCITY),
        current_a=values.get(StateMode.CURRENT),
        status=Status(data[-2]),
        error_code=data[-1],
    )


@dataclass
class DecoderStats:
    frames: int = 0
    crc_errors: int = 0
    bytes_skipped: int = 0  # bytes dropped while looking for a frame start


@dataclass
class StreamDecoder:
    """Cuts a byte stream into CRC-checked messages.

    A frame whose CRC does not match is counted and dropped; the decoder then
    resynchronises one byte after the bad frame's start, so a corrupted length
    byte cannot swallow the good frames behind it.
    """

    accept_headers: tuple[int, ...] = HEADERS
    stats: DecoderStats = field(default_factory=DecoderStats)
    _buffer: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> Iterator[Message]:
        self._buffer.extend(data)
        buf = self._buffer
        while True:
            start = next((i for i, b in enumerate(buf) if b in self.accept_headers), len(buf))
            if start:
                self.stats.bytes_skipped += start
                del buf[:start]
            if len(buf) < 3:
                return
            dlen = buf[2]
            if not 1 <= dlen <= MAX_DLEN:
                self.stats.bytes_skipped += 1
                del buf[:1]
                continue
            total = 3 + dlen + 2
            if len(buf) < total:
                return
            body = bytes(buf[: 3 + dlen])
            (crc,) = struct.unpack_from("<H", buf, 3 + dlen)
            if crc != crc16_arc(body):
                self.stats.crc_errors += 1
                del buf[:1]
                continue
            del buf[:total]
            self.stats.frames += 1
            yield Message(header=body[0], module_id=body[1], command=body[3], data=body[4:])

    @property
    def pending(self) -> int:
        """Bytes held back as the start of a frame not yet complete."""
        return len(self._buffer)

    def clear(self) -> None:
        self._buffer.clear()
