"""read_sensor_node, wire_params_node and tactile_device in-process, over DDS, against virtual fingers on ptys."""

from __future__ import annotations

import array
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_common.errors import ConfigurationError
from remodel_common.topics import port_token, tactile_topic
from remodel_tactile.errors import FingerSelectionError, NoFingerFoundError
from remodel_tactile.protocol import VOLTS_PER_COUNT
from remodel_tactile.read_sensor_node import ReadSensorNode
from remodel_tactile.wire_fit import SeedWireEstimator
from remodel_tactile.wire_params_node import WireParamsNode
from sim_serial.tactile_device import TactileDeviceNode
from sim_serial.tactile_physics import NO_CONTACT
from sim_serial.tactile_physics import WireContact as Contact
from sim_serial.virtual_finger import VirtualTactileDevice
from std_srvs.srv import Trigger

from remodel_msgs.msg import (
    Centroids,
    FirstOrderParams,
    GripperState,
    SecondOrderParams,
    TactileSensorData,
    WireContact,
    WireEstimate,
)
from tests.conftest import spin_until


def read_node(ros_context, port: str, **params) -> ReadSensorNode:
    overrides = [
        Parameter("ports", value=[port]),
        Parameter("port_patterns", value=[""]),
        Parameter("interactive", value=False),
    ]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return ReadSensorNode(context=ros_context, parameter_overrides=overrides)


class Recorder(Node):
    def __init__(self, context, topics: dict[str, type]) -> None:
        super().__init__("recorder", context=context)
        self.got: dict[str, list] = {t: [] for t in topics}
        for topic, cls in topics.items():
            self.create_subscription(cls, topic, self.got[topic].append, 5000)


def wire_params_rig(ros_context, executor, finger_id: str, topics: dict[str, type], **params):
    """wire_params_node (parameters as given, fast discovery), a talker publishing the finger's tactile
    topic, and a Recorder of ``topics``; waits until the node has found the finger."""
    overrides = [Parameter("discovery_period_s", value=0.1)] + [Parameter(k, value=v) for k, v in params.items()]
    node = WireParamsNode(context=ros_context, parameter_overrides=overrides)
    talker = Node("talker", context=ros_context)
    pub = talker.create_publisher(TactileSensorData, f"TactileData_dev_ttyUSB9_{finger_id}", 10)
    rec = Recorder(ros_context, topics)
    for n in (node, talker, rec):
        executor.add_node(n)
    assert spin_until(executor, lambda: finger_id in node.fingers, 10)
    return node, talker, pub, rec


def frame_message(finger_id: str, volts: np.ndarray) -> TactileSensorData:
    """An offset-removed 5 x 5 frame of ``finger_id`` on /dev/ttyUSB9."""
    return TactileSensorData(
        port="/dev/ttyUSB9", finger_id=finger_id, offset_removed=True, rows=5, cols=5,
        voltages=array.array("f", np.asarray(volts, dtype=np.float32).reshape(-1).tobytes()),
    )  # fmt: skip


def stamp_of(msg) -> tuple[int, int]:  # type: ignore[no-untyped-def]
    return msg.header.stamp.sec, msg.header.stamp.nanosec


def in_contact_pairs(frames: list, outputs: list) -> list[tuple[np.ndarray, object]]:
    """(the frame's voltages, the output published for it) for each output in contact, matched by stamp."""
    by_stamp = {stamp_of(m): m for m in outputs}
    pairs = []
    for frame in frames:
        output = by_stamp.get(stamp_of(frame))
        if output is not None and output.in_contact:
            pairs.append((np.asarray(frame.voltages, dtype=np.float32), output))
    return pairs


def test_topic_names_follow_the_deliverable():
    assert tactile_topic("/dev/ttyUSB0", "F001", raw=True) == "TactileData_dev_ttyUSB0_F001_raw"
    assert tactile_topic("/dev/ttyUSB0", "F001", raw=False) == "TactileData_dev_ttyUSB0_F001"
    assert port_token("/tmp/a.b/ttyUSB1") == "tmp_a_b_ttyUSB1"


def test_read_sensor_node_publishes_raw_and_offset_removed(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001"], record_sent=20000) as dev:
        node = read_node(ros_context, port, offset_samples=50)
        raw_topic, topic = "/" + tactile_topic(port, "F001", True), "/" + tactile_topic(port, "F001", False)
        rec = Recorder(
            ros_context, {raw_topic: TactileSensorData, topic: TactileSensorData, "/diagnostics": DiagnosticArray}
        )
        for n in (node, rec):
            executor.add_node(n)
        try:
            assert spin_until(executor, lambda: len(rec.got[topic]) >= 60, 15)
            raw, removed = rec.got[raw_topic], rec.got[topic]
            assert raw[0].port == port and raw[0].finger_id == "F001" and not raw[0].offset_removed
            assert removed[0].offset_removed and len(removed[0].voltages) == 25
            assert raw[0].header.frame_id == "finger_F001"
            # Every offset-removed frame is its raw frame minus the node's offset (the mean of its
            # first 50 samples: tests/test_offset.py), matched by stamp.
            by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): np.asarray(m.voltages) for m in raw}
            offset = node.channels[0].offset.offset_v
            assert offset is not None and np.all((offset > 0.3) & (offset < 1.3))  # the cells' baselines
            matched = 0
            for m in removed[:30]:
                key = (m.header.stamp.sec, m.header.stamp.nanosec)
                if key in by_stamp:
                    assert np.allclose(np.asarray(m.voltages), by_stamp[key] - offset, atol=1e-5)
                    matched += 1
            assert matched >= 10
            # Rate within loose bounds over one second.
            start = len(raw)
            t0 = time.monotonic()
            spin_until(executor, lambda: time.monotonic() - t0 > 1.0, 3)
            rate = (len(rec.got[raw_topic]) - start) / (time.monotonic() - t0)
            assert 250 < rate < 650
            assert spin_until(executor, lambda: bool(rec.got["/diagnostics"]), 5)
            status = rec.got["/diagnostics"][-1].status[0]
            values = {kv.key: kv.value for kv in status.values}
            assert values["bad_frames"] == "0" and values["connected"] == "True"
            # Published voltages are exactly what the device sent.
            sent = {tuple(c) for c in dev.sent_snapshot().values()}
            for m in raw[:200]:
                assert tuple(np.rint(np.asarray(m.voltages) / VOLTS_PER_COUNT).astype(int)) in sent
        finally:
            node.destroy_node()


def test_on_simulated_time_before_the_clock_speaks_frames_are_stamped_zero_not_refused(ros_context, executor, port_dir):
    """use_sim_time with no /clock yet: the node's time is 0, and a frame read a moment before the stamp
    was taken must not go below it (rclpy refuses negative times: the reading thread died of it)."""
    port = str(port_dir / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001"]):
        node = read_node(ros_context, port, use_sim_time=True)
        topic = "/" + tactile_topic(port, "F001", True)
        rec = Recorder(ros_context, {topic: TactileSensorData})
        for n in (node, rec):
            executor.add_node(n)
        try:
            assert spin_until(executor, lambda: len(rec.got[topic]) >= 20, 15)
            assert all((m.header.stamp.sec, m.header.stamp.nanosec) == (0, 0) for m in rec.got[topic])
        finally:
            for n in (node, rec):
                n.destroy_node()


def test_corrupt_frames_are_counted_never_published(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001", "F002"], contact=Contact(offset_mm=2.0), record_sent=50000) as dev:
        node = read_node(ros_context, port, fingers=["all"], diagnostics_period_s=0.2)
        raw_topic = "/" + tactile_topic(port, "F002", True)
        rec = Recorder(ros_context, {raw_topic: TactileSensorData, "/diagnostics": DiagnosticArray})
        for n in (node, rec):
            executor.add_node(n)
        try:
            assert spin_until(executor, lambda: len(rec.got[raw_topic]) > 10, 15)
            dev.faults.flip_bit_prob = 0.2
            dev.faults.drop_byte_prob = 0.1
            count = len(rec.got[raw_topic])
            assert spin_until(executor, lambda: len(rec.got[raw_topic]) > count + 400, 20)

            def diag_bad() -> int:
                # Bad frames are the port's: a damaged frame names no finger for sure.
                for array_msg in reversed(rec.got["/diagnostics"]):
                    for st in array_msg.status:
                        if st.hardware_id == port:
                            return int({kv.key: kv.value for kv in st.values}["bad_frames"])
                return 0

            assert spin_until(executor, lambda: diag_bad() > 10, 5)
            sent = {tuple(c) for (fid, _), c in dev.sent_snapshot().items() if fid == "F002"}
            for m in rec.got[raw_topic]:
                assert tuple(np.rint(np.asarray(m.voltages) / VOLTS_PER_COUNT).astype(int)) in sent
        finally:
            node.destroy_node()


def test_unplug_is_reported_and_replug_recovers(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB0")
    dev = VirtualTactileDevice(port, ["F001"])
    dev.start()
    node = read_node(ros_context, port, reconnect_period_s=0.1, diagnostics_period_s=0.2)
    topic = "/" + tactile_topic(port, "F001", True)
    rec = Recorder(ros_context, {topic: TactileSensorData, "/diagnostics": DiagnosticArray})
    for n in (node, rec):
        executor.add_node(n)
    try:
        assert spin_until(executor, lambda: len(rec.got[topic]) > 20, 15)
        dev.unplug()
        assert spin_until(executor, lambda: not node.workers[0].connected, 5)

        def reported_disconnected() -> bool:
            last = rec.got["/diagnostics"][-1:] or [DiagnosticArray()]
            return any(s.level == s.ERROR and "disconnected" in s.message for s in last[0].status)

        assert spin_until(executor, reported_disconnected, 5)
        frozen = len(rec.got[topic])
        dev.replug()
        assert spin_until(executor, lambda: len(rec.got[topic]) > frozen + 50, 15)
        assert node.workers[0].reconnects == 1
    finally:
        node.destroy_node()
        dev.stop()


def test_zero_offset_service_restarts_the_offset(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001"]) as dev:
        node = read_node(ros_context, port, offset_samples=20)
        topic = "/" + tactile_topic(port, "F001", False)
        rec = Recorder(ros_context, {topic: TactileSensorData})
        client = rec.create_client(Trigger, "/read_sensor_node/zero_offset")
        for n in (node, rec):
            executor.add_node(n)
        try:
            assert spin_until(executor, lambda: len(rec.got[topic]) > 5, 15)
            dev.set_contact(Contact(force_n=3.0))  # pressed after the offset: a clear signal
            assert spin_until(executor, lambda: np.max(rec.got[topic][-1].voltages) > 0.2, 5)
            future = client.call_async(Trigger.Request())
            assert spin_until(executor, future.done, 5) and future.result().success
            assert spin_until(executor, lambda: np.max(np.abs(rec.got[topic][-1].voltages)) < 0.05, 5)
        finally:
            node.destroy_node()


def test_several_fingers_and_no_choice_stops_with_the_list(ros_context, port_dir):
    port = str(port_dir / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001", "F002"]), pytest.raises(FingerSelectionError) as err:
        read_node(ros_context, port)
    assert "fingers" in str(err.value) and len(err.value.candidates) == 2


def test_no_port_or_no_finger_is_a_clear_error(ros_context, port_dir):
    with pytest.raises(NoFingerFoundError, match="cannot open"):
        read_node(ros_context, str(port_dir / "absent"))
    with pytest.raises(NoFingerFoundError, match="no serial port matches"):
        read_node(ros_context, "", port_patterns=[str(port_dir / "ttyUSB*")])


@pytest.mark.parametrize("name, value", [("rate_hz", 5000.0), ("legacy_finger_id", "X"), ("baudrate", "fast")])
def test_invalid_parameter_stops_the_node_naming_it(ros_context, port_dir, name, value):
    with pytest.raises(ConfigurationError, match=name):
        read_node(ros_context, str(port_dir / "ttyUSB0"), **{name: value})


def test_wire_params_node_runs_algorithm_1_per_finger(ros_context, executor):
    topics = {
        "/first_order_params_F007": FirstOrderParams,
        "/second_order_params_F007": SecondOrderParams,
        "/centroids_F007": Centroids,
        "/wire_estimate_F007": WireEstimate,
    }
    node, _, pub, rec = wire_params_rig(ros_context, executor, "F007", topics)
    try:
        grid = np.zeros((5, 5))
        grid[1] = 0.6
        grid[2] = 0.3
        frame = grid.reshape(-1).astype(np.float32)
        msg = frame_message("F007", frame)
        msg.header.frame_id = "finger_F007"

        def all_arrived() -> bool:
            if not rec.got["/first_order_params_F007"]:
                pub.publish(msg)
            return all(rec.got.values())

        assert spin_until(executor, all_arrived, 10)
        expected = SeedWireEstimator().estimate(frame)
        first = rec.got["/first_order_params_F007"][0]
        assert first.in_contact and first.main_direction == FirstOrderParams.HORIZONTAL
        assert first.m == pytest.approx(expected.m, abs=1e-6) and first.n == pytest.approx(expected.n, abs=1e-5)
        assert first.header.frame_id == "finger_F007"
        assert rec.got["/second_order_params_F007"][0].c == pytest.approx(expected.c, abs=1e-5)
        assert list(rec.got["/centroids_F007"][0].y_mm) == pytest.approx(expected.centroid_y_mm.tolist(), abs=1e-5)
        # No contact: a clear output, no NaN.
        for topic in rec.got:
            rec.got[topic].clear()
        msg.voltages = array.array("f", np.zeros(25, np.float32).tobytes())

        def no_contact_arrived() -> bool:
            pub.publish(msg)
            return any(not m.in_contact for m in rec.got["/first_order_params_F007"]) and any(
                not m.in_contact for m in rec.got["/wire_estimate_F007"]
            )

        assert spin_until(executor, no_contact_arrived, 10)
        first = next(m for m in rec.got["/first_order_params_F007"] if not m.in_contact)
        assert (first.m, first.n) == (0.0, 0.0)
    finally:
        node.destroy_node()


def test_wire_estimate_has_its_uncertainty_and_the_diameter_only_while_the_gripper_holds_the_wire(
    ros_context, executor
):
    node, talker, pub, rec = wire_params_rig(
        ros_context,
        executor,
        "F008",
        {"/wire_estimate_F008": WireEstimate},
        gripper_state_topic="test_gripper/state",
        gripper_diameter_offset_mm=0.4,
        max_wire_diameter_mm=6.0,
    )
    gripper_pub = talker.create_publisher(GripperState, "test_gripper/state", 10)
    try:
        grid = np.zeros((5, 5))
        grid[1], grid[2], grid[3] = 0.25, 0.6, 0.25
        msg = frame_message("F008", grid.reshape(-1) + 0.01 * np.arange(25) % 0.03)

        def estimate_after(state: GripperState | None) -> WireEstimate:
            rec.got["/wire_estimate_F008"].clear()
            stamp = talker.get_clock().now().to_msg()
            if state is not None:
                state.header.stamp = stamp

                def state_arrived() -> bool:
                    gripper_pub.publish(state)
                    latest = node.wire_estimates.gripper.latest
                    return (
                        latest is not None
                        and latest.position_reached == state.position_reached
                        and (latest.position_mm == pytest.approx(state.position_mm))
                    )

                assert spin_until(executor, state_arrived, 10)
            msg.header.stamp = stamp

            def ours() -> list[WireEstimate]:  # not an estimate of a frame sent before this state
                return [e for e in rec.got["/wire_estimate_F008"] if e.header.stamp == stamp]

            def arrived() -> bool:
                pub.publish(msg)
                return bool(ours())

            assert spin_until(executor, arrived, 10)
            return ours()[-1]

        free = estimate_after(None)
        assert free.in_contact and free.diameter_source == WireEstimate.DIAMETER_UNKNOWN and free.diameter_mm == 0.0
        assert 0.0 < free.offset_std_mm < 1.0 and 0.0 < free.angle_std_rad < 0.5 and free.force_n == 0.0
        holding = dict(connected=True, referenced=True, moving=False, move_end=True, position_reached=False)
        held = estimate_after(GripperState(position_mm=2.1, **holding))
        assert held.diameter_source == WireEstimate.DIAMETER_GRIPPER
        assert held.diameter_mm == pytest.approx(2.5, abs=1e-5)  # opening + gripper_diameter_offset_mm
        wide = estimate_after(GripperState(position_mm=7.0, **holding))  # wider than max_wire_diameter_mm
        assert wide.diameter_source == WireEstimate.DIAMETER_UNKNOWN
        reached = estimate_after(GripperState(position_mm=2.1, **{**holding, "position_reached": True}))
        assert reached.diameter_source == WireEstimate.DIAMETER_UNKNOWN  # closed on nothing
    finally:
        node.destroy_node()


@pytest.mark.parametrize("estimator", ["learned", "refined"])
def test_the_estimator_parameter_picks_the_estimate_published(ros_context, executor, tmp_path, estimator):
    from remodel_tactile.learned_fit import KNOT_SPACING_MM, SPAN_MM, LearnedResponse, LearnedWireEstimator
    from remodel_tactile.refined_fit import RefinedCalibration, RefinedWireEstimator, save_calibration_file

    knots = np.arange(-1.0, SPAN_MM + 2.0, KNOT_SPACING_MM)[: len(np.arange(0.0, SPAN_MM + 1e-9, KNOT_SPACING_MM)) + 2]
    response = LearnedResponse((1.0,) * 25, (tuple(np.exp(-(knots**2) / 6.0)), tuple(0.1 * np.exp(-np.abs(knots)))))
    calibration = RefinedCalibration(learned=response)
    save_calibration_file(tmp_path / "cal.json", {"F009": calibration})
    node, _, pub, rec = wire_params_rig(
        ros_context,
        executor,
        "F009",
        {"/wire_estimate_F009": WireEstimate},
        calibration_file=str(tmp_path / "cal.json"),
        estimator=estimator,
    )
    try:
        learned = LearnedWireEstimator(response)
        # The load tilted along the wire: the response times 1 + 0.3 * u / 10 mm.
        along = learned._x * np.cos(0.2) + learned._y * np.sin(0.2)
        frame = (learned._design(np.array(1.3), np.array(0.2)) @ np.array([0.8, 0.05])) * (1 + 0.3 * along / 10)
        frame = frame.astype(np.float32)
        msg = frame_message("F009", frame)

        def arrived() -> bool:
            pub.publish(msg)
            return bool(rec.got["/wire_estimate_F009"])

        assert spin_until(executor, arrived, 10)
        got = rec.got["/wire_estimate_F009"][0]
        volts = frame.astype(np.float64)
        if estimator == "learned":
            assert got.offset_mm == pytest.approx(1.3, abs=2e-3) and got.angle_rad == pytest.approx(0.2, abs=5e-4)
            assert got.load_tilt == pytest.approx(0.3, abs=0.02)
        else:
            assert got.load_tilt == 0.0  # the refined estimator assumes an even load
            expected = RefinedWireEstimator(calibration).estimate(volts)
            assert got.offset_mm == pytest.approx(expected.offset_mm, abs=1e-4)
            assert abs(got.offset_mm - 1.3) > 1e-3  # not the learned answer: the profile family differs
    finally:
        node.destroy_node()


def test_tactile_device_node_serves_a_pty_and_takes_contacts(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB0")
    node = TactileDeviceNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("port", value=port),
            Parameter("finger_count", value=2),
            Parameter("contact_delay_s", value=0.05),
            Parameter("offset_mm", value=1.5),
            Parameter("truth_rate_hz", value=50.0),
        ],
    )
    rec = Recorder(ros_context, {"/sim/tactile_truth": WireContact})
    pub = rec.create_publisher(WireContact, "/sim/set_contact", 10)
    for n in (node, rec):
        executor.add_node(n)
    try:
        assert [f.finger_id for f in node.device.fingers] == ["F001", "F002"]
        assert spin_until(executor, lambda: node.device.fingers[0].contact.offset_mm == 1.5, 5)
        assert node.set_parameters([Parameter("angle_rad", value=0.2)])[0].successful
        assert node.device.fingers[1].contact.angle_rad == pytest.approx(0.2)
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 5)
        pub.publish(WireContact(finger_id="F002", in_contact=False, diameter_mm=2.0, force_n=1.0))
        assert spin_until(executor, lambda: not node.device.fingers[1].contact.in_contact, 5)
        assert node.device.fingers[0].contact.in_contact
        assert spin_until(
            executor, lambda: any(m.finger_id == "F002" and not m.in_contact for m in rec.got["/sim/tactile_truth"]), 5
        )
        assert node.set_parameters([Parameter("diameter_mm", value=50.0)])[0].successful is False
        assert node.device.fingers[0].contact != NO_CONTACT
    finally:
        node.destroy_node()


def test_tactile_device_contact_parameters_set_through_the_service_change_the_counts(ros_context, executor, port_dir):
    """Each of the contact's six parameters, as `ros2 param set` sends it, reaches both fingers' physics."""
    from tests.conftest import set_parameters_through_service

    node = TactileDeviceNode(
        context=ros_context,
        parameter_overrides=[Parameter("port", value=str(port_dir / "ttyUSB0")), Parameter("finger_count", value=2)],
    )
    client = Node("setter", context=ros_context)
    for n in (node, client):
        executor.add_node(n)

    def noiseless_volts() -> np.ndarray:
        finger = node.device.fingers[1]
        return np.asarray(finger.physics.response_v(finger.contact))

    try:
        for name, value in (
            ("offset_mm", 2.0),
            ("angle_rad", 0.3),
            ("curvature_per_mm", 0.02),
            ("diameter_mm", 4.0),
            ("force_n", 5.0),
            ("in_contact", False),
        ):
            before = noiseless_volts()
            result = set_parameters_through_service(executor, client, "tactile_device", **{name: value})[0]
            assert result.successful, (name, result.reason)

            # The device applies a new contact after its contact_delay_s, as a pad settles.
            def applied(name: str = name, value: object = value) -> bool:
                return all(getattr(f.contact, name) == pytest.approx(value) for f in node.device.fingers)

            assert spin_until(executor, applied, 5), name
            assert np.abs(noiseless_volts() - before).max() > 1e-3, f"{name}: the pad's voltages did not change"
    finally:
        client.destroy_node()
        node.destroy_node()


def test_a_board_damaged_at_start_up_is_scanned_again_and_found_with_all_its_fingers(ros_context, port_dir):
    """Every byte it sends is damaged for the first 0.4 s: the first scan fails, a later one finds both."""
    import threading

    port = str(port_dir / "ttyUSB0")
    with VirtualTactileDevice(port, ["F001", "F002"]) as dev:
        dev.faults.corrupt_byte_prob = 0.5
        threading.Timer(0.4, lambda: setattr(dev.faults, "corrupt_byte_prob", 0.0)).start()
        node = read_node(ros_context, port, fingers=["all"], reconnect_period_s=0.2, identify_timeout_ms=50.0)
        try:
            assert [c.finger.finger_id for c in node.channels] == ["F001", "F002"]
            assert node.workers[0].protocol == "framed"
        finally:
            node.destroy_node()


def test_a_framed_port_stays_framed_across_a_replug_with_damaged_replies(ros_context, executor, port_dir):
    port = str(port_dir / "ttyUSB0")
    dev = VirtualTactileDevice(port, ["F001", "F002"], record_sent=50000)
    dev.start()
    node = read_node(ros_context, port, fingers=["all"], reconnect_period_s=0.1, diagnostics_period_s=0.2)
    topics = {f: "/" + tactile_topic(port, f, True) for f in ("F001", "F002")}
    rec = Recorder(ros_context, {t: TactileSensorData for t in topics.values()} | {"/diagnostics": DiagnosticArray})
    for n in (node, rec):
        executor.add_node(n)
    try:
        assert spin_until(executor, lambda: all(len(rec.got[t]) > 20 for t in topics.values()), 15)
        dev.unplug()
        assert spin_until(executor, lambda: not node.workers[0].connected, 5)
        dev.faults.flip_bit_prob = 1.0  # every reply after the replug has a flipped bit, for a while
        dev.replug()
        spin_until(executor, lambda: False, 1.0)
        assert not node.workers[0].connected and node.workers[0].protocol == "framed"
        frozen = {t: len(rec.got[t]) for t in topics.values()}
        dev.faults.flip_bit_prob = 0.0
        assert spin_until(executor, lambda: all(len(rec.got[t]) > frozen[t] + 50 for t in topics.values()), 15)
        assert node.workers[0].link is not None and node.workers[0].link.mode == "framed"
        sent = {tuple(c) for c in dev.sent_snapshot().values()}
        for topic in topics.values():
            for m in rec.got[topic]:
                assert tuple(np.rint(np.asarray(m.voltages) / VOLTS_PER_COUNT).astype(int)) in sent

        # Diagnostics: the port's counters once, under the port; each finger's own under the finger.
        def latest() -> dict[str, dict[str, str]]:
            last = rec.got["/diagnostics"][-1]
            return {s.hardware_id: {kv.key: kv.value for kv in s.values} for s in last.status}

        # A report taken after the reconnect (one may have been on its way while the frames resumed).
        assert spin_until(executor, lambda: latest()[port]["reconnects"] == "1", 5)
        by_id = latest()
        assert set(by_id) == {port, f"{port}:F001", f"{port}:F002"}
        assert by_id[port]["protocol"] == "framed"
        assert "bad_frames" in by_id[port] and all("bad_frames" not in by_id[f"{port}:{f}"] for f in ("F001", "F002"))
        assert all("lost_replies" in by_id[f"{port}:{f}"] for f in ("F001", "F002"))
        assert "lost_replies" not in by_id[port]
    finally:
        node.destroy_node()
        dev.stop()


def test_fused_mode_publishes_algorithm_1_from_the_reading_process(ros_context, executor, port_dir):
    """read_sensor_node with fit_algorithm_1 fits the line itself, on the frames it publishes."""
    port = str(port_dir / "ttyFUSED")
    device = VirtualTactileDevice(port, ["F011"], seed=3)
    device.start()
    try:
        node = read_node(ros_context, port, fit_algorithm_1=True, offset_samples=5)
        topic = "/" + tactile_topic(port, "F011", raw=False)
        rec = Recorder(ros_context, {"/first_order_params_F011": FirstOrderParams, topic: TactileSensorData})
        for n in (node, rec):
            executor.add_node(n)
        try:
            assert spin_until(executor, lambda: len(rec.got[topic]) >= 5, 10)
            device.set_contact(Contact(True, 1.5, 0.1, 0.0, 2.5, 2.0))
            # Frames with the wire on them, and the line fitted from exactly those frames.
            assert spin_until(executor, lambda: sum(m.in_contact for m in rec.got["/first_order_params_F011"]) >= 5, 10)
            estimator = SeedWireEstimator()
            pairs = in_contact_pairs(rec.got[topic], rec.got["/first_order_params_F011"])
            for volts, line in pairs:
                expected = estimator.estimate(volts)
                assert line.m == pytest.approx(expected.m, abs=1e-5) and line.n == pytest.approx(expected.n, abs=1e-4)
                assert line.finger_id == "F011" and line.header.frame_id == "finger_F011"
            assert len(pairs) >= 3
        finally:
            node.destroy_node()
    finally:
        device.stop()


@pytest.mark.parametrize("mode, finger_id", [("framed", "F013"), ("legacy", "F000")])
def test_fit_wire_estimate_publishes_the_calibrated_estimate_from_the_reading_process(
    ros_context, executor, port_dir, tmp_path, mode, finger_id
):
    """read_sensor_node with fit_wire_estimate publishes wire_estimate_FXXX itself: the estimate of the
    calibration's learned response on exactly the frames it read, and no Algorithm 1 topic unless asked.
    Legacy: the step onto the wire is held back one poll, so that poll gives two frames of the finger,
    each estimated under its own stamp."""
    from remodel_tactile.calibrated_estimate import CalibratedWireEstimator
    from remodel_tactile.refined_fit import RefinedCalibration, save_calibration_file

    from tests.tactile.test_calibrated_estimate import learned_response

    calibration = RefinedCalibration(learned=learned_response())
    save_calibration_file(tmp_path / "cal.json", {finger_id: calibration})
    port = str(port_dir / "ttyESTIMATE")
    device = VirtualTactileDevice(port, [finger_id], seed=5, mode=mode)
    device.start()
    try:
        node = read_node(
            ros_context, port, fit_wire_estimate=True, calibration_file=str(tmp_path / "cal.json"), offset_samples=5
        )
        topic = "/" + tactile_topic(port, finger_id, raw=False)
        estimate_topic = f"/wire_estimate_{finger_id}"
        rec = Recorder(ros_context, {estimate_topic: WireEstimate, topic: TactileSensorData})
        for n in (node, rec):
            executor.add_node(n)
        try:
            assert node.channels[0].wire_estimate is not None and node.channels[0].algorithm1 is None
            assert spin_until(executor, lambda: len(rec.got[topic]) >= 5, 10)
            device.set_contact(Contact(True, 1.5, 0.1, 0.0, 2.5, 2.0))
            assert spin_until(executor, lambda: sum(m.in_contact for m in rec.got[estimate_topic]) >= 5, 10)
            assert node.count_publishers(f"/first_order_params_{finger_id}") == 0
            stamps = [stamp_of(m) for m in rec.got[estimate_topic]]
            assert len(set(stamps)) == len(stamps)
            if mode == "legacy":
                assert node.workers[0].link.stats.legacy_held_back >= 1
            # Every frame read between the first estimate and the last has its own (none lost to a second
            # frame of the same finger in one poll).
            inside = [stamp_of(m) for m in rec.got[topic] if stamps[0] <= stamp_of(m) <= stamps[-1]]
            estimated = set(stamps)
            missing = [k for k, t in enumerate(inside) if t not in estimated]
            assert len(inside) >= 5 and not missing, (len(inside), missing)
            expected_estimator = CalibratedWireEstimator(calibration, "learned")
            seed_estimator = SeedWireEstimator()
            pairs = in_contact_pairs(rec.got[topic], rec.got[estimate_topic])
            for volts, got in pairs:
                expected = expected_estimator.estimate(volts, seed_estimator.estimate(volts))
                # The message's floats are 32-bit.
                assert got.offset_mm == pytest.approx(expected.offset_mm, rel=1e-6, abs=1e-6)
                assert got.angle_rad == pytest.approx(expected.angle_rad, rel=1e-6, abs=1e-6)
                assert got.offset_std_mm == pytest.approx(expected.offset_std_mm, rel=1e-6, abs=1e-6)
                assert got.finger_id == finger_id and got.header.frame_id == f"finger_{finger_id}"
                assert got.diameter_source == WireEstimate.DIAMETER_UNKNOWN  # no gripper state was published
            assert len(pairs) >= 3
        finally:
            node.destroy_node()
    finally:
        device.stop()


def test_read_sensor_node_refuses_an_unreadable_calibration_file_naming_it(ros_context, port_dir, tmp_path):
    bad = tmp_path / "cal.json"
    bad.write_text("{not json")
    with pytest.raises(ConfigurationError, match="calibration_file"):
        read_node(ros_context, str(port_dir / "ttyUSB0"), fit_wire_estimate=True, calibration_file=str(bad))


def test_a_topic_nobody_reads_is_not_published_until_someone_subscribes(ros_context, executor, port_dir):
    """The 500 Hz loop serialises no message for a topic without subscribers; one that joins gets frames."""
    port = str(port_dir / "ttyLAZY")
    device = VirtualTactileDevice(port, ["F012"], seed=4)
    device.start()
    try:
        node = read_node(ros_context, port, fit_algorithm_1=True, offset_samples=5)
        channel = node.channels[0]
        assert channel.algorithm1 is not None
        publishers = {
            "raw": channel.raw_pub,
            "second": channel.algorithm1.second_pub,
            "centroids": channel.algorithm1.centroids_pub,
        }
        published = dict.fromkeys(publishers, 0)
        for name, publisher in publishers.items():
            real_publish = publisher.publish

            def counting(message, name=name, real_publish=real_publish):
                published[name] += 1
                real_publish(message)

            publisher.publish = counting  # a spy on the real publisher: it still publishes
        first = Recorder(ros_context, {"/first_order_params_F012": FirstOrderParams})
        for n in (node, first):
            executor.add_node(n)
        try:
            assert spin_until(executor, lambda: len(first.got["/first_order_params_F012"]) >= 50, 10)
            assert published == {"raw": 0, "second": 0, "centroids": 0}
            raw_topic = "/" + tactile_topic(port, "F012", raw=True)
            late = Recorder(ros_context, {raw_topic: TactileSensorData, "/centroids_F012": Centroids})
            executor.add_node(late)
            assert spin_until(executor, lambda: all(len(got) >= 5 for got in late.got.values()), 10)
            assert published["raw"] >= 5 and published["centroids"] >= 5 and published["second"] == 0
            assert late.got[raw_topic][0].finger_id == "F012" and not late.got[raw_topic][0].offset_removed
        finally:
            node.destroy_node()
    finally:
        device.stop()


def test_wire_params_node_leaves_algorithm_1_to_the_fused_reader_when_told(ros_context, executor):
    topics = {"/wire_estimate_F012": WireEstimate, "/first_order_params_F012": FirstOrderParams}
    node, _, pub, rec = wire_params_rig(ros_context, executor, "F012", topics, publish_algorithm_1=False)
    try:
        grid = np.zeros((5, 5))
        grid[2] = 0.5
        msg = frame_message("F012", grid)

        def estimated() -> bool:
            pub.publish(msg)
            return len(rec.got["/wire_estimate_F012"]) >= 3

        assert spin_until(executor, estimated, 10)
        assert rec.got["/first_order_params_F012"] == []
        assert node.count_publishers("/first_order_params_F012") == 0
    finally:
        node.destroy_node()
