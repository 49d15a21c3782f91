"""sim_camera_node publishes a still scene with fresh noise and its CameraInfo; the detector finds its cable."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rclpy.time import Time
from remodel_common.qos import LATCHED
from remodel_vision.dlo_detector_node import DloDetectorNode
from remodel_vision.image_conversion import array_to_image, image_to_array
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


def stereo_detector(context, camera: SimCameraNode) -> DloDetectorNode:  # type: ignore[no-untyped-def]
    """A detector in stereo mode, told where ``camera``'s second camera is."""
    xyz = [float(v) for v in camera.transform_right_to_left[:3, 3]]
    rpy = [float(v) for v in Rotation.from_matrix(camera.transform_right_to_left[:3, :3]).as_euler("xyz")]
    overrides = {"stereo": True, "right_camera_xyz_m": xyz, "right_camera_rpy_rad": rpy}
    return DloDetectorNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def test_a_second_camera_gives_the_depth(ros_context, executor):
    # Supports up to 8 cm off the known distance: one camera misses that depth, two see it.
    camera = plain_camera(ros_context, seed=2, depth_spread_m=0.08, stereo_baseline_m=0.12)
    detector = stereo_detector(ros_context, camera)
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


def test_stereo_age_and_crossing_limits_set_at_run_time_decide_whether_depth_is_triangulated(ros_context, executor):
    """The two cameras' images sent by hand, the second one ``lag_s`` older than the first."""
    camera = plain_camera(ros_context, seed=2, depth_spread_m=0.08, stereo_baseline_m=0.12)  # its scenes only
    assert camera.right_scene is not None
    detector = stereo_detector(ros_context, camera)
    viewer = Viewer(ros_context)
    publishers = {
        name: viewer.create_publisher(kind, name, qos_profile_sensor_data)
        for name, kind in (
            ("image", Image),
            ("camera_info", CameraInfo),
            ("right/image", Image),
            ("right/camera_info", CameraInfo),
        )
    }
    left = array_to_image(camera.scene.image, "rgb8", "camera")
    right = array_to_image(camera.right_scene.image, "rgb8", "camera_right")
    for node in (detector, viewer):
        executor.add_node(node)

    def detect(lag_s: float) -> CableDetection:
        now_ns = viewer.get_clock().now().nanoseconds
        right.header.stamp = Time(nanoseconds=now_ns - int(lag_s * 1e9)).to_msg()
        left.header.stamp = Time(nanoseconds=now_ns).to_msg()
        publishers["right/camera_info"].publish(camera.right_info)
        publishers["camera_info"].publish(camera.info)
        publishers["right/image"].publish(right)
        # The right image is processed before the left one is sent: the detector pairs the latest of each.
        assert spin_until(
            executor,
            lambda: (
                detector.right_cables is not None
                and detector.right_cables[0] == (right.header.stamp.sec + 1e-9 * right.header.stamp.nanosec)
            ),
            10,
        )
        publishers["image"].publish(left)
        assert spin_until(executor, lambda: any(d.header.stamp == left.header.stamp for d in viewer.detections), 10)
        return next(d for d in viewer.detections if d.header.stamp == left.header.stamp)

    try:
        assert spin_until(executor, lambda: publishers["image"].get_subscription_count() > 0, 10)
        assert detect(lag_s=0.3).depth_source == "stereo"  # within the default 0.5 s
        assert set_parameters_through_service(executor, viewer, "dlo_detector_node", stereo_max_age_s=0.1)[0].successful
        late = detect(lag_s=0.3)
        assert late.depth_source == "known_distance" and "close enough in time" in late.message, late.message
        assert detect(lag_s=0.0).depth_source == "stereo"
        assert set_parameters_through_service(executor, viewer, "dlo_detector_node", stereo_min_crossing_deg=89.0)[
            0
        ].successful
        grazing = detect(lag_s=0.0)
        assert grazing.depth_source == "known_distance" and "stereo depth not used" in grazing.message
    finally:
        detector.destroy_node()
        camera.destroy_node()
