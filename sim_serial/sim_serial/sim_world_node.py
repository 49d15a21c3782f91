"""sim_world: the simulated cable-grasping cell behind the virtual devices and the camera.

One source of truth for the scene (:mod:`sim_serial.world`): the cable hanging
between its supports, the installed camera, the marker on the finger. It
serves the virtual tactile finger and the virtual PG70 on their pseudo-terminals
(the real drivers open them as they would USB ports), follows the arm on
``/joint_states``, and at ``rate_hz``:

* works out where the cable crosses the gripper: a cable between the fingers
  stops the PG70 at its diameter, and one lying across the sensing pad while
  the PG70 presses it drives the tactile finger (offset, angle, curvature,
  the PG70's grip force);
* renders the camera at ``camera_rate_hz`` (``image``, ``camera_info``): the
  cable as the camera sees it and the marker where the arm holds it;
* publishes the truth on ``sim/world_truth`` (remodel_msgs/WireContact, the
  cable in the sensing pad's frame) for evaluation only: no node of the real
  pipeline subscribes to it.

The cable can be moved at run time (``sim/set_cable``, a PoseStamped whose
position shifts both supports and whose yaw turns the cable about the vertical).
Faults for tests: ``sim/pg70_fault`` (std_msgs/UInt8, an SMP error code the
PG70 latches) and ``camera_error_shift_m`` (the camera draws the cable
displaced, as a mis-calibrated camera would, so the fingers miss it).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from remodel_common.errors import ConfigurationError
from remodel_common.frames import inverse
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_grasp.grasp_geometry import DEFAULT_TRANSFORM_MARKER_TO_FINGER, marker_in_world
from remodel_grasp.planning.panda_model import ARM_JOINTS, PandaModel
from remodel_vision.image_conversion import array_to_image, camera_info
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import UInt8

from remodel_msgs.msg import WireContact as WireContactMsg

from .errors import SimSerialError
from .finger_mechanics import FINGER_MODELS
from .synthetic import BACKGROUNDS, DEFAULT_CAMERA, SceneSpec, render_scene, with_sensor_noise
from .tactile_physics import NO_CONTACT, SiliconeModel, WireContact
from .virtual_finger import VirtualTactileDevice
from .virtual_pg70 import VirtualPG70
from .world import CableSpec, CameraRig, pad_contact


@dataclass(frozen=True)
class SimWorldConfig:
    """sim_world's parameters, typed (``sim_world --help`` lists them)."""

    tactile_port: str = param("/tmp/remodel_sim/ttyUSB0", "Path of the virtual tactile finger's port")
    pg70_port: str = param("/tmp/remodel_sim/ttyUSB1", "Path of the virtual PG70's port")
    finger_id: str = param("F001", "ID of the sensing finger (4 characters)")
    seed: int = param(0, "Seed of the finger's cells, the noise and the camera's scene", 0, 2**31 - 1)
    finger_model: str = param(
        "profile",
        "Physics of the sensing finger: profile (the response-profile model) or a mechanical preset "
        "(docs/tactile_finger_models.md)",
        choices=FINGER_MODELS,
    )
    tactile_noise_fraction: float = param(
        0.01, "Tactile noise, fraction of the peak response (the profile model; the presets have their own)", 0.0, 1.0
    )
    repeatable_noise: bool = param(
        True,
        "Noise fixed by the seed and the scene's state (each contact and each still view gets one draw), so "
        "that a run repeats exactly; false: fresh noise in every tactile sample and camera frame",
    )
    cable_end_a: tuple[float, ...] = param((0.55, -0.23, 0.40), "One support top, m (world)")
    cable_end_b: tuple[float, ...] = param((0.55, 0.23, 0.40), "The other support top, m (world)")
    cable_sag_m: float = param(0.02, "Sag of the cable at mid-span, m", 0.0, 0.3)
    cable_diameter_m: float = param(0.0025, "Cable diameter, m", 0.0005, 0.01)
    camera_position: tuple[float, ...] = param((0.55, 0.0, 1.0), "Camera position, m (world); it looks straight down")
    background: str = param("drip", "What the camera sees behind the cable", choices=BACKGROUNDS)
    camera_noise_std: float = param(3.0, "Camera sensor noise per frame, grey levels", 0.0, 50.0, writable=True)
    camera_rate_hz: float = param(2.0, "Camera frame rate, Hz (0: no camera)", 0.0, 30.0)
    rate_hz: float = param(200.0, "Rate of the contact computation and of sim/world_truth, Hz", 10.0, 1000.0)
    marker_id: int = param(7, "ArUco id of the finger's marker (DICT_4X4_50)", 0, 49)
    marker_size_m: float = param(0.04, "Side of the marker's black square, m", 0.005, 0.5)
    camera_error_shift_m: tuple[float, ...] = param(
        (0.0, 0.0, 0.0),
        "Fault: the camera draws the cable shifted by this (world, m), as a mis-calibrated camera would",
        writable=True,
    )
    tcp_offset_m: float = param(-0.0125, "Pad centre from panda_hand_tcp along the approach, m", -0.1, 0.1)


PARAMS = param_specs(SimWorldConfig)


def xyz(values: tuple[float, ...], parameter: str) -> tuple[float, float, float]:
    """A point parameter as (x, y, z), m; anything but three numbers is refused with the parameter's name."""
    if len(values) != 3:
        raise ConfigurationError(parameter, f"needs 3 numbers (x, y, z in m), got {len(values)}")
    return (values[0], values[1], values[2])


class SimWorldNode(Node):
    """The ROS shell around :mod:`sim_serial.world` and the virtual devices."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("sim_world", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, SimWorldConfig, self._on_config)
        self.cable = CableSpec(
            xyz(self.config.cable_end_a, "cable_end_a"),
            xyz(self.config.cable_end_b, "cable_end_b"),
            self.config.cable_sag_m,
            self.config.cable_diameter_m,
        ).validated()
        self.cable_world = self.cable.points_world()
        self.camera_rig = CameraRig(xyz(self.config.camera_position, "camera_position"))
        self.transform_camera_to_world = self.camera_rig.transform_camera_to_world()
        self.panda = PandaModel(tcp_offset_m=self.config.tcp_offset_m)
        self.q = np.zeros(7)
        self.have_joint_states = False
        self.capture_opening_m = 0.0
        self.last_opening_m = 0.0
        self.contact = NO_CONTACT
        seed = self.config.seed
        silicone = SiliconeModel(noise_fraction=self.config.tactile_noise_fraction)
        self.finger = VirtualTactileDevice(
            self.config.tactile_port,
            [self.config.finger_id],
            seed=seed,
            silicone=silicone,
            finger_model=self.config.finger_model,
        )
        self.pg70 = VirtualPG70(self.config.pg70_port, seed=seed)
        self.finger.repeatable_noise = self.config.repeatable_noise
        self.fresh_noise_rng = np.random.default_rng(seed + 101)
        self.finger.start()
        self.pg70.start()
        self.truth_pub = self.create_publisher(WireContactMsg, "sim/world_truth", 10)
        self.create_subscription(JointState, "joint_states", self._on_joint_states, qos_profile_sensor_data)
        self.create_subscription(PoseStamped, "sim/set_cable", self._on_set_cable, 10)
        self.create_subscription(UInt8, "sim/pg70_fault", self._on_pg70_fault, 10)
        self.create_timer(1.0 / self.config.rate_hz, self._update_contact)
        self.spec = SceneSpec(
            camera=DEFAULT_CAMERA,
            background=self.config.background,
            marker=True,
            marker_id=self.config.marker_id,
            marker_size_m=self.config.marker_size_m,
            noise_std=(0.0, 0.0),
            blur_sigma_px=(0.3, 0.3),
        )
        if self.config.camera_rate_hz > 0:
            self.info = camera_info(DEFAULT_CAMERA, "camera_optical")
            self.image_pub = self.create_publisher(Image, "image", qos_profile_sensor_data)
            self.info_pub = self.create_publisher(CameraInfo, "camera_info", qos_profile_sensor_data)
            self.create_timer(1.0 / self.config.camera_rate_hz, self._render)
        self.get_logger().info(
            f"cable {self.cable.diameter_m * 1000:.1f} mm between {list(self.cable.end_a_m)} and "
            f"{list(self.cable.end_b_m)}; tactile finger {self.config.finger_id} on {self.finger.port_path}, "
            f"PG70 on {self.pg70.port_path}; camera at {list(self.camera_rig.position_m)}"
        )

    # -- inputs ---------------------------------------------------------------------

    def _on_config(self, config: SimWorldConfig) -> None:
        """A writable parameter was set: each camera frame reads the config."""
        self.config = config

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            self.q = np.array([msg.position[list(msg.name).index(name)] for name in ARM_JOINTS])
            self.have_joint_states = True
        except (ValueError, IndexError):
            self.get_logger().warning("joint_states without the 7 arm joints", throttle_duration_sec=10.0)

    def _on_set_cable(self, msg: PoseStamped) -> None:
        shift = np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z])
        q = msg.pose.orientation
        yaw = (
            Rotation.from_quat([q.x, q.y, q.z, q.w]).as_euler("xyz")[2] if (q.x, q.y, q.z, q.w) != (0, 0, 0, 0) else 0.0
        )
        base_a, base_b = np.asarray(self.config.cable_end_a), np.asarray(self.config.cable_end_b)
        centre = (base_a + base_b) / 2
        turn = Rotation.from_euler("z", yaw).as_matrix()
        end_a, end_b = (centre + turn @ (end - centre) + shift for end in (base_a, base_b))
        try:
            self.cable = CableSpec(tuple(end_a), tuple(end_b), self.cable.sag_m, self.cable.diameter_m).validated()
        except SimSerialError as exc:
            self.get_logger().error(f"sim/set_cable refused: {exc}")
            return
        self.cable_world = self.cable.points_world()
        self.get_logger().info(f"cable moved: supports at {np.round(end_a, 3).tolist()}, {np.round(end_b, 3).tolist()}")

    def _on_pg70_fault(self, msg: UInt8) -> None:
        self.pg70.inject_error(int(msg.data), time.monotonic())
        self.get_logger().warning(f"PG70 fault 0x{msg.data:02X} injected")

    # -- the contact ----------------------------------------------------------------------
    def _update_contact(self) -> None:
        if not self.have_joint_states:
            return
        now = time.monotonic()
        opening_m = self.pg70.opening_mm(now) / 1000.0
        # The fingers push a cable they close on toward the middle: what counts is the gap at the
        # start of the closing stroke, not the gap now.
        if opening_m >= self.last_opening_m - 1e-6:
            self.capture_opening_m = opening_m
        self.last_opening_m = opening_m
        transform_tcp_to_world = self.panda.tcp_pose(self.q).homogeneous
        seen = pad_contact(self.cable_world, transform_tcp_to_world, self.capture_opening_m, self.cable.diameter_m)
        self.pg70.set_object_width(self.cable.diameter_m * 1000.0 if seen.between_fingers else None)
        force = self.pg70.grip_force_n(now)
        if seen.on_pad and force > 0.0:
            contact = WireContact(
                True, seen.offset_mm, seen.angle_rad, seen.curvature_per_mm, self.cable.diameter_m * 1000.0, force
            )
        else:
            contact = NO_CONTACT
        if contact != self.contact:
            self.finger.set_contact(contact)
            self.contact = contact
        msg = WireContactMsg(
            finger_id=self.config.finger_id,
            in_contact=contact.in_contact,
            offset_mm=float(contact.offset_mm),
            angle_rad=float(contact.angle_rad),
            curvature_per_mm=float(contact.curvature_per_mm),
            diameter_mm=float(self.cable.diameter_m * 1000.0),
            force_n=float(force),
        )
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = f"finger_{self.config.finger_id}"
        self.truth_pub.publish(msg)

    # -- the camera ----------------------------------------------------------------------------
    def _render(self) -> None:
        stamp = self.get_clock().now().to_msg()  # the moment the scene is read, not when the render is done
        world_to_camera = inverse(self.transform_camera_to_world)
        drawn = self.cable_world + np.asarray(self.config.camera_error_shift_m, dtype=float)
        cable_camera = drawn @ world_to_camera[:3, :3].T + world_to_camera[:3, 3]
        opening_m = self.last_opening_m
        hand = self.panda.frame_pose(self.q, "panda_hand").homogeneous
        marker_camera = world_to_camera @ marker_in_world(hand, opening_m, DEFAULT_TRANSFORM_MARKER_TO_FINGER)
        # Drawn only when it faces the camera and lies in front of it.
        facing = marker_camera[2, 3] > 0.05 and marker_camera[:3, 2] @ -marker_camera[:3, 3] > 0.0
        drawn_marker = bool(self.have_joint_states and facing)
        try:
            scene = render_scene(
                self.spec,
                np.random.default_rng(self.config.seed),  # the same still scene every frame
                transform_marker_to_camera=marker_camera,
                cable_points_camera_m=[cable_camera],
                cable_diameters_m=[self.cable.diameter_m],
                draw_marker=drawn_marker,
            )
        except ValueError as exc:
            self.get_logger().warning(f"camera: {exc}", throttle_duration_sec=10.0)
            return
        if self.config.repeatable_noise:
            # Noise from the seed and the scene's state: frames of a still scene repeat from run to run.
            # (The opening matters only to a marker in view: the fingers may still be opening at home.)
            seen = (*self.q, opening_m if drawn_marker else 0.0, *self.cable.end_a_m, *self.cable.end_b_m)
            state = [round(v * 1e4) for v in seen]
            noise_rng = np.random.default_rng([self.config.seed + 101, *(abs(v) for v in state)])
        else:
            noise_rng = self.fresh_noise_rng
        noisy = with_sensor_noise(scene.image, self.config.camera_noise_std, noise_rng)
        image = array_to_image(noisy, "rgb8", "camera_optical")
        image.header.stamp = stamp
        self.info.header.stamp = stamp
        self.image_pub.publish(image)
        self.info_pub.publish(self.info)

    def destroy_node(self) -> None:
        for device in (getattr(self, "finger", None), getattr(self, "pg70", None)):
            if device is not None:
                device.stop()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:

    return run_node(SimWorldNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "sim_world", argv)


if __name__ == "__main__":
    sys.exit(main())
