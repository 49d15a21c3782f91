"""A virtual tactile-finger board: one or more fingers on one serial link.

The device logic (:meth:`VirtualTactileDevice.handle_bytes`) is a pure
function of the bytes received and the device state; the I/O thread and the
faults for tests (dropped bytes, flipped bits, garbage, a stall, unplug/replug)
come from :class:`~sim_serial.pty_device.PtyDevice`.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from remodel_tactile.layout import DEFAULT_LAYOUT, PadLayout

from remodel_tactile import protocol as proto

from .errors import DeviceConfigError
from .finger_mechanics import FingerModel, make_finger_model
from .pty_device import PtyDevice
from .tactile_physics import NO_CONTACT, SiliconeModel, WireContact

FRAMED = "framed"
LEGACY = "legacy"


@dataclass
class DeviceStats:
    requests: int = 0
    legacy_polls: int = 0
    samples_sent: int = 0
    bad_requests: int = 0  # request frames with a bad CRC (answered with ERROR 02)


def checkable_last_count(first_counts: npt.ArrayLike) -> int:
    """The last cell of a checkable sample: a mix of the others that any one changed bit alters."""
    values = np.asarray(first_counts, dtype=np.int64)
    weights = np.arange(1, len(values) + 1, dtype=np.int64) * 2 + 1  # odd: a flip of bit b moves it
    return int((values @ weights) % (proto.ADC_MAX_COUNT + 1))


def checkable_pattern_holds(counts: npt.ArrayLike) -> bool:
    """Whether a sample of a ``checkable`` device arrived as it was sent (a frame damaged anywhere fails,
    but for damage that happens to keep the mix: about one in 4096)."""
    values = np.asarray(counts, dtype=np.int64)
    return bool(values[-1] == checkable_last_count(values[:-1]))


class VirtualFinger:
    """One finger of the board: its physics, its current contact, its sample counter."""

    def __init__(self, finger_id: str, physics: FingerModel, contact: WireContact = NO_CONTACT) -> None:
        if len(finger_id) != proto.FINGER_ID_SIZE or not finger_id.isascii():
            raise DeviceConfigError("finger_ids", f"'{finger_id}' is not 4 ASCII characters such as F001")
        self.finger_id = finger_id
        self.physics = physics
        self.contact = contact.validated()
        self.sample_index = 0
        self.noise_key: list[int] = [0]  # set by the device: see VirtualTactileDevice.repeatable_noise

    @property
    def info(self) -> proto.FingerInfo:
        layout = self.physics.layout
        return proto.FingerInfo(self.finger_id, layout.rows, layout.cols)


class VirtualTactileDevice(PtyDevice):
    """A board with ``finger_ids`` on one pty at ``port_path``."""

    def __init__(
        self,
        port_path: str,
        finger_ids: list[str],
        mode: str = FRAMED,
        seed: int = 0,
        layout: PadLayout = DEFAULT_LAYOUT,
        silicone: SiliconeModel | None = None,
        contact: WireContact = NO_CONTACT,
        record_sent: int = 0,
        finger_model: str = "profile",
    ) -> None:
        """``record_sent`` > 0 keeps that many sent samples in :attr:`sent` (for tests and benchmarks).
        ``finger_model``: ``profile`` (:class:`FingerPhysics`, with ``silicone``) or a mechanical preset
        of :mod:`sim_serial.finger_mechanics`."""
        if mode not in (FRAMED, LEGACY):
            raise DeviceConfigError("protocol", f"'{mode}' is neither '{FRAMED}' nor '{LEGACY}'")
        if not finger_ids:
            raise DeviceConfigError("finger_ids", "a device needs at least one finger")
        if len(set(finger_ids)) != len(finger_ids):
            raise DeviceConfigError("finger_ids", f"duplicate IDs in {finger_ids}")
        if mode == LEGACY and len(finger_ids) != 1:
            raise DeviceConfigError("finger_ids", "a legacy device carries exactly one finger")
        super().__init__(port_path, fault_seed=seed + 13)
        self.mode = mode
        self.finger_model = finger_model
        self.fingers = [
            VirtualFinger(fid, make_finger_model(finger_model, layout, seed * 1009 + k, silicone), contact)
            for k, fid in enumerate(finger_ids)
        ]
        self.stats = DeviceStats()
        self.seed = seed
        # True: each contact gets one noise draw, repeated in every sample (a fixed-pattern error fixed by
        # the seed and the contact) instead of fresh noise per sample, so that a run repeats exactly.
        self.repeatable_noise = False
        self._noise_rng = np.random.default_rng(seed + 7)
        for k, finger in enumerate(self.fingers):
            finger.noise_key = [seed + 7, k, int(finger.contact.in_contact), 0, 0, 0]
        self._decoder = proto.StreamDecoder(accept_legacy_poll=True)
        self.faults.fake_sync = proto.SYNC
        # True: every sample carries a checkable pattern (see checkable_pattern_holds), so that a receiver
        # can tell any published frame that is not what was sent, without a record (bench/tactile_soak.py).
        self.checkable = False
        # (finger_id, sample_index) -> counts as sent, before any injected fault.
        self.sent: collections.OrderedDict[tuple[str, int], np.ndarray] = collections.OrderedDict()
        self._record_sent = record_sent

    # -- state --------------------------------------------------------------
    def finger(self, finger_id: str) -> VirtualFinger:
        for finger in self.fingers:
            if finger.finger_id == finger_id:
                return finger
        raise DeviceConfigError("finger_id", f"no finger '{finger_id}' on this device")

    def set_contact(self, contact: WireContact, finger_id: str | None = None) -> None:
        """Change the wire on one finger (or on all when ``finger_id`` is None), at run time."""
        contact = contact.validated()
        targets = self.fingers if not finger_id else [self.finger(finger_id)]
        for finger in targets:
            finger.contact = contact  # one reference swap: atomic for the I/O thread
        for finger in targets:
            key = [round(abs(v) * 1e6) for v in (contact.offset_mm, contact.angle_rad, contact.force_n)]
            finger.noise_key = [self.seed + 7, self.fingers.index(finger), int(contact.in_contact), *key]

    def sent_snapshot(self) -> dict[tuple[str, int], np.ndarray]:
        """A copy of :attr:`sent`, taken while the I/O thread cannot add to it."""
        with self._lock:
            return dict(self.sent)

    # -- the device logic (pure of I/O) ---------------------------------------
    def handle_bytes(self, data: bytes, now_s: float = 0.0) -> list[bytes]:
        """Bytes in from the host -> reply messages out (each a frame or a legacy reply)."""
        with self._lock:
            if self.mode == LEGACY:
                polls = data.count(proto.LEGACY_POLL)
                self.stats.legacy_polls += polls
                return [self._legacy_reply() for _ in range(polls)]
            replies: list[bytes] = []
            bad_before = self._decoder.bad_frames
            items = self._decoder.feed(data)
            # A request with a bad CRC: its addr and seq cannot be trusted, so the ERROR says FF for both
            # (docs/tactile_protocol.md); the host counts it and waits out its reply timeout.
            for _ in range(self._decoder.bad_frames - bad_before):
                self.stats.bad_requests += 1
                replies.append(
                    proto.encode_frame(
                        proto.FrameType.ERROR, proto.BROADCAST, 0xFF, bytes((proto.DeviceError.BAD_CRC,))
                    )
                )
            for item in items:
                if isinstance(item, proto.LegacyPoll):
                    self.stats.legacy_polls += 1
                    replies.append(self._legacy_reply())
                    continue
                self.stats.requests += 1
                replies.extend(self._answer(item))
            return replies

    def _answer(self, frame: proto.Frame) -> list[bytes]:
        t = proto.FrameType
        if frame.payload and frame.type in (t.IDENTIFY, t.POLL, t.POLL_ALL):
            return [self._error(frame, proto.DeviceError.BAD_LENGTH)]  # these requests carry no payload
        if frame.type == t.IDENTIFY:
            payload = proto.encode_identify_reply([f.info for f in self.fingers])
            return [proto.encode_frame(t.IDENTIFY_REPLY, frame.addr, frame.seq, payload)]
        if frame.type == t.POLL:
            if frame.addr >= len(self.fingers):
                return [self._error(frame, proto.DeviceError.BAD_ADDRESS)]
            return [self._sample_frame(frame.addr, frame.seq)]
        if frame.type == t.POLL_ALL:
            return [self._sample_frame(k, frame.seq) for k in range(len(self.fingers))]
        return [self._error(frame, proto.DeviceError.UNKNOWN_TYPE)]

    def _error(self, frame: proto.Frame, code: proto.DeviceError) -> bytes:
        return proto.encode_frame(proto.FrameType.ERROR, frame.addr, frame.seq, bytes((code,)))

    def _sample_counts(self, finger: VirtualFinger) -> np.ndarray:
        finger.sample_index = (finger.sample_index + 1) & 0xFFFF
        self.stats.samples_sent += 1
        rng = np.random.default_rng(finger.noise_key) if self.repeatable_noise else self._noise_rng
        counts = finger.physics.sample_counts(finger.contact, rng)
        if self.checkable:
            counts[-1] = checkable_last_count(counts[:-1])
        if self._record_sent:
            self.sent[(finger.finger_id, finger.sample_index)] = counts
            while len(self.sent) > self._record_sent:
                self.sent.popitem(last=False)
        return counts

    def _sample_frame(self, index: int, seq: int) -> bytes:
        finger = self.fingers[index]
        counts = self._sample_counts(finger)
        payload = proto.encode_sample(finger.sample_index, counts)
        return proto.encode_frame(proto.FrameType.SAMPLE, index, seq, payload)

    def _legacy_reply(self) -> bytes:
        return proto.encode_counts(self._sample_counts(self.fingers[0]))
