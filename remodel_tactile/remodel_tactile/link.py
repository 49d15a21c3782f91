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
from .errors import FingerSelectionError, FrameDecodeError, InvalidValueError, LinkError, NoFingerFoundError

Clock = Callable[[], float]

LEGACY = "legacy"
FRAMED = "framed"
AUTO = "auto"
PROTOCOLS = (AUTO, FRAMED, LEGACY)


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
class FingerStats:
    """Counters of one finger on a link, cumulative."""

    samples: int = 0  # valid samples received
    lost_replies: int = 0  # polls of this finger that gave no valid sample within the timeout
    index_gaps: int = 0  # samples this finger counted but the host never received


@dataclass
class PollStats:
    """Counters of one link (one port), cumulative; per-finger ones in :attr:`fingers`, keyed by index."""

    polls: int = 0
    samples: int = 0  # all fingers together
    timeouts: int = 0  # lost replies, all fingers together
    bad_frames: int = 0  # CRC, length or content errors (dropped): a damaged frame names no finger
    stale_replies: int = 0  # replies to an older request (dropped)
    error_replies: int = 0  # ERROR frames from the device
    index_gaps: int = 0  # all fingers together
    legacy_held_back: int = 0  # legacy frames held one poll for a sharp change, then published
    legacy_rejected: int = 0  # legacy frames dropped as implausible (a spike the next frame did not confirm)
    fingers: dict[int, FingerStats] = field(default_factory=dict)

    def finger(self, index: int) -> FingerStats:
        return self.fingers.setdefault(index, FingerStats())


@dataclass
class PolledSample:
    finger: FoundFinger
    sample_index: int
    counts: npt.NDArray[np.uint16]
    read_s: float = 0.0  # the link clock when its bytes were read (earlier than the poll for a held frame)


class LegacyPlausibilityCheck:
    """Holds back a legacy frame that jumps, until the next one shows whether the jump was real.

    A legacy reply has no checksum: a flipped bit in a count's high bits changes that cell by 256 to
    2048 counts in one frame, which the length and top-nibble checks cannot see. A real pad changes
    by far less between two polls (noise and pressing: under 100 counts per 2 ms in simulation). So a
    frame in which some cell moved more than ``max_step_counts`` from the last published frame is
    held for one poll: if the next frame stays near the held one (or continues past it), the change
    was real and the held frame is published, one poll late; if the next frame is back near the old
    values, the held frame was a spike and is dropped (:attr:`rejected`). Flips of a count's low
    bits (below ``max_step_counts``) look like noise and pass: only framed mode's CRC catches those.
    """

    def __init__(self, max_step_counts: int = 200) -> None:
        self.max_step_counts = max_step_counts
        self.last: npt.NDArray[np.int32] | None = None
        self.held: tuple[npt.NDArray[np.uint16], float] | None = None
        self.held_back = 0
        self.rejected = 0

    def _near(self, a: npt.NDArray[np.int32], b: npt.NDArray[np.int32]) -> bool:
        return bool(np.max(np.abs(a - b)) <= self.max_step_counts)

    def feed(self, counts: npt.NDArray[np.uint16], read_s: float) -> list[tuple[npt.NDArray[np.uint16], float]]:
        """The frames to publish now, oldest first: none, this one, or the held one and/or this one."""
        out: list[tuple[npt.NDArray[np.uint16], float]] = []
        new = counts.astype(np.int32)
        if self.held is not None and self.last is not None:
            held = self.held[0].astype(np.int32)
            low = np.minimum(self.last, new) - self.max_step_counts
            high = np.maximum(self.last, new) + self.max_step_counts
            if np.all((held >= low) & (held <= high)):  # between the old values and the new: a real change
                out.append(self.held)
                self.held_back += 1
                self.last = held
            else:
                self.rejected += 1
            self.held = None
        if self.last is None or self._near(new, self.last):
            out.append((counts, read_s))
            self.last = new
        else:
            self.held = (counts, read_s)
        return out

    def reset(self) -> None:
        """A new connection: nothing to compare with."""
        self.last, self.held = None, None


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
        first_seq: int = 0,
        legacy_max_step_counts: int = 200,
        inter_byte_timeout_s: float = 0.003,
    ) -> None:
        """``first_seq``: the seq of the first request; pass the last link's :attr:`next_seq` when
        reopening a port, so that no seq repeats within the recent window (a late reply to the old
        connection is then told apart). ``inter_byte_timeout_s``: silence inside a frame after which the
        frame is taken as broken (a lost byte) and the poll as over (the board sends its replies back
        to back; a frame of 60 bytes takes 0.6 ms at 1 Mbaud)."""
        self.transport = transport
        self.inter_byte_timeout_s = inter_byte_timeout_s
        self.port_name = port_name
        self.clock = clock
        self.reply_timeout_s = reply_timeout_s
        self.legacy_finger_id = legacy_finger_id
        self.decoder = proto.StreamDecoder()
        self.stats = PollStats()
        self.mode: str | None = None
        self.fingers: list[FoundFinger] = []
        self._seq = first_seq & 0xFF
        self._last_index: dict[int, int] = {}
        self.legacy_check = LegacyPlausibilityCheck(legacy_max_step_counts)
        self._last_legacy_bytes = b""

    @property
    def next_seq(self) -> int:
        """The seq the next request will start from."""
        return self._seq

    # -- discovery --------------------------------------------------------
    def identify(
        self, timeout_s: float = 0.1, attempts: int = 3, protocol: str = AUTO, legacy_confirmations: int = 3
    ) -> list[FoundFinger]:
        """Ask who is on the link; raises NoFingerFoundError when nothing valid answers.

        ``protocol`` AUTO: the framed IDENTIFY up to ``attempts`` times, each with a fresh seq (a late
        reply to an earlier one is told apart); only if no framed sync came back in all of them, the
        legacy exchange, which must give ``legacy_confirmations`` clean and mutually consistent
        replies. A framed board also answers a bare legacy poll, and taking it for a legacy finger
        would lose its other fingers and its checksums (issue 19): the sync bytes ``A5 5A`` cannot
        occur in a clean legacy reply (every high byte is below 0x10), so any sync seen, even in a
        damaged frame, makes the port framed. FRAMED: IDENTIFY only (a port known to be framed stays
        framed across reconnects). LEGACY: the legacy exchange only, one clean reply.
        """
        if protocol not in (AUTO, FRAMED, LEGACY):
            raise InvalidValueError(f"protocol must be {AUTO!r}, {FRAMED!r} or {LEGACY!r}, not {protocol!r}")
        self.decoder.reset()
        self.legacy_check.reset()
        self._last_index.clear()
        sync_seen = False
        if protocol != LEGACY:
            for _ in range(max(1, attempts)):
                self.transport.discard_input()
                self.decoder.reset()
                seq, frame = self._next_request(proto.FrameType.IDENTIFY, proto.BROADCAST)
                self.transport.write(frame)
                deadline = self.clock() + timeout_s
                tail = b""
                while (left := deadline - self.clock()) > 0:
                    data = self.transport.read(left)
                    sync_seen = sync_seen or proto.SYNC in tail + data
                    tail = data[-1:] if data else tail
                    for item in self.decoder.feed(data):
                        if not isinstance(item, proto.Frame):
                            continue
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
            if protocol == FRAMED or sync_seen:
                raise NoFingerFoundError(
                    f"{self.port_name}: a framed board answered, but no valid IDENTIFY reply in {attempts} tries"
                    if sync_seen
                    else f"{self.port_name}: no framed board answered IDENTIFY in {attempts} tries"
                )
        needed = 1 if protocol == LEGACY else max(1, legacy_confirmations)
        replies: list[npt.NDArray[np.uint16]] = []
        for _ in range(needed):
            self.transport.discard_input()
            counts, framed = self._legacy_probe(timeout_s)
            if framed:
                raise NoFingerFoundError(f"{self.port_name}: framed sync bytes in a legacy reply: a framed board")
            if counts is None:
                raise NoFingerFoundError(
                    f"{self.port_name}: no tactile finger answered (framed, or legacy: "
                    f"{len(replies)} of {needed} clean replies)"
                )
            replies.append(counts)
        check = LegacyPlausibilityCheck(self.legacy_check.max_step_counts)
        if any(len(check.feed(c, 0.0)) != 1 for c in replies):
            raise NoFingerFoundError(f"{self.port_name}: {needed} legacy replies that disagree: not a finger's")
        self.mode = LEGACY
        self.fingers = [FoundFinger(self.port_name, 0, proto.FingerInfo(self.legacy_finger_id), LEGACY)]
        return list(self.fingers)

    def _legacy_probe(self, timeout_s: float) -> tuple[npt.NDArray[np.uint16] | None, bool]:
        """One legacy exchange at discovery, stricter than in operation: nothing may follow the reply.
        Returns the counts (None: no clean reply) and whether framed sync bytes were among the bytes."""
        counts = self._legacy_exchange(timeout_s)
        extra = self.transport.read(min(timeout_s, 0.005))  # a legacy finger sends nothing more
        raw = self._last_legacy_bytes + extra
        if proto.SYNC in raw:
            return None, True
        if extra:
            return None, False
        return counts, False

    # -- polling ----------------------------------------------------------
    def poll(self, fingers: Sequence[FoundFinger]) -> list[PolledSample]:
        """One sample of each of ``fingers`` (a subset of :attr:`fingers`); missing ones are counted."""
        self.stats.polls += 1
        if self.mode == LEGACY:
            finger_stats = self.stats.finger(0)
            read_s = self.clock()
            counts = self._legacy_exchange(self.reply_timeout_s)
            if counts is None:
                self.stats.timeouts += 1
                finger_stats.lost_replies += 1
                return []
            check = self.legacy_check
            held_before, rejected_before = check.held_back, check.rejected
            out = []
            for accepted, accepted_read_s in check.feed(counts, read_s):
                self.stats.samples += 1
                finger_stats.samples += 1
                out.append(PolledSample(fingers[0], self.stats.samples & 0xFFFF, accepted, accepted_read_s))
            self.stats.legacy_held_back += check.held_back - held_before
            self.stats.legacy_rejected += check.rejected - rejected_before
            return out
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
            for index in sorted(wanted):  # the replies come in this order
                seq, frame = self._next_request(proto.FrameType.POLL, index)
                seqs[index] = seq
                frames.append(frame)
            self.transport.write(b"".join(frames))
        return self._collect(wanted, seqs)

    def _collect(self, wanted: dict[int, FoundFinger], seqs: dict[int, int]) -> list[PolledSample]:
        """The replies to one poll; ``reply_timeout_s`` is for the whole poll (all its fingers)."""
        got: dict[int, PolledSample] = {}
        waiting = set(wanted)
        deadline = self.clock() + self.reply_timeout_s
        bad_before = self.decoder.bad_frames
        while waiting and (left := deadline - self.clock()) > 0:
            pending = self.decoder.pending
            damaged = pending or self.decoder.bad_frames > bad_before
            data = self.transport.read(min(left, self.inter_byte_timeout_s) if damaged else left)
            if data:
                items = self.decoder.feed(data)
            elif pending:
                # Silence inside a frame: a byte of it was lost, or its sync was fake and its length
                # promised more than came. Give it up; real frames it swallowed are decoded still.
                items = self.decoder.drop_partial()
            elif damaged:
                # Silence after a damaged frame: the board writes its replies back to back, so the
                # damaged one was the last, and nothing more will come for this poll.
                break
            else:
                items = []
            for item in items:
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
                got[item.addr] = PolledSample(finger, sample.sample_index, sample.counts, self.clock())
                # The board answers in index order: a finger before this one whose reply has not come
                # lost it (damaged on the way); waiting out the timeout for it would only cost the rate.
                waiting = {index for index in waiting if index > item.addr}
        self.stats.bad_frames += self.decoder.bad_frames - bad_before
        missing = len(wanted) - len(got)
        for index in wanted:
            if index in got:
                self.stats.finger(index).samples += 1
            else:
                self.stats.finger(index).lost_replies += 1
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
                self.stats.finger(addr).index_gaps += gap
        self._last_index[addr] = index

    def _legacy_exchange(self, timeout_s: float) -> npt.NDArray[np.uint16] | None:
        size = proto.legacy_reply_size()
        self.transport.write(proto.LEGACY_POLL)
        data = bytearray()
        deadline = self.clock() + timeout_s
        while len(data) < size and (left := deadline - self.clock()) > 0:
            data.extend(self.transport.read(left))
        if len(data) == size:
            # Bytes already waiting behind a reply of the right length: it was not one clean reply
            # (garbage before it, say), and leaving them would shift every later reply.
            data.extend(self.transport.read(0.0))
        self._last_legacy_bytes = bytes(data)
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
    next_seqs: dict[str, int] = field(default_factory=dict)  # port -> the seq its next link starts from


def scan_ports(
    ports: Iterable[str],
    opener: Callable[[str], Transport],
    clock: Clock,
    identify_timeout_s: float = 0.1,
    legacy_finger_id: str = "F000",
    protocol: str = AUTO,
    first_seqs: dict[str, int] | None = None,
    legacy_max_step_counts: int = 200,
) -> ScanReport:
    """Probe each port with IDENTIFY (then legacy, as ``protocol`` allows); report the fingers found,
    why other ports failed, and where each port's seqs go on (pass it back as ``first_seqs`` to a
    later scan or link of the same port)."""
    report = ScanReport()
    for port in ports:
        try:
            transport = opener(port)
        except SerialLinkError as exc:
            report.failures[port] = str(exc)
            continue
        first_seq = (first_seqs or {}).get(port, 0)
        link = TactileLink(
            transport,
            port,
            clock,
            legacy_finger_id=legacy_finger_id,
            first_seq=first_seq,
            legacy_max_step_counts=legacy_max_step_counts,
        )
        try:
            report.found.extend(link.identify(identify_timeout_s, protocol=protocol))
        except (NoFingerFoundError, SerialLinkError) as exc:
            report.failures[port] = str(exc)
        finally:
            report.next_seqs[port] = link.next_seq
            link.close()
    return report


def link_capacity_hz(baudrate: int, cell_counts: Sequence[int]) -> float:
    """The highest poll rate one link can carry for fingers of ``cell_counts`` cells, Hz.

    Framed, 8N1 (10 bits a byte): per poll one POLL_ALL (8 bytes; with one finger a POLL, also 8) down,
    and per finger one SAMPLE of 6 + 2 + 2 * cells + 2 bytes up (60 for 5x5). The two directions
    overlap, so the longer one sets the limit; replies of several fingers come one after another.
    """
    if baudrate <= 0 or not cell_counts:
        raise InvalidValueError(f"need a positive baud rate and at least one finger, got {baudrate}, {cell_counts}")
    up_bytes = sum(proto.HEADER_SIZE + 2 + 2 * cells + proto.CRC_SIZE for cells in cell_counts)
    down_bytes = proto.HEADER_SIZE + proto.CRC_SIZE
    return baudrate / (10.0 * max(up_bytes, down_bytes))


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
