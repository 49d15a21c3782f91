"""sim_camera_node publishes a still scene with fresh noise and its CameraInfo; the detector finds its cable."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from remodel_common.qos import LATCHED
from remodel_vision.dlo_detector_node import DloDetectorNode
from remodel_vision.image_conversion import image_to_array
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image
from sim_serial.sim_camera_node import SimCameraNode

from remodel_msgs.msg import CableDetection
from tests.conftest import set_parameters_through_service, spin_until


class Viewer(Node):
    def __init__(self, context) -> None:
        super().__init__("viewer", context=context)
        self.images: list[Image] = []
        self.infos: list[CameraInfo] = []
        self.truth: list[PoseStamped] = []
        self.detections: list[CableDetection] = []
        self.create_subscription(Image, "image", self.images.append, qos_profile_sensor_data)
        self.create_subscription(CameraInfo, "camera_info", self.infos.append, qos_profile_sensor_data)
        self.create_subscription(PoseStamped, "sim/grasp_truth", self.truth.append, LATCHED)
        self.create_subscription(CableDetection, "cable_detection", self.detections.append, 10)


def plain_camera(context, **overrides) -> SimCameraNode:
    """A 10 Hz simulated camera on a plain background without the marker (the wiring under test, not the network)."""
    values = {"rate_hz": 10.0, "background": "plain", "marker": False, **overrides}
    return SimCameraNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])


def test_simulated_camera_feeds_the_detector(ros_context, executor):
    camera = plain_camera(ros_context)
    detector = DloDetectorNode(context=ros_context)
    viewer = Viewer(ros_context)
    for node in (camera, detector, viewer):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: len(viewer.images) >= 2 and viewer.infos and viewer.truth, 15)
        first, second = (image_to_array(m).astype(int) for m in viewer.images[:2])
        assert first.shape == (480, 640, 3)
        difference = np.abs(first - second)
        assert 0 < difference.mean() < 10  # the same scene, new noise
        info = viewer.infos[-1]
        assert (info.width, info.height) == (640, 480) and info.k[0] == pytest.approx(camera.scene.camera.fx)
        assert info.header.frame_id == viewer.images[0].header.frame_id == "camera_optical"
        assert spin_until(executor, lambda: any(d.grasp_pose_camera.pose.position.z > 0 for d in viewer.detections), 20)
        det = next(d for d in viewer.detections if d.grasp_pose_camera.pose.position.z > 0)
        assert det.cable_found
        truth = viewer.truth[0].pose.position
        found = det.grasp_pose_camera.pose.position
        assert np.hypot(found.x - truth.x, found.y - truth.y) < 0.02  # within 2 cm at 0.6 m
    finally:
        detector.destroy_node()
        camera.destroy_node()


def test_a_second_camera_gives_the_depth(ros_context, executor):
    # Supports up to 8 cm off the known distance: one camera misses that depth, two see it.
    camera = plain_camera(ros_context, seed=2, depth_spread_m=0.08, stereo_baseline_m=0.12)
    xyz = [float(v) for v in camera.transform_right_to_left[:3, 3]]
    rpy = [float(v) for v in Rotation.from_matrix(camera.transform_right_to_left[:3, :3]).as_euler("xyz")]
    detector = DloDetectorNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("stereo", value=True),
            Parameter("right_camera_xyz_m", value=xyz),
            Parameter("right_camera_rpy_rad", value=rpy),
        ],
    )
    viewer = Viewer(ros_context)
    for node in (camera, detector, viewer):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: any(d.depth_source == "stereo" for d in viewer.detections), 30), [
            d.message for d in viewer.detections[-3:]
        ]
        det = next(d for d in viewer.detections if d.depth_source == "stereo")
        truth = viewer.truth[0].pose.position
        found = det.grasp_pose_camera.pose.position
        error_m = np.linalg.norm([found.x - truth.x, found.y - truth.y, found.z - truth.z])
        assert abs(truth.z - 0.6) > 0.01  # this seed's cable is far enough off the known distance to matter
        assert error_m < 0.006, (found, truth)
        mono_error_m = np.linalg.norm(
            np.array([truth.x, truth.y, truth.z]) * (0.6 / truth.z) - [truth.x, truth.y, truth.z]
        )
        assert error_m < 0.5 * mono_error_m  # better than the known distance could do
    finally:
        detector.destroy_node()
        camera.destroy_node()


def test_noise_set_at_run_time_reaches_the_next_frames(ros_context, executor):
    camera = plain_camera(ros_context, rate_hz=20.0)
    viewer = Viewer(ros_context)
    for node in (camera, viewer):
        executor.add_node(node)
    try:
        result = set_parameters_through_service(executor, viewer, "sim_camera_node", noise_std=0.0)[0]
        assert result.successful, result.reason
        viewer.images.clear()
        assert spin_until(executor, lambda: len(viewer.images) >= 2, 10)
        first, second = (image_to_array(m).astype(int) for m in viewer.images[-2:])
        assert np.array_equal(first, second)  # no noise: the still scene, twice alike
        np.testing.assert_array_equal(first, camera.scene.image)
    finally:
        camera.destroy_node()
