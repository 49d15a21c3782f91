"""Byte codec of the REMODEL tactile link, shared by the driver and the virtual finger.

Two modes (full description in docs/tactile_protocol.md):

* **legacy**: the host writes one byte ``'a'`` (0x61); the finger answers
  exactly ``2 * rows * cols`` bytes, 12-bit counts low byte first, the top
  nibble of every high byte zero. No header, no checksum, no identifier.
* **framed**: every message, both ways, is one frame::

      A5 5A | type | addr | seq | len | payload (len bytes) | crc_hi crc_lo

  ``crc`` is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over
  ``type .. payload``, sent big-endian. ``addr`` is the finger index on the
  link (0xFF for all), ``seq`` is echoed by the reply so the host can match
  replies to requests.

Nothing here does I/O or reads a clock.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import numpy.typing as npt

from .errors import FrameDecodeError, InvalidValueError

SYNC = b"\xa5\x5a"
HEADER_SIZE = 6  # sync(2) type addr seq len
CRC_SIZE = 2
MAX_PAYLOAD = 255
BROADCAST = 0xFF
PROTOCOL_VERSION = 1

LEGACY_POLL = b"a"
"""The single byte a legacy host writes to ask for one sample."""

ADC_BITS = 12
ADC_FULL_SCALE_V = 3.3
ADC_MAX_COUNT = (1 << ADC_BITS) - 1
VOLTS_PER_COUNT = ADC_FULL_SCALE_V / (1 << ADC_BITS)
"""volts = counts * 3.3 / 4096, as in the related public driver."""

FINGER_ID_SIZE = 4  # "F001"


class FrameType(IntEnum):
    """Frame types. Host requests have the top bit clear, device replies set."""

    IDENTIFY = 0x01
    POLL = 0x02
    POLL_ALL = 0x03
    IDENTIFY_REPLY = 0x81
    SAMPLE = 0x82
    ERROR = 0xEE


class DeviceError(IntEnum):
    """Codes carried by an ERROR frame's one-byte payload."""

    UNKNOWN_TYPE = 0x01
    BAD_CRC = 0x02
    BAD_ADDRESS = 0x03
    BAD_LENGTH = 0x04


@dataclass(frozen=True)
class Frame:
    """One decoded framed message."""

    type: int
    addr: int
    seq: int
    payload: bytes


@dataclass(frozen=True)
class FingerInfo:
    """One finger as announced in an IDENTIFY reply."""

    finger_id: str
    rows: int = 5
    cols: int = 5

    @property
    def cell_count(self) -> int:
        return self.rows * self.cols


@dataclass(frozen=True)
class Sample:
    """Payload of a SAMPLE frame: the finger's running sample index and its counts."""

    sample_index: int
    counts: npt.NDArray[np.uint16]


class LegacyPoll:
    """Marker yielded by a device-side decoder for a bare legacy ``'a'`` byte."""

    __slots__ = ()

    def __repr__(self) -> str:
        return "LegacyPoll()"


LEGACY_POLL_EVENT = LegacyPoll()


def crc16(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value 0x29B1 for b"123456789")."""
    return binascii.crc_hqx(data, 0xFFFF)


def encode_frame(frame_type: int, addr: int, seq: int, payload: bytes = b"") -> bytes:
    """Serialise one frame. Raises ValueError on out-of-range fields."""
    if not (0 <= frame_type <= 0xFF and 0 <= addr <= 0xFF and 0 <= seq <= 0xFF):
        raise InvalidValueError(f"type, addr and seq must be bytes: {frame_type}, {addr}, {seq}")
    if len(payload) > MAX_PAYLOAD:
        raise InvalidValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = bytes((frame_type, addr, seq, len(payload))) + payload
    return SYNC + body + crc16(body).to_bytes(2, "big")


def decode_frame(data: bytes) -> Frame:
    """Decode exactly one frame. Raises FrameDecodeError if ``data`` is not one valid frame."""
    if len(data) < HEADER_SIZE + CRC_SIZE:
        raise FrameDecodeError(f"frame too short: {len(data)} bytes")
    if data[:2] != SYNC:
        raise FrameDecodeError(f"bad sync bytes {data[:2].hex()}")
    length = data[5]
    if len(data) != HEADER_SIZE + length + CRC_SIZE:
        raise FrameDecodeError(f"length byte says {length} payload bytes, frame has {len(data)} bytes")
    body = data[2 : HEADER_SIZE + length]
    expected = crc16(body)
    got = int.from_bytes(data[HEADER_SIZE + length :], "big")
    if expected != got:
        raise FrameDecodeError(f"CRC mismatch: computed {expected:04x}, frame says {got:04x}")
    return Frame(type=data[2], addr=data[3], seq=data[4], payload=bytes(data[HEADER_SIZE : HEADER_SIZE + length]))


class StreamDecoder:
    """Incremental decoder: feed it bytes as they arrive, get whole frames out.

    A frame with a bad CRC or an impossible length is counted in
    :attr:`bad_frames` and dropped; decoding resumes at the next sync, so one
    damaged byte never shifts later frames. Bytes outside any frame are
    counted in :attr:`discarded_bytes`. With ``accept_legacy_poll`` (device
    side) a bare ``'a'`` outside a frame is yielded as :data:`LEGACY_POLL_EVENT`.
    """

    def __init__(self, *, accept_legacy_poll: bool = False, max_buffer: int = 4096) -> None:
        self._buffer = bytearray()
        self._accept_legacy_poll = accept_legacy_poll
        self._max_buffer = max_buffer
        self.bad_frames = 0
        self.discarded_bytes = 0

    def reset(self) -> None:
        """Forget any partial frame (after a timeout or a reconnect)."""
        self.discarded_bytes += len(self._buffer)
        self._buffer.clear()

    def drop_partial(self) -> list[Frame | LegacyPoll]:
        """Give up the frame being waited for (the line went quiet inside it: a byte was lost, or its
        sync was fake): count it as bad, skip its sync, and decode what follows (a real frame may lie
        inside what it swallowed)."""
        if not self._buffer:
            return []
        self.bad_frames += 1
        del self._buffer[:1]
        self.discarded_bytes += 1
        return self.feed(b"")

    @property
    def pending(self) -> int:
        """Bytes held while waiting for the rest of a frame."""
        return len(self._buffer)

    def feed(self, data: bytes) -> list[Frame | LegacyPoll]:
        """Add bytes; return every complete item they finish, in order."""
        buf = self._buffer
        buf.extend(data)
        out: list[Frame | LegacyPoll] = []
        while buf:
            start = buf.find(SYNC)
            if start < 0:
                # Keep a trailing 0xA5: it may be the first half of a sync.
                keep = 1 if buf[-1] == SYNC[0] else 0
                self._skip(buf, len(buf) - keep, out)
                break
            if start > 0:
                self._skip(buf, start, out)
                continue
            if len(buf) < HEADER_SIZE:
                break
            total = HEADER_SIZE + buf[5] + CRC_SIZE
            if len(buf) < total:
                if len(buf) > self._max_buffer:  # cannot happen with len <= 255; defensive
                    self.bad_frames += 1
                    self._skip(buf, 1, out)
                    continue
                break
            body = bytes(buf[2 : HEADER_SIZE + buf[5]])
            if crc16(body) == int.from_bytes(buf[total - 2 : total], "big"):
                out.append(Frame(type=body[0], addr=body[1], seq=body[2], payload=body[4:]))
                del buf[:total]
            else:
                self.bad_frames += 1
                # Resynchronise one byte further: a later sync may be inside this one.
                del buf[:1]
                self.discarded_bytes += 1
        return out

    def _skip(self, buf: bytearray, count: int, out: list[Frame | LegacyPoll]) -> None:
        if self._accept_legacy_poll:
            polls = buf.count(LEGACY_POLL, 0, count)
            out.extend([LEGACY_POLL_EVENT] * polls)
            self.discarded_bytes += count - polls
        else:
            self.discarded_bytes += count
        del buf[:count]


# -- payloads ---------------------------------------------------------------


def encode_counts(counts: npt.ArrayLike) -> bytes:
    """12-bit counts to bytes, low byte first, as the legacy finger sends them."""
    values = np.asarray(counts)
    if values.size and (values.min() < 0 or values.max() > ADC_MAX_COUNT):
        raise InvalidValueError(f"counts must lie in 0..{ADC_MAX_COUNT}")
    return values.astype("<u2").tobytes()


def decode_counts(data: bytes, cell_count: int) -> npt.NDArray[np.uint16]:
    """Bytes (low byte first) to 12-bit counts. Raises FrameDecodeError on a wrong size or a set top nibble."""
    if len(data) != 2 * cell_count:
        raise FrameDecodeError(f"expected {2 * cell_count} data bytes, got {len(data)}")
    raw = np.frombuffer(data, dtype="<u2")
    if np.any(raw > ADC_MAX_COUNT):
        bad = int(np.argmax(raw > ADC_MAX_COUNT))
        raise FrameDecodeError(f"cell {bad + 1}: high byte {data[2 * bad + 1]:#04x} has its top nibble set")
    return raw.astype(np.uint16)


def counts_to_volts(counts: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """ADC counts to volts (counts * 3.3 / 4096)."""
    return (np.asarray(counts, dtype=np.float32) * np.float32(VOLTS_PER_COUNT)).astype(np.float32)


def volts_to_counts(volts: npt.ArrayLike) -> npt.NDArray[np.uint16]:
    """Volts to ADC counts, rounded and clipped to 0..4095 (the ADC's quantisation and saturation)."""
    counts = np.rint(np.asarray(volts, dtype=np.float64) / VOLTS_PER_COUNT)
    return np.clip(counts, 0, ADC_MAX_COUNT).astype(np.uint16)


def encode_sample(sample_index: int, counts: npt.ArrayLike) -> bytes:
    """SAMPLE payload: uint16 sample index (little-endian, wraps) + counts."""
    return struct.pack("<H", sample_index & 0xFFFF) + encode_counts(counts)


def decode_sample(payload: bytes, cell_count: int) -> Sample:
    """Parse a SAMPLE payload. Raises FrameDecodeError."""
    if len(payload) != 2 + 2 * cell_count:
        raise FrameDecodeError(f"SAMPLE payload of {len(payload)} bytes, expected {2 + 2 * cell_count}")
    (index,) = struct.unpack_from("<H", payload)
    return Sample(sample_index=index, counts=decode_counts(payload[2:], cell_count))


def encode_identify_reply(fingers: list[FingerInfo]) -> bytes:
    """IDENTIFY_REPLY payload: version, count, then per finger 4 ASCII id bytes, rows, cols."""
    parts = [bytes((PROTOCOL_VERSION, len(fingers)))]
    for finger in fingers:
        raw_id = finger.finger_id.encode("ascii")
        if len(raw_id) != FINGER_ID_SIZE:
            raise InvalidValueError(f"finger id must be {FINGER_ID_SIZE} ASCII characters: {finger.finger_id!r}")
        parts.append(raw_id + bytes((finger.rows, finger.cols)))
    payload = b"".join(parts)
    if len(payload) > MAX_PAYLOAD:
        raise InvalidValueError(f"too many fingers for one IDENTIFY reply: {len(fingers)}")
    return payload


def decode_identify_reply(payload: bytes) -> list[FingerInfo]:
    """Parse an IDENTIFY_REPLY payload. Raises FrameDecodeError."""
    if len(payload) < 2:
        raise FrameDecodeError("IDENTIFY reply too short")
    version, count = payload[0], payload[1]
    if version != PROTOCOL_VERSION:
        raise FrameDecodeError(f"unsupported protocol version {version}")
    entry = FINGER_ID_SIZE + 2
    if len(payload) != 2 + count * entry:
        raise FrameDecodeError(f"IDENTIFY reply announces {count} fingers in {len(payload)} bytes")
    fingers = []
    for k in range(count):
        chunk = payload[2 + k * entry : 2 + (k + 1) * entry]
        try:
            finger_id = chunk[:FINGER_ID_SIZE].decode("ascii")
        except UnicodeDecodeError as exc:
            raise FrameDecodeError(f"finger {k}: id is not ASCII") from exc
        if not finger_id.isprintable():
            raise FrameDecodeError(f"finger {k}: id {finger_id!r} is not printable")
        rows, cols = chunk[FINGER_ID_SIZE], chunk[FINGER_ID_SIZE + 1]
        if rows == 0 or cols == 0 or 2 + 2 * rows * cols > MAX_PAYLOAD:
            raise FrameDecodeError(f"finger {finger_id}: impossible pad size {rows}x{cols}")
        fingers.append(FingerInfo(finger_id, rows, cols))
    return fingers


def legacy_reply_size(cell_count: int = 25) -> int:
    """Bytes of one legacy reply (50 for a 5x5 pad)."""
    return 2 * cell_count
