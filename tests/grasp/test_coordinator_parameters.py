"""Each writable parameter of grasp_coordinator_node, set through its parameter service, changes what it does.

The coordinator talks to a fake cell (``FakeCell``, named as such: one node in this process standing
in for the arm controller, the PG70, camera_pose_node, dlo_detector_node and the tactile chain, each
answering at once). It records what the coordinator asks of it: trajectories, finger motions and the
arm's configuration at every close; the pad reports scripted readings, one per close. The coordinator
itself is the real node with the real Panda model, IK and planner. Everything spins in the test's
thread, in a DDS domain of its own (no other test's cell can answer).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Coroutine, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
import rclpy
from builtin_interfaces.msg import Duration
from rclpy.action import ActionServer
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from remodel_common.frames import inverse, transform
from remodel_common.ros_cli import spin_until
from remodel_common.ros_conversions import pose_from_transform
from remodel_common.topics import first_order_topic, wire_estimate_topic
from remodel_grasp.errors import GraspAbortedError
from remodel_grasp.grasp_client import GraspClient
from remodel_grasp.grasp_coordinator_node import GraspCoordinatorNode
from remodel_grasp.grasp_geometry import TRANSFORM_TCP_TO_GRASP
from remodel_grasp.planning.panda_model import ARM_JOINTS, FINGER_JOINTS, READY_CONFIGURATION
from remodel_grasp.regrasp_policy import Outcome
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from remodel_msgs.action import ExecuteTrajectory
from remodel_msgs.msg import CableDetection, FirstOrderParams, GripperState, WireEstimate
from remodel_msgs.srv import CollectMarkerView, GripperMove, GripperTrigger
from tests.conftest import set_parameters_through_service

# The TCP pointing down at a cable along the world's y, in reach and clear of the scene's supports.
GRASP_TCP = transform(np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]), np.array([0.55, 0.05, 0.36]))
GRASP_FRAME = GRASP_TCP @ inverse(TRANSFORM_TCP_TO_GRASP)
CABLE_WIDTH_MM = 2.5  # where closing fingers stop on the cable


@dataclass
class Reading:
    """What the pad reports after a close: the refined estimate and Algorithm 1's (as y = m x + n)."""

    offset_mm: float = 0.0
    angle_rad: float = 0.0
    first_order_n_mm: float = 0.0
    first_order_m: float = 0.0


class FakeCell(Node):
    """A mock of the cell around the coordinator (no arm, gripper, camera or finger exists in this test)."""

    def __init__(self, context: Context) -> None:
        super().__init__("fake_cell", context=context)
        self.q = np.asarray(READY_CONFIGURATION, dtype=float).copy()
        self.opening_mm = 30.0
        self.cable_between_fingers = True
        self.gripper_finishes = True
        self.detecting = True
        self.detection_failures_left = 0  # the next this many detections find no cable
        self.tactile_rate_hz = 200.0
        self.tactile_on = True
        self.readings: list[Reading] = [Reading()]  # one per close; the last one repeats
        self.closes = 0
        self.close_configurations: list[np.ndarray] = []
        self.gripper_requests: list[tuple[float, float]] = []  # (position_mm, speed_mm_s)
        self.trajectories: list[Any] = []  # trajectory_msgs/JointTrajectory, as sent
        self.tactile_published = 0
        self.joint_pub = self.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
        self.gripper_pub = self.create_publisher(GripperState, "gripper/state", 10)
        self.detection_pub = self.create_publisher(CableDetection, "cable_detection", 10)
        self.refined_pub = self.create_publisher(WireEstimate, wire_estimate_topic("F001"), qos_profile_sensor_data)
        self.first_pub = self.create_publisher(FirstOrderParams, first_order_topic("F001"), qos_profile_sensor_data)
        self.create_timer(0.01, self._publish_joints)
        self.create_timer(0.02, self._publish_gripper)
        self.create_timer(0.1, self._publish_detection)
        self.tactile_timer = self.create_timer(1.0 / self.tactile_rate_hz, self._publish_tactile)
        self.create_service(GripperMove, "gripper/move", self._move)
        self.create_service(GripperTrigger, "gripper/stop", lambda _req, res: self._ok(res))
        self.create_service(GripperTrigger, "gripper/acknowledge", lambda _req, res: self._ok(res))
        self.create_service(CollectMarkerView, "camera_pose/collect", lambda _req, res: self._ok(res))
        self.create_service(Trigger, "camera_pose/reset", lambda _req, res: self._ok(res))
        self.arm = ActionServer(self, ExecuteTrajectory, "arm/execute_trajectory", execute_callback=self._execute)

    @staticmethod
    def _ok(response: Any) -> Any:
        response.success = True
        return response

    def set_tactile_rate(self, rate_hz: float) -> None:
        self.destroy_timer(self.tactile_timer)
        self.tactile_timer = self.create_timer(1.0 / rate_hz, self._publish_tactile)

    def _execute(self, goal: Any) -> ExecuteTrajectory.Result:
        trajectory = goal.request.trajectory
        self.trajectories.append(trajectory)
        self.q = np.array(trajectory.points[-1].positions, dtype=float)
        goal.succeed()
        return ExecuteTrajectory.Result(error_code=ExecuteTrajectory.Result.SUCCESSFUL)

    def _move(self, request: GripperMove.Request, response: GripperMove.Response) -> GripperMove.Response:
        self.gripper_requests.append((float(request.position_mm), float(request.speed_mm_s)))
        target = float(request.position_mm)
        if target < CABLE_WIDTH_MM and self.cable_between_fingers:
            target = CABLE_WIDTH_MM
        self.opening_mm = target
        if request.position_mm == 0.0:
            self.closes += 1
            self.close_configurations.append(self.q.copy())
        response.success = True
        return response

    def touching(self) -> bool:
        return self.closes > 0 and self.cable_between_fingers and self.opening_mm <= CABLE_WIDTH_MM

    def _publish_joints(self) -> None:
        half_opening_m = self.opening_mm / 2000.0
        self.joint_pub.publish(
            JointState(
                name=[*ARM_JOINTS, *FINGER_JOINTS],
                position=[float(v) for v in self.q] + [half_opening_m, half_opening_m],
            )
        )

    def _publish_gripper(self) -> None:
        finished = self.gripper_finishes
        self.gripper_pub.publish(
            GripperState(
                connected=True,
                referenced=True,
                position_mm=float(self.opening_mm),
                moving=not finished,
                move_end=finished,
                position_reached=finished,
            )
        )

    def _publish_detection(self) -> None:
        if not self.detecting:
            return
        found = self.detection_failures_left <= 0
        self.detection_failures_left -= 1
        message = CableDetection(cable_found=found, cable_index=0, cable_count=int(found))
        message.header.stamp = self.get_clock().now().to_msg()
        if found:
            message.grasp_pose_world_valid = True
            message.grasp_pose_world.header.frame_id = "world"
            message.grasp_pose_world.pose = pose_from_transform(GRASP_FRAME)
        else:
            message.message = "no cable in this image"
        self.detection_pub.publish(message)

    def _publish_tactile(self) -> None:
        if not self.tactile_on:
            return
        reading = self.readings[min(max(self.closes - 1, 0), len(self.readings) - 1)]
        stamp = self.get_clock().now().to_msg()
        refined = WireEstimate(
            finger_id="F001", in_contact=self.touching(), offset_mm=reading.offset_mm, angle_rad=reading.angle_rad
        )
        refined.header.stamp = stamp
        first = FirstOrderParams(
            finger_id="F001",
            in_contact=self.touching(),
            main_direction=FirstOrderParams.HORIZONTAL,
            m=reading.first_order_m,
            n=reading.first_order_n_mm,
        )
        first.header.stamp = stamp
        self.refined_pub.publish(refined)
        self.first_pub.publish(first)
        self.tactile_published += 1

    def tcp_at_closes(self, coordinator: GraspCoordinatorNode) -> list[np.ndarray]:
        return [coordinator.motion.tcp(q) for q in self.close_configurations]

    def destroy_node(self) -> None:
        self.arm.destroy()
        super().destroy_node()


class FakeGoal:
    """The few members of a goal handle that the coordinator's steps use (no action client is involved)."""

    is_cancel_requested = False

    def __init__(self) -> None:
        self.feedback: list[Any] = []

    def publish_feedback(self, feedback: Any) -> None:
        self.feedback.append(feedback)


@dataclass
class Cell:
    executor: SingleThreadedExecutor
    fake: FakeCell
    coordinator: GraspCoordinatorNode
    client: Node

    def set(self, **values: Any) -> None:
        results = set_parameters_through_service(self.executor, self.client, "grasp_coordinator_node", **values)
        assert all(r.successful for r in results), [r.reason for r in results]

    def run(self, make: Callable[[], Coroutine[Any, Any, Any]], timeout_s: float = 30.0) -> tuple[Any, float]:
        """Run one of the coordinator's coroutines to its end; its value (or its exception) and seconds."""

        async def caught() -> Any:
            # An exception escaping a task is re-raised by the executor's spin: keep it as the value.
            try:
                return await make()
            except GraspAbortedError as exc:
                return exc

        started = time.monotonic()
        task = self.executor.create_task(caught())
        assert spin_until(self.executor, task.done, timeout_s), "the coroutine did not end"
        return task.result(), time.monotonic() - started

    def goal(self, **goal: Any) -> Any:
        client = GraspClient(self.client, self.executor)
        try:
            assert client.wait_until_ready(10.0)
            return client.grasp_and_wait(timeout_s=120.0, **goal)
        finally:
            client.destroy()


@pytest.fixture
def cell() -> Iterator[Cell]:
    context = Context()
    # A domain of its own: this fake cell must never meet the processes of a real cell that other tests start.
    rclpy.init(context=context, domain_id=(int(os.environ["ROS_DOMAIN_ID"]) + 2) % 100)
    executor = SingleThreadedExecutor(context=context)
    fake = FakeCell(context)
    coordinator = GraspCoordinatorNode(context=context)
    client = Node("parameter_setter", context=context)
    for node in (fake, coordinator, client):
        executor.add_node(node)
    try:
        ready = spin_until(executor, lambda: coordinator.q is not None and coordinator.gripper is not None, 10.0)
        assert ready, "the coordinator never heard the fake cell"
        yield Cell(executor, fake, coordinator, client)
    finally:
        executor.shutdown(timeout_sec=1.0)
        for node in (client, coordinator, fake):
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def duration_s(trajectory: Any) -> float:
    stamp: Duration = trajectory.points[-1].time_from_start
    return stamp.sec + stamp.nanosec * 1e-9


def rotation_angle_rad(a: np.ndarray, b: np.ndarray) -> float:
    cosine = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return float(math.acos(float(np.clip(cosine, -1.0, 1.0))))


def distance_mm(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3]) * 1000.0)


# -- the pad's reading ------------------------------------------------------------------------------------


def test_wire_source_chooses_which_estimate_is_read(cell):
    cell.fake.closes = 1  # the fingers hold the cable
    cell.fake.opening_mm = CABLE_WIDTH_MM
    cell.fake.readings = [Reading(offset_mm=1.5, angle_rad=0.1, first_order_n_mm=-2.0, first_order_m=0.0)]
    refined, _ = cell.run(cell.coordinator.read_wire)
    assert refined.offset_mm == pytest.approx(1.5, abs=1e-5) and refined.angle_rad == pytest.approx(0.1, abs=1e-5)
    cell.set(wire_source="first_order")
    first, _ = cell.run(cell.coordinator.read_wire)
    assert first.offset_mm == pytest.approx(-2.0, abs=1e-5) and first.angle_rad == pytest.approx(0.0, abs=1e-6)


def test_tactile_settle_samples_and_timeout_set_how_long_a_reading_takes(cell):
    cell.fake.closes, cell.fake.opening_mm = 1, CABLE_WIDTH_MM
    cell.set(tactile_settle_s=0.0, tactile_samples=5)
    reading, quick = cell.run(cell.coordinator.read_wire)
    assert reading is not None and quick < 1.0
    cell.set(tactile_settle_s=1.2)
    reading, settled = cell.run(cell.coordinator.read_wire)
    assert reading is not None and settled >= 1.2
    cell.set(tactile_settle_s=0.0)
    cell.fake.set_tactile_rate(50.0)
    cell.set(tactile_samples=60)  # 60 estimates at 50 Hz: 1.2 s
    published = cell.fake.tactile_published
    reading, many = cell.run(cell.coordinator.read_wire)
    assert reading is not None and many >= 1.0 and cell.fake.tactile_published - published >= 60
    cell.fake.tactile_on = False  # the pad goes silent
    cell.set(tactile_timeout_s=0.3)
    reading, short = cell.run(cell.coordinator.read_wire)
    assert reading is None and short < 1.2
    cell.set(tactile_timeout_s=1.5)
    reading, long = cell.run(cell.coordinator.read_wire)
    assert reading is None and long >= 1.5


# -- the gripper ------------------------------------------------------------------------------------------


def test_gripper_speed_is_what_the_pg70_is_asked_for(cell):
    cell.run(lambda: cell.coordinator.gripper_to(20.0, None))
    cell.set(gripper_speed_mm_s=17.5)
    cell.run(lambda: cell.coordinator.gripper_to(25.0, None))
    assert cell.fake.gripper_requests == [(20.0, 60.0), (25.0, 17.5)]


def test_gripper_timeout_is_how_long_an_unfinished_motion_is_waited_for(cell):
    cell.fake.gripper_finishes = False
    cell.set(gripper_timeout_s=0.6)
    error, short = cell.run(lambda: cell.coordinator.gripper_to(20.0, None))
    assert isinstance(error, GraspAbortedError) and error.outcome == Outcome.GRIPPER_ERROR and short < 2.0
    cell.set(gripper_timeout_s=2.0)
    error, long = cell.run(lambda: cell.coordinator.gripper_to(20.0, None))
    assert isinstance(error, GraspAbortedError) and long >= 2.0


def test_missed_below_is_the_opening_that_counts_as_nothing_between_the_fingers(cell):
    reading, _ = cell.run(lambda: cell.coordinator.close_and_read(FakeGoal(), 0))
    assert reading is not None  # closed at 2.5 mm: the cable
    cell.set(missed_below_mm=3.0)
    cell.run(lambda: cell.coordinator.gripper_to(30.0, None))
    reading, _ = cell.run(lambda: cell.coordinator.close_and_read(FakeGoal(), 0))
    assert reading is None  # 2.5 mm is now "closed on nothing"


# -- the camera's detection ---------------------------------------------------------------------------------


def test_detection_timeout_is_how_long_a_silent_detector_is_waited_for(cell):
    cell.fake.detecting = False
    cell.set(detection_timeout_s=0.5)
    error, short = cell.run(lambda: cell.coordinator.detect(FakeGoal(), 0))
    assert isinstance(error, GraspAbortedError) and error.outcome == Outcome.NO_CABLE_SEEN and short < 2.0
    cell.set(detection_timeout_s=2.0)
    error, long = cell.run(lambda: cell.coordinator.detect(FakeGoal(), 0))
    assert isinstance(error, GraspAbortedError) and long >= 2.0


def test_detection_attempts_is_how_many_images_without_the_cable_are_tried(cell):
    cell.set(detection_attempts=2)
    cell.fake.detection_failures_left = 3
    error, _ = cell.run(lambda: cell.coordinator.detect(FakeGoal(), 0))
    assert isinstance(error, GraspAbortedError) and error.outcome == Outcome.NO_CABLE_SEEN
    cell.set(detection_attempts=6)
    cell.fake.detection_failures_left = 3
    grasp_frame, _ = cell.run(lambda: cell.coordinator.detect(FakeGoal(), 0))
    assert np.allclose(grasp_frame, GRASP_FRAME, atol=1e-6)


# -- motions --------------------------------------------------------------------------------------------------


def test_pre_grasp_distance_is_the_length_of_the_straight_approach(cell):
    lengths = []
    for distance_m in (0.06, 0.12):
        cell.set(pre_grasp_distance_m=distance_m)
        cell.run(lambda: cell.coordinator.move_home(None))
        before = len(cell.fake.trajectories)
        reading, _ = cell.run(lambda: cell.coordinator.grasp_at(GRASP_TCP, FakeGoal(), 0))
        assert reading is not None
        approach = cell.fake.trajectories[-1]
        assert len(cell.fake.trajectories) - before == 2  # to the pre-grasp pose, then the approach
        start = cell.coordinator.motion.tcp(np.array(approach.points[0].positions))
        end = cell.coordinator.motion.tcp(np.array(approach.points[-1].positions))
        assert distance_mm(end, GRASP_TCP) < 0.5
        lengths.append(distance_mm(start, end))
    assert lengths == pytest.approx([60.0, 120.0], abs=0.5)


def test_speed_scales_set_how_long_the_same_motions_take(cell):
    away = np.asarray(READY_CONFIGURATION, dtype=float) + np.array([0.8, 0.3, -0.5, 0.4, 0.6, -0.3, 0.9])

    def timed_move_home(**values: Any) -> float:
        cell.set(**values)
        cell.fake.q = away.copy()
        assert spin_until(cell.executor, lambda: np.allclose(cell.coordinator.q, away), 5.0)
        cell.run(lambda: cell.coordinator.move_home(None))
        return duration_s(cell.fake.trajectories[-1])

    def timed_approach(**values: Any) -> float:
        cell.set(**values)
        cell.run(lambda: cell.coordinator.move_home(None))
        start = cell.coordinator.motion.tcp(cell.coordinator.current_q())
        cell.run(lambda: cell.coordinator.move_straight(start @ transform(translation=np.array([0, 0, 0.05])), None))
        return duration_s(cell.fake.trajectories[-1])

    fast = timed_move_home(velocity_scale=0.8, acceleration_scale=0.8)
    slow = timed_move_home(velocity_scale=0.2)
    assert slow > 2.0 * fast
    gentle = timed_move_home(velocity_scale=0.8, acceleration_scale=0.05)
    assert gentle > 1.5 * fast
    careful = timed_approach(velocity_scale=0.8, acceleration_scale=0.8, approach_scale=0.05)
    quick = timed_approach(approach_scale=0.5)
    assert careful > 2.0 * quick


# -- whole goals: the re-grasp policy's settings ----------------------------------------------------------------


def test_first_grasp_offsets_move_the_first_grasp_off_the_camera_target(cell):
    report = cell.goal(max_regrasps=0)
    assert report.outcome is Outcome.SUCCESS
    [first] = cell.fake.tcp_at_closes(cell.coordinator)
    assert distance_mm(first, GRASP_TCP) < 0.5 and rotation_angle_rad(first, GRASP_TCP) < 0.005
    cell.set(first_grasp_offset_mm=20.0, first_grasp_offset_rad=0.3)
    report = cell.goal(max_regrasps=0)
    assert report.outcome is Outcome.SUCCESS
    offset = cell.fake.tcp_at_closes(cell.coordinator)[-1]
    shift, turn = distance_mm(offset, GRASP_TCP), rotation_angle_rad(offset, GRASP_TCP)
    assert shift <= 20.5 and turn <= 0.305 and (shift > 0.5 or turn > 0.005)
    along_approach = (offset[:3, 3] - GRASP_TCP[:3, 3]) @ GRASP_TCP[:3, 2] * 1000.0
    assert abs(along_approach) == pytest.approx(shift, abs=0.5)  # the shift is along the approach only


def test_search_offsets_are_where_a_missed_cable_is_looked_for(cell):
    cell.fake.cable_between_fingers = False  # every close finds nothing
    cell.set(search_offsets_mm=[5.0])
    report = cell.goal(max_regrasps=0)
    assert report.outcome is Outcome.NO_CONTACT and cell.fake.closes == 2
    first, searched = cell.fake.tcp_at_closes(cell.coordinator)
    assert ((searched[:3, 3] - first[:3, 3]) @ first[:3, 2]) * 1000.0 == pytest.approx(5.0, abs=0.5)
    cell.fake.closes, cell.fake.close_configurations = 0, []
    cell.set(search_offsets_mm=[-4.0, 8.0])
    report = cell.goal(max_regrasps=0)
    assert report.outcome is Outcome.NO_CONTACT and cell.fake.closes == 3
    first, *searched = cell.fake.tcp_at_closes(cell.coordinator)
    along = [((s[:3, 3] - first[:3, 3]) @ first[:3, 2]) * 1000.0 for s in searched]
    assert along == pytest.approx([-4.0, 8.0], abs=0.5)


def test_max_correction_limits_one_regrasp(cell):
    tolerance = {"position_tolerance_mm": 0.5, "angle_tolerance_rad": 0.02}

    def correction(**values: Any) -> tuple[float, float]:
        if values:
            cell.set(**values)
        cell.fake.closes, cell.fake.close_configurations = 0, []
        cell.fake.readings = [Reading(offset_mm=6.0, angle_rad=0.3), Reading()]
        report = cell.goal(max_regrasps=1, **tolerance)
        assert report.outcome is Outcome.SUCCESS and report.regrasps == 1, report.message
        first, corrected = cell.fake.tcp_at_closes(cell.coordinator)
        return distance_mm(first, corrected), rotation_angle_rad(first, corrected)

    shift, turn = correction()
    assert shift == pytest.approx(6.0, abs=0.3) and turn == pytest.approx(0.3, abs=0.005)
    shift, turn = correction(max_correction_mm=2.0, max_correction_rad=0.1)
    assert shift == pytest.approx(2.0, abs=0.3) and turn == pytest.approx(0.1, abs=0.005)


def test_restart_from_camera_decides_where_a_grasp_that_went_wrong_goes_next(cell):
    def third_grasp(restart: bool) -> np.ndarray:
        cell.set(restart_from_camera=restart)
        cell.fake.closes, cell.fake.close_configurations = 0, []
        # The correction made it worse by 3 mm: the pad misread the wire.
        cell.fake.readings = [Reading(offset_mm=1.0), Reading(offset_mm=4.0), Reading()]
        cell.goal(max_regrasps=3, position_tolerance_mm=0.5)
        return cell.fake.tcp_at_closes(cell.coordinator)[2]

    assert distance_mm(third_grasp(restart=True), GRASP_TCP) < 0.5  # back where the camera saw it
    assert distance_mm(third_grasp(restart=False), GRASP_TCP) > 2.0  # corrected from the bad reading
