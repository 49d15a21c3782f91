"""dlo_detector_node in-process: a rendered scene gives the grasp frame; blank or corrupt images give 'no cable'."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from remodel_common.qos import LATCHED
from remodel_common.ros_conversions import transform_from
from remodel_vision.dlo_detector_node import DloDetectorNode
from remodel_vision.image_conversion import array_to_image
from sensor_msgs.msg import CameraInfo, Image
from sim_serial.synthetic import SceneSpec, render_scene

from remodel_msgs.msg import CableDetection
from tests.conftest import set_parameters_through_service, spin_until


class Camera(Node):
    def __init__(self, context) -> None:
        super().__init__("fake_camera", context=context)
        self.image_pub = self.create_publisher(Image, "image", 5)
        self.info_pub = self.create_publisher(CameraInfo, "camera_info", 5)
        self.pose_pub = self.create_publisher(PoseStamped, "camera_pose", LATCHED)
        self.detections: list[CableDetection] = []
        self.debug: list[Image] = []
        self.create_subscription(CableDetection, "cable_detection", self.detections.append, 10)
        self.create_subscription(Image, "debug_image", self.debug.append, 10)


@pytest.fixture
def rig(ros_context, executor):
    detector = DloDetectorNode(context=ros_context)
    camera = Camera(ros_context)
    for node in (detector, camera):
        executor.add_node(node)
    assert spin_until(executor, lambda: camera.image_pub.get_subscription_count() > 0, 10)
    yield detector, camera
    detector.destroy_node()


def send(executor, camera, image_msg, extra=lambda: None):
    before = len(camera.detections)

    def arrived():
        if len(camera.detections) == before:
            extra()
            camera.image_pub.publish(image_msg)
        return len(camera.detections) > before

    assert spin_until(executor, arrived, 20)
    return camera.detections[-1]


def test_rendered_scene_gives_the_grasp_frame_in_camera_and_world(rig, executor):
    _, camera = rig
    # The wiring under test, not the network (bench/vision_*.py measure that): a plain background.
    scene = render_scene(SceneSpec(cables=1, background="plain", diameter_m=(0.006, 0.008)), np.random.default_rng(5))
    cam = scene.camera
    info = CameraInfo(width=cam.width, height=cam.height, k=[cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0])
    pose = PoseStamped()
    pose.header.frame_id = "world"
    pose.pose.position.x, pose.pose.position.z = 1.0, 0.5
    pose.pose.orientation.w = 1.0
    camera.pose_pub.publish(pose)
    msg = array_to_image(scene.image, "rgb8", "camera_optical")
    det = send(executor, camera, msg, lambda: camera.info_pub.publish(info))
    if not det.grasp_pose_world_valid:  # camera_info or camera_pose came after that image: once more
        det = send(executor, camera, msg, lambda: camera.info_pub.publish(info))
    assert det.cable_found and det.cable_count == 1, det.message
    assert np.hypot(det.grasp_u_px - scene.grasp.origin_px[0], det.grasp_v_px - scene.grasp.origin_px[1]) < 15
    assert det.samples_s[0] == 0.0 and det.samples_u_px[0] < det.samples_u_px[-1]  # s = 0 on the left
    p = det.grasp_pose_camera.pose.position
    assert p.z == pytest.approx(0.6) and det.grasp_pose_camera.header.frame_id == "camera_optical"
    rotation = transform_from(det.grasp_pose_camera.pose)[:3, :3]
    assert rotation[:, 2] == pytest.approx([0, 0, -1], abs=1e-6)  # z toward the camera
    assert det.grasp_pose_world_valid and det.grasp_pose_world.header.frame_id == "world"
    assert det.grasp_pose_world.pose.position.x == pytest.approx(1.0 + p.x)
    assert spin_until(executor, lambda: bool(camera.debug), 5)
    assert camera.debug[-1].encoding == "rgb8"


def test_frames_that_came_while_it_was_busy_are_skipped_for_the_newest(ros_context, executor):
    """A detector slower than its camera answers the newest frame, not a queue of old ones."""
    detector = DloDetectorNode(context=ros_context)
    camera = Camera(ros_context)
    executor.add_node(camera)
    detector_executor = SingleThreadedExecutor(context=ros_context)
    detector_executor.add_node(detector)
    try:
        assert spin_until(executor, lambda: camera.image_pub.get_subscription_count() > 0, 10)
        msg = array_to_image(np.full((480, 640, 3), 200, np.uint8), "rgb8")
        for second in range(1, 6):  # five frames while the detector's executor is busy elsewhere (not spun)
            msg.header.stamp.sec = second
            camera.image_pub.publish(msg)
        spin_until(executor, lambda: False, 1.0)  # delivered into the detector's reader meanwhile
        spin_until(detector_executor, lambda: False, 2.0)
        assert spin_until(executor, lambda: bool(camera.detections), 5)
        spin_until(executor, lambda: False, 0.5)
        assert [d.header.stamp.sec for d in camera.detections] == [5]
    finally:
        detector_executor.shutdown(timeout_sec=1.0)
        detector.destroy_node()


@pytest.mark.parametrize("kind", ["blank", "corrupt", "mono"])
def test_no_cable_is_reported_not_raised(rig, executor, kind):
    _, camera = rig
    if kind == "blank":
        msg = array_to_image(np.full((480, 640, 3), 200, np.uint8), "rgb8")
    elif kind == "corrupt":
        msg = Image(height=480, width=640, encoding="rgb8", step=1920, data=bytes(1000))
    else:
        msg = array_to_image(np.zeros((480, 640), np.uint8), "mono8")
    det = send(executor, camera, msg)
    assert not det.cable_found
    assert det.message.startswith("no cable")
    if kind == "corrupt":
        assert "corrupt" in det.message


def test_a_parameter_set_at_run_time_changes_what_the_detector_does(rig, executor):
    detector, camera = rig
    scene = render_scene(SceneSpec(cables=2, background="plain", diameter_m=(0.006, 0.008)), np.random.default_rng(7))
    cam = scene.camera
    info = CameraInfo(width=cam.width, height=cam.height, k=[cam.fx, 0.0, cam.cx, 0.0, cam.fy, cam.cy, 0.0, 0.0, 1.0])
    msg = array_to_image(scene.image, "rgb8", "camera_optical")
    masks: list[Image] = []
    camera.create_subscription(Image, "cable_mask", masks.append, 10)

    def detect():
        # Each image its own stamp, and the answer to that image: images sent before may still be queued.
        msg.header.stamp.sec += 1
        stamp = msg.header.stamp

        def answered() -> bool:
            camera.info_pub.publish(info)
            camera.image_pub.publish(msg)
            return spin_until(executor, lambda: any(d.header.stamp == stamp for d in camera.detections), 0.5)

        assert spin_until(executor, answered, 20)
        assert spin_until(executor, lambda: any(m.header.stamp == stamp for m in masks), 5)
        det = next(d for d in camera.detections if d.header.stamp == stamp)
        mask = next(m for m in masks if m.header.stamp == stamp)
        return det, int(np.count_nonzero(np.frombuffer(bytes(mask.data), np.uint8)))

    before, area = detect()
    assert before.cable_found and before.cable_count == 2 and before.cable_index == 0, before.message

    def spline_moved_px(detection: CableDetection) -> float:
        du = np.abs(np.array(detection.samples_u_px) - before.samples_u_px)
        dv = np.abs(np.array(detection.samples_v_px) - before.samples_v_px)
        return float(max(du.max(), dv.max()))

    # Coarse superpixels: a graph walk over a few big regions draws another spline of the same cable (both
    # cables leave the image on the left, so they keep their order: top to bottom); back at 10 px, the same.
    set_parameters_through_service(executor, camera, "dlo_detector_node", region_size_px=80.0)
    coarse = detect()[0]
    assert coarse.cable_index == 0 and spline_moved_px(coarse) > 2.0
    assert abs(coarse.grasp_v_px - before.grasp_v_px) < 20  # the same cable (the other is 100 px away)
    set_parameters_through_service(executor, camera, "dlo_detector_node", region_size_px=10.0)
    assert spline_moved_px(detect()[0]) < 0.5
    assert all(
        r.successful for r in set_parameters_through_service(executor, camera, "dlo_detector_node", cable_index=1)
    )
    after, _ = detect()
    moved = np.hypot(after.grasp_u_px - before.grasp_u_px, after.grasp_v_px - before.grasp_v_px)
    assert after.cable_index == 1 and moved > 5  # the other cable's grasp point
    set_parameters_through_service(executor, camera, "dlo_detector_node", camera_distance_m=0.9)
    assert detect()[0].grasp_pose_camera.pose.position.z == pytest.approx(0.9)
    result = set_parameters_through_service(executor, camera, "dlo_detector_node", threshold=0.02)
    assert result[0].successful, result[0].reason
    assert detector.segmenter.threshold == 0.02
    assert detect()[1] > area  # more pixels are likely enough to be cable
    set_parameters_through_service(executor, camera, "dlo_detector_node", threshold=0.5, min_blob_px=1_000_000)
    assert detect()[1] == 0  # every piece is now speckle
    set_parameters_through_service(executor, camera, "dlo_detector_node", min_blob_px=300, publish_debug_image=False)
    detect()
    shown = len(camera.debug)
    detect()
    assert len(camera.debug) == shown  # no debug image any more
    refused = set_parameters_through_service(executor, camera, "dlo_detector_node", weights="/elsewhere.pt")
    assert not refused[0].successful and "read-only" in refused[0].reason
    assert detector.config.weights == ""


def test_compile_network_compiles_for_the_images_size_on_the_first_image(ros_context, executor):
    from rclpy.parameter import Parameter

    detector = DloDetectorNode(context=ros_context, parameter_overrides=[Parameter("compile_network", value=True)])
    camera = Camera(ros_context)
    for node in (detector, camera):
        executor.add_node(node)
    try:
        assert spin_until(executor, lambda: camera.image_pub.get_subscription_count() > 0, 10)
        scene = render_scene(
            SceneSpec(cables=2, background="plain", diameter_m=(0.006, 0.008)), np.random.default_rng(7)
        )
        height, width = scene.image.shape[:2]
        assert not detector.segmenter.compiled_for(width, height)
        image = array_to_image(scene.image, "rgb8", "camera_optical")

        def answered() -> bool:
            camera.image_pub.publish(image)
            return bool(camera.detections)

        # The first image waits for the compiler: 10 to 30 s here, longer on a cold cache or a slow machine.
        assert spin_until(executor, answered, 180)
        assert camera.detections[-1].cable_found, camera.detections[-1].message
        assert detector.segmenter.compiled_for(width, height)
    finally:
        detector.destroy_node()
