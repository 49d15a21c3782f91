"""cell_markers_node: the cell as visualization_msgs markers for RViz and Foxglove, in the world frame.

Publishes ``cell_markers`` (visualization_msgs/MarkerArray) at ``rate_hz``, one namespace each:

- ``scene``: the planner's obstacles (table, cable supports, camera and mount) from ``scene_file``;
- ``cable``: the cable's spline as the camera saw it (``cable_detection``), placed in the world by the
  camera's pose (``camera_pose``) at the grasp frame's depth;
- ``grasp_frame``: the grasp frame (``grasp_pose_world``) as three arrows, x red, y green, z blue;
- ``tcp_path``: the TCP's path of the last planned motion (``planned_path``);
- ``pad_<finger>``: the sensing finger's pad at the arm's pose (``joint_states``, the planner's
  kinematics) as one cube per cell coloured by its voltage (``TactileData_*`` of ``finger_id``), and the
  wire's line on it from ``wire_estimate_<finger>``.

A piece whose inputs have not arrived yet is left out; the robot itself comes from
``robot_description`` (the coordinator's, drawn by robot_state_publisher on a full install).

Where tf2_msgs is installed (a full ROS install; not the pip route), it also broadcasts on ``/tf``
the frames that robot_state_publisher does not know: ``camera`` (from ``camera_pose``) and
``grasp_frame`` (from ``grasp_pose_world``), both in ``world``.
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message
from remodel_common.fast_lane import FastLane
from remodel_common.qos import LATCHED
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_common.ros_conversions import pose_from_transform, transform_from
from remodel_common.topics import parse_tactile_topic, wire_estimate_topic
from remodel_grasp.planning.panda_model import ARM_JOINTS, DEFAULT_SCENE, PandaModel, load_scene
from remodel_grasp.planning.robot_description import WORLD_FRAME
from remodel_tactile.layout import DEFAULT_LAYOUT
from sensor_msgs.msg import CameraInfo, JointState
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from remodel_msgs.msg import CableDetection, TactileSensorData, WireEstimate

from .cell_markers import (
    cable_points_in_world,
    pad_cells_in_world,
    pad_transform_in_world,
    voltage_colours,
    wire_line_in_world,
)

CELL_SIZE_M = 0.0035  # a cube per photo-reflector cell, a little under the 5 mm pitch
CAMERA_FRAME = "camera"
GRASP_FRAME = "grasp_frame"

TFMessage: Any = None
with contextlib.suppress(ImportError):  # a full ROS install; tf2_msgs is not on the pip route
    from tf2_msgs.msg import TFMessage  # type: ignore[import-not-found, no-redef, unused-ignore]


@dataclass(frozen=True)
class CellMarkersConfig:
    """cell_markers_node's parameters, typed (``cell_markers_node --help`` lists them)."""

    finger_id: str = param("F001", "The sensing finger whose pad is drawn")
    rate_hz: float = param(2.0, "Marker updates a second", 0.1, 60.0)
    scene_file: str = param("", "Collision scene YAML drawn as obstacles; empty: the shipped scene")
    tcp_offset_m: float = param(-0.0125, "Pad centre from panda_hand_tcp along the approach, m (as the coordinator)",
                                -0.1, 0.1)  # fmt: skip
    full_scale_v: float = param(1.0, "Cell voltage drawn in the brightest colour, V", 0.01, 3.3)
    discovery_period_s: float = param(1.0, "How often to look for the finger's tactile topic, s", 0.05, 60.0)


PARAMS = param_specs(CellMarkersConfig)


def _colour(r: float, g: float, b: float, a: float = 1.0) -> ColorRGBA:
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _points(xyz: np.ndarray) -> list[Point]:
    return [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in xyz]


class CellMarkersNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("cell_markers_node", **kwargs)
        self.config = declare_config(self, CellMarkersConfig)
        self.scene = load_scene(self.config.scene_file or DEFAULT_SCENE)
        self._scene_markers = [self._scene_marker(index, obj) for index, obj in enumerate(self.scene)]
        self.panda = PandaModel(tcp_offset_m=self.config.tcp_offset_m)  # kinematics only: no scene needed
        self.camera_matrix: np.ndarray | None = None
        self.transform_camera_to_world: np.ndarray | None = None
        self._camera_pose: PoseStamped | None = None
        self.detection: CableDetection | None = None
        self.grasp_world: PoseStamped | None = None
        self.path: Path | None = None
        # The high-rate inputs (joints, the pad, its estimate: hundreds of messages a second) arrive on a
        # thread of their own as bytes; only the latest is decoded, when the markers are drawn.
        self.lane = FastLane(self)
        self._latest: dict[str, bytes] = {}
        self.tactile_topic = ""
        self.publisher = self.create_publisher(MarkerArray, "cell_markers", 10)
        self.tf_publisher = self.create_publisher(TFMessage, "/tf", 10) if TFMessage is not None else None
        self.create_subscription(CameraInfo, "camera_info", self._on_info, qos_profile_sensor_data)
        self.create_subscription(PoseStamped, "camera_pose", self._on_camera_pose, LATCHED)
        self.create_subscription(CableDetection, "cable_detection", self._keep("detection"), 10)
        self.create_subscription(PoseStamped, "grasp_pose_world", self._keep("grasp_world"), 10)
        self.create_subscription(Path, "planned_path", self._keep("path"), LATCHED)
        self.lane.add(JointState, "joint_states", qos_profile_sensor_data, self._keep_bytes("joints"), raw=True)
        self.lane.add(
            WireEstimate,
            wire_estimate_topic(self.config.finger_id),
            qos_profile_sensor_data,
            self._keep_bytes("estimate"),
            raw=True,
        )
        self.create_timer(self.config.discovery_period_s, self._discover)
        self.create_timer(1.0 / self.config.rate_hz, self.publish_markers)
        self._discover()
        self.get_logger().info(
            f"drawing the cell on cell_markers ({WORLD_FRAME} frame), pad of {self.config.finger_id}"
        )

    def _keep(self, name: str) -> Any:
        def callback(msg: object) -> None:
            setattr(self, name, msg)

        return callback

    def _on_info(self, msg: CameraInfo) -> None:
        self.camera_matrix = np.asarray(msg.k, dtype=float).reshape(3, 3)

    def _on_camera_pose(self, msg: PoseStamped) -> None:
        self._camera_pose = msg
        self.transform_camera_to_world = transform_from(msg.pose)

    def _keep_bytes(self, name: str) -> Any:
        def callback(data: bytes) -> None:
            self._latest[name] = data  # one assignment: safe against the drawing thread

        return callback

    @property
    def q(self) -> np.ndarray | None:
        """The arm's joints (rad), from the latest joint_states; None before one with the Panda's joints."""
        data = self._latest.get("joints")
        if data is None:
            return None
        msg = deserialize_message(data, JointState)
        names = list(msg.name)
        if not all(n in names for n in ARM_JOINTS):
            return None
        return np.array([msg.position[names.index(n)] for n in ARM_JOINTS])

    @property
    def volts(self) -> np.ndarray | None:
        data = self._latest.get("tactile")
        return None if data is None else np.asarray(deserialize_message(data, TactileSensorData).voltages, dtype=float)

    @property
    def estimate(self) -> WireEstimate | None:
        data = self._latest.get("estimate")
        return None if data is None else deserialize_message(data, WireEstimate)

    def _discover(self) -> None:
        if self.tactile_topic:
            return
        for name, types in self.get_topic_names_and_types():
            parsed = parse_tactile_topic(name)
            if parsed and not parsed[2] and parsed[1] == self.config.finger_id and len(types) == 1:
                self.tactile_topic = name
                self.lane.add(TactileSensorData, name, qos_profile_sensor_data, self._keep_bytes("tactile"), raw=True)
                return

    def _marker(self, namespace: str, marker_id: int, kind: int) -> Marker:
        marker = Marker(ns=namespace, id=marker_id, type=kind, action=Marker.ADD)
        marker.header.frame_id = WORLD_FRAME
        marker.header.stamp = self.get_clock().now().to_msg()
        marker.pose.orientation.w = 1.0
        marker.lifetime = Duration(sec=0)
        return marker

    def _scene_marker(self, index: int, obj: Any) -> Marker:
        kind = Marker.CUBE if obj.shape == "box" else Marker.CYLINDER
        marker = self._marker("scene", index, kind)
        marker.pose = pose_from_transform(obj.transform_object_to_world)
        if obj.shape == "box":
            marker.scale.x, marker.scale.y, marker.scale.z = (float(v) for v in obj.size_m)
        else:
            radius, length = obj.size_m
            marker.scale.x = marker.scale.y = 2.0 * float(radius)
            marker.scale.z = float(length)
        # A keep-out region (where the cable hangs) is no solid: drawn faint and orange.
        marker.color = _colour(1.0, 0.55, 0.1, 0.15) if obj.keep_out else _colour(0.6, 0.6, 0.65, 0.5)
        return marker

    def markers(self) -> MarkerArray:
        """Every piece whose inputs have arrived."""
        out = MarkerArray()
        stamp = self.get_clock().now().to_msg()
        for marker in self._scene_markers:  # built once: the scene does not move
            marker.header.stamp = stamp
            out.markers.append(marker)
        detection = self.detection
        if (detection is not None and detection.cable_found and self.camera_matrix is not None
                and self.transform_camera_to_world is not None and len(detection.samples_u_px) > 1):  # fmt: skip
            cable = self._marker("cable", 0, Marker.LINE_STRIP)
            depth_m = float(detection.grasp_pose_camera.pose.position.z)
            points = cable_points_in_world(
                np.asarray(detection.samples_u_px), np.asarray(detection.samples_v_px), depth_m,
                self.camera_matrix, self.transform_camera_to_world,
            )  # fmt: skip
            cable.points = _points(points)
            cable.scale.x = 0.0025
            cable.color = _colour(1.0, 0.55, 0.0)
            out.markers.append(cable)
        if self.grasp_world is not None:
            frame = transform_from(self.grasp_world.pose)
            for axis, colour in enumerate(((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))):
                arrow = self._marker("grasp_frame", axis, Marker.ARROW)
                arrow.points = _points(np.array([frame[:3, 3], frame[:3, 3] + 0.03 * frame[:3, axis]]))
                arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.002, 0.004, 0.006
                arrow.color = _colour(*colour)
                out.markers.append(arrow)
        if self.path is not None and len(self.path.poses) > 1:
            line = self._marker("tcp_path", 0, Marker.LINE_STRIP)
            line.points = [
                Point(x=p.pose.position.x, y=p.pose.position.y, z=p.pose.position.z) for p in self.path.poses
            ]
            line.scale.x = 0.002
            line.color = _colour(0.2, 0.8, 1.0)
            out.markers.append(line)
        q = self.q
        if q is not None:
            pad = pad_transform_in_world(self.panda.tcp_pose(q).homogeneous)
            namespace = f"pad_{self.config.finger_id}"
            volts = self.volts
            if volts is not None and volts.size == DEFAULT_LAYOUT.cell_count:
                cells = self._marker(namespace, 0, Marker.CUBE_LIST)
                cells.pose = pose_from_transform(np.eye(4))
                cells.points = _points(pad_cells_in_world(*DEFAULT_LAYOUT.cell_xy_mm(), pad))
                cells.colors = [_colour(*c) for c in voltage_colours(volts, self.config.full_scale_v)]
                cells.scale.x = cells.scale.y = cells.scale.z = CELL_SIZE_M
                out.markers.append(cells)
            estimate = self.estimate
            if estimate is not None and estimate.in_contact:
                line = self._marker(namespace, 1, Marker.LINE_STRIP)
                line.points = _points(wire_line_in_world(estimate.offset_mm, estimate.angle_rad, pad))
                line.scale.x = 0.001
                line.color = _colour(1.0, 1.0, 1.0)
                out.markers.append(line)
        return out

    def transforms(self) -> list[TransformStamped]:
        """The camera and the grasp frame in the world, for /tf (what has arrived of them)."""
        out = []
        stamp = self.get_clock().now().to_msg()
        poses = [(CAMERA_FRAME, self._camera_pose), (GRASP_FRAME, self.grasp_world)]
        for child, pose in poses:
            if pose is None:
                continue
            t = TransformStamped()
            t.header.stamp, t.header.frame_id, t.child_frame_id = stamp, WORLD_FRAME, child
            p, q = pose.pose.position, pose.pose.orientation
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = p.x, p.y, p.z
            t.transform.rotation = q
            out.append(t)
        return out

    def publish_markers(self) -> None:
        self.publisher.publish(self.markers())
        if self.tf_publisher is not None:
            transforms = self.transforms()
            if transforms:
                self.tf_publisher.publish(TFMessage(transforms=transforms))

    def destroy_node(self) -> None:
        self.lane.stop()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return run_node(CellMarkersNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "cell_markers_node", argv)


if __name__ == "__main__":
    sys.exit(main())
