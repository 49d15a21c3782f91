"""render_cell_view draws a recording's views into a picture, and says what a recording lacks."""

from __future__ import annotations

from pathlib import Path

import matplotlib.image
import pytest
from geometry_msgs.msg import Point
from rclpy.serialization import serialize_message
from remodel_bringup.errors import BringupError
from remodel_bringup.render_cell_view import main, render, shipped_rviz_displays
from remodel_common.bag import BagWriter
from remodel_grasp.planning.panda_model import ARM_JOINTS, READY_CONFIGURATION
from remodel_grasp.planning.robot_description import robot_description_urdf
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from remodel_msgs.msg import GripperState, WireEstimate


def _recording(path: Path, with_joints: bool = True) -> Path:
    cable = Marker(ns="cable", type=Marker.LINE_STRIP, points=[Point(x=0.4, y=-0.2, z=0.4), Point(x=0.4, y=0.2, z=0.4)])
    cable.color.r = 1.0
    box = Marker(ns="scene", type=Marker.CUBE)
    box.pose.position.x, box.scale.x, box.scale.y, box.scale.z = 0.4, 0.1, 0.1, 0.3
    with BagWriter(path) as bag:
        topics = {"/robot_description": "std_msgs/msg/String", "/cell_markers": "visualization_msgs/msg/MarkerArray",
                  "/gripper/state": "remodel_msgs/msg/GripperState",
                  "/wire_estimate_F001": "remodel_msgs/msg/WireEstimate"}  # fmt: skip
        if with_joints:
            topics["/joint_states"] = "sensor_msgs/msg/JointState"
        for topic, kind in topics.items():
            bag.add_topic(topic, kind)
        bag.write("/robot_description", 1_000, serialize_message(String(data=robot_description_urdf())))
        for k in range(20):
            t = 1_000_000_000 + k * 100_000_000
            bag.write("/cell_markers", t, serialize_message(MarkerArray(markers=[box, cable])))
            bag.write("/gripper/state", t, serialize_message(GripperState(position_mm=30.0 - k)))
            estimate = WireEstimate(finger_id="F001", in_contact=True, offset_mm=0.1 * k, angle_rad=0.01)
            bag.write("/wire_estimate_F001", t, serialize_message(estimate))
            if with_joints:
                joints = JointState(name=list(ARM_JOINTS), position=[float(v) for v in READY_CONFIGURATION])
                bag.write("/joint_states", t, serialize_message(joints))
    return path


def test_a_recording_is_drawn_into_one_picture(tmp_path: Path):
    picture = render(_recording(tmp_path / "run.mcap"), tmp_path / "view.png", at_s=1.0)
    pixels = matplotlib.image.imread(picture)
    assert pixels.shape[0] > 500 and pixels.shape[1] > 1000
    assert pixels[..., :3].std() > 0.05  # something was drawn, not a blank canvas
    assert main([str(tmp_path / "run.mcap")]) == 0 and (tmp_path / "cell_view.png").is_file()


def test_a_recording_without_the_robots_joints_is_refused_saying_so(tmp_path: Path):
    bag = _recording(tmp_path / "partial.mcap", with_joints=False)
    with pytest.raises(BringupError, match="has no /joint_states"):
        render(bag, tmp_path / "view.png")
    assert main([str(bag)]) == 1


def test_the_rviz_view_lists_the_shipped_displays_and_draws_the_scene(tmp_path: Path):
    displays = shipped_rviz_displays()
    topics = {topic for _, topic in displays}
    assert {"/robot_description", "/cell_markers", "/debug_image"} <= topics  # read from config/cell.rviz
    bag = _recording(tmp_path / "run.mcap")
    rviz = matplotlib.image.imread(render(bag, tmp_path / "rviz.png", at_s=1.0, view="rviz"))
    foxglove = matplotlib.image.imread(render(bag, tmp_path / "foxglove.png", at_s=1.0))
    assert rviz.shape != foxglove.shape or (rviz != foxglove).any()  # two layouts, not one picture twice
    assert rviz[..., :3].std() > 0.05
    assert main([str(bag), "--view", "rviz"]) == 0 and (tmp_path / "cell_view_rviz.png").is_file()


def test_an_unknown_view_is_refused_with_the_choices(tmp_path: Path):
    with pytest.raises(BringupError, match="foxglove, rviz"):
        render(_recording(tmp_path / "run.mcap"), tmp_path / "view.png", view="gazebo")
