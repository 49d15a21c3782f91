"""camera_pose_node: the camera's pose in the world from the ArUco marker on the finger (equation 1).

Subscribes to ``image`` and ``camera_info``. On ``camera_pose/collect``
(remodel_msgs/CollectMarkerView), with the arm held still where the camera
sees the marker, it takes ``frames_per_pose`` frames: for each, the marker's
pose in the camera (PnP, the planar ambiguity settled by the installed
camera's rough orientation ``prior_camera_rpy``). The marker's pose in the
world comes with the request: the caller (the grasp coordinator) knows the
robot and computes it from the arm's kinematics, so this node needs no robot
model. The camera's pose then
comes from one PnP over the marker corners of every frame collected so far,
at every arm pose (their world positions known from the kinematics): equation
(1) solved over all views at once, which the spread of the arm poses makes far
better conditioned than averaging per-frame poses. It is published on
``camera_pose`` (PoseStamped, latched), which dlo_detector_node uses to put the
grasp frame in the world. ``camera_pose/reset`` starts over.

Frames: ``transform_a_to_b`` is the pose of a in b (maps a's coordinates
into b), so ``transform_camera_to_world`` is the camera's pose in the world.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.task import Future
from remodel_common.errors import ConfigurationError
from remodel_common.qos import LATCHED
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_common.ros_conversions import pose_from, transform_from
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image
from std_srvs.srv import Trigger

from remodel_msgs.srv import CollectMarkerView

from .cable_model import PinholeCamera
from .errors import MarkerNotFoundError, VisionError
from .image_conversion import to_rgb8
from .marker_pose import (
    camera_from_world_points,
    camera_in_world,
    detect_marker,
    marker_object_points,
    transform_error,
)


@dataclass(frozen=True)
class CameraPoseConfig:
    """camera_pose_node's parameters, typed (``camera_pose_node --help`` lists them)."""

    marker_id: int = param(7, "ArUco id of the finger's marker (DICT_4X4_50)", 0, 49)
    marker_size_m: float = param(0.04, "Side of the marker's black square, m", 0.005, 0.5)
    prior_camera_rpy: tuple[float, ...] = param(
        (3.141592653589793, 0.0, -1.5707963267948966),
        "Rough orientation of the installed camera in the world (within about 20 deg), rad",
    )
    frames_per_pose: int = param(5, "Frames taken at each arm pose", 1, 100, writable=True)
    frame_timeout_s: float = param(
        10.0, "Give up a collect when this passes without enough frames, s", 0.5, 120.0, writable=True
    )
    world_frame: str = param("world", "frame_id of the published pose")


PARAMS = param_specs(CameraPoseConfig)


class CameraPoseNode(Node):
    """The ROS shell around :mod:`remodel_vision.marker_pose`."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("camera_pose_node", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, CameraPoseConfig, self._on_config)
        if len(self.config.prior_camera_rpy) != 3:
            raise ConfigurationError("prior_camera_rpy", "needs 3 values (roll, pitch, yaw)")
        self.prior_camera_rotation = Rotation.from_euler("xyz", self.config.prior_camera_rpy).as_matrix()
        self.camera: PinholeCamera | None = None
        self.transform_marker_to_world: np.ndarray | None = None  # of the collect that is running
        self.corners_world: list[np.ndarray] = []  # (4, 3) per collected frame, m
        self.corners_px: list[np.ndarray] = []  # (4, 2) per collected frame
        self._wanted = 0
        self._batch: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (world, px, single-frame camera pose)
        self._done: Future | None = None
        self._since_ns = 0
        self.pose_pub = self.create_publisher(PoseStamped, "camera_pose", LATCHED)
        self.create_subscription(CameraInfo, "camera_info", self._on_info, qos_profile_sensor_data)
        self.create_subscription(Image, "image", self._on_image, qos_profile_sensor_data)
        # Its own group: the collect waits for frames, which the image callback must be free to deliver.
        self.create_service(
            CollectMarkerView, "camera_pose/collect", self._on_collect, callback_group=ReentrantCallbackGroup()
        )
        self.create_service(Trigger, "camera_pose/reset", self._on_reset)
        self.get_logger().info(
            f"marker {self.config.marker_id} ({self.config.marker_size_m * 100:.1f} cm); call camera_pose/collect"
        )

    def _on_config(self, config: CameraPoseConfig) -> None:
        """A writable parameter was set: each collect reads the config."""
        self.config = config

    def _on_info(self, msg: CameraInfo) -> None:
        self.camera = PinholeCamera(msg.k[0], msg.k[4], msg.k[2], msg.k[5], msg.width, msg.height)

    def _on_image(self, msg: Image) -> None:
        marker_to_world = self.transform_marker_to_world
        if self._done is None or self._done.done() or self.camera is None or marker_to_world is None:
            return
        if msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec < self._since_ns:
            return  # taken before the collect began, maybe while the arm still moved: its pose is not ours
        prior = self.prior_camera_rotation.T @ marker_to_world[:3, :3]  # the marker as the camera should see it
        try:
            seen = detect_marker(
                to_rgb8(msg),
                self.camera,
                self.config.marker_id,
                self.config.marker_size_m,
                prior_rotation=prior,
            )
        except (MarkerNotFoundError, VisionError) as exc:
            self.get_logger().warning(f"frame skipped: {exc}", throttle_duration_sec=2.0)
            return
        corners_world = marker_object_points(self.config.marker_size_m) @ marker_to_world[:3, :3].T
        corners_world += marker_to_world[:3, 3]
        single = camera_in_world(marker_to_world, seen.transform_marker_to_camera)
        self._batch.append((corners_world, seen.corners_px, single))
        if len(self._batch) >= self._wanted:
            self._done.set_result(True)

    async def _on_collect(
        self, request: CollectMarkerView.Request, response: CollectMarkerView.Response
    ) -> CollectMarkerView.Response:
        if self._done is not None and not self._done.done():
            response.success, response.message = False, "a collect is already running"
            return response
        self.transform_marker_to_world = transform_from(request.marker_pose_world)
        self._batch, self._wanted = [], self.config.frames_per_pose
        self._since_ns = self.get_clock().now().nanoseconds
        self._done = Future()
        timer = self.create_timer(self.config.frame_timeout_s, lambda: self._time_out())
        await self._done
        self.destroy_timer(timer)
        if len(self._batch) < self._wanted:
            response.success = False
            response.message = (
                "no camera_info received"
                if self.camera is None
                else f"only {len(self._batch)} of {self._wanted} frames showed the marker: is it in view?"
            )
            return response
        assert self.camera is not None  # frames are only taken once camera_info came
        self.corners_world += [b[0] for b in self._batch]
        self.corners_px += [b[1] for b in self._batch]
        try:
            pose, rms_px = camera_from_world_points(
                np.concatenate(self.corners_world), np.concatenate(self.corners_px), self.camera
            )
        except VisionError as exc:
            response.success, response.message = False, f"camera pose: {exc}"
            return response
        singles = [b[2] for b in self._batch]
        spread_m, spread_rad = (max(transform_error(pose, e)[k] for e in singles) for k in (0, 1))
        msg = PoseStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.config.world_frame
        msg.pose = pose_from(pose[:3, 3], pose[:3, :3])
        self.pose_pub.publish(msg)
        response.success = True
        response.message = (
            f"camera at {np.round(pose[:3, 3], 4).tolist()} from {len(self.corners_px)} frames, "
            f"reprojection {rms_px:.2f} px (single frames here differ by up to {spread_m * 1000:.1f} mm, "
            f"{np.degrees(spread_rad):.2f} deg)"
        )
        self.get_logger().info(response.message)
        return response

    def _time_out(self) -> None:
        if self._done is not None and not self._done.done():
            self._done.set_result(False)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.corners_world.clear()
        self.corners_px.clear()
        response.success, response.message = True, "camera pose estimate cleared"
        return response


def main(argv: list[str] | None = None) -> int:

    return run_node(CameraPoseNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "camera_pose_node", argv)


if __name__ == "__main__":
    sys.exit(main())
