"""Host side of the tactile link: open ports, identify fingers, poll them.

No rclpy here. Serial I/O goes through remodel_common's :class:`Transport` so that
tests can use any pyserial object (a real port, a pseudo-terminal, ``loop://``),
and the clock is passed in.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from remodel_common.errors import SerialLinkError
from remodel_common.serial_transport import Transport

from . import protocol as proto
from .errors import FingerSelectionError, FrameDecodeError, LinkError, NoFingerFoundError

Clock = Callable[[], float]

LEGACY = "legacy"
FRAMED = "framed"


@dataclass(frozen=True)
class FoundFinger:
    """A finger discovered on a port."""

    port: str
    index: int  # address on the link (framed) or 0 (legacy)
    info: proto.FingerInfo
    mode: str  # FRAMED or LEGACY

    @property
    def finger_id(self) -> str:
        return self.info.finger_id

    @property
    def label(self) -> str:
        return f"{self.port}:{self.info.finger_id}"


@dataclass
class PollStats:
    """Counters of one link, cumulative."""

    polls: int = 0
    samples: int = 0
    timeouts: int = 0  # a finger that gave no valid reply within the timeout
    bad_frames: int = 0  # CRC, length or content errors (dropped)
    stale_replies: int = 0  # replies to an older request (dropped)
    error_replies: int = 0  # ERROR frames from the device
    index_gaps: int = 0  # samples the device counted but the host never received


@dataclass
class PolledSample:
    finger: FoundFinger
    sample_index: int
    counts: npt.NDArray[np.uint16]


def _request_seq_without_legacy_byte(frame_type: int, addr: int, seq: int) -> tuple[int, bytes]:
    """Pick the next seq whose frame has no 'a' byte, so a legacy finger on the link never answers it."""
    for _ in range(256):
        frame = proto.encode_frame(frame_type, addr, seq)
        if proto.LEGACY_POLL[0] not in frame:
            return seq, frame
        seq = (seq + 1) & 0xFF
    raise AssertionError("unreachable: some seq always avoids 0x61")


class TactileLink:
    """One serial link with one or more fingers on it."""

    def __init__(
        self,
        transport: Transport,
        port_name: str,
        clock: Clock,
        reply_timeout_s: float = 0.004,
        legacy_finger_id: str = "F000",
    ) -> None:
        self.transport = transport
        self.port_name = port_name
        self.clock = clock
        self.reply_timeout_s = reply_timeout_s
        self.legacy_finger_id = legacy_finger_id
        self.decoder = proto.StreamDecoder()
        self.stats = PollStats()
        self.mode: str | None = None
        self.fingers: list[FoundFinger] = []
        self._seq = 0
        self._last_index: dict[int, int] = {}

    # -- discovery --------------------------------------------------------
    def identify(self, timeout_s: float = 0.1, attempts: int = 3) -> list[FoundFinger]:
        """Ask who is on the link: the framed IDENTIFY (up to ``attempts`` times), then a legacy 'a' poll.

        Each IDENTIFY has a fresh seq, so that a late reply to an earlier one is told apart. Once any
        framed frame was seen, the port is framed and the legacy exchange is never tried: a framed
        board also answers a bare legacy poll, and taking it for a legacy finger loses its fingers
        and its checksums (issue 19). Raises NoFingerFoundError when nothing valid answers.
        """
        framed_seen = False
        for _ in range(max(1, attempts)):
            self.transport.discard_input()
            self.decoder.reset()
            seq, frame = self._next_request(proto.FrameType.IDENTIFY, proto.BROADCAST)
            self.transport.write(frame)
            deadline = self.clock() + timeout_s
            while (left := deadline - self.clock()) > 0:
                for item in self.decoder.feed(self.transport.read(left)):
                    if not isinstance(item, proto.Frame):
                        continue
                    framed_seen = True
                    if item.type != proto.FrameType.IDENTIFY_REPLY or item.seq != seq:
                        continue  # a late answer to an earlier request
                    try:
                        infos = proto.decode_identify_reply(item.payload)
                    except FrameDecodeError:
                        self.stats.bad_frames += 1
                        continue
                    self.mode = FRAMED
                    self.fingers = [FoundFinger(self.port_name, k, info, FRAMED) for k, info in enumerate(infos)]
                    return list(self.fingers)
        if framed_seen:
            raise NoFingerFoundError(
                f"{self.port_name}: a framed board answered, but no valid IDENTIFY reply in {attempts} tries"
            )
        # No framed answer: try the legacy exchange.
        self.transport.discard_input()
        counts = self._legacy_exchange(timeout_s)
        if counts is None:
            raise NoFingerFoundError(f"{self.port_name}: no tactile finger answered (framed or legacy)")
        self.mode = LEGACY
        self.fingers = [FoundFinger(self.port_name, 0, proto.FingerInfo(self.legacy_finger_id), LEGACY)]
        return list(self.fingers)

    # -- polling ----------------------------------------------------------
    def poll(self, fingers: Sequence[FoundFinger]) -> list[PolledSample]:
        """One sample of each of ``fingers`` (a subset of :attr:`fingers`); missing ones are counted."""
        self.stats.polls += 1
        if self.mode == LEGACY:
            counts = self._legacy_exchange(self.reply_timeout_s)
            if counts is None:
                self.stats.timeouts += 1
                return []
            self.stats.samples += 1
            return [PolledSample(fingers[0], self.stats.samples & 0xFFFF, counts)]
        if self.mode != FRAMED:
            raise LinkError(f"{self.port_name}: poll before identify")
        wanted = {f.index: f for f in fingers}
        if len(wanted) == len(self.fingers) and len(wanted) > 1:
            seq, frame = self._next_request(proto.FrameType.POLL_ALL, proto.BROADCAST)
            self.transport.write(frame)
            seqs = {index: seq for index in wanted}
        else:
            seqs = {}
            frames = []
            for index in wanted:
                seq, frame = self._next_request(proto.FrameType.POLL, index)
                seqs[index] = seq
                frames.append(frame)
            self.transport.write(b"".join(frames))
        return self._collect(wanted, seqs)

    def _collect(self, wanted: dict[int, FoundFinger], seqs: dict[int, int]) -> list[PolledSample]:
        got: dict[int, PolledSample] = {}
        deadline = self.clock() + self.reply_timeout_s
        bad_before = self.decoder.bad_frames
        while len(got) < len(wanted) and (left := deadline - self.clock()) > 0:
            for item in self.decoder.feed(self.transport.read(left)):
                if not isinstance(item, proto.Frame):
                    continue
                if item.type == proto.FrameType.ERROR:
                    self.stats.error_replies += 1
                    continue
                if item.type != proto.FrameType.SAMPLE or item.addr not in wanted:
                    self.stats.stale_replies += 1
                    continue
                if item.seq != seqs[item.addr] or item.addr in got:
                    self.stats.stale_replies += 1
                    continue
                finger = wanted[item.addr]
                try:
                    sample = proto.decode_sample(item.payload, finger.info.cell_count)
                except FrameDecodeError:
                    self.stats.bad_frames += 1
                    continue
                self._count_gap(item.addr, sample.sample_index)
                got[item.addr] = PolledSample(finger, sample.sample_index, sample.counts)
        self.stats.bad_frames += self.decoder.bad_frames - bad_before
        missing = len(wanted) - len(got)
        if missing:
            self.stats.timeouts += missing
            # A partial frame left now would be completed by the next reply's bytes.
            self.decoder.reset()
        self.stats.samples += len(got)
        return [got[index] for index in wanted if index in got]

    def _count_gap(self, addr: int, index: int) -> None:
        last = self._last_index.get(addr)
        if last is not None:
            gap = (index - last - 1) & 0xFFFF
            if gap < 0x8000:
                self.stats.index_gaps += gap
        self._last_index[addr] = index

    def _legacy_exchange(self, timeout_s: float) -> npt.NDArray[np.uint16] | None:
        size = proto.legacy_reply_size()
        self.transport.write(proto.LEGACY_POLL)
        data = bytearray()
        deadline = self.clock() + timeout_s
        while len(data) < size and (left := deadline - self.clock()) > 0:
            data.extend(self.transport.read(left))
        if len(data) != size:
            if data:
                self.stats.bad_frames += 1
            self.transport.discard_input()
            return None
        try:
            return proto.decode_counts(bytes(data), size // 2)
        except FrameDecodeError:
            self.stats.bad_frames += 1
            return None

    def _next_request(self, frame_type: int, addr: int) -> tuple[int, bytes]:
        seq, frame = _request_seq_without_legacy_byte(frame_type, addr, self._seq)
        self._seq = (seq + 1) & 0xFF
        return seq, frame

    def close(self) -> None:
        self.transport.close()


# -- scanning and choosing ----------------------------------------------------


def candidate_ports(patterns: Iterable[str], explicit: Iterable[str] = ()) -> list[str]:
    """Explicit ports first, then every glob match, without duplicates (same device through a link counts once)."""
    seen: set[str] = set()
    ports: list[str] = []
    for path in [*explicit, *(p for pattern in patterns for p in sorted(glob.glob(pattern)))]:
        if not path:
            continue
        key = os.path.realpath(path)
        if key in seen:
            continue
        seen.add(key)
        ports.append(path)
    return ports


@dataclass
class ScanReport:
    found: list[FoundFinger] = field(default_factory=list)
    failures: dict[str, str] = field(default_factory=dict)  # port -> why it was not usable


def scan_ports(
    ports: Iterable[str],
    opener: Callable[[str], Transport],
    clock: Clock,
    identify_timeout_s: float = 0.1,
    legacy_finger_id: str = "F000",
) -> ScanReport:
    """Probe each port with IDENTIFY (then legacy); report the fingers found and why other ports failed."""
    report = ScanReport()
    for port in ports:
        try:
            transport = opener(port)
        except SerialLinkError as exc:
            report.failures[port] = str(exc)
            continue
        link = TactileLink(transport, port, clock, legacy_finger_id=legacy_finger_id)
        try:
            report.found.extend(link.identify(identify_timeout_s))
        except (NoFingerFoundError, SerialLinkError) as exc:
            report.failures[port] = str(exc)
        finally:
            link.close()
    return report


def select_fingers(
    found: Sequence[FoundFinger],
    wanted: Sequence[str],
    ask: Callable[[Sequence[FoundFinger]], list[FoundFinger]] | None,
) -> list[FoundFinger]:
    """Choose the fingers to poll.

    ``wanted``: empty (one found: take it; several: ``ask`` if given, else
    raise FingerSelectionError listing them), ``["all"]``, or finger IDs /
    ``port:ID`` labels. Raises NoFingerFoundError when a wanted finger is absent.
    """
    if not found:
        raise NoFingerFoundError("no tactile finger found on any scanned port")
    if list(wanted) == ["all"]:
        return list(found)
    if wanted:
        chosen = []
        for item in wanted:
            matches = [f for f in found if item in (f.finger_id, f.label)]
            if not matches:
                raise NoFingerFoundError(f"finger '{item}' not found; found: {', '.join(f.label for f in found)}")
            if len(matches) > 1:
                raise FingerSelectionError(
                    f"finger '{item}' is on several ports; name it as port:ID", [f.label for f in matches]
                )
            chosen.append(matches[0])
        return chosen
    if len(found) == 1:
        return list(found)
    if ask is not None:
        return ask(found)
    labels = [f.label for f in found]
    listing = "\n".join(f"  {k + 1}. {label}" for k, label in enumerate(labels))
    raise FingerSelectionError(
        f"{len(found)} tactile fingers found and none chosen:\n{listing}\n"
        "set the parameter 'fingers' to their IDs (e.g. -p fingers:=\"['F001']\"), or to ['all']",
        labels,
    )
