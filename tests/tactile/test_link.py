"""The host link against the virtual finger board on real pseudo-terminals opened by pyserial."""

from __future__ import annotations

import time

import numpy as np
import pytest
from remodel_common.errors import SerialLinkError
from remodel_common.serial_transport import open_serial_port
from remodel_tactile.errors import FingerSelectionError, NoFingerFoundError
from remodel_tactile.link import (
    FoundFinger,
    LegacyPlausibilityCheck,
    TactileLink,
    candidate_ports,
    link_capacity_hz,
    scan_ports,
    select_fingers,
)
from sim_serial.pty_port import PtyPort
from sim_serial.tactile_physics import WireContact
from sim_serial.virtual_finger import VirtualTactileDevice

from remodel_tactile import protocol as proto


def connect(port: str, reply_timeout_s: float = 0.05) -> TactileLink:
    link = TactileLink(open_serial_port(port, 1_000_000), port, time.monotonic, reply_timeout_s=reply_timeout_s)
    link.identify()
    return link


def test_framed_identify_and_poll(port_dir):
    port = str(port_dir / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001", "F002"], contact=WireContact(offset_mm=1.0), record_sent=1000) as dev:
        link = connect(port)
        assert [(f.finger_id, f.index, f.mode) for f in link.fingers] == [("F001", 0, "framed"), ("F002", 1, "framed")]
        for _ in range(50):
            samples = link.poll(link.fingers)
            assert [s.finger.finger_id for s in samples] == ["F001", "F002"]
            for s in samples:
                assert np.array_equal(s.counts, dev.sent[(s.finger.finger_id, s.sample_index)])
        only_second = link.poll([link.fingers[1]])
        assert [s.finger.finger_id for s in only_second] == ["F002"]
        assert link.stats.timeouts == 0 and link.stats.bad_frames == 0 and link.stats.index_gaps == 0
        link.close()


def test_legacy_finger_is_found_and_polled(port_dir):
    port = str(port_dir / "ttyUSB3")
    with VirtualTactileDevice(port, ["F009"], mode="legacy", record_sent=100) as dev:
        link = TactileLink(
            open_serial_port(port, 1_000_000), port, time.monotonic, reply_timeout_s=0.05, legacy_finger_id="F042"
        )
        assert [(f.finger_id, f.mode) for f in link.identify()] == [("F042", "legacy")]
        sample = link.poll(link.fingers)[0]
        assert np.array_equal(sample.counts, dev.sent[("F009", dev.fingers[0].sample_index)])
        link.close()


@pytest.mark.parametrize("fault", ["flip_bit_prob", "drop_byte_prob", "garbage_prob"])
def test_faults_are_counted_and_never_accepted(port_dir, fault):
    port = str(port_dir / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001", "F002"], contact=WireContact(), record_sent=5000) as dev:
        link = connect(port, reply_timeout_s=0.015)
        setattr(dev.faults, fault, 0.3)
        accepted = 0
        for _ in range(300):
            for s in link.poll(link.fingers):
                assert np.array_equal(s.counts, dev.sent[(s.finger.finger_id, s.sample_index)])
                accepted += 1
        if fault != "garbage_prob":  # leading garbage is skipped, the frame after it survives
            assert link.stats.timeouts > 30
            assert link.stats.bad_frames + link.stats.timeouts > 30
        assert accepted > 300
        setattr(dev.faults, fault, 0.0)
        assert len(link.poll(link.fingers)) == 2  # clean again at once
        link.close()


def test_stalled_device_times_out_then_recovers(port_dir):
    port = str(port_dir / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001"]) as dev:
        link = connect(port)
        dev.faults.stalled = True
        assert link.poll(link.fingers) == []
        assert link.stats.timeouts == 1
        dev.faults.stalled = False
        assert len(link.poll(link.fingers)) == 1
        link.close()


def test_unplug_raises_link_error_and_replug_serves_again(port_dir):
    port = str(port_dir / "ttyUSB0")
    dev = VirtualTactileDevice(port, ["F001"])
    dev.start()
    try:
        link = connect(port)
        dev.unplug()
        with pytest.raises(SerialLinkError):
            for _ in range(5):
                link.poll(link.fingers)
        link.close()
        with pytest.raises(SerialLinkError, match="cannot open"):
            open_serial_port(port, 1_000_000)
        dev.replug()
        again = connect(port)
        assert len(again.poll(again.fingers)) == 1
        again.close()
    finally:
        dev.stop()


def test_scan_reports_fingers_and_silent_ports(port_dir):
    silent = PtyPort(port_dir / "ttyACM0")  # a port nobody answers on
    silent.open()
    try:
        with VirtualTactileDevice(str(port_dir / "ttyUSB1"), ["F001", "F002"]):
            ports = candidate_ports([str(port_dir / "tty*")], [str(port_dir / "ttyUSB1")])
            assert ports == [str(port_dir / "ttyUSB1"), str(port_dir / "ttyACM0")]
            report = scan_ports(ports, lambda p: open_serial_port(p, 1_000_000), time.monotonic, 0.05)
            assert [f.label for f in report.found] == [f"{port_dir}/ttyUSB1:F001", f"{port_dir}/ttyUSB1:F002"]
            assert "no tactile finger answered" in report.failures[str(port_dir / "ttyACM0")]
    finally:
        silent.close()


def test_device_logic_without_a_port():
    dev = VirtualTactileDevice("/nonexistent/ttyUSB0", ["F001", "F002"])
    replies = dev.handle_bytes(proto.encode_frame(proto.FrameType.POLL, 5, 1) + b"a")
    error = proto.decode_frame(replies[0])
    assert error.type == proto.FrameType.ERROR and error.payload == bytes((proto.DeviceError.BAD_ADDRESS,))
    assert len(replies[1]) == 50  # the legacy exchange is answered by finger 0 in framed mode too


def _found(*labels: str) -> list[FoundFinger]:
    return [
        FoundFinger(label.split(":")[0], k, proto.FingerInfo(label.split(":")[1]), "framed")
        for k, label in enumerate(labels)
    ]


def test_finger_selection_rules():
    one = _found("/dev/ttyUSB0:F001")
    two = _found("/dev/ttyUSB0:F001", "/dev/ttyUSB0:F002")
    assert select_fingers(one, [], None) == one
    assert select_fingers(two, ["all"], None) == two
    assert select_fingers(two, ["F002"], None) == [two[1]]
    assert select_fingers(two, [], lambda found: [found[0]]) == [two[0]]
    with pytest.raises(FingerSelectionError, match="fingers") as err:
        select_fingers(two, [], None)
    assert err.value.candidates == ["/dev/ttyUSB0:F001", "/dev/ttyUSB0:F002"]
    with pytest.raises(NoFingerFoundError, match="F007"):
        select_fingers(two, ["F007"], None)
    dup = _found("/dev/ttyUSB0:F001", "/dev/ttyUSB1:F001")
    with pytest.raises(FingerSelectionError, match="port:ID"):
        select_fingers(dup, ["F001"], None)
    assert select_fingers(dup, ["/dev/ttyUSB1:F001"], None) == [dup[1]]
    with pytest.raises(NoFingerFoundError):
        select_fingers([], [], None)


def test_repeatable_noise_repeats_per_contact_and_fresh_noise_does_not():
    from sim_serial.tactile_physics import WireContact

    def counts(dev: VirtualTactileDevice) -> tuple[int, ...]:
        (reply,) = dev.handle_bytes(proto.encode_frame(proto.FrameType.POLL, 0, 1))
        return tuple(proto.decode_sample(proto.decode_frame(reply).payload, 25).counts)

    press = WireContact(offset_mm=1.0, angle_rad=0.1, force_n=3.0)
    fresh = VirtualTactileDevice("/nonexistent/ttyUSB0", ["F001"], seed=4, contact=press)
    assert counts(fresh) != counts(fresh)  # fresh noise in every sample
    runs = []
    for _ in range(2):
        dev = VirtualTactileDevice("/nonexistent/ttyUSB0", ["F001"], seed=4)
        dev.repeatable_noise = True
        dev.set_contact(press)
        first = counts(dev)
        assert counts(dev) == first  # the same contact: the same samples
        dev.set_contact(WireContact(offset_mm=1.5, angle_rad=0.1, force_n=3.0))
        runs.append((first, counts(dev)))
    assert runs[0] == runs[1] and runs[0][0] != runs[0][1]  # a run repeats; another contact differs


class LateFirstReply:
    """A transport straight into a virtual device (no pty) whose first reply is held back past the
    identify timeout, as a starved device process or a damaged reply makes it on a real link."""

    def __init__(self, device: VirtualTactileDevice, clock: list[float]) -> None:
        self.device, self.clock = device, clock
        self.held: list[bytes] = []
        self.ready: list[bytes] = []
        self.writes = 0

    def write(self, data: bytes) -> None:
        replies = self.device.handle_bytes(data, self.clock[0])
        self.writes += 1
        if self.writes == 1:
            self.held += replies  # it comes, but only while the next request is out
        else:
            self.ready += self.held + replies
            self.held = []

    def read(self, timeout_s: float) -> bytes:
        if not self.ready:
            self.clock[0] += timeout_s
            return b""
        return self.ready.pop(0)

    def discard_input(self) -> None:
        self.ready.clear()

    def close(self) -> None:
        pass


def test_a_late_identify_reply_does_not_turn_a_framed_board_into_a_legacy_finger(tmp_path):
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001", "F002"])
    transport = LateFirstReply(device, clock)
    link = TactileLink(transport, "/dev/ttyUSB0", lambda: clock[0], reply_timeout_s=0.05)
    found = link.identify(0.1)
    assert [f.finger_id for f in found] == ["F001", "F002"] and all(f.mode == "framed" for f in found)
    assert transport.writes == 2  # a second IDENTIFY, not the legacy poll


# -- issue 19: discovery that a bad byte cannot mislead, seqs, per-finger counters, the document's answers --


class Line:
    """A transport straight into a virtual device (no pty), on a clock of the test's own: ``damage``
    may change each reply on its way (its number counts from 0) or drop it (return b"")."""

    def __init__(
        self,
        device: VirtualTactileDevice,
        clock: list[float],
        damage=lambda number, reply: reply,  # type: ignore[no-untyped-def]
        seconds_per_reply: float = 0.0,
    ) -> None:
        self.device, self.clock, self.damage = device, clock, damage
        self.seconds_per_reply = seconds_per_reply
        self.ready: list[bytes] = []
        self.replies = 0
        self.written: list[bytes] = []
        self._arriving_s: float | None = None

    def write(self, data: bytes) -> None:
        self.written.append(data)
        for reply in self.device.handle_bytes(data, self.clock[0]):
            self.ready.append(self.damage(self.replies, reply))
            self.replies += 1

    def read(self, timeout_s: float) -> bytes:
        """The next reply once its ``seconds_per_reply`` have passed; nothing if the timeout comes first."""
        while self.ready and not self.ready[0]:
            self.ready.pop(0)
        if not self.ready:
            self.clock[0] += timeout_s
            return b""
        if self._arriving_s is None:
            self._arriving_s = self.seconds_per_reply
        if self._arriving_s > timeout_s:
            self.clock[0] += timeout_s
            self._arriving_s -= timeout_s
            return b""
        self.clock[0] += self._arriving_s
        self._arriving_s = None
        return self.ready.pop(0)

    def discard_input(self) -> None:
        self.ready.clear()

    def close(self) -> None:
        pass


def flip(reply: bytes, rng: np.random.Generator) -> bytes:
    damaged = bytearray(reply)
    damaged[int(rng.integers(len(damaged)))] ^= 1 << int(rng.integers(8))
    return bytes(damaged)


def test_damaged_first_identify_replies_never_turn_a_framed_board_into_a_legacy_finger(tmp_path):
    """100 start-ups, each with its first one or two IDENTIFY replies damaged (a flipped bit, a dropped
    byte, or garbage with fake syncs in front): every one finds both framed fingers."""
    rng = np.random.default_rng(19)
    for startup in range(100):
        clock = [0.0]
        device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001", "F002"], seed=startup)
        damaged = int(rng.integers(1, 3))
        kind = startup % 3

        def damage(number: int, reply: bytes, damaged: int = damaged, kind: int = kind) -> bytes:
            if number >= damaged:
                return reply
            if kind == 0:
                return flip(reply, rng)
            if kind == 1:
                return reply[:5] + reply[6:]
            return b"\xa5\x5a\x81\xff" + bytes(rng.integers(0, 256, 6, dtype=np.uint8)) + reply[:-1]

        link = TactileLink(Line(device, clock, damage), "/dev/ttyUSB0", lambda clock=clock: clock[0])
        found = link.identify(0.1)
        assert [(f.finger_id, f.mode) for f in found] == [("F001", "framed"), ("F002", "framed")], startup


def test_a_framed_board_whose_identify_replies_are_all_damaged_is_refused_not_taken_for_legacy(tmp_path):
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001", "F002"])
    rng = np.random.default_rng(3)
    line = Line(device, clock, lambda number, reply: flip(reply, rng))
    link = TactileLink(line, "/dev/ttyUSB0", lambda: clock[0])
    with pytest.raises(NoFingerFoundError, match="a framed board answered"):
        link.identify(0.1)
    assert b"a" not in b"".join(line.written)  # the legacy poll was never sent


def test_legacy_needs_three_clean_consistent_replies_unless_the_protocol_says_legacy(tmp_path):
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F009"], mode="legacy")
    line = Line(device, clock)
    link = TactileLink(line, "/dev/ttyUSB3", lambda: clock[0])
    assert [f.mode for f in link.identify(0.05)] == ["legacy"]
    assert device.stats.legacy_polls == 3
    # A reply with a byte too many (not what a legacy finger sends) is refused.
    noisy = Line(device, clock, lambda number, reply: reply + b"\x00" if number == 1 else reply)
    with pytest.raises(NoFingerFoundError, match="1 of 3 clean replies"):
        TactileLink(noisy, "/dev/ttyUSB3", lambda: clock[0]).identify(0.05)
    # A framed-only port never tries the legacy exchange; a legacy-only one trusts one reply.
    polls = device.stats.legacy_polls
    with pytest.raises(NoFingerFoundError, match="no framed board"):
        TactileLink(Line(device, clock), "/dev/ttyUSB3", lambda: clock[0]).identify(0.05, protocol="framed")
    assert device.stats.legacy_polls == polls
    trusting = TactileLink(Line(device, clock), "/dev/ttyUSB3", lambda: clock[0])
    assert [f.mode for f in trusting.identify(0.05, protocol="legacy")] == ["legacy"]
    assert device.stats.legacy_polls == polls + 1


def test_seqs_never_repeat_within_the_window_across_identify_and_reconnects(tmp_path):
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001", "F002"])
    seqs: list[int] = []
    written: list[bytes] = []
    next_seq = 0
    for _connection in range(3):
        line = Line(device, clock)
        link = TactileLink(line, "/dev/ttyUSB0", lambda: clock[0], first_seq=next_seq)
        link.identify(0.1)
        for _ in range(60):
            link.poll(link.fingers)
        next_seq = link.next_seq
        seqs += [frame[4] for frame in line.written]
        written += line.written
    window = 200
    for k in range(len(seqs) - window):
        assert len(set(seqs[k : k + window])) == window, k
    assert all(proto.LEGACY_POLL not in frame for frame in written)  # no request a legacy finger would answer


def test_counters_are_per_finger_where_they_belong_to_one(tmp_path):
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001", "F002"])

    def lose_second_fingers_samples(number: int, reply: bytes) -> bytes:
        frame = proto.decode_frame(reply)
        return b"" if frame.type == proto.FrameType.SAMPLE and frame.addr == 1 and number % 3 == 0 else reply

    link = TactileLink(Line(device, clock, lose_second_fingers_samples), "/dev/ttyUSB0", lambda: clock[0])
    link.identify(0.1)
    for _ in range(90):
        link.poll(link.fingers)
    first, second = link.stats.finger(0), link.stats.finger(1)
    assert first.lost_replies == 0 and first.samples == 90 and first.index_gaps == 0
    assert second.lost_replies > 10 and second.samples == 90 - second.lost_replies
    assert link.stats.timeouts == second.lost_replies  # the port's total is the fingers' sum


def test_legacy_frames_with_a_flipped_high_bit_are_held_and_dropped(tmp_path):
    """Without a checksum, a flipped bit among a count's high bits (256 counts and more) is caught by
    the plausibility check; every published frame is one the finger sent."""
    clock = [0.0]
    device = VirtualTactileDevice(
        str(tmp_path / "unused"), ["F009"], mode="legacy", contact=WireContact(offset_mm=1.0), record_sent=5000
    )
    rng = np.random.default_rng(5)

    def flip_high_bit(number: int, reply: bytes) -> bytes:
        if number < 3 or rng.random() > 0.1:
            return reply
        damaged = bytearray(reply)
        cell = int(rng.integers(25))
        damaged[2 * cell + 1] ^= 1 << int(rng.integers(4))  # bit 8..11 of the count
        return bytes(damaged)

    link = TactileLink(Line(device, clock, flip_high_bit), "/dev/ttyUSB3", lambda: clock[0])
    link.identify(0.05)
    published = [s for _ in range(1000) for s in link.poll(link.fingers)]
    sent = {tuple(c) for c in device.sent.values()}
    assert all(tuple(s.counts) in sent for s in published)
    assert link.stats.legacy_rejected > 50 and len(published) > 850


def test_the_plausibility_check_passes_real_changes_late_and_drops_spikes():
    check = LegacyPlausibilityCheck(max_step_counts=100)
    base = np.full(25, 1000, dtype=np.uint16)
    assert [t for _, t in check.feed(base, 0.0)] == [0.0]
    spike = base.copy()
    spike[7] += 512
    assert check.feed(spike, 1.0) == []  # held
    assert [t for _, t in check.feed(base, 2.0)] == [2.0] and check.rejected == 1  # the spike is gone
    ramp = [base + 150 * k for k in range(1, 5)]
    out = [t for k, frame in enumerate(ramp) for _, t in check.feed(frame.astype(np.uint16), 3.0 + k)]
    assert out == [3.0, 4.0, 5.0]  # every step of a fast press comes, each one poll late
    assert check.held_back == 3 and check.rejected == 1


def test_document_answers_top_nibble_applies_to_framed_samples_too(tmp_path):
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001"])

    def set_top_nibble(number: int, reply: bytes) -> bytes:
        frame = proto.decode_frame(reply)
        if frame.type != proto.FrameType.SAMPLE:
            return reply
        payload = bytearray(frame.payload)
        payload[3] |= 0x80  # the first count's high byte; the CRC is made good again
        return proto.encode_frame(frame.type, frame.addr, frame.seq, bytes(payload))

    link = TactileLink(Line(device, clock, set_top_nibble), "/dev/ttyUSB0", lambda: clock[0])
    link.identify(0.1)
    assert link.poll(link.fingers) == [] and link.stats.bad_frames == 1


def test_document_answers_which_addr_and_seq_an_error_carries():
    device = VirtualTactileDevice("/nonexistent/ttyUSB0", ["F001"])
    damaged = bytearray(proto.encode_frame(proto.FrameType.POLL, 0, 9))
    damaged[-1] ^= 0x01
    (error,) = [proto.decode_frame(r) for r in device.handle_bytes(bytes(damaged))]
    assert (error.type, error.addr, error.seq, error.payload) == (0xEE, 0xFF, 0xFF, b"\x02")
    (error,) = [
        proto.decode_frame(r) for r in device.handle_bytes(proto.encode_frame(proto.FrameType.POLL, 0, 9, b"x"))
    ]
    assert (error.addr, error.seq, error.payload) == (0, 9, b"\x04")  # a trusted request: its own addr and seq


def test_document_answers_reply_timeout_is_for_the_whole_poll(tmp_path):
    """Each SAMPLE takes 0.6 of the timeout to arrive: in a POLL_ALL of two fingers the second is late."""
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001", "F002"])
    line = Line(device, clock)
    link = TactileLink(line, "/dev/ttyUSB0", lambda: clock[0], reply_timeout_s=0.01)
    link.identify(0.1)
    line.seconds_per_reply = 0.006
    samples = link.poll(link.fingers)
    assert [s.finger.finger_id for s in samples] == ["F001"]
    assert link.stats.finger(1).lost_replies == 1


def test_document_answers_decoding_after_a_bad_length_restarts_after_its_sync():
    good = proto.encode_frame(proto.FrameType.SAMPLE, 0, 3, proto.encode_sample(1, np.zeros(25)))
    too_long = bytearray(good)
    too_long[5] += 20  # the length byte: its frame now swallows the next one
    decoder = proto.StreamDecoder()
    frames = decoder.feed(bytes(too_long) + good + bytes(20))
    assert frames == [proto.decode_frame(good)] and decoder.bad_frames == 1
    too_short = bytearray(good)
    too_short[5] -= 20
    decoder = proto.StreamDecoder()
    assert decoder.feed(bytes(too_short) + good) == [proto.decode_frame(good)] and decoder.bad_frames == 1


def test_document_answers_the_sample_index_starts_at_one_and_a_restart_counts_no_gap(tmp_path):
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001"])
    link = TactileLink(Line(device, clock), "/dev/ttyUSB0", lambda: clock[0])
    link.identify(0.1)
    assert [s.sample_index for _ in range(3) for s in link.poll(link.fingers)] == [1, 2, 3]
    device.fingers[0].sample_index += 99  # 99 samples this host never got
    assert [s.sample_index for s in link.poll(link.fingers)] == [103]
    assert link.stats.index_gaps == 99
    device.fingers[0].sample_index = 40000  # beyond half the range: a jump back, not counted as a gap
    link.poll(link.fingers)
    # Power-up (a replug that powered the board down): the index starts again; the link, identifying
    # the board again as at every (re)connect, starts counting afresh instead of seeing 25,535 lost.
    link.transport = Line(VirtualTactileDevice(str(tmp_path / "unused"), ["F001"]), clock)
    link.identify(0.1)
    assert [s.sample_index for s in link.poll(link.fingers)] == [1]
    assert link.stats.index_gaps == 99 and link.stats.finger(0).index_gaps == 99


def test_document_answers_what_one_link_carries():
    assert link_capacity_hz(1_000_000, [25]) == pytest.approx(1666.7, abs=0.1)
    assert link_capacity_hz(1_000_000, [25, 25]) == pytest.approx(833.3, abs=0.1)
    assert link_capacity_hz(1_000_000, [25] * 4) < 500.0


def test_a_lost_earlier_reply_is_known_lost_when_a_later_finger_answers(tmp_path):
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001", "F002"])

    def lose_first_fingers_samples(number: int, reply: bytes) -> bytes:
        frame = proto.decode_frame(reply)
        return b"" if frame.type == proto.FrameType.SAMPLE and frame.addr == 0 else reply

    link = TactileLink(Line(device, clock, lose_first_fingers_samples), "/dev/ttyUSB0", lambda: clock[0], 0.02)
    link.identify(0.1)
    started = clock[0]
    assert [s.finger.finger_id for s in link.poll(link.fingers)] == ["F002"]
    assert clock[0] - started < 0.02  # not the reply timeout: F002's answer says F001's will not come
    assert link.stats.finger(0).lost_replies == 1


def drop_a_byte(reply: bytes) -> bytes:
    return reply[:20] + reply[21:]


def flip_a_bit(reply: bytes) -> bytes:
    return reply[:30] + bytes((reply[30] ^ 0x10,)) + reply[31:]


@pytest.mark.parametrize("damage", [drop_a_byte, flip_a_bit])
def test_a_damaged_last_reply_ends_the_poll_without_waiting_out_the_timeout(tmp_path, damage):
    """The second finger's reply loses a byte (silence inside a frame) or gets a bad CRC (silence after)."""
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001", "F002"])

    def damage_the_second(number: int, reply: bytes) -> bytes:
        frame = proto.decode_frame(reply)
        return damage(reply) if frame.type == proto.FrameType.SAMPLE and frame.addr == 1 else reply

    link = TactileLink(Line(device, clock, damage_the_second), "/dev/ttyUSB0", lambda: clock[0], 0.02)
    link.identify(0.1)
    started = clock[0]
    assert [s.finger.finger_id for s in link.poll(link.fingers)] == ["F001"]
    assert clock[0] - started < 0.01 and link.stats.bad_frames == 1 and link.stats.finger(1).lost_replies == 1
    assert [s.finger.finger_id for s in link.poll(link.fingers)] == ["F001"]  # not thrown off by the last one


def test_a_fake_sync_in_front_of_the_replies_loses_none_of_them(tmp_path):
    """A garbage burst that starts like a frame, whose length swallows both real replies."""
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F001", "F002"])

    def fake_sync_before_the_first(number: int, reply: bytes) -> bytes:
        frame = proto.decode_frame(reply)
        if frame.type == proto.FrameType.SAMPLE and frame.addr == 0:
            return b"\xa5\x5a\x82\x00\x07\xf0" + reply  # a header whose length (240) swallows both
        return reply

    link = TactileLink(Line(device, clock, fake_sync_before_the_first), "/dev/ttyUSB0", lambda: clock[0], 0.02)
    link.identify(0.1)
    started = clock[0]
    assert [s.finger.finger_id for s in link.poll(link.fingers)] == ["F001", "F002"]
    assert clock[0] - started < 0.01 and link.stats.bad_frames == 1


def test_a_legacy_reply_with_bytes_behind_it_is_dropped_and_later_replies_stay_aligned(tmp_path):
    clock = [0.0]
    device = VirtualTactileDevice(str(tmp_path / "unused"), ["F009"], mode="legacy", record_sent=100)

    def garbage_in_front_of_the_fifth(number: int, reply: bytes) -> bytes:
        return b"\x01\x02" + reply if number == 4 else reply

    class Split(Line):
        """Delivers a reply with extra bytes in two reads: 50 bytes, then the rest."""

        def read(self, timeout_s: float) -> bytes:
            data = super().read(timeout_s)
            if len(data) > 50:
                self.ready.insert(0, data[50:])
                return data[:50]
            return data

    link = TactileLink(Split(device, clock, garbage_in_front_of_the_fifth), "/dev/ttyUSB3", lambda: clock[0], 0.02)
    link.identify(0.05)  # three replies
    published = [s for _ in range(6) for s in link.poll(link.fingers)]
    sent = {tuple(c) for c in device.sent.values()}
    assert len(published) == 5 and all(tuple(s.counts) in sent for s in published)
    assert link.stats.bad_frames == 1
