"""camera_pose_node in-process: collects of a rendered marker give the camera pose; its writable parameters act.

The camera is the world here (transform_camera_to_world = identity, prior_camera_rpy = 0), so the
marker's world pose that a collect carries is the rendered marker's pose in the camera, and the
camera pose found must be the identity.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from remodel_common.qos import LATCHED
from remodel_common.ros_conversions import pose_from_transform, transform_from
from remodel_vision.camera_pose_node import CameraPoseNode
from remodel_vision.image_conversion import array_to_image, camera_info
from sensor_msgs.msg import CameraInfo, Image
from sim_serial.synthetic import SceneSpec, render_scene

from remodel_msgs.srv import CollectMarkerView
from tests.conftest import set_parameters_through_service, spin_until


class Camera(Node):
    """Publishes one rendered frame of the marker again and again, freshly stamped, at 20 Hz."""

    def __init__(self, context) -> None:  # type: ignore[no-untyped-def]
        super().__init__("marker_camera", context=context)
        self.scene = render_scene(SceneSpec(cables=1, marker=True, background="plain"), np.random.default_rng(3))
        self.image = array_to_image(self.scene.image, "rgb8", "camera_optical")
        self.info = camera_info(self.scene.camera, "camera_optical")
        self.sending = True
        self.sent = 0
        self.image_pub = self.create_publisher(Image, "image", 5)
        self.info_pub = self.create_publisher(CameraInfo, "camera_info", 5)
        self.poses: list[PoseStamped] = []
        self.create_subscription(PoseStamped, "camera_pose", self.poses.append, LATCHED)
        self.collect = self.create_client(CollectMarkerView, "camera_pose/collect")
        self.create_timer(0.05, self._send)

    def _send(self) -> None:
        if not self.sending:
            return
        stamp = self.get_clock().now().to_msg()
        self.image.header.stamp = self.info.header.stamp = stamp
        self.info_pub.publish(self.info)
        self.image_pub.publish(self.image)
        self.sent += 1


@pytest.fixture
def rig(ros_context, executor):
    node = CameraPoseNode(context=ros_context, parameter_overrides=[Parameter("prior_camera_rpy", value=[0.0] * 3)])
    camera = Camera(ros_context)
    for n in (node, camera):
        executor.add_node(n)
    assert spin_until(executor, camera.collect.service_is_ready, 10)
    yield node, camera
    node.destroy_node()
    camera.destroy_node()


def collect(executor, camera) -> tuple[CollectMarkerView.Response, int, float]:  # type: ignore[no-untyped-def]
    """A collect at the rendered marker's pose: the answer, the frames sent meanwhile, the seconds it took."""
    request = CollectMarkerView.Request(marker_pose_world=pose_from_transform(camera.scene.transform_marker_to_camera))
    sent, started = camera.sent, time.monotonic()
    future = camera.collect.call_async(request)
    assert spin_until(executor, future.done, 30)
    return future.result(), camera.sent - sent, time.monotonic() - started


def test_frames_per_pose_is_how_many_frames_a_collect_takes(rig, executor):
    _, camera = rig
    assert set_parameters_through_service(executor, camera, "camera_pose_node", frames_per_pose=2)[0].successful
    answer, frames, _ = collect(executor, camera)
    assert answer.success and "from 2 frames" in answer.message, answer.message
    assert set_parameters_through_service(executor, camera, "camera_pose_node", frames_per_pose=8)[0].successful
    answer, frames, _ = collect(executor, camera)
    assert answer.success and "from 10 frames" in answer.message, answer.message  # the views add up
    assert frames >= 8  # it waited for eight more images
    assert spin_until(executor, lambda: len(camera.poses) == 2, 5)
    found = transform_from(camera.poses[-1].pose)
    assert np.linalg.norm(found[:3, 3]) < 0.03  # the camera is the world origin (one face-on view: cm)


def test_frame_timeout_is_how_long_a_collect_waits_for_the_marker(rig, executor):
    _, camera = rig
    camera.sending = False  # the marker is out of view
    assert set_parameters_through_service(executor, camera, "camera_pose_node", frame_timeout_s=0.5)[0].successful
    answer, _, quick = collect(executor, camera)
    assert not answer.success and quick < 2.0
    assert set_parameters_through_service(executor, camera, "camera_pose_node", frame_timeout_s=2.5)[0].successful
    answer, _, slow = collect(executor, camera)
    # The node's timer may fire a few ms before the test's clock says 2.5 s (seen: 2.489 s).
    assert not answer.success and slow >= 2.4, answer.message
