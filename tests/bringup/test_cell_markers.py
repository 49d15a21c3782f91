"""The cell's 3-D view: its geometry (plain functions) and cell_markers_node over DDS in this process."""

from __future__ import annotations

import array
import importlib.util
import math

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from remodel_bringup.cell_markers import (
    cable_points_in_world,
    pad_cells_in_world,
    pad_transform_in_world,
    voltage_colours,
    wire_line_in_world,
)
from remodel_bringup.cell_markers_node import CellMarkersNode
from remodel_common.frames import rotation_about, transform
from remodel_common.qos import LATCHED
from remodel_common.ros_conversions import pose_from_transform
from remodel_grasp.planning.panda_model import ARM_JOINTS, READY_CONFIGURATION, PandaModel
from remodel_tactile.layout import DEFAULT_LAYOUT
from sensor_msgs.msg import CameraInfo, JointState
from visualization_msgs.msg import Marker, MarkerArray

from remodel_msgs.msg import CableDetection, TactileSensorData, WireEstimate
from tests.conftest import spin_until

K = np.array([[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]])
CAMERA_TO_WORLD = transform(rotation_about("x", math.pi), np.array([0.55, 0.0, 1.0]))  # looking down


def test_cable_points_project_back_to_their_pixels_at_the_given_depth():
    u, v = np.array([100.0, 320.0, 500.0]), np.array([200.0, 240.0, 300.0])
    world = cable_points_in_world(u, v, 0.6, K, CAMERA_TO_WORLD)
    camera = (np.linalg.inv(CAMERA_TO_WORLD) @ np.vstack([world.T, np.ones(3)]))[:3]
    np.testing.assert_allclose(camera[2], 0.6)
    pixels = K @ (camera / camera[2])
    np.testing.assert_allclose(pixels[0], u, atol=1e-9)
    np.testing.assert_allclose(pixels[1], v, atol=1e-9)
    np.testing.assert_allclose(world[1], [0.55, 0.0, 0.4], atol=1e-12)  # the image centre, 0.6 m below


def test_the_pad_and_its_wire_line_lie_in_the_pad_frame():
    pad = pad_transform_in_world(transform(rotation_about("z", 0.3), np.array([0.4, 0.1, 0.2])))
    cells = pad_cells_in_world(*DEFAULT_LAYOUT.cell_xy_mm(), pad)
    np.testing.assert_allclose(cells.mean(axis=0), pad[:3, 3], atol=1e-12)  # centred on the pad
    assert np.ptp((cells - pad[:3, 3]) @ pad[:3, 2]) < 1e-12  # flat in the pad's plane
    ends = wire_line_in_world(2.0, 0.2, pad)
    local = (np.linalg.inv(pad) @ np.vstack([ends.T, np.ones(2)]))[:3].T * 1e3
    direction = (local[1] - local[0]) / np.linalg.norm(local[1] - local[0])
    np.testing.assert_allclose(direction[:2], [math.cos(0.2), math.sin(0.2)], atol=1e-12)
    midpoint = local.mean(axis=0)
    np.testing.assert_allclose(midpoint[:2], [-2.0 * math.sin(0.2), 2.0 * math.cos(0.2)], atol=1e-12)
    assert np.linalg.norm(local[1] - local[0]) == pytest.approx(25.0)


def test_colours_brighten_with_the_voltage_and_saturate():
    colours = voltage_colours(np.array([0.0, 0.25, 0.5, 1.0, 2.0]), full_scale_v=1.0)
    brightness = colours[:, :3].sum(axis=1)
    assert np.all(np.diff(brightness[:4]) > 0) and brightness[3] == brightness[4]
    assert np.all(colours[:, 3] == 1.0)


def test_the_node_draws_each_piece_once_its_inputs_arrive(ros_context, executor):
    node = CellMarkersNode(context=ros_context)
    talker = Node("talker", context=ros_context)
    got: list[MarkerArray] = []
    talker.create_subscription(MarkerArray, "cell_markers", got.append, 10)
    for n in (node, talker):
        executor.add_node(n)
    try:
        assert spin_until(executor, lambda: bool(got), 5)
        assert {m.ns for m in got[-1].markers} == {"scene"}  # nothing else has arrived yet
        assert len(got[-1].markers) == len(node.scene)

        talker.create_publisher(CameraInfo, "camera_info", 10).publish(CameraInfo(k=K.reshape(-1).tolist()))
        pose = PoseStamped(pose=pose_from_transform(CAMERA_TO_WORLD))
        talker.create_publisher(PoseStamped, "camera_pose", LATCHED).publish(pose)
        detection = CableDetection(cable_found=True, samples_u_px=[100.0, 320.0, 500.0], samples_v_px=[240.0] * 3)
        detection.grasp_pose_camera.pose.position.z = 0.6
        grasp = PoseStamped(pose=pose_from_transform(transform(translation=np.array([0.5, 0.0, 0.4]))))
        planner = PandaModel(tcp_offset_m=-0.0125)
        path = Path(poses=[PoseStamped(pose=pose_from_transform(planner.tcp_pose(READY_CONFIGURATION).homogeneous))
                           for _ in range(2)])  # fmt: skip
        joints = JointState(name=list(ARM_JOINTS), position=[float(v) for v in READY_CONFIGURATION])
        volts = array.array("f", np.linspace(0.0, 1.0, 25, dtype=np.float32).tobytes())
        frame = TactileSensorData(finger_id="F001", rows=5, cols=5, offset_removed=True, voltages=volts)
        estimate = WireEstimate(finger_id="F001", in_contact=True, offset_mm=1.0, angle_rad=0.1)
        publishers = {
            "cable_detection": (CableDetection, detection), "grasp_pose_world": (PoseStamped, grasp),
            "joint_states": (JointState, joints), "wire_estimate_F001": (WireEstimate, estimate),
            "TactileData_dev_ttyUSB9_F001": (TactileSensorData, frame),
        }  # fmt: skip
        pubs = {topic: (talker.create_publisher(kind, topic, 10), msg) for topic, (kind, msg) in publishers.items()}
        talker.create_publisher(Path, "planned_path", LATCHED).publish(path)

        def all_drawn() -> bool:
            for publisher, msg in pubs.values():
                publisher.publish(msg)
            node._discover()
            # Every piece, the pad's cells included (its tactile topic is found by discovery, later).
            drawn = {(m.ns, m.id) for m in got[-1].markers} if got else set()
            return {("cable", 0), ("grasp_frame", 0), ("tcp_path", 0), ("pad_F001", 0), ("pad_F001", 1)} <= drawn

        assert spin_until(executor, all_drawn, 10)
        markers = {(m.ns, m.id): m for m in got[-1].markers}
        assert all(m.header.frame_id == "world" for m in markers.values())
        cable = markers[("cable", 0)]
        assert cable.type == Marker.LINE_STRIP and len(cable.points) == 3
        assert cable.points[1].x == pytest.approx(0.55) and cable.points[1].z == pytest.approx(0.4)
        assert {markers[("grasp_frame", k)].type for k in range(3)} == {Marker.ARROW}
        cells = markers[("pad_F001", 0)]
        assert cells.type == Marker.CUBE_LIST and len(cells.points) == len(cells.colors) == 25
        assert cells.colors[-1].r > cells.colors[0].r  # the brightest cell is the one with the highest voltage
        tcp = planner.tcp_pose(READY_CONFIGURATION).homogeneous[:3, 3]
        centre = np.mean([[p.x, p.y, p.z] for p in cells.points], axis=0)
        np.testing.assert_allclose(centre, tcp, atol=1e-6)  # the pad is drawn where the arm holds it
        assert markers[("pad_F001", 1)].type == Marker.LINE_STRIP
        assert len(markers[("tcp_path", 0)].points) == 2
        # The frames robot_state_publisher does not know, as /tf would carry them.
        frames = {t.child_frame_id: t for t in node.transforms()}
        assert set(frames) == {"camera", "grasp_frame"} and frames["camera"].header.frame_id == "world"
        assert frames["camera"].transform.translation.z == pytest.approx(1.0)
        assert frames["grasp_frame"].transform.translation.x == pytest.approx(0.5)
    finally:
        node.destroy_node()
        talker.destroy_node()


@pytest.mark.skipif(
    importlib.util.find_spec("tf2_msgs") is None,
    reason="tf2_msgs is not installed (pip route): /tf is published only on a full ROS 2 install",
)
def test_the_camera_and_grasp_frames_go_out_on_tf(ros_context, executor):
    from tf2_msgs.msg import TFMessage  # type: ignore[import-not-found]

    node = CellMarkersNode(context=ros_context)
    talker = Node("talker", context=ros_context)
    got: list = []
    talker.create_subscription(TFMessage, "/tf", got.append, 10)
    talker.create_publisher(PoseStamped, "camera_pose", LATCHED).publish(
        PoseStamped(pose=pose_from_transform(CAMERA_TO_WORLD))
    )
    for n in (node, talker):
        executor.add_node(n)
    try:
        assert spin_until(executor, lambda: any(t.child_frame_id == "camera" for m in got for t in m.transforms), 10)
    finally:
        node.destroy_node()
        talker.destroy_node()
