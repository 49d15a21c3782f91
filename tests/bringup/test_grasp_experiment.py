"""The whole cell across processes: grasps corrected from touch, and the failures that must end cleanly.

One pipeline (sim_world, the tactile chain, pg70_node, sim_arm, the vision
nodes, grasp_coordinator_node: eight processes over DDS, devices on ptys) is
started for the module; each test sends GraspCable goals to it.
"""

from __future__ import annotations

import argparse
import math
import re
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from remodel_bringup.cell import start_cell
from remodel_bringup.grasp_demo import (
    FINGER_ID,
    RECORDING,
    CableFell,
    Observer,
    build_parser,
    cell_config,
    grasp_unless_the_cable_falls,
)
from remodel_bringup.launcher import ProcessGroup
from remodel_common.qos import LATCHED
from remodel_common.topics import tactile_topic
from remodel_grasp.grasp_client import GraspClient, GraspClientError, GraspReport
from remodel_grasp.grasp_geometry import grasp_errors
from remodel_grasp.planning.panda_model import READY_CONFIGURATION
from remodel_grasp.regrasp_policy import Outcome
from remodel_tactile.refined_fit import save_calibration_file
from sensor_msgs.msg import JointState
from sim_serial.calibration_rig import calibrate_device_fingers
from std_msgs.msg import Bool, Empty, UInt8

from remodel_msgs.action import GraspCable
from remodel_msgs.msg import CableDetection, GripperState, WireContact
from tests.conftest import REPO, set_parameters_through_service, spin_until

R = GraspCable.Result
SLACK_NS = 1_000_000_000  # the wall clock's possible steps during a module, ns
LID_SCENE = """
objects:
  - {name: table, shape: box, size: [1.4, 1.2, 0.04], xyz: [0.35, 0.0, -0.02], touches: [panda_link0]}
  - {name: lid_over_the_cable, shape: box, size: [0.5, 0.7, 0.02], xyz: [0.55, 0.0, 0.43]}
"""


class Cell:
    """The running pipeline and a client node in this process."""

    def __init__(self, tmp: Path) -> None:
        self.args: argparse.Namespace = build_parser().parse_args(
            ["--seed", "3", "--calibration-poses", "60", "--output-dir", str(tmp)]
        )
        self.tmp = tmp
        self.calibration = tmp / "calibration.json"
        save_calibration_file(self.calibration, calibrate_device_fingers([FINGER_ID], self.args.seed, 60))
        self.started = time.monotonic()
        self.started_wall_ns = time.time_ns()
        self.group = ProcessGroup(tmp / "logs")
        self.ports = tmp / "dev"
        self.ports.mkdir()
        # A short search keeps the fault tests short. With a 4 s wait for a detection, a busier CI machine
        # once saw no fresh one in time.
        quick = {"detection_timeout_s": 8.0, "search_offsets_mm": [6.0]}
        try:
            start_cell(self.group, cell_config(self.args, self.ports, self.calibration, quick))
        except BaseException:
            # A cell that did not come up must not outlive the module: its nodes would answer every later test.
            self.print_log_tails()
            self.group.stop()
            raise
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node("experiment_test", context=self.context)
        self.truth: list[WireContact] = []
        self.gripper: list[GripperState] = []
        self.node.create_subscription(WireContact, "sim/world_truth", self.truth.append, 10)
        self.node.create_subscription(GripperState, "gripper/state", self.gripper.append, 10)
        self.fault_pub = self.node.create_publisher(UInt8, "sim/pg70_fault", 10)
        self.world_params = self.node.create_client(SetParameters, "/sim_world/set_parameters")
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.client = GraspClient(self.node, self.executor)
        # The tests give the coordinator 8 s to see the cable: wait until the camera chain runs (the
        # detector loads its network and compiles its kernels first, longer on a busy machine).
        detections: list[CableDetection] = []
        self.node.create_subscription(CableDetection, "cable_detection", detections.append, 10)
        if not self.spin_until(lambda: bool(detections), 120.0):
            self.group.check_alive()
            pytest.fail("dlo_detector_node published no cable_detection within 120 s")

    def spin_until(self, condition, timeout_s: float) -> bool:  # type: ignore[no-untyped-def]
        return spin_until(self.executor, condition, timeout_s)

    def grasp(self, timeout_s: float = 120.0, **goal: object) -> GraspReport:
        if not self.client.wait_until_ready(60.0):
            self.group.check_alive()
            pytest.fail("grasp_cable never appeared")
        try:
            report = self.client.grasp_and_wait(timeout_s, **goal)
        except GraspClientError as exc:
            self.group.check_alive()
            self.print_log_tails()
            pytest.fail(str(exc))
        if report.outcome != R.SUCCESS:
            self.print_log_tails()  # shown when the test fails: what the nodes said
        return report

    def print_log_tails(self, lines: int = 15) -> None:
        for node in self.group.nodes:
            print(f"--- {node.name} ---\n{node.tail(lines)}")

    def set_camera_error(self, shift_m: list[float]) -> None:
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=shift_m)
        request = SetParameters.Request(parameters=[ParameterMsg(name="camera_error_shift_m", value=value)])
        assert self.world_params.wait_for_service(timeout_sec=10)
        future = self.world_params.call_async(request)
        assert self.spin_until(future.done, 10) and future.result().results[0].successful

    def set_parameters(self, node_name: str, **values: object) -> list:  # type: ignore[type-arg]
        return set_parameters_through_service(self.executor, self.node, node_name, **values)

    def gripper_open(self) -> bool:
        self.spin_until(lambda: False, 0.3)  # a fresh state
        state = self.gripper[-1]
        return state.connected and not state.error and state.position_mm >= 25.0 and not state.moving

    def close(self) -> None:
        self.client.destroy()
        self.node.destroy_node()
        self.executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown(context=self.context)
        self.group.stop()


@pytest.fixture(scope="module")
def cell() -> Iterator[Cell]:
    with tempfile.TemporaryDirectory(prefix="remodel_cell_") as tmp:
        running = Cell(Path(tmp))
        try:
            yield running
        finally:
            running.close()


def test_grasps_are_corrected_from_touch(cell):
    results = [cell.grasp(max_regrasps=5, recompute_camera_pose=(k == 0)) for k in range(2)]
    for result in results:
        assert result.outcome == R.SUCCESS, result.message
        assert result.final_pos_err_mm <= 0.5 and result.final_ang_err_rad <= 0.02
        assert result.final_pos_err_mm <= result.first_pos_err_mm + 1e-6
        assert result.final_ang_err_rad <= result.first_ang_err_rad + 1e-6
    assert any(r.regrasps >= 1 for r in results)  # the offsets made the first grasps need correcting
    # The simulator agrees with what the finger measured: the cable really is centred on the pad.
    truth = cell.truth[-1]
    assert truth.in_contact
    position, angle = grasp_errors(truth.offset_mm, truth.angle_rad)
    assert position < 0.5 and angle < 0.02


def test_the_coordinators_parameters_set_while_it_runs_change_the_next_goal(cell):
    loose = cell.set_parameters("grasp_coordinator_node", position_tolerance_mm=20.0, angle_tolerance_rad=1.0)
    try:
        assert all(r.successful for r in loose)
        result = cell.grasp(max_regrasps=5)
        assert result.outcome == R.SUCCESS and result.regrasps == 0, result.message  # the first grasp will do
        assert result.first_pos_err_mm > 0.5 or result.first_ang_err_rad > 0.02  # which the default would not take
    finally:
        cell.set_parameters("grasp_coordinator_node", position_tolerance_mm=0.5, angle_tolerance_rad=0.02)
    refused = cell.set_parameters("grasp_coordinator_node", planner="PRM")
    assert not refused[0].successful and "read-only" in refused[0].reason


def test_the_openings_set_while_the_coordinator_runs_are_the_ones_the_gripper_goes_to(cell):
    assert all(r.successful for r in cell.set_parameters("grasp_coordinator_node", open_mm=40.0, regrasp_open_mm=8.0))
    try:
        start = len(cell.gripper)
        result = cell.grasp(max_regrasps=5)
        assert result.outcome == R.SUCCESS, result.message
        parked = [round(s.position_mm, 1) for s in cell.gripper[start:] if s.position_reached and not s.moving]
        assert max(parked) == pytest.approx(40.0, abs=0.2)  # the approach opening (it was 30 mm)
        if result.regrasps:
            assert 8.0 in parked  # each re-grasp opens this far, the cable still between the fingers
    finally:
        cell.set_parameters("grasp_coordinator_node", open_mm=30.0, regrasp_open_mm=12.0)


def test_gripper_error_ends_with_its_code_and_the_fingers_open(cell):
    cell.fault_pub.publish(UInt8(data=0xDE))
    assert cell.spin_until(lambda: cell.gripper and cell.gripper[-1].error, 5.0)
    result = cell.grasp(max_regrasps=2)
    assert result.outcome == R.GRIPPER_ERROR and "0xDE" in result.message and "current too high" in result.message
    assert cell.gripper_open()


def test_a_missed_cable_is_searched_for_then_reported(cell):
    cell.set_camera_error([0.04, 0.0, 0.0])  # the camera places the cable 4 cm off along the closing axis
    try:
        result = cell.grasp(max_regrasps=2, timeout_s=180.0)
    finally:
        cell.set_camera_error([0.0, 0.0, 0.0])
    assert result.outcome == R.NO_CONTACT, result.message
    assert math.isnan(result.first_pos_err_mm)
    assert cell.gripper_open()
    with open(cell.tmp / "logs" / "grasp_coordinator_node.log") as log:
        assert "searching" in log.read()


def test_no_cable_in_view_is_no_cable_seen(cell):
    cell.set_camera_error([0.0, 0.6, 0.0])  # drawn far outside the image
    try:
        result = cell.grasp(max_regrasps=2)
    finally:
        cell.set_camera_error([0.0, 0.0, 0.0])
    assert result.outcome == R.NO_CABLE_SEEN, result.message
    assert "no cable seen in" in result.message  # the detector's answers to frames of the empty table
    assert cell.gripper_open()


def test_cancel_stops_the_arm_where_it_is(cell):
    joints: list = []
    subscription = cell.node.create_subscription(JointState, "joint_states", joints.append, 100)
    feedback: list = []
    assert cell.client.grasp(max_regrasps=2, on_feedback=feedback.append)
    approaching = GraspCable.Feedback.PHASE_APPROACH
    assert cell.spin_until(
        lambda: any(f.phase == approaching for f in feedback) or cell.client.is_task_complete(), 60.0
    )
    if cell.client.is_task_complete():  # the goal ended before its approach: show why, not a timeout
        result = cell.client.get_result()
        cell.print_log_tails()
        pytest.fail(f"the goal ended before its approach: {result.outcome.name}: {result.message}")
    assert cell.client.get_feedback() is feedback[-1]
    assert cell.client.cancel_task(10.0)
    assert cell.spin_until(cell.client.is_task_complete, 20.0)
    assert cell.client.get_result().outcome is Outcome.CANCELED
    cell.spin_until(lambda: False, 0.5)
    still = np.asarray(joints[-1].position[:7])
    cell.spin_until(lambda: False, 1.0)
    np.testing.assert_allclose(joints[-1].position[:7], still, atol=1e-9)  # nothing moves after a cancel
    cell.node.destroy_subscription(subscription)


def test_a_cable_that_falls_off_its_supports_ends_the_trial_with_its_own_outcome(cell):
    joints: list = []
    subscription = cell.node.create_subscription(JointState, "joint_states", joints.append, 100)
    observer = Observer()
    on_supports = cell.node.create_subscription(Bool, "sim/cable_on_supports", observer.on_supports, LATCHED)
    reset_pub = cell.node.create_publisher(Empty, "sim/reset_cable", 10)
    drop_pub = cell.node.create_publisher(Empty, "sim/drop_cable", 10)
    dropped: list[int] = []

    def knock_the_clip_open_at_closing(feedback: GraspCable.Feedback) -> None:
        if feedback.phase == GraspCable.Feedback.PHASE_CLOSE and not dropped:
            drop_pub.publish(Empty())  # as if someone knocked the cable out of its clip as the fingers close
            dropped.append(len(joints))

    result = grasp_unless_the_cable_falls(
        cell.client, observer, reset_pub, 120.0, max_regrasps=2, on_feedback=knock_the_clip_open_at_closing
    )
    assert dropped, "the trial never reached its closing phase"
    assert isinstance(result, CableFell), result
    assert result.phase != "before the trial" and "came off its supports" in result.message
    assert observer.cable_on_supports  # put back for the next trial
    assert cell.gripper_open()
    np.testing.assert_allclose(joints[-1].position[:7], READY_CONFIGURATION, atol=1e-3)  # released, back home
    with open(cell.tmp / "logs" / "sim_world.log") as log:
        text = log.read()
        assert "came off end b's support" in text and "put back on its supports" in text
    report = cell.grasp(max_regrasps=5)  # the cable back where it was, the next trial goes as before
    assert report.outcome == R.SUCCESS, report.message
    for entity in (subscription, on_supports):
        cell.node.destroy_subscription(entity)


def test_planning_failure_ends_with_its_code(cell):
    scene = cell.tmp / "lid.yaml"
    scene.write_text(LID_SCENE)
    cell.group.stop_node("grasp_coordinator_node")
    cell.group.start(
        "grasp_coordinator_node",
        "remodel_grasp.grasp_coordinator_node",
        ["--scene-file", str(scene), "--detection-timeout-s", "8", "--seed", "3"],
    )
    time.sleep(1.0)
    result = cell.grasp(max_regrasps=2, recompute_camera_pose=False)
    assert result.outcome in (R.PLANNING_FAILED, R.UNREACHABLE), result.message
    assert "lid_over_the_cable" in result.message or "collide" in result.message
    assert cell.gripper_open()
    assert np.isnan(result.first_pos_err_mm)


def test_the_run_is_recorded_in_a_bag_that_an_independent_reader_opens(cell):
    """Last in this module: it stops the recorder, which has recorded every test above."""
    reader_module = pytest.importorskip("rosbags.highlevel", reason="rosbags (the independent reader) is not installed")
    started_ns = cell.started_wall_ns
    cell.group.stop_node("bag_recorder")
    bag = cell.tmp / RECORDING
    tactile = "/" + tactile_topic(cell_config(cell.args, cell.ports, cell.calibration).tactile_port, FINGER_ID, False)
    expected = {
        tactile: "remodel_msgs/msg/TactileSensorData",
        "/wire_estimate_F001": "remodel_msgs/msg/WireEstimate",
        "/first_order_params_F001": "remodel_msgs/msg/FirstOrderParams",
        "/gripper/state": "remodel_msgs/msg/GripperState",
        "/joint_states": "sensor_msgs/msg/JointState",
        "/image": "sensor_msgs/msg/Image",
        "/cable_detection": "remodel_msgs/msg/CableDetection",
        "/camera_pose": "geometry_msgs/msg/PoseStamped",
        "/clock": "rosgraph_msgs/msg/Clock",
        "/sim/world_truth": "remodel_msgs/msg/WireContact",
        "/robot_description": "std_msgs/msg/String",
        "/planned_path": "nav_msgs/msg/Path",
        "/cell_markers": "visualization_msgs/msg/MarkerArray",
    }
    with reader_module.AnyReader([bag]) as reader:
        found = {c.topic: c for c in reader.connections}
        for topic, type_name in expected.items():
            assert topic in found, f"{topic} was not recorded; the bag has {sorted(found)}"
            assert found[topic].msgtype == type_name and found[topic].msgcount > 0, topic
        assert not any("/_action/" in topic for topic in found)  # hidden topics stay out, as with rosbag2
        stamps = []
        estimates = 0
        namespaces: set[str] = set()
        for connection, stamp_ns, raw in reader.messages():
            stamps.append(stamp_ns)
            if connection.topic == "/wire_estimate_F001":
                estimate = reader.deserialize(raw, connection.msgtype)
                estimates += 1
                assert estimate.finger_id == FINGER_ID
            elif connection.topic == "/cell_markers":
                markers = reader.deserialize(raw, connection.msgtype).markers
                namespaces |= {m.ns for m in markers}
                assert all(m.header.frame_id == "world" for m in markers)
            elif connection.topic == "/robot_description":
                urdf = reader.deserialize(raw, connection.msgtype).data
                assert "grasp_tcp" in urdf and "tactile_pad" in urdf
        assert stamps == sorted(stamps)
        # Wall-clock stamps of this run (not simulated time, not zero). The VM's wall clock is corrected
        # against its monotonic one while a module runs (one CI run put the first stamp 0.18 s before a
        # start converted from the monotonic clock), hence the start read from the wall clock and a second
        # of slack.
        assert started_ns - SLACK_NS <= stamps[0] and stamps[-1] <= time.time_ns() + SLACK_NS
        assert estimates == found["/wire_estimate_F001"].msgcount
        # Frames arrived all through the run (the poll is 500 Hz; under the whole cell on 2 cores, far fewer).
        seconds = (stamps[-1] - stamps[0]) * 1e-9
        assert found[tactile].msgcount >= 20 * seconds
    # Over the grasps, every piece of the 3-D view was drawn.
    assert {"scene", "cable", "grasp_frame", "tcp_path", f"pad_{FINGER_ID}"} <= namespaces
    # The shipped RViz and Foxglove views name only topics that the cell published.
    for view in (REPO / "remodel_bringup" / "config").glob("cell.*"):
        named = set(re.findall(r"(?:Value: |\"(?:topic|imageTopic|value)\": \")(/[A-Za-z0-9_/]+)", view.read_text()))
        named |= set(re.findall(r"\"(/[A-Za-z0-9_/]+)\": \{\"visible", view.read_text()))
        assert named, f"{view.name} names no topic"
        assert named <= set(found), f"{view.name} names topics the cell does not publish: {sorted(named - set(found))}"
