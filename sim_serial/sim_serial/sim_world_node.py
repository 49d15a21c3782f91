"""sim_world: the simulated cable-grasping cell behind the virtual devices and the camera.

One source of truth for the scene: the cable hanging between its supports, the
installed camera, the marker on the finger. Two worlds (``world``):

* ``physics`` (:mod:`sim_serial.physics_cell`, MuJoCo): the cable is an elastic
  rod that the closing jaws push, squeeze, drag and twist, and that springs
  back when released; the PG70 stops where the contact stops it, the pad feels
  the force the contact makes, and the camera sees the cable as physics shaped
  it. The engine exchanges with the devices at ``physics_rate_hz`` and ``/clock`` carries its time;
* ``geometric`` (:mod:`sim_serial.world`): the cable is a fixed sagging curve
  and the contact is worked out from the gripper's pose (fast; for unit tests).

It
serves the virtual tactile finger and the virtual PG70 on their pseudo-terminals
(the real drivers open them as they would USB ports), follows the arm on
``/joint_states``, and at ``rate_hz``:

* works out where the cable crosses the gripper: a cable between the fingers
  stops the PG70 at its diameter, and one lying across the sensing pad while
  the PG70 presses it drives the tactile finger (offset, angle, curvature,
  the PG70's grip force);
* renders the camera at ``camera_rate_hz`` (``image``, ``camera_info``): the
  cable as the camera sees it, the arm and gripper where they are in view
  (:mod:`sim_serial.arm_view`) and the marker where the arm holds it (a cable
  moved out of view leaves frames of the table without it, as a camera sends);
* publishes the truth on ``sim/world_truth`` (remodel_msgs/WireContact, the
  cable in the sensing pad's frame) for evaluation only: no node of the real
  pipeline subscribes to it.

The cable can be moved at run time (``sim/set_cable``, a PoseStamped whose
position shifts both supports and whose yaw turns the cable about the vertical).
Faults for tests: ``sim/pg70_fault`` (std_msgs/UInt8, an SMP error code the
PG70 latches) and ``camera_error_shift_m`` (the camera draws the cable
displaced, as a mis-calibrated camera would, so the fingers miss it).

The supports (physics world): end b sits in a clip that lets go when the cable
pulls it harder than ``cable_clip_hold_force_n`` (a held cable lifted or dragged
away); ``sim/drop_cable`` (std_msgs/Empty) knocks it out as a fault.
``sim/cable_on_supports`` (std_msgs/Bool, latched) says whether the cable is
still on both supports; ``sim/reset_cable`` (std_msgs/Empty) puts it back, at
rest where it was last placed. Like ``sim/world_truth``, for the experiment
only: no node of the real pipeline reads them.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from remodel_common.errors import ConfigurationError
from remodel_common.fast_lane import FastLane
from remodel_common.frames import inverse
from remodel_common.qos import LATCHED
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_grasp.grasp_geometry import DEFAULT_TRANSFORM_MARKER_TO_FINGER, marker_in_world
from remodel_grasp.planning.panda_model import ARM_JOINTS, DEFAULT_SCENE, PandaModel, load_scene
from remodel_vision.image_conversion import array_to_image, camera_info
from rosgraph_msgs.msg import Clock
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Bool, Empty, UInt8

from remodel_msgs.msg import WireContact as WireContactMsg

from .arm_view import ArmView, draw_silhouettes
from .cables import CABLES, cable_material
from .errors import DeviceConfigError, InvalidValueError, SimSerialError
from .finger_mechanics import FINGER_MODELS
from .physics_cell import PhysicsCell, PhysicsModelError, PhysicsOptions
from .synthetic import BACKGROUNDS, DEFAULT_CAMERA, SceneSpec, render_empty_scene, render_scene, with_sensor_noise
from .tactile_physics import NO_CONTACT, SiliconeModel, WireContact
from .virtual_finger import VirtualTactileDevice
from .virtual_pg70 import VirtualPG70
from .world import CableSpec, CameraRig, load_tilt_along_chord, pad_contact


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
    cable: str = param(
        "figure_25",
        "The cable, one of the deliverable's: figure_25 (2.5 mm, the grasp experiment's), wire_3 (3.5 mm, "
        "Figure 21), wire_4 (1 mm, Figure 22); its diameter, stiffness, density and friction "
        "(docs/physics_cell.md)",
        choices=tuple(CABLES),
    )
    cable_diameter_m: float = param(0.0, "Cable diameter, m (0.0005 to 0.01); 0: the cable's own", 0.0, 0.01)
    camera_position: tuple[float, ...] = param((0.55, 0.0, 1.0), "Camera position, m (world); it looks straight down")
    background: str = param("drip", "What the camera sees behind the cable", choices=BACKGROUNDS)
    camera_noise_std: float = param(3.0, "Camera sensor noise per frame, grey levels", 0.0, 50.0, writable=True)
    camera_rate_hz: float = param(2.0, "Camera frame rate, Hz (0: no camera)", 0.0, 30.0)
    rate_hz: float = param(
        200.0, "Rate of the contact computation and of sim/world_truth, Hz (the geometric world)", 10.0, 1000.0
    )
    marker_id: int = param(7, "ArUco id of the finger's marker (DICT_4X4_50)", 0, 49)
    marker_size_m: float = param(0.04, "Side of the marker's black square, m", 0.005, 0.5)
    camera_error_shift_m: tuple[float, ...] = param(
        (0.0, 0.0, 0.0),
        "Fault: the camera draws the cable shifted by this (world, m), as a mis-calibrated camera would",
        writable=True,
    )
    tcp_offset_m: float = param(-0.0125, "Pad centre from panda_hand_tcp along the approach, m", -0.1, 0.1)
    world: str = param(
        "physics",
        "physics: the cable an elastic rod in MuJoCo, contact and the PG70's stop decided by the engine; "
        "geometric: a fixed curve, contact from the gripper's pose (fast, for unit tests)",
        choices=("physics", "geometric"),
    )
    scene_file: str = param(
        "", "Scene of the physical cell (remodel_grasp's config/scene.yaml format); empty: the planner's"
    )
    stamp_with_sim_time: bool = param(
        False,
        "Stamp camera frames, camera_info and the sim truths with the physics clock that /clock carries, not "
        "the wall clock: for a cell whose other nodes run with use_sim_time (physics world only)",
    )
    physics_timestep_s: float = param(0.002, "Step of the physics engine, s", 0.0001, 0.005)
    physics_rate_hz: float = param(
        100.0,
        "Rate at which the physical cell exchanges with the arm, the PG70 and the finger, Hz "
        "(the engine steps physics_timestep_s in between)",
        20.0,
        500.0,
    )
    cable_bending_modulus_pa: float = param(
        0.0,
        "Young's modulus of a solid rod as stiff in bending as the cable, Pa (1e5 to 1e11; physics); 0: the "
        "cable's own",
        0.0,
        1e11,
    )
    cable_friction: float = param(
        0.0, "Friction of the cable on the pads (0.05 to 3; physics); 0: the cable's own", 0.0, 3.0
    )
    cable_clip_hold_force_n: float = param(
        1.5,
        "End b's clip lets go when the cable pulls it harder than this, N (physics; end a is clamped). "
        "The settled 2.5 mm cable pulls it with 0.17 N, a grasp closing on it with up to 0.22 N",
        0.01,
        1000.0,
    )


PARAMS = param_specs(SimWorldConfig)
MAX_CATCH_UP_S = 2.0  # further behind the wall clock, the physical cell drops the debt (and says so in its RTF)
MAX_SLICES_PER_TICK = 4  # periods of the physical cell stepped in one tick before the pad is published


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
        try:
            self.material = cable_material(
                self.config.cable,
                self.config.cable_diameter_m,
                self.config.cable_bending_modulus_pa,
                self.config.cable_friction,
            )
        except DeviceConfigError as exc:
            # Named as the parameter that set it: CableMaterial names its own fields.
            names = {"diameter_m": "cable_diameter_m", "bending_modulus_pa": "cable_bending_modulus_pa"}
            raise ConfigurationError(
                names.get(exc.option, "cable_friction" if exc.option == "friction" else exc.option),
                str(exc).split(": ", 1)[-1],
            ) from exc
        self.cable = CableSpec(
            xyz(self.config.cable_end_a, "cable_end_a"),
            xyz(self.config.cable_end_b, "cable_end_b"),
            self.config.cable_sag_m,
            self.material.diameter_m,
        ).validated()
        if self.config.stamp_with_sim_time and self.config.world != "physics":
            raise ConfigurationError("stamp_with_sim_time", "needs world physics: the geometric world has no clock")
        self.cable_world = self.cable.points_world()
        self.scene_objects = load_scene(self.config.scene_file or DEFAULT_SCENE)
        self.physics: PhysicsCell | None = None
        self.physics_started_wall_s: float | None = None
        self.physics_started_sim_s = 0.0
        self.rtf_logged_sim_s = 0.0
        self.last_frame: tuple[tuple[float, ...], Image] | None = None  # the last frame's scene and image
        self.frames_rendered = 0  # camera frames drawn (a still scene's frames are published again, not drawn)
        self.ticks, self.longest_tick_gap_s = 0, 0.0
        self.tilts_in_contact: list[float] = []  # WireContact.load_tilt of each tick in contact, for the log
        self.last_tick_wall_s: float | None = None
        self.cable_moved = False
        self.physics_paced_wall_s = 0.0
        self.physics_paced_sim_s = 0.0
        self.last_sim_clock_s = 0.0
        self.sim_time_offset_s = 0.0  # keeps the engine's clock running on when the cell is rebuilt
        if self.config.world == "physics":
            self.physics = self._build_physics(self.cable)
            self.cable_world = self.physics.cable_points_world(0.002)
            self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.camera_rig = CameraRig(xyz(self.config.camera_position, "camera_position"))
        self.transform_camera_to_world = self.camera_rig.transform_camera_to_world()
        self.panda = PandaModel(tcp_offset_m=self.config.tcp_offset_m)
        self.arm_view = ArmView(self.panda)  # the camera draws the arm and the gripper where they are in view
        self.q = np.zeros(7)
        self.have_joint_states = False
        self.capture_opening_m = 0.0
        self.last_opening_m = 0.0
        self.hand_placed = False
        self.joint_state_stamp_ns = 0
        self.physics_q = np.zeros(7)  # the arm's joints the physical hand was last put at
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
        if self.physics is not None:
            self.pg70.clock = self.sim_clock_s  # the PG70 moves in the engine's time, never ahead of it
        self.finger.start()
        self.pg70.start()
        self.truth_pub = self.create_publisher(WireContactMsg, "sim/world_truth", 10)
        # The arm's state on a thread of its own: the camera's render (~0.1 s) holds the executor, and the
        # physics must not learn late where the hand is (the jaws closed up to 8 mm short of the approach's
        # end when it did: the arm's state was up to 188 ms old).
        self.lane = FastLane(self)
        self.lane.add(JointState, "joint_states", qos_profile_sensor_data, self._on_joint_states)
        self.create_subscription(PoseStamped, "sim/set_cable", self._on_set_cable, 10)
        self.create_subscription(UInt8, "sim/pg70_fault", self._on_pg70_fault, 10)
        self.on_supports_pub = self.create_publisher(Bool, "sim/cable_on_supports", LATCHED)
        self.on_supports_pub.publish(Bool(data=True))
        self.cable_on_supports = True
        self.create_subscription(Empty, "sim/drop_cable", self._on_drop_cable, 10)
        self.create_subscription(Empty, "sim/reset_cable", self._on_reset_cable, 10)
        # The physical cell steps in its own thread: a camera frame (~0.1 s of work) or a slow callback
        # must not hold the engine, the PG70's stop and the pad back (the executor's timer would).
        self.physics_lock = threading.Lock()
        self.physics_stop = threading.Event()
        self.physics_thread: threading.Thread | None = None
        if self.physics is None:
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
        if self.physics is not None:
            self.physics_thread = threading.Thread(target=self._physics_loop, name="physics", daemon=True)
            self.physics_thread.start()
        self.get_logger().info(
            f"cable {self.cable.diameter_m * 1000:.1f} mm between {list(self.cable.end_a_m)} and "
            f"{list(self.cable.end_b_m)}; tactile finger {self.config.finger_id} on {self.finger.port_path}, "
            f"PG70 on {self.pg70.port_path}; camera at {list(self.camera_rig.position_m)}"
        )

    def sim_clock_s(self) -> float:
        """The physical cell's time, s (monotonic over rebuilds of the cell)."""
        return self.sim_time_offset_s + (self.physics.time_s if self.physics is not None else 0.0)

    def _rebuild_physics(self) -> None:
        self.physics = self._build_physics(self.cable)
        # The clock runs on from the last good tick (an engine that went unstable has reset its time).
        self.sim_time_offset_s = self.last_sim_clock_s - self.physics.time_s
        self.hand_placed = False

    def _build_physics(self, cable: CableSpec) -> PhysicsCell:
        """The MuJoCo cell with this cable, settled under gravity."""
        started = time.monotonic()
        material = dataclasses.replace(self.material, diameter_m=cable.diameter_m)
        options = PhysicsOptions(
            timestep_s=self.config.physics_timestep_s, clip_hold_force_n=self.config.cable_clip_hold_force_n
        )
        cell = PhysicsCell(cable, self.scene_objects, material, options)
        sag = float(np.max(cable.points_world()[:, 2]) - np.min(cell.cable_vertices_world()[:, 2]))
        self.get_logger().info(
            f"physics: a {cell.segments}-segment elastic rod, settled in {time.monotonic() - started:.2f} s "
            f"(sags {sag * 1000:.1f} mm)"
        )
        return cell

    # -- inputs ---------------------------------------------------------------------

    def _on_config(self, config: SimWorldConfig) -> None:
        """A writable parameter was set: each camera frame reads the config."""
        self.config = config

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            self.q = np.array([msg.position[list(msg.name).index(name)] for name in ARM_JOINTS])
            self.have_joint_states = True
            self.joint_state_stamp_ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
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
        if self.physics is not None:
            with self.physics_lock:
                self._rebuild_physics()
                self.cable_world = self.physics.cable_points_world(0.002)
                self._publish_on_supports()
        self.get_logger().info(f"cable moved: supports at {np.round(end_a, 3).tolist()}, {np.round(end_b, 3).tolist()}")

    def _on_drop_cable(self, _msg: Empty) -> None:
        if self.physics is None:
            self.get_logger().warning("sim/drop_cable ignored: the geometric world's cable cannot fall")
            return
        with self.physics_lock:
            self.get_logger().warning("fault: end b's clip knocked open (sim/drop_cable)")
            self.physics.release_clip()
            self._publish_on_supports()

    def _on_reset_cable(self, _msg: Empty) -> None:
        if self.physics is None:
            return
        with self.physics_lock:
            self._rebuild_physics()
            self.cable_world = self.physics.cable_points_world(0.002)
            self.cable_moved = True
            self._publish_on_supports()
        self.get_logger().info("cable put back on its supports (sim/reset_cable)")

    def _publish_on_supports(self) -> None:
        """Say so when the cable came off its supports or is back on them (the physics lock is held)."""
        cell = self.physics
        on = cell is None or cell.on_supports
        if on == self.cable_on_supports:
            return
        self.cable_on_supports = on
        if not on and cell is not None:
            hold_n = self.config.cable_clip_hold_force_n
            pull_n = cell.clip_pull_at_release_n
            why = f"pulled with {pull_n:.2f} N, its clip holds {hold_n} N" if np.isfinite(pull_n) else "knocked open"
            self.get_logger().error(
                f"physics: the cable came off end b's support ({why}; the pad's centre "
                f"{cell.hand_to_cable_m() * 1000:.0f} mm from the cable, {cell.jaw_force_n():.1f} N on the jaws) and "
                "falls where physics takes it. The trial cannot go on: sim/reset_cable puts it back"
            )
        self.on_supports_pub.publish(Bool(data=on))

    def _on_pg70_fault(self, msg: UInt8) -> None:
        self.pg70.inject_error(int(msg.data), self.pg70.clock())
        self.get_logger().warning(f"PG70 fault 0x{msg.data:02X} injected")

    # -- the contact ----------------------------------------------------------------------
    def _physics_loop(self) -> None:
        period_s = 1.0 / self.config.physics_rate_hz
        next_s = time.monotonic()
        while not self.physics_stop.is_set():
            try:
                with self.physics_lock:
                    self._step_physics()
            except Exception as exc:  # the cell cannot go on without its physics: say why and stop the node
                if self.physics_stop.is_set() or not self.context.ok():
                    return  # shut down under the step (its publishers' context went away): nothing failed
                self.get_logger().fatal(f"the physical cell stopped: {exc!r}; sim_world shuts down")
                self.context.try_shutdown()
                return
            next_s = max(next_s + period_s, time.monotonic())
            self.physics_stop.wait(max(0.0, next_s - time.monotonic()))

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
        self._publish_contact(contact, force)

    def _step_physics(self) -> None:
        """One tick of the physical cell: the arm in, the engine on in slices with the PG70, the pad out."""
        cell = self.physics
        assert cell is not None
        if self.physics_started_wall_s is None:
            self.physics_started_wall_s, self.physics_started_sim_s = time.monotonic(), self.sim_clock_s()
        transform_tcp_to_world = self.panda.tcp_pose(self.q).homogeneous if self.have_joint_states else None
        if transform_tcp_to_world is not None and not self.hand_placed:
            cell.set_arm(transform_tcp_to_world, self.q)
            cell.place_hand()  # the arm's first state: the hand starts there, it does not fly there
            self.hand_placed = True
            self.physics_q = self.q.copy()
        # Real time: the engine catches up with the wall clock (a tick delayed by the camera's render
        # or by the other processes steps further), in slices of one period, each with the PG70's
        # command and stop, so that the jaws never skip past the cable. More than MAX_CATCH_UP_S behind,
        # the debt is dropped: a cell that cannot keep up runs slower than real time, and its clock
        # (the PG70's too) says so.
        period_s = 1.0 / self.config.physics_rate_hz
        wall_s = time.monotonic()
        behind_s = (wall_s - self.physics_paced_wall_s) - (self.sim_clock_s() - self.physics_paced_sim_s)
        if self.physics_paced_wall_s == 0.0 or behind_s > MAX_CATCH_UP_S:
            self.physics_paced_wall_s, self.physics_paced_sim_s = wall_s, self.sim_clock_s()
            behind_s = period_s
        force_limit_n = 0.0
        # At most MAX_SLICES_PER_TICK at once: the pad and the truth are published after every few
        # slices, and the debt left is caught up by the next ticks.
        slices = min(MAX_SLICES_PER_TICK, max(1, round(behind_s / period_s)))
        start_q, end_q = self.physics_q, self.q.copy()
        for k in range(slices):
            now = self.sim_clock_s()
            if transform_tcp_to_world is not None:
                # The arm between the states it reported, as it moved: a late tick must not make the
                # hand jump (and strike the cable) where the arm glided.
                q = start_q + (end_q - start_q) * (k + 1) / slices
                cell.set_arm(self.panda.tcp_pose(q).homogeneous, q)
            opening_mm, force_limit_n, pressing = self.pg70.jaw_command(now)
            cell.command_jaws(opening_mm / 1000.0, force_limit_n, pressing)
            try:
                cell.step_to(cell.time_s + period_s)
            except PhysicsModelError as exc:
                self.get_logger().error(f"{exc}: the cell is rebuilt with the cable at rest")
                self._rebuild_physics()
                return
            if cell.resting:
                continue
            physical_opening_mm = cell.jaw_opening_m() * 1000.0
            jaw_force_n = cell.jaw_force_n()
            # The pads are held apart by the cable: the PG70's closing motion ends blocked where they are.
            if not pressing and jaw_force_n > 0.5 * force_limit_n and physical_opening_mm > opening_mm + 0.05:
                if self.pg70.stop_on_object(physical_opening_mm, now):
                    where = ""
                    if transform_tcp_to_world is not None:
                        seen = pad_contact(
                            cell.cable_points_world(),
                            transform_tcp_to_world,
                            cell.jaw_opening_m(),
                            self.cable.diameter_m,
                        )
                        where = f", {seen.offset_mm:.2f} mm from the pad centre" if seen.on_pad else ", off the pad"
                    self.get_logger().info(
                        f"physics: the cable stopped the PG70 at {physical_opening_mm:.2f} mm "
                        f"({jaw_force_n:.1f} N on the jaws, {cell.pad_force_n():.1f} N on the pad{where}; "
                        f"arm state {(self._stamp_ns() - self.joint_state_stamp_ns) / 1e6:.0f} ms old)"
                    )
            elif pressing:
                self.pg70.pressed_at(physical_opening_mm, now)
            elif jaw_force_n < 0.05:
                self.pg70.release_object()
        self.physics_q = end_q
        self._publish_on_supports()
        self.last_sim_clock_s = self.sim_clock_s()
        self.last_opening_m = cell.jaw_opening_m()
        contact, force = NO_CONTACT, 0.0
        if not cell.resting:
            self.cable_moved = True
            points, forces = cell.pad_contacts()  # where along the pad, and how hard
            force = float(forces.sum())
            if force > 3.0 * force_limit_n:
                # A transient of the engine (a jaw striking the cable); the finger's range ends at 100 N.
                self.get_logger().warning(
                    f"physics: {force:.1f} N on the pad (grip {force_limit_n:.1f} N)", throttle_duration_sec=5.0
                )
                force = min(force, 100.0)
            if transform_tcp_to_world is not None and force > 0.05:
                seen = pad_contact(
                    cell.cable_points_world(), transform_tcp_to_world, cell.jaw_opening_m(), self.cable.diameter_m
                )
                if seen.on_pad:
                    # How the load varies along the pad, from the rod's contacts (rounded: the finger models
                    # keep their responses by contact, and the engine's contacts jitter in the third digit).
                    tilt = load_tilt_along_chord(points, forces, transform_tcp_to_world, seen.offset_mm, seen.angle_rad)
                    contact = WireContact(
                        True,
                        seen.offset_mm,
                        seen.angle_rad,
                        seen.curvature_per_mm,
                        self.cable.diameter_m * 1000.0,
                        force,
                        round(tilt, 2),
                    )
        self._publish_contact(contact, force if contact.in_contact else 0.0)
        if contact.in_contact:
            self.tilts_in_contact.append(contact.load_tilt)
        self.ticks += 1
        if self.last_tick_wall_s is not None:
            self.longest_tick_gap_s = max(self.longest_tick_gap_s, wall_s - self.last_tick_wall_s)
        self.last_tick_wall_s = wall_s
        if self.sim_clock_s() - self.rtf_logged_sim_s >= 30.0:
            self.rtf_logged_sim_s = self.sim_clock_s()
            tilts = np.abs(self.tilts_in_contact)
            load = (
                f"; the load's tilt along the pad over {len(tilts)} ticks in contact: median {np.median(tilts):.2f}, "
                f"95th percentile {np.percentile(tilts, 95):.2f}"
                if len(tilts)
                else ""
            )
            self.tilts_in_contact = []
            self.get_logger().info(
                f"physics: real-time factor {self.real_time_factor():.2f} since start; {self.ticks} ticks, "
                f"the longest gap between two {self.longest_tick_gap_s * 1000:.0f} ms{load}"
            )
            self.ticks, self.longest_tick_gap_s = 0, 0.0
        sim_ns = round(self.sim_clock_s() * 1e9)
        self.clock_pub.publish(Clock(clock=Time(sec=sim_ns // 10**9, nanosec=sim_ns % 10**9)))

    def _stamp_ns(self) -> int:
        now = self.stamp()
        return int(now.sec) * 10**9 + int(now.nanosec)

    def stamp(self) -> Time:
        """Now, as a message stamp: the physics clock's time with stamp_with_sim_time, else the node's clock."""
        if self.config.stamp_with_sim_time and self.physics is not None:
            ns = round(self.sim_clock_s() * 1e9)
            return Time(sec=ns // 10**9, nanosec=ns % 10**9)
        return self.get_clock().now().to_msg()

    def real_time_factor(self) -> float:
        """Simulated over wall time since the engine's first tick (nan before it)."""
        if self.physics is None or self.physics_started_wall_s is None:
            return float("nan")
        wall = time.monotonic() - self.physics_started_wall_s
        return (self.sim_clock_s() - self.physics_started_sim_s) / wall if wall > 0 else float("nan")

    def _publish_contact(self, contact: WireContact, force: float) -> None:
        if contact.in_contact != self.contact.in_contact and self.physics is not None:
            self.get_logger().info(
                f"physics: the cable {'lies on' if contact.in_contact else 'left'} the pad"
                + (
                    f" at {contact.offset_mm:.2f} mm, {contact.angle_rad:.3f} rad, {force:.1f} N, the load's tilt "
                    f"along it {contact.load_tilt:+.2f}"
                    if contact.in_contact
                    else ""
                )
            )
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
        msg.header.stamp = self.stamp()
        msg.header.frame_id = f"finger_{self.config.finger_id}"
        self.truth_pub.publish(msg)

    # -- the camera ----------------------------------------------------------------------------
    def _render(self) -> None:
        stamp = self.stamp()  # the moment the scene is read, not when the render is done
        world_to_camera = inverse(self.transform_camera_to_world)
        if self.physics is not None and self.cable_moved:
            with self.physics_lock:
                self.cable_world = self.physics.cable_points_world(0.002)
                self.cable_moved = False
        drawn = self.cable_world + np.asarray(self.config.camera_error_shift_m, dtype=float)
        cable_camera = drawn @ world_to_camera[:3, :3].T + world_to_camera[:3, 3]
        opening_m = self.last_opening_m
        hand = self.panda.frame_pose(self.q, "panda_hand").homogeneous
        marker_camera = world_to_camera @ marker_in_world(hand, opening_m, DEFAULT_TRANSFORM_MARKER_TO_FINGER)
        # Drawn only when it faces the camera and lies in front of it.
        facing = marker_camera[2, 3] > 0.05 and marker_camera[:3, 2] @ -marker_camera[:3, 3] > 0.0
        drawn_marker = bool(self.have_joint_states and facing)
        arm_in_view = (
            self.arm_view.silhouettes(self.q, world_to_camera, DEFAULT_CAMERA, finger_opening_m=opening_m)
            if self.have_joint_states
            else []
        )
        state: list[int] = []
        if self.config.repeatable_noise:
            # Noise from the seed and the scene's state: frames of a still scene repeat from run to run.
            # (The opening matters only to a marker or fingers in view: they may still be opening at home.)
            # The arm's joints matter only while it or the marker is in view: a frame of a still cable is
            # rendered once however the arm moves out of sight.
            seen = (
                *(self.q if drawn_marker or arm_in_view else np.zeros(7)),
                opening_m if drawn_marker or arm_in_view else 0.0,
                *self.cable.end_a_m,
                *self.cable.end_b_m,
                *self.cable_world.mean(axis=0),  # the physical cable moves between still views
            )
            state = [round(v * 1e4) for v in seen]
            # A still scene repeats its frame: the render (~0.1 s) is spent only when something moved.
            key = (*state, *self.config.camera_error_shift_m, self.config.camera_noise_std)
            if self.last_frame is not None and key == self.last_frame[0]:
                self._publish_frame(self.last_frame[1], stamp)
                return

        def occluders(image: np.ndarray) -> np.ndarray:  # the arm, in front of the cable and the table
            return draw_silhouettes(image, arm_in_view)

        try:
            drawn_image = render_scene(
                self.spec,
                np.random.default_rng(self.config.seed),  # the same still scene every frame
                transform_marker_to_camera=marker_camera,
                cable_points_camera_m=[cable_camera],
                cable_diameters_m=[self.cable.diameter_m],
                draw_marker=drawn_marker,
                occluders=occluders,
            ).image
        except InvalidValueError as exc:
            # A camera goes on sending frames when the cable has left its view: the table without it.
            self.get_logger().warning(f"camera: {exc}", throttle_duration_sec=10.0)
            drawn_image = render_empty_scene(
                self.spec,
                np.random.default_rng(self.config.seed),
                transform_marker_to_camera=marker_camera,
                draw_marker=drawn_marker,
                occluders=occluders,
            )
        except ValueError as exc:
            self.get_logger().warning(f"camera: no frame: {exc}", throttle_duration_sec=10.0)
            return
        if self.config.repeatable_noise:
            noise_rng = np.random.default_rng([self.config.seed + 101, *(abs(v) for v in state)])
        else:
            noise_rng = self.fresh_noise_rng
        self.frames_rendered += 1
        noisy = with_sensor_noise(drawn_image, self.config.camera_noise_std, noise_rng)
        image = array_to_image(noisy, "rgb8", "camera_optical")
        if self.config.repeatable_noise:
            self.last_frame = (key, image)
        self._publish_frame(image, stamp)

    def _publish_frame(self, image: Image, stamp: Time) -> None:
        image.header.stamp = stamp
        self.info.header.stamp = stamp
        self.image_pub.publish(image)
        self.info_pub.publish(self.info)

    def destroy_node(self) -> None:
        if getattr(self, "lane", None) is not None:
            self.lane.stop()
        if getattr(self, "physics_thread", None) is not None:
            self.physics_stop.set()
            self.physics_thread.join(timeout=2.0)  # type: ignore[union-attr]
        for device in (getattr(self, "finger", None), getattr(self, "pg70", None)):
            if device is not None:
                device.stop()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:

    return run_node(SimWorldNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "sim_world", argv)


if __name__ == "__main__":
    sys.exit(main())
