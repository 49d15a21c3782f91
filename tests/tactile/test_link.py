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
    TactileLink,
    candidate_ports,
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
