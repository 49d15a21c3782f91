"""The PG70: SMP frames byte for byte, the simulated module's physics, the driver against the virtual module."""

from __future__ import annotations

import itertools
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_common.ros_cli import wait_until
from remodel_common.serial_transport import open_serial_port
from remodel_grasp.errors import GripperRejectedError, GripperRequestError, GripperTimeoutError
from remodel_grasp.pg70 import smp
from remodel_grasp.pg70.driver import PG70Driver
from remodel_grasp.pg70.pg70_node import PG70Node
from sim_serial.pg70_physics import FORCE_PER_AMP_N, MotionEnd, PG70Physics
from sim_serial.virtual_pg70 import VirtualPG70

from remodel_msgs.msg import GripperState
from remodel_msgs.srv import GripperMove, GripperTrigger
from tests.conftest import set_parameters_through_service, spin_until

WORKED_FRAMES = {  # devices.md, module id 12
    "REFERENCE": "05 0C 01 92 40 F2",
    "ACK": "05 0C 01 8B 81 38",
    "STOP": "05 0C 01 91 00 F3",
}


# -- the codec -------------------------------------------------------------------------
def test_crc_check_value():
    assert smp.crc16_arc(b"123456789") == 0xBB3D


@pytest.mark.parametrize("name", sorted(WORKED_FRAMES))
def test_commands_without_data_match_the_worked_frames(name):
    assert smp.encode_request(12, smp.Command[name]) == bytes.fromhex(WORKED_FRAMES[name])


def test_get_state_and_move_pos_match_the_worked_frames():
    assert smp.get_state_request(12, 0.0, smp.StateMode.POSITION) == bytes.fromhex("05 0C 06 95 00 00 00 00 01 85 C0")
    move_10mm = smp.encode_request(12, smp.Command.MOVE_POS, smp.encode_floats(10.0))
    assert move_10mm == bytes.fromhex("05 0C 05 B0 00 00 20 41 94 40")


def test_move_pos_keeps_fractional_millimetres():
    frame = smp.move_pos_request(12, 12.75, 33.5, 150.25)
    (message,) = smp.StreamDecoder().feed(frame)
    assert smp.decode_floats(message.data, 3) == (12.75, 33.5, 150.25)


def test_decoder_drops_a_corrupt_frame_and_keeps_the_next():
    good = smp.encode(smp.HEADER_REPLY, 12, smp.Command.STOP, smp.OK_REPLY)
    bad = bytearray(good)
    bad[4] ^= 0x01
    decoder = smp.StreamDecoder()
    got = list(decoder.feed(b"\xff\x00" + bytes(bad) + good))
    assert got == [smp.Message(smp.HEADER_REPLY, 12, smp.Command.STOP, b"OK")]
    assert decoder.stats.crc_errors == 1


def test_decoder_reassembles_frames_split_anywhere():
    frames = [smp.get_state_request(12), smp.move_pos_request(12, 5.0, 20.0, 100.0), smp.encode_request(3, 0x91)]
    stream = b"".join(frames)
    for cut in range(1, len(stream)):
        decoder = smp.StreamDecoder()
        got = list(decoder.feed(stream[:cut])) + list(decoder.feed(stream[cut:]))
        assert [smp.encode(m.header, m.module_id, m.command, m.data) for m in got] == frames


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_decoder_never_raises_and_yields_only_crc_valid_frames(noise):
    for message in smp.StreamDecoder().feed(noise):
        frame = smp.encode(message.header, message.module_id, message.command, message.data)
        assert frame in noise  # whatever it yields was a complete, CRC-valid frame in the input


def test_state_data_round_trip_for_every_mode():
    for mode in (smp.StateMode(m) for m in range(1, 8)):
        data = smp.encode_state_data(mode, 12.5, -3.0, 0.25, 0xA1, 0xD9)
        reply = smp.decode_state_data(data, mode)
        assert reply.status == smp.Status(0xA1) and reply.error_code == 0xD9
        assert reply.position_mm == (12.5 if mode & smp.StateMode.POSITION else None)
        assert reply.velocity_mm_s == (-3.0 if mode & smp.StateMode.VELOCITY else None)
        assert reply.current_a == (0.25 if mode & smp.StateMode.CURRENT else None)
    with pytest.raises(smp.SmpError):
        smp.decode_state_data(b"\x00\x00", smp.StateMode.POSITION)


# -- the physics ---------------------------------------------------------------------------
def referenced_physics(position_mm: float = 60.0) -> PG70Physics:
    return PG70Physics(position_mm=position_mm, target_mm=position_mm, referenced=True, time_s=0.0)


def test_move_respects_velocity_and_acceleration_and_its_estimate():
    p = referenced_physics(60.0)
    assert p.move(0.0, 10.0, 50.0, 200.0) == 0
    estimate = p.estimated_time_s()
    t, dt, last_v, positions = 0.0, 0.002, 0.0, []
    while p.moving and t < 5.0:
        t += dt
        p.advance(t)
        assert abs(p.velocity_mm_s) <= 50.0 + 1e-9
        if p.moving:
            assert abs(p.velocity_mm_s - last_v) <= 200.0 * dt + 1e-6
        else:
            assert abs(last_v) < 1.0  # the last few micrometres end in a stop from under 1 mm/s
        assert p.brake != p.moving
        last_v = p.velocity_mm_s
        positions.append(p.position_mm)
    assert p.position_mm == 10.0 and p.position_reached and p.brake
    assert p.take_motion_ends() == [MotionEnd.REACHED]
    assert t == pytest.approx(estimate, abs=0.02)
    assert all(b <= a for a, b in itertools.pairwise(positions))  # no overshoot, no reversal


def test_closing_on_a_cable_stops_at_its_diameter_and_reports_contact():
    p = referenced_physics(40.0)
    p.object_width_mm = 4.0
    p.move(0.0, 0.0, 80.0, 300.0, current_a=0.8)
    p.advance(2.0)
    force = 0.8 * FORCE_PER_AMP_N
    assert p.in_contact and not p.moving and p.move_end and not p.position_reached
    assert p.position_mm == pytest.approx(4.0 - force / 10.0)
    assert p.grip_force_n == pytest.approx(force) and p.current_a == pytest.approx(0.8)
    assert p.take_motion_ends() == [MotionEnd.BLOCKED]
    p.move(2.0, 30.0, 80.0, 300.0)  # opening releases it
    p.advance(4.0)
    assert not p.in_contact and p.grip_force_n == 0.0 and p.position_mm == 30.0


def test_moves_are_refused_until_referenced_and_reference_opens_fully():
    p = PG70Physics(position_mm=20.0, target_mm=20.0, time_s=0.0)
    assert p.move(0.0, 10.0, 50.0, 200.0) == smp.ERROR_NOT_REFERENCED
    assert p.reference(0.0) == 0
    p.advance(5.0)
    assert p.referenced and p.position_mm == smp.POSITION_MAX_MM


def test_fast_stop_latches_until_acknowledged_and_limits_are_checked():
    p = referenced_physics(50.0)
    p.move(0.0, 0.0, 50.0, 200.0)
    p.advance(0.2)
    assert p.fast_stop(0.2) == 0
    stopped_at = p.position_mm
    assert not p.moving and p.status & smp.Status.ERROR and p.error_code == smp.ERROR_EMERGENCY_STOP
    assert p.move(0.3, 10.0, 50.0, 200.0) == smp.ERROR_EMERGENCY_STOP
    p.advance(1.0)
    assert p.position_mm == stopped_at
    p.acknowledge(1.0)
    assert p.move(1.0, 70.0, 50.0, 200.0) == smp.ERROR_VALUE_OUT_OF_RANGE
    assert p.move(1.0, 10.0, 90.0, 200.0) == smp.ERROR_VALUE_OUT_OF_RANGE
    assert p.move(1.0, 10.0, 50.0, 200.0) == 0


# -- the driver against the virtual module on a real pty ----------------------------------
@pytest.fixture
def pg70(port_dir):
    port = str(port_dir / "ttyUSB1")
    device = VirtualPG70(port, physics=PG70Physics(position_mm=60.0, target_mm=60.0))  # near the reference end
    device.start()
    driver = PG70Driver(open_serial_port(port, 9600), time.monotonic, reply_timeout_s=0.2)
    yield device, driver
    driver.close()
    device.stop()


def referenced(driver: PG70Driver) -> None:
    driver.reference()
    assert wait_until(lambda: driver.read_state().status & smp.Status.REFERENCED, 5.0)


def test_driver_references_and_moves_without_waiting_for_the_motion(pg70):
    _device, driver = pg70
    with pytest.raises(GripperRejectedError) as refused:
        driver.move_position(10.0, 40.0, 200.0)
    assert refused.value.error_code == smp.ERROR_NOT_REFERENCED
    referenced(driver)
    assert driver.read_state().position_mm == pytest.approx(69.0)
    t0 = time.monotonic()
    estimate = driver.move_position(20.5, 40.0, 200.0)
    assert time.monotonic() - t0 < 0.1 < estimate  # the call returned long before the motion could end
    assert driver.read_state().status & smp.Status.MOVING
    assert wait_until(lambda: driver.read_state().status & smp.Status.POSITION_REACHED, 5.0)
    state = driver.read_state()
    assert state.position_mm == pytest.approx(20.5) and state.status & smp.Status.BRAKE
    assert driver.last_motion_end is not None and not driver.last_motion_end.blocked


def test_driver_stop_halts_a_motion_midway(pg70):
    _device, driver = pg70
    referenced(driver)
    driver.move_position(0.0, 20.0, 200.0)
    time.sleep(0.5)
    driver.stop()
    assert wait_until(lambda: not driver.read_state().status & smp.Status.MOVING, 2.0)
    position = driver.read_state().position_mm
    assert 20.0 < position < 65.0
    time.sleep(0.2)
    assert driver.read_state().position_mm == position


def test_driver_error_and_acknowledge(pg70):
    device, driver = pg70
    referenced(driver)
    device.inject_error(smp.ERROR_CURRENT_TOO_HIGH, time.monotonic())
    state = driver.read_state()
    assert state.status & smp.Status.ERROR and state.error_code == smp.ERROR_CURRENT_TOO_HIGH
    with pytest.raises(GripperRejectedError, match="current too high"):
        driver.move_position(30.0, 40.0, 200.0)
    driver.acknowledge()
    assert not driver.read_state().status & smp.Status.ERROR
    driver.move_position(60.0, 40.0, 200.0)


def test_driver_reports_contact_on_a_cable(pg70):
    device, driver = pg70
    referenced(driver)
    device.set_object_width(3.0)
    driver.move_position(0.0, 80.0, 320.0)
    assert wait_until(lambda: driver.read_state().status & smp.Status.MOVE_END, 3.0)
    state = driver.read_state()
    assert not state.status & smp.Status.POSITION_REACHED
    assert state.position_mm == pytest.approx(3.0 - device.physics.grip_force_n / 10.0)
    assert state.current_a > 0.0 and device.grip_force_n(time.monotonic()) > 0.0
    assert driver.last_motion_end is not None and driver.last_motion_end.blocked


def test_driver_rejects_out_of_range_requests_before_sending(pg70):
    device, driver = pg70
    sent = device.stats.requests
    for args in ((70.0, 40.0, 200.0), (10.0, 0.0, 200.0), (10.0, 40.0, 400.0), (-1.0, 40.0, 200.0)):
        with pytest.raises(GripperRequestError):
            driver.move_position(*args)
    assert device.stats.requests == sent


def test_corrupt_replies_are_detected_and_never_returned(pg70):
    device, driver = pg70
    referenced(driver)
    truth = driver.read_state()
    device.faults.corrupt_byte_prob = 0.02
    good = timeouts = 0
    for _ in range(150):
        try:
            state = driver.read_state()
        except GripperTimeoutError:
            timeouts += 1
            continue
        good += 1
        assert state == truth
    assert driver.decoder.stats.crc_errors > 10  # faults were really injected and seen
    assert good > 130 and good + timeouts == 150


def test_silent_module_times_out_with_advice(pg70):
    device, driver = pg70
    device.faults.stalled = True
    with pytest.raises(GripperTimeoutError, match="check the port"):
        driver.read_state()


# -- pg70_node in-process, against the virtual module ---------------------------------------
class PG70NodeRig:
    """pg70_node on ``port`` with the given parameters, and a client node that keeps gripper/state and
    calls the node's services and parameter service, all spun by ``executor``."""

    def __init__(self, ros_context, executor, port: str, **params: object) -> None:  # type: ignore[no-untyped-def]
        self.executor = executor
        overrides = [Parameter("port", value=port), *(Parameter(k, value=v) for k, v in params.items())]
        self.node = PG70Node(context=ros_context, parameter_overrides=overrides)
        self.client = Node("pg70_client", context=ros_context)
        self.states: list[GripperState] = []
        self.client.create_subscription(GripperState, "gripper/state", self.states.append, 100)
        self.move = self.client.create_client(GripperMove, "gripper/move")
        self.acknowledge = self.client.create_client(GripperTrigger, "gripper/acknowledge")
        for n in (self.node, self.client):
            executor.add_node(n)

    def call(self, client, request):  # type: ignore[no-untyped-def]
        future = client.call_async(request)
        assert spin_until(self.executor, future.done, 5.0)
        return future.result()

    def set_parameters(self, **values: object) -> None:
        results = set_parameters_through_service(self.executor, self.client, "pg70_node", **values)
        assert all(r.successful for r in results), [r.reason for r in results]

    def destroy(self) -> None:
        self.node.destroy_node()
        self.client.destroy_node()


def test_pg70_node_references_serves_moves_and_reconnects(ros_context, executor, port_dir):

    port = str(port_dir / "ttyUSB1")
    device = VirtualPG70(port, physics=PG70Physics(position_mm=60.0, target_mm=60.0))
    device.start()
    rig = PG70NodeRig(ros_context, executor, port, state_rate_hz=50.0, reconnect_period_s=0.1)
    node, states, move, acknowledge, call, client_node = (
        rig.node,
        rig.states,
        rig.move,
        rig.acknowledge,
        rig.call,
        rig.client,
    )

    try:
        assert spin_until(executor, lambda: states and states[-1].referenced and states[-1].position_reached, 10)
        assert states[-1].connected and states[-1].position_mm == pytest.approx(69.0)
        response = call(move, GripperMove.Request(position_mm=25.0, speed_mm_s=60.0))
        assert response.success and response.estimated_time_s > 0.3 and response.state.moving
        assert spin_until(executor, lambda: states[-1].position_reached and states[-1].position_mm == 25.0, 5)
        # A move that names no speed uses default_speed_mm_s, which can be set while the node runs.
        assert set_parameters_through_service(executor, client_node, "pg70_node", default_speed_mm_s=5.0)[0].successful
        slow = call(move, GripperMove.Request(position_mm=30.0))
        assert slow.success and slow.estimated_time_s > 0.9  # 5 mm at 5 mm/s
        assert spin_until(executor, lambda: states[-1].position_reached and states[-1].position_mm == 30.0, 5)
        refused = call(move, GripperMove.Request(position_mm=80.0))
        assert not refused.success and "position_mm" in refused.message
        device.inject_error(smp.ERROR_EMERGENCY_STOP, time.monotonic())
        assert spin_until(executor, lambda: states[-1].error and states[-1].error_code == 0xD9, 5)
        assert "emergency stop" in states[-1].error_text
        assert not call(move, GripperMove.Request(position_mm=30.0)).success
        assert call(acknowledge, GripperTrigger.Request()).success
        assert spin_until(executor, lambda: not states[-1].error, 5)

        device.unplug()
        assert spin_until(executor, lambda: not states[-1].connected, 5)
        assert not call(move, GripperMove.Request(position_mm=30.0)).success
        device.replug()
        assert spin_until(executor, lambda: states[-1].connected, 10)
        assert node.reconnects == 2 and states[-1].position_mm == pytest.approx(30.0)
    finally:
        rig.destroy()
        device.stop()


def test_pg70_node_rejects_an_invalid_parameter(ros_context):

    with pytest.raises(Exception, match="state_rate_hz"):
        PG70Node(context=ros_context, parameter_overrides=[Parameter("state_rate_hz", value=1000.0)])


def test_pg70_node_parameters_set_at_run_time_act_on_the_next_move_and_connection(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB1")
    device = VirtualPG70(port, physics=PG70Physics(position_mm=30.0, target_mm=30.0, referenced=False))
    # Started before its module is plugged in.
    rig = PG70NodeRig(ros_context, executor, port, state_rate_hz=50.0, reconnect_period_s=0.1)
    states, move, call, set_parameters = rig.states, rig.move, rig.call, rig.set_parameters

    try:
        assert spin_until(executor, lambda: states and not states[-1].connected, 5)
        set_parameters(reference_on_start=False)
        device.start()
        assert spin_until(executor, lambda: states[-1].connected, 5)
        spin_until(executor, lambda: False, 0.5)
        assert not states[-1].referenced and states[-1].position_mm == pytest.approx(30.0)  # left as it was

        # A reconnect waits reconnect_period_s after the failed attempt; and references now that it may.
        set_parameters(reconnect_period_s=2.0, reference_on_start=True)
        device.unplug()
        assert spin_until(executor, lambda: not states[-1].connected, 5)
        lost = time.monotonic()
        spin_until(executor, lambda: False, 0.3)  # the first attempt fails on the missing port
        device.replug()
        assert spin_until(executor, lambda: states[-1].connected, 5)
        assert time.monotonic() - lost >= 1.6
        assert spin_until(executor, lambda: states[-1].referenced and states[-1].position_reached, 10)

        # A move that names no acceleration uses default_acceleration_mm_s2.
        brisk = call(move, GripperMove.Request(position_mm=60.0, speed_mm_s=40.0))
        assert brisk.success and spin_until(executor, lambda: states[-1].position_mm == pytest.approx(60.0), 5)
        set_parameters(default_acceleration_mm_s2=10.0)
        gentle = call(move, GripperMove.Request(position_mm=50.0, speed_mm_s=40.0))
        # 10 mm: 2 sqrt(10 / 10) = 2 s at 10 mm/s^2, 0.45 s at the default 200 mm/s^2.
        assert brisk.estimated_time_s < 0.6 and gentle.estimated_time_s > 1.8, (brisk, gentle)
    finally:
        rig.destroy()
        device.stop()


class DeafToReferenceAtFirst(VirtualPG70):
    """A module that never hears REFERENCE for its first ``deaf_s`` (the request damaged on the way in,
    every time), and hears everything after."""

    def __init__(self, port: str, deaf_s: float) -> None:
        super().__init__(port, physics=PG70Physics(position_mm=30.0, target_mm=30.0, referenced=False))
        self.deaf_until = time.monotonic() + deaf_s
        self.references_missed = 0

    def handle_bytes(self, data: bytes, now_s: float) -> list[bytes]:
        reference = smp.encode_request(self.module_id, smp.Command.REFERENCE)
        if reference in data and time.monotonic() < self.deaf_until:
            self.references_missed += 1
            data = data.replace(reference, b"")
        return super().handle_bytes(data, now_s)


def test_pg70_node_references_again_when_the_first_reference_was_lost(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB1")
    device = DeafToReferenceAtFirst(port, deaf_s=1.5)
    device.start()
    rig = PG70NodeRig(
        ros_context, executor, port, state_rate_hz=20.0, reply_timeout_s=0.1, retries=1, reconnect_period_s=0.5
    )
    states = rig.states
    try:
        assert spin_until(executor, lambda: states and states[-1].connected, 5)
        assert device.references_missed >= 2  # both tries of the first REFERENCE went unheard
        assert spin_until(executor, lambda: states[-1].referenced and states[-1].position_reached, 10)
        assert states[-1].position_mm == pytest.approx(69.0)  # referencing opens fully
    finally:
        rig.destroy()
        device.stop()


def test_pg70_node_managed_configures_activates_refuses_when_inactive_and_closes(ros_context, executor, port_dir):
    from rclpy.lifecycle import TransitionCallbackReturn

    port = str(port_dir / "ttyUSB1")
    absent = PG70NodeRig(ros_context, executor, port, managed=True, reply_timeout_s=0.05, retries=0)
    try:
        assert absent.node.lifecycle_state == "unconfigured"
        assert absent.node.trigger_configure() == TransitionCallbackReturn.FAILURE  # nothing on the port yet
        assert "configure again" in str(absent.node.transition_error)
        assert absent.node.lifecycle_state == "unconfigured"
    finally:
        absent.destroy()
    device = VirtualPG70(port, physics=PG70Physics(position_mm=60.0, target_mm=60.0))
    device.start()
    rig = PG70NodeRig(ros_context, executor, port, managed=True, state_rate_hz=50.0)
    try:
        spin_until(executor, lambda: False, 0.3)
        assert rig.states == []  # unconfigured: no state published
        assert rig.node.trigger_configure() == TransitionCallbackReturn.SUCCESS
        assert rig.node.driver is not None and rig.node.lifecycle_state == "inactive"
        refused = rig.call(rig.move, GripperMove.Request(position_mm=30.0))
        assert not refused.success and "inactive" in refused.message
        assert rig.node.trigger_activate() == TransitionCallbackReturn.SUCCESS
        assert spin_until(executor, lambda: rig.states and rig.states[-1].referenced, 10)
        assert rig.call(rig.move, GripperMove.Request(position_mm=30.0, speed_mm_s=60.0)).success
        assert rig.node.trigger_deactivate() == TransitionCallbackReturn.SUCCESS
        spin_until(executor, lambda: False, 0.2)
        count = len(rig.states)
        spin_until(executor, lambda: False, 0.4)
        assert len(rig.states) == count  # no polls while inactive
        assert rig.node.trigger_cleanup() == TransitionCallbackReturn.SUCCESS
        assert rig.node.driver is None and rig.node.lifecycle_state == "unconfigured"
    finally:
        rig.destroy()
        device.stop()
