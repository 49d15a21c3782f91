"""dlo_detector_node: the cable in the camera image and the grasp frame on it (deliverable, Section 2.1).

Subscribes to ``image`` (sensor_msgs/Image) and ``camera_info``
(sensor_msgs/CameraInfo), and to ``camera_pose`` (PoseStamped, the camera in
the world, latched) when a camera_pose_node publishes it. It keeps only the
newest image (best effort, depth 1): slower than the camera, it skips frames
rather than answering late. For each image it works on:

* ``cable_mask`` (mono8 Image, Figure 5): the network's mask;
* ``cable_detection`` (remodel_msgs/CableDetection): the chosen cable's
  spline (control points and samples in pixels, s = 0 on the left), the grasp
  point and angle in the image, the grasp pose in the camera frame and, when
  the camera pose is known, in the world; or ``cable_found: false`` and why;
* ``grasp_pose`` / ``grasp_pose_world`` (PoseStamped): the grasp frame;
* ``debug_image`` (rgb8 Image, Figures 6 and 7): splines and grasp frame drawn.

With ``stereo`` true it also reads a second camera (``right/image``,
``right/camera_info``, its pose in this camera's frame as parameters) and
triangulates both grasp points (:mod:`remodel_vision.stereo`) instead of
placing them at ``camera_distance_m``; when the second view has no usable
match the known distance is used and the message says why.

A blank, corrupt or cable-free image gives ``cable_found: false`` with a
message, never an exception.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from remodel_common.errors import ConfigurationError
from remodel_common.qos import LATCHED, LATEST_FRAME
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_common.ros_conversions import pose_from, transform_from
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image

from remodel_msgs.msg import CableDetection

from .ariadne import DetectedCable, detect_cables
from .cable_model import GraspFrameImage, PinholeCamera, grasp_frame_in_image, grasp_pose_in_camera
from .drawing import draw_detection
from .errors import NoCableError, StereoError, VisionError
from .image_conversion import array_to_image, to_rgb8
from .segmentation import DEFAULT_WEIGHTS, MIN_BLOB_PX, PRECISIONS, CableSegmenter
from .stereo import StereoRig, grasp_pose_stereo


@dataclass(frozen=True)
class DetectorConfig:
    """dlo_detector_node's parameters, typed (``dlo_detector_node --help`` lists them)."""

    weights: str = param("", "Segmentation weights (.pt from train_segmentation); empty: the shipped ones")
    threshold: float = param(0.5, "Probability above which a pixel is cable", 0.01, 0.99, writable=True)
    precision: str = param(
        "auto",
        "Network arithmetic; auto: bfloat16 where the CPU multiplies it in hardware (AMX, AVX-512 BF16), "
        "about half the time, else float32",
        choices=PRECISIONS,
    )
    keep_freed_memory: bool = param(
        True,
        "Keep the buffers a frame frees for the next one (glibc's malloc thresholds, for the whole process): "
        "some thousands of page faults a frame fewer, 7 to 16 ms a 640x480 frame on a 2-core machine",
    )
    compile_network: bool = param(
        False,
        "Compile the network for this CPU (TorchInductor, weights frozen in) on the first image of each size: "
        "about 9 ms less a 640x480 frame on a 2-core machine, 10 to 30 s on that first image; needs a C++ "
        "compiler, else it says so and runs uncompiled",
    )
    min_blob_px: int = param(
        MIN_BLOB_PX,
        "Mask pieces of fewer pixels are dropped as speckle (image pixels; 0 keeps all)",
        0,
        1_000_000,
        writable=True,
    )
    cable_index: int = param(
        0,
        "Which cable to grasp, counted left to right by their left ends (those leaving the image on its left side "
        "first, top to bottom)",
        0,
        100,
        writable=True,
    )
    camera_distance_m: float = param(
        0.6, "Known distance from the camera to the cable plane, m", 0.05, 10.0, writable=True
    )
    region_size_px: float = param(10.0, "Superpixel size of the graph walk, pixels", 3.0, 100.0, writable=True)
    publish_debug_image: bool = param(True, "Publish debug_image with the splines and the grasp frame", writable=True)
    stereo: bool = param(False, "Triangulate the grasp depth with a second camera (right/image, right/camera_info)")
    right_camera_xyz_m: tuple[float, ...] = param(
        (0.0, -0.12, 0.0),
        "Position of the second camera in this camera's optical frame (x right, y down, z forward), m",
    )
    right_camera_rpy_rad: tuple[float, ...] = param(
        (-0.19739556, 0.0, 0.0),
        "Orientation of the second camera in this camera's optical frame: roll, pitch, yaw about x, y, z, rad",
    )
    stereo_max_age_s: float = param(
        0.5, "Oldest second-camera detection paired with an image, s", 0.0, 10.0, writable=True
    )
    stereo_min_crossing_deg: float = param(
        20.0, "Smallest angle between epipolar line and cable for a match, deg", 1.0, 89.0, writable=True
    )


PARAMS = param_specs(DetectorConfig)
# Older answers are warned about: in the cell, 99 % came within 1.1 s, all within 2.1 s with a core kept busy.
LATE_ANSWER_S = 1.5
OTHER_CLOCK_S = 60.0  # a frame stamped this long ago comes from a camera on a clock of its own


class DloDetectorNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("dlo_detector_node", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, DetectorConfig, self._on_config)
        self.segmenter = CableSegmenter(
            self.config.weights or DEFAULT_WEIGHTS,
            self.config.threshold,
            min_blob_px=self.config.min_blob_px,
            precision=self.config.precision,
            keep_freed_memory=self.config.keep_freed_memory,
        )
        kept = "kept for the next frame" if self.segmenter.keeps_freed_memory else "returned to the system"
        self.get_logger().info(
            f"segmentation network in {str(self.segmenter.dtype).removeprefix('torch.')}; freed buffers {kept}"
        )
        self._compile_failed: set[tuple[int, int]] = set()
        self.camera: PinholeCamera | None = None
        self.transform_camera_to_world: np.ndarray | None = None
        self.world_frame = "world"
        self.mask_pub = self.create_publisher(Image, "cable_mask", 5)
        self.detection_pub = self.create_publisher(CableDetection, "cable_detection", 5)
        self.grasp_pub = self.create_publisher(PoseStamped, "grasp_pose", LATCHED)
        self.grasp_world_pub = self.create_publisher(PoseStamped, "grasp_pose_world", LATCHED)
        self.debug_pub = self.create_publisher(Image, "debug_image", 2)
        self.create_subscription(CameraInfo, "camera_info", self._on_camera_info, qos_profile_sensor_data)
        self.create_subscription(PoseStamped, "camera_pose", self._on_camera_pose, LATCHED)
        self.create_subscription(Image, "image", self._on_image, LATEST_FRAME)
        self.right_camera: PinholeCamera | None = None
        self.right_cables: tuple[float, list[DetectedCable]] | None = None  # (stamp s, cables)
        self.transform_right_to_left = self._right_camera_pose()
        if self.config.stereo:
            self.create_subscription(CameraInfo, "right/camera_info", self._on_right_info, qos_profile_sensor_data)
            self.create_subscription(Image, "right/image", self._on_right_image, LATEST_FRAME)
        self.get_logger().info(
            f"segmentation weights {self.config.weights or DEFAULT_WEIGHTS} "
            f"({self.segmenter.record.data.get('iterations', '?')} training iterations); waiting for images"
            + (f"; stereo with the second camera {self.config.right_camera_xyz_m} m away" if self.config.stereo else "")
        )

    def _on_config(self, config: DetectorConfig) -> None:
        """A writable parameter was set: every frame reads the config; the segmenter keeps its own copy."""
        self.config = config
        self.segmenter.threshold = config.threshold
        self.segmenter.min_blob_px = config.min_blob_px

    def _right_camera_pose(self) -> np.ndarray:
        xyz, rpy = list(self.config.right_camera_xyz_m), list(self.config.right_camera_rpy_rad)
        if len(xyz) != 3 or len(rpy) != 3:
            raise ConfigurationError("right_camera_xyz_m", "it and right_camera_rpy_rad need three numbers each")
        transform = np.eye(4)
        transform[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
        transform[:3, 3] = xyz
        if self.config.stereo and float(np.linalg.norm(transform[:3, 3])) < 1e-6:
            raise ConfigurationError("right_camera_xyz_m", "stereo is on but this is zero: stereo needs a baseline")
        return transform

    def _on_right_info(self, msg: CameraInfo) -> None:
        k = msg.k
        if k[0] > 0 and k[4] > 0:
            self.right_camera = PinholeCamera(k[0], k[4], k[2], k[5], msg.width, msg.height)

    def _on_right_image(self, msg: Image) -> None:
        stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        try:
            cables = detect_cables(self.segmenter.mask(to_rgb8(msg)), region_size_px=self.config.region_size_px)
        except (VisionError, NoCableError):
            cables = []
        self.right_cables = (stamp, cables)

    def _compile_for(self, width: int, height: int) -> None:
        """With compile_network, compile for this image size once (the executor waits meanwhile)."""
        if not self.config.compile_network or self.segmenter.compiled_for(width, height):
            return
        if (width, height) in self._compile_failed:
            return
        log = self.get_logger()
        log.info(f"compiling the segmentation network for {width}x{height} images (once; 10 to 30 s)")
        try:
            seconds = self.segmenter.compile_for(width, height)
        except VisionError as exc:
            self._compile_failed.add((width, height))
            log.warning(f"{exc}; running it uncompiled")
            return
        log.info(f"compiled for {width}x{height} in {seconds:.1f} s")

    def _on_camera_info(self, msg: CameraInfo) -> None:
        k = msg.k
        if k[0] <= 0 or k[4] <= 0:
            self.get_logger().error("camera_info has no focal length; ignored", throttle_duration_sec=10.0)
            return
        self.camera = PinholeCamera(k[0], k[4], k[2], k[5], msg.width, msg.height)

    def _on_camera_pose(self, msg: PoseStamped) -> None:
        self.transform_camera_to_world = transform_from(msg.pose)
        self.world_frame = msg.header.frame_id or "world"

    def _on_image(self, msg: Image) -> None:
        detection = CableDetection()
        detection.header = msg.header
        try:
            image = to_rgb8(msg)
        except VisionError as exc:
            detection.message = f"no cable: corrupt or unsupported image ({exc})"
            self.detection_pub.publish(detection)
            self.get_logger().warning(detection.message, throttle_duration_sec=5.0)
            return
        self._compile_for(image.shape[1], image.shape[0])
        mask = self.segmenter.mask(image)
        mask_msg = array_to_image((mask * 255).astype(np.uint8), "mono8", msg.header.frame_id)
        mask_msg.header = msg.header
        self.mask_pub.publish(mask_msg)
        try:
            cables = detect_cables(mask, region_size_px=self.config.region_size_px)
        except NoCableError as exc:
            cables, detection.message = [], f"no cable: {exc}"
        index = self.config.cable_index
        chosen = frame = None
        if cables and index >= len(cables):
            detection.message = f"no cable {index}: {len(cables)} found (cable_index counts from 0 at the left)"
        elif cables:
            chosen = index
            cable = cables[index]
            frame = grasp_frame_in_image(cable.spline)
            self._fill(detection, cable, frame, len(cables), index)
        if self.config.publish_debug_image:
            debug = array_to_image(draw_detection(image, cables, chosen, frame), "rgb8", msg.header.frame_id)
            debug.header = msg.header
            self.debug_pub.publish(debug)
        self.detection_pub.publish(detection)
        self._warn_if_late(msg)

    def _warn_if_late(self, msg: Image) -> None:
        """Say so when answers come late: a grasp waits for a frame taken after the arm came home."""
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        age_s = (self.get_clock().now().nanoseconds - stamp_ns) * 1e-9
        if LATE_ANSWER_S < age_s < OTHER_CLOCK_S:  # far older: stamped by another clock, not late
            self.get_logger().warning(
                f"answered a frame {age_s:.1f} s after it was taken: this machine is slower than the camera "
                "(lower its rate, set compile_network, or give the detector a core of its own)",
                throttle_duration_sec=10.0,
            )

    def _fill(
        self, detection: CableDetection, cable: DetectedCable, frame: GraspFrameImage, count: int, index: int
    ) -> None:
        spline = cable.spline
        detection.cable_found = True
        detection.cable_index, detection.cable_count = index, count
        control = spline.control_points_px
        detection.control_points_u_px, detection.control_points_v_px = control[:, 0].tolist(), control[:, 1].tolist()
        s, pts = spline.sample(50)
        detection.samples_s, detection.samples_u_px, detection.samples_v_px = (
            s.tolist(),
            pts[:, 0].tolist(),
            pts[:, 1].tolist(),
        )
        detection.grasp_u_px, detection.grasp_v_px = (float(v) for v in frame.origin_px)
        detection.grasp_angle_rad = float(frame.angle_rad)
        if self.camera is None:
            detection.message = "no camera_info yet: grasp pose in pixels only"
            return
        position, rotation = grasp_pose_in_camera(frame, self.camera, self.config.camera_distance_m)
        detection.depth_source = "known_distance"
        if self.config.stereo:
            stamp = detection.header.stamp.sec + 1e-9 * detection.header.stamp.nanosec
            try:
                position, rotation = self._stereo_pose(frame, index, stamp)
                detection.depth_source = "stereo"
            except StereoError as exc:
                detection.message = f"stereo depth not used ({exc}); grasp at camera_distance_m"
                self.get_logger().warning(detection.message, throttle_duration_sec=5.0)
        detection.grasp_pose_camera.header = detection.header
        detection.grasp_pose_camera.pose = pose_from(position, rotation)
        self.grasp_pub.publish(detection.grasp_pose_camera)
        if self.transform_camera_to_world is not None:
            world = self.transform_camera_to_world @ np.block([[rotation, position[:, None]], [np.zeros((1, 3)), 1]])
            detection.grasp_pose_world_valid = True
            detection.grasp_pose_world.header.stamp = detection.header.stamp
            detection.grasp_pose_world.header.frame_id = self.world_frame
            detection.grasp_pose_world.pose = pose_from(world[:3, 3], world[:3, :3])
            self.grasp_world_pub.publish(detection.grasp_pose_world)

    def _stereo_pose(self, frame: GraspFrameImage, index: int, stamp: float) -> tuple[np.ndarray, np.ndarray]:
        """Both grasp points triangulated with the second camera's cable (the same index when it can be)."""
        if self.right_camera is None or self.camera is None:
            raise StereoError("no right/camera_info yet")
        if self.right_cables is None or abs(stamp - self.right_cables[0]) > self.config.stereo_max_age_s:
            raise StereoError("no second-camera image close enough in time")
        cables = self.right_cables[1]
        if not cables:
            raise StereoError("no cable in the second camera's image")
        rig = StereoRig(self.camera, self.right_camera, self.transform_right_to_left)
        min_angle = math.radians(self.config.stereo_min_crossing_deg)
        order = sorted(range(len(cables)), key=lambda k: abs(k - index))  # same index first, then neighbours
        errors = []
        for k in order:
            try:
                grasp = grasp_pose_stereo(frame, cables[k].spline, rig, min_crossing_angle_rad=min_angle)
            except StereoError as exc:
                errors.append(str(exc))
                continue
            return grasp.position_m, grasp.rotation
        raise StereoError(errors[0])


def main(argv: list[str] | None = None) -> int:
    return run_node(DloDetectorNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "dlo_detector_node", argv)


if __name__ == "__main__":
    sys.exit(main())
