"""sim_camera_node: a simulated 2D camera looking at the deliverable's set-up (Figure 1).

Renders one scene (:mod:`sim_serial.synthetic`: the cable suspended at
``distance_m``, the background, the finger's marker) and publishes it at
``rate_hz`` on ``image`` (rgb8) with ``camera_info``, each frame with fresh
sensor noise. For evaluation only, the true grasp frame goes out on
``sim/grasp_truth`` (PoseStamped, camera frame); no node of the real
pipeline subscribes to it.

With ``stereo_baseline_m`` above zero a second camera that far above the
first, tilted down to the same cable, publishes ``right/image`` and
``right/camera_info`` with the same stamps; its pose in the first camera's
frame is logged (dlo_detector_node's ``right_camera_*`` parameters).
``depth_spread_m`` puts the supports nearer or farther than ``distance_m``,
which one camera cannot see and two can.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from remodel_common.qos import LATCHED
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_common.ros_conversions import pose_from
from remodel_vision.cable_model import grasp_pose_from_points
from remodel_vision.image_conversion import array_to_image, camera_info
from remodel_vision.stereo import stereo_camera_above
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image

from .synthetic import (
    BACKGROUNDS,
    Scene,
    SceneSpec,
    point_on_cable_at_pixel,
    render_scene,
    render_stereo_pair,
    with_sensor_noise,
)


@dataclass(frozen=True)
class SimCameraConfig:
    """sim_camera_node's parameters, typed (``sim_camera_node --help`` lists them)."""

    rate_hz: float = param(5.0, "Frames per second", 0.1, 60.0)
    seed: int = param(0, "Seed of the scene and of the noise", 0, 2**31 - 1)
    background: str = param("drip", "Behind the cable", choices=BACKGROUNDS)
    cables: int = param(1, "Cables in the scene", 1, 10)
    marker: bool = param(True, "Show the ArUco marker on the finger")
    distance_m: float = param(0.6, "Camera to the cable supports, m", 0.2, 5.0)
    noise_std: float = param(3.0, "Sensor noise per frame, grey levels", 0.0, 50.0, writable=True)
    depth_spread_m: float = param(0.0, "Each support up to this much off distance_m, m", 0.0, 0.5)
    stereo_baseline_m: float = param(0.0, "A second camera this far above the first (0: none), m", 0.0, 1.0)
    frame_id: str = param("camera_optical", "Frame of the images (x right, y down, z forward)")


PARAMS = param_specs(SimCameraConfig)


def true_grasp_pose(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The grasp frame on the rendered cable itself (3D points under s = 0.45 and 0.55 of the image)."""
    polyline, points = scene.centrelines_px[0], scene.points_camera_m[0]
    return grasp_pose_from_points(
        point_on_cable_at_pixel(polyline, points, scene.grasp.origin_px),
        point_on_cable_at_pixel(polyline, points, scene.grasp.axis_point_px),
    )


class SimCameraNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("sim_camera_node", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, SimCameraConfig, self._on_config)
        self.rng = np.random.default_rng(self.config.seed)
        spec = SceneSpec(
            cables=self.config.cables,
            background=self.config.background,
            marker=self.config.marker,
            distance_m=self.config.distance_m,
            noise_std=(0.0, 0.0),
            blur_sigma_px=(0.0, 0.6),
            depth_spread_m=self.config.depth_spread_m,
        )
        baseline = self.config.stereo_baseline_m
        self.right_scene: Scene | None = None
        if baseline > 0:
            self.transform_right_to_left = stereo_camera_above(baseline, self.config.distance_m)
            self.scene, self.right_scene = render_stereo_pair(spec, self.rng, self.transform_right_to_left)
        else:
            self.scene = render_scene(spec, self.rng)
        cam = self.scene.camera
        self.info = camera_info(cam, self.config.frame_id)
        self.image_pub = self.create_publisher(Image, "image", qos_profile_sensor_data)
        self.info_pub = self.create_publisher(CameraInfo, "camera_info", qos_profile_sensor_data)
        self.truth_pub = self.create_publisher(PoseStamped, "sim/grasp_truth", LATCHED)
        if self.right_scene is not None:
            self.right_image_pub = self.create_publisher(Image, "right/image", qos_profile_sensor_data)
            self.right_info_pub = self.create_publisher(CameraInfo, "right/camera_info", qos_profile_sensor_data)
            self.right_info = camera_info(self.right_scene.camera, self.config.frame_id + "_right")
            rpy = Rotation.from_matrix(self.transform_right_to_left[:3, :3]).as_euler("xyz")
            self.get_logger().info(
                f"second camera {baseline} m above: right_camera_xyz_m "
                f"{[round(float(v), 6) for v in self.transform_right_to_left[:3, 3]]}, right_camera_rpy_rad "
                f"{[round(float(v), 8) for v in rpy]}"
            )
        truth = PoseStamped()
        truth.header.frame_id = self.info.header.frame_id
        truth.pose = pose_from(*true_grasp_pose(self.scene))
        self.truth_pub.publish(truth)
        self.frames = 0
        self.create_timer(1.0 / self.config.rate_hz, self._publish)
        self.get_logger().info(
            f"simulated camera {cam.width}x{cam.height}, f = {cam.fx:.0f} px, {self.config.cables} cable(s) at "
            f"{self.config.distance_m} m over '{self.config.background}', {self.config.rate_hz} Hz "
            f"on {self.image_pub.topic_name}"
        )

    def _on_config(self, config: SimCameraConfig) -> None:
        """A writable parameter was set: each frame reads the config."""
        self.config = config

    def _publish(self) -> None:
        stamp = self.get_clock().now().to_msg()
        std = self.config.noise_std
        image = array_to_image(with_sensor_noise(self.scene.image, std, self.rng), "rgb8", self.info.header.frame_id)
        image.header.stamp = self.info.header.stamp = stamp
        self.info_pub.publish(self.info)
        self.image_pub.publish(image)
        if self.right_scene is not None:
            right = with_sensor_noise(self.right_scene.image, std, self.rng)
            right_msg = array_to_image(right, "rgb8", self.right_info.header.frame_id)
            right_msg.header.stamp = self.right_info.header.stamp = stamp
            self.right_info_pub.publish(self.right_info)
            self.right_image_pub.publish(right_msg)
        self.frames += 1


def main(argv: list[str] | None = None) -> int:
    return run_node(SimCameraNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "sim_camera_node", argv)


if __name__ == "__main__":
    sys.exit(main())
