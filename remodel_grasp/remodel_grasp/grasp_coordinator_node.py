"""grasp_coordinator_node: grasp the cable the camera sees, then correct the grasp from touch.

A ``grasp_cable`` action server (remodel_msgs/GraspCable) running the
deliverable's sequence (Sections 2 and 3.6):

1. the camera pose from the finger's marker (``camera_pose/collect`` of
   camera_pose_node at a few arm poses, each with the marker's pose in the
   world from the Panda's kinematics; once, or when the goal asks);
2. the cable from the camera (``cable_detection`` of dlo_detector_node, the
   grasp frame in the world), hence the TCP target;
3. open the PG70 (``gripper/move``), plan and move to a pre-grasp pose
   (``arm/execute_trajectory``), approach in a straight line, close;
4. read the wire on the sensing pad (``wire_estimate_FXXX``, or Algorithm 1's
   ``first_order_params_FXXX`` with ``wire_source: first_order``) and judge it
   against m = 0, n = 0 within the tolerances;
5. if it is not good enough: open a little, move the TCP by the correction
   (turn by the wire's angle about the pad normal, shift by its offset), close
   again; up to ``max_regrasps`` times. When the corrections go wrong (two
   in a row unreachable or losing the cable, or a reading worse than the
   last by 2 mm or 0.2 rad: the pad misread a wire near its edge), it
   re-grasps once where the camera saw the cable, without the first grasp's
   offsets (``restart_from_camera``), and corrects from there;
6. report the first and final grasp errors.

A missed cable (the fingers close on nothing, or the pad feels nothing) is
searched for along the approach before the goal gives up. Every failure ends
with its own outcome code, the gripper open and the arm back at its home pose.
Cancelling stops the arm and the gripper where they are; a ``release_only``
goal then opens the gripper, backs off along the approach and goes home
(as the next grasp would begin by doing).
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.task import Future
from remodel_common.errors import ConfigurationError
from remodel_common.frames import transform
from remodel_common.pad_line import line_offset_angle
from remodel_common.qos import LATCHED
from remodel_common.ros_cli import declare_config, param, param_specs, run_node
from remodel_common.ros_conversions import pose_from_transform
from remodel_common.topics import first_order_topic, wire_estimate_topic
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from remodel_msgs.action import ExecuteTrajectory, GraspCable
from remodel_msgs.msg import CableDetection, FirstOrderParams, GripperState, WireEstimate
from remodel_msgs.srv import CollectMarkerView, GripperMove, GripperTrigger

from .errors import GraspAbortedError, GraspError, PlanningError, UnreachablePoseError
from .grasp_geometry import marker_in_world, offset_along, tcp_for_grasp
from .grasp_sequence import (
    GraspTolerance,
    MotionPlanner,
    WireReading,
    marker_view_poses,
    mean_wire,
    perturb_grasp,
)
from .planning.panda_model import ARM_JOINTS, DEFAULT_SCENE, FINGER_JOINTS, READY_CONFIGURATION, PandaModel, load_scene
from .planning.planner import COLLISION_MODELS, JointPlanner, PlannerOptions
from .planning.robot_description import MESH_URIS, WORLD_FRAME, robot_description_urdf
from .planning.ros_conversions import to_msg
from .planning.trajectory import JointTrajectory
from .regrasp_policy import (
    CorrectTo,
    Felt,
    Finished,
    GraspAt,
    Missed,
    Moved,
    NotReachable,
    Outcome,
    RegraspOptions,
    RegraspPolicy,
    ReturnTo,
    StepResult,
)

R = GraspCable.Result
F = GraspCable.Feedback
PHASE_NAMES = {
    F.PHASE_CAMERA_POSE: "camera pose",
    F.PHASE_DETECT_CABLE: "detect cable",
    F.PHASE_PLAN: "plan",
    F.PHASE_APPROACH: "approach",
    F.PHASE_CLOSE: "close",
    F.PHASE_EVALUATE: "evaluate",
    F.PHASE_RELEASE: "release",
    F.PHASE_RETREAT: "retreat",
}


@dataclass(frozen=True)
class CoordinatorConfig:
    """grasp_coordinator_node's parameters, typed (``grasp_coordinator_node --help`` lists them)."""

    finger_id: str = param("F001", "ID of the sensing finger (on the TCP's +y side)")
    wire_source: str = param(
        "refined", "Which tactile estimate corrects the grasp", choices=("refined", "first_order"), writable=True
    )
    position_tolerance_mm: float = param(0.5, "Accept |n| below this, mm", 0.01, 20.0, writable=True)
    angle_tolerance_rad: float = param(0.02, "Accept |atan(m)| below this, rad", 0.001, 1.0, writable=True)
    pre_grasp_distance_m: float = param(
        0.06, "Pre-grasp pose this far back along the approach, m", 0.01, 0.3, writable=True
    )
    velocity_scale: float = param(0.7, "Arm speed as a fraction of the Panda's limits", 0.01, 1.0, writable=True)
    acceleration_scale: float = param(
        0.7, "Arm acceleration as a fraction of the Panda's limits", 0.01, 1.0, writable=True
    )
    approach_scale: float = param(0.3, "Speed fraction of the straight approach and retreat", 0.01, 1.0, writable=True)
    collision_model: str = param(
        "spheres",
        "Planning collision model: spheres (compiled sphere checks, continuous, meshes where near) or meshes (OMPL)",
        choices=COLLISION_MODELS,
    )
    planner: str = param("RRTConnect", "OMPL planner, with collision_model meshes")
    planning_timeout_s: float = param(1.0, "Time budget per plan, s", 0.01, 60.0)
    open_mm: float = param(30.0, "Opening for the approach, mm", 5.0, 69.0, writable=True)
    regrasp_open_mm: float = param(
        12.0, "Opening for a re-grasp (the cable stays between the fingers), mm", 3.0, 69.0, writable=True
    )
    release_settle_s: float = param(
        0.5,
        "Wait after opening for a re-grasp, before the arm moves, s: a released cable springs back "
        "(measured on the physical cell: up to 1 mm, at rest within about a second)",
        0.0,
        5.0,
        writable=True,
    )
    gripper_speed_mm_s: float = param(60.0, "Finger speed, mm/s", 1.0, 83.0, writable=True)
    gripper_timeout_s: float = param(5.0, "Longest wait for a finger motion, s", 0.5, 60.0, writable=True)
    missed_below_mm: float = param(
        1.0, "The fingers closed below this: nothing between them, mm", 0.0, 20.0, writable=True
    )
    max_correction_mm: float = param(8.0, "Largest shift of one re-grasp, mm", 0.1, 50.0, writable=True)
    max_correction_rad: float = param(0.5, "Largest turn of one re-grasp, rad", 0.01, 1.6, writable=True)
    tactile_settle_s: float = param(0.25, "Wait after closing before reading the pad, s", 0.0, 5.0, writable=True)
    tactile_samples: int = param(25, "Estimates averaged per reading", 1, 5000, writable=True)
    tactile_timeout_s: float = param(2.0, "Longest wait for the tactile estimates, s", 0.1, 60.0, writable=True)
    detection_timeout_s: float = param(10.0, "Longest wait for a cable detection, s", 0.5, 120.0, writable=True)
    detection_attempts: int = param(3, "Fresh detections tried before NO_CABLE_SEEN", 1, 100, writable=True)
    search_offsets_mm: tuple[float, ...] = param(
        (6.0, -6.0, 12.0, -12.0), "Shifts along the approach tried after a miss, mm", writable=True
    )
    restart_from_camera: bool = param(
        True,
        "Once per goal, re-grasp where the camera saw the cable when the touch corrections go wrong",
        writable=True,
    )
    first_grasp_offset_mm: float = param(
        0.0, "Random shift of the first grasp along the approach (up to), mm", 0.0, 50.0, writable=True
    )
    first_grasp_offset_rad: float = param(
        0.0, "Random turn of the first grasp about the closing axis (up to)", 0.0, 1.5, writable=True
    )
    seed: int = param(0, "Seed of the first-grasp offsets and of the IK restarts", 0, 2**31 - 1)
    camera_position: tuple[float, ...] = param((0.55, 0.0, 1.0), "Rough camera position, m, for the marker poses")
    marker_on_finger_xyz: tuple[float, ...] = param((0.0, 0.012, 0.03), "Marker centre in the finger's frame, m")
    marker_on_finger_rpy: tuple[float, ...] = param(
        (-1.5707963267948966, 0.0, 0.0), "Marker orientation in the finger's frame (roll, pitch, yaw), rad"
    )
    scene_file: str = param("", "Collision scene YAML; empty: the shipped scene")
    tcp_offset_m: float = param(-0.0125, "Pad centre from panda_hand_tcp along the approach, m", -0.1, 0.1)
    home_positions: tuple[float, ...] = param(tuple(float(v) for v in READY_CONFIGURATION), "Home (safe) pose, rad")
    publish_robot_description: bool = param(
        True, "Publish the planner's URDF on robot_description (off where the robot's own bring-up publishes one)"
    )
    robot_description_mesh_uri: str = param(
        "package",
        "Mesh URIs of the robot_description published: package:// (a full install) or file:// (this machine)",
        choices=MESH_URIS,
    )
    path_samples: int = param(60, "TCP poses per planned motion on planned_path (RViz, Foxglove)", 2, 1000)


PARAMS = param_specs(CoordinatorConfig)


def stamp_ns(header: Any) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


class GraspCoordinatorNode(Node):
    """Sequences the camera, the planner, the arm, the PG70 and the tactile finger."""

    def __init__(self, **kwargs: object) -> None:
        super().__init__("grasp_coordinator_node", **kwargs)  # type: ignore[arg-type]
        self.config = declare_config(self, CoordinatorConfig, self._on_config)
        scene = load_scene(self.config.scene_file or DEFAULT_SCENE)
        self.panda = PandaModel(scene, tcp_offset_m=self.config.tcp_offset_m)
        self.rng = np.random.default_rng(self.config.seed)
        options = PlannerOptions(
            planner=self.config.planner,
            timeout_s=self.config.planning_timeout_s,
            collision_model=self.config.collision_model,
        )
        # Free-space motions also keep out of the scene's keep-out regions (where the cable hangs).
        keep_out = [o.name for o in scene if o.keep_out]
        keep_out_planner = (
            JointPlanner(PandaModel(scene, tcp_offset_m=self.config.tcp_offset_m, with_keep_out=True), options,
                         seed=self.config.seed)
            if keep_out
            else None
        )  # fmt: skip
        self.motion = MotionPlanner(
            self.panda,
            JointPlanner(self.panda, options, seed=self.config.seed),
            self.rng,
            self.config.velocity_scale,
            self.config.acceleration_scale,
            self.config.approach_scale,
            keep_out_planner=keep_out_planner,
        )
        if keep_out:
            self.get_logger().info(f"free-space motions keep out of {', '.join(keep_out)}")
        self.home = np.asarray(self.config.home_positions, dtype=float)
        # The planner's robot for robot_state_publisher / RViz / Foxglove, and each motion's TCP path.
        if self.config.publish_robot_description:
            self.description_pub = self.create_publisher(String, "robot_description", LATCHED)
            self.description_pub.publish(
                String(data=robot_description_urdf(self.config.tcp_offset_m, self.config.robot_description_mesh_uri))
            )
        self.path_pub = self.create_publisher(Path, "planned_path", LATCHED)
        if len(self.config.marker_on_finger_xyz) != 3 or len(self.config.marker_on_finger_rpy) != 3:
            raise ConfigurationError("marker_on_finger_xyz", "it and marker_on_finger_rpy need 3 values each")
        self.transform_marker_to_finger = transform(
            Rotation.from_euler("xyz", self.config.marker_on_finger_rpy).as_matrix(),
            np.asarray(self.config.marker_on_finger_xyz),
        )
        self.q: np.ndarray | None = None
        self.finger_opening_m = 0.0  # both finger joints together, from joint_states
        self.gripper: GripperState | None = None
        self.gripper_received = 0.0
        self.detections: deque[tuple[float, CableDetection]] = deque(maxlen=20)
        self.wire: deque[tuple[float, float, float, bool]] = deque(maxlen=2000)  # (time, offset, angle, contact)
        self.camera_pose_known = False
        self._active_trajectory: Any = None
        group = ReentrantCallbackGroup()
        finger = self.config.finger_id
        self.create_subscription(JointState, "joint_states", self._on_joints, qos_profile_sensor_data)
        self.create_subscription(GripperState, "gripper/state", self._on_gripper, 10)
        self.create_subscription(CableDetection, "cable_detection", self._on_detection, 10)
        self.create_subscription(WireEstimate, wire_estimate_topic(finger), self._on_estimate, qos_profile_sensor_data)
        self.create_subscription(FirstOrderParams, first_order_topic(finger), self._on_first, qos_profile_sensor_data)
        self.move_client = self.create_client(GripperMove, "gripper/move", callback_group=group)
        self.stop_client = self.create_client(GripperTrigger, "gripper/stop", callback_group=group)
        self.ack_client = self.create_client(GripperTrigger, "gripper/acknowledge", callback_group=group)
        self.collect_client = self.create_client(CollectMarkerView, "camera_pose/collect", callback_group=group)
        self.reset_client = self.create_client(Trigger, "camera_pose/reset", callback_group=group)
        self.arm = ActionClient(self, ExecuteTrajectory, "arm/execute_trajectory", callback_group=group)
        self.busy = False
        self.server = ActionServer(
            self,
            GraspCable,
            "grasp_cable",
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=group,
        )
        self.get_logger().info(
            f"ready: grasp_cable action; correcting from {self.config.wire_source} estimates of finger {finger}, "
            f"tolerance {self.config.position_tolerance_mm} mm / {self.config.angle_tolerance_rad} rad"
        )

    def _on_config(self, config: CoordinatorConfig) -> None:
        """A writable parameter was set: it holds from the next step of a goal on (each step reads the
        config); the motion planner keeps its own copy of the speed scales."""
        self.config = config
        self.motion.velocity_scale = config.velocity_scale
        self.motion.acceleration_scale = config.acceleration_scale
        self.motion.approach_scale = config.approach_scale

    # -- inputs ---------------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        names = list(msg.name)
        try:
            self.q = np.array([msg.position[names.index(n)] for n in ARM_JOINTS])
            self.finger_opening_m = float(sum(msg.position[names.index(n)] for n in FINGER_JOINTS))
        except (ValueError, IndexError):
            self.get_logger().warning("joint_states lacks the Panda's joints", throttle_duration_sec=10.0)

    def _on_gripper(self, msg: GripperState) -> None:
        self.gripper = msg
        self.gripper_received = time.monotonic()

    def _on_detection(self, msg: CableDetection) -> None:
        self.detections.append((time.monotonic(), msg))

    def _on_estimate(self, msg: WireEstimate) -> None:
        if self.config.wire_source == "refined":
            self.wire.append((time.monotonic(), float(msg.offset_mm), float(msg.angle_rad), bool(msg.in_contact)))

    def _on_first(self, msg: FirstOrderParams) -> None:
        if self.config.wire_source == "first_order":
            offset, angle = line_offset_angle(msg.main_direction, msg.m, msg.n)
            self.wire.append((time.monotonic(), float(offset), float(angle), bool(msg.in_contact)))

    def _on_goal(self, _goal: GraspCable.Goal) -> GoalResponse:
        if self.busy:
            self.get_logger().warning("grasp_cable refused: a goal is already running")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    # -- helpers that wait ---------------------------------------------------------------------
    async def sleep(self, seconds: float) -> None:
        done = Future()
        timer = self.create_timer(max(seconds, 1e-3), lambda: done.done() or done.set_result(True))
        await done
        self.destroy_timer(timer)

    async def wait_for(self, condition: Callable[[], bool], timeout_s: float, period_s: float = 0.02) -> bool:
        deadline = time.monotonic() + timeout_s
        while not condition():
            if time.monotonic() > deadline:
                return False
            await self.sleep(period_s)
        return True

    async def call(self, client: Any, request: Any, what: str, timeout_s: float = 10.0) -> Any:
        if not client.service_is_ready() and not await self.wait_for(client.service_is_ready, timeout_s):
            raise GraspAbortedError(R.INTERNAL_ERROR, f"{what}: service {client.srv_name} is not available")
        future = client.call_async(request)
        if not await self.wait_for(future.done, timeout_s):
            raise GraspAbortedError(R.INTERNAL_ERROR, f"{what}: no answer from {client.srv_name} within {timeout_s} s")
        return future.result()

    # -- arm and gripper ------------------------------------------------------------------------
    def current_q(self) -> np.ndarray:
        if self.q is None:
            raise GraspAbortedError(R.INTERNAL_ERROR, "no joint_states from the arm")
        return self.q.copy()

    async def execute(self, trajectory: JointTrajectory, goal: ServerGoalHandle | None) -> None:
        """Follow a trajectory; ``goal`` (None: not cancellable) is watched for a cancel request."""
        if not self.arm.server_is_ready() and not await self.wait_for(self.arm.server_is_ready, 10.0):
            raise GraspAbortedError(
                R.MOTION_FAILED, "arm/execute_trajectory is not available: is the arm controller running?"
            )
        self.publish_path(trajectory)
        sent = self.arm.send_goal_async(ExecuteTrajectory.Goal(trajectory=to_msg(trajectory)))
        await self.wait_for(sent.done, 10.0)
        handle = sent.result()
        if handle is None or not handle.accepted:
            raise GraspAbortedError(R.MOTION_FAILED, "the arm refused the trajectory (busy?)")
        self._active_trajectory = handle
        result = handle.get_result_async()
        while not result.done():
            if goal is not None and goal.is_cancel_requested:
                await self._cancel_motion(handle)
                raise GraspAbortedError(R.CANCELED, "canceled during a motion")
            await self.sleep(0.02)
        self._active_trajectory = None
        outcome = result.result().result
        if outcome.error_code != ExecuteTrajectory.Result.SUCCESSFUL:
            raise GraspAbortedError(R.MOTION_FAILED, f"the arm did not follow the trajectory: {outcome.message}")
        # The result can arrive before the last joint_states of the motion (topic and action are separate
        # channels): the next plan would start from a state 0.01 rad behind and the arm refuse it. Wait
        # until joint_states shows the final point; if it never does, the arm's own check will say why.
        final = trajectory.positions[-1]
        await self.wait_for(lambda: self.q is not None and float(np.max(np.abs(self.q - final))) < 1e-3, 1.0)

    def publish_path(self, trajectory: JointTrajectory) -> None:
        """The TCP's path along ``trajectory`` on planned_path (world frame), ``path_samples`` poses."""
        path = Path()
        path.header.frame_id = WORLD_FRAME
        path.header.stamp = self.get_clock().now().to_msg()
        count = len(trajectory.positions)
        for index in np.unique(np.linspace(0, count - 1, min(self.config.path_samples, count)).round().astype(int)):
            pose = PoseStamped()
            pose.header = path.header
            pose.pose = pose_from_transform(self.panda.tcp_pose(trajectory.positions[index]).homogeneous)
            path.poses.append(pose)
        self.path_pub.publish(path)

    async def _cancel_motion(self, handle: Any) -> None:
        cancel = handle.cancel_goal_async()
        await self.wait_for(cancel.done, 2.0)
        self._active_trajectory = None

    async def move_to_pose(
        self, transform_tcp_to_world: np.ndarray, goal: ServerGoalHandle | None, twin: bool = True
    ) -> None:
        try:
            motion = self.motion.to_pose(self.current_q(), transform_tcp_to_world, allow_twin=twin)
        except UnreachablePoseError as exc:
            raise GraspAbortedError(R.UNREACHABLE, str(exc)) from exc
        except PlanningError as exc:
            raise GraspAbortedError(R.PLANNING_FAILED, str(exc)) from exc
        await self.execute(motion.trajectory, goal)

    async def move_straight(self, transform_tcp_to_world: np.ndarray, goal: ServerGoalHandle | None) -> None:
        try:
            motion = self.motion.straight_to(self.current_q(), transform_tcp_to_world)
        except PlanningError as exc:
            raise GraspAbortedError(R.PLANNING_FAILED, str(exc)) from exc
        await self.execute(motion.trajectory, goal)

    async def move_home(self, goal: ServerGoalHandle | None) -> None:
        q = self.current_q()
        if np.max(np.abs(q - self.home)) < 1e-3:
            return
        try:
            motion = self.motion.to_configuration(q, self.home)
        except PlanningError as exc:
            raise GraspAbortedError(R.PLANNING_FAILED, f"no way home: {exc}") from exc
        await self.execute(motion.trajectory, goal)

    async def gripper_to(self, opening_mm: float, goal: ServerGoalHandle | None) -> GripperState:
        """Move the fingers and wait until they stop (reached, or blocked by the cable)."""
        response = await self.call(
            self.move_client,
            GripperMove.Request(position_mm=float(opening_mm), speed_mm_s=self.config.gripper_speed_mm_s),
            "gripper",
        )
        if not response.success:
            raise GraspAbortedError(R.GRIPPER_ERROR, f"the PG70 refused to move: {response.message}")
        commanded = time.monotonic()

        def stopped() -> bool:
            # Only a state read after the command counts: an older one shows the previous motion's end.
            s = self.gripper
            return s is not None and self.gripper_received > commanded and not s.moving and s.move_end

        def cancelled() -> bool:
            return goal is not None and goal.is_cancel_requested

        ok = await self.wait_for(lambda: stopped() or cancelled(), self.config.gripper_timeout_s)
        state = self.gripper
        if goal is not None and goal.is_cancel_requested:
            await self.call(self.stop_client, GripperTrigger.Request(), "gripper stop")
            raise GraspAbortedError(R.CANCELED, "canceled during a gripper motion")
        if state is None or not ok:
            raise GraspAbortedError(R.GRIPPER_ERROR, "the PG70 did not finish its motion in time")
        if state.error:
            raise GraspAbortedError(
                R.GRIPPER_ERROR, f"the PG70 reports error 0x{state.error_code:02X}: {state.error_text}"
            )
        return state

    async def read_wire(self) -> WireReading | None:
        """The wire on the pad averaged over fresh estimates; None when the pad feels nothing."""
        await self.sleep(self.config.tactile_settle_s)
        since = time.monotonic()
        wanted = self.config.tactile_samples

        def fresh() -> list[tuple[float, float, float, bool]]:
            return [w for w in self.wire if w[0] >= since]

        await self.wait_for(lambda: len(fresh()) >= wanted, self.config.tactile_timeout_s)
        samples = fresh()
        touching = [w for w in samples if w[3]]
        if len(touching) < max(1, len(samples) // 2):
            return None
        return mean_wire([w[1] for w in touching], [w[2] for w in touching])

    # -- phases -------------------------------------------------------------------------------------
    def feedback(self, goal: ServerGoalHandle, phase: int, attempt: int, reading: WireReading | None) -> None:
        position, angle = reading.errors if reading else (math.nan, math.nan)
        goal.publish_feedback(
            F(phase=phase, phase_name=PHASE_NAMES[phase], attempt=attempt, pos_err_mm=position, ang_err_rad=angle)
        )
        self.get_logger().info(
            f"[attempt {attempt}] {PHASE_NAMES[phase]}"
            + (f": |n| = {position:.3f} mm, |atan m| = {angle:.4f} rad" if reading else "")
        )

    async def camera_pose(self, goal: ServerGoalHandle) -> None:
        self.feedback(goal, F.PHASE_CAMERA_POSE, 0, None)
        await self.call(self.reset_client, Trigger.Request(), "camera pose reset")
        shown = 0
        for pose in marker_view_poses(self.config.camera_position):
            await self.move_to_pose(pose, goal, twin=False)
            await self.sleep(0.3)  # let the arm settle in the images
            hand = self.panda.frame_pose(self.current_q(), "panda_hand").homogeneous
            marker = marker_in_world(hand, self.finger_opening_m, self.transform_marker_to_finger)
            request = CollectMarkerView.Request(marker_pose_world=pose_from_transform(marker))
            response = await self.call(self.collect_client, request, "camera pose", timeout_s=30.0)
            if response.success:
                shown += 1
            else:
                self.get_logger().warning(f"camera pose: {response.message}")
        if not shown:
            raise GraspAbortedError(
                R.CAMERA_POSE_FAILED, "the camera never saw the marker: check the marker id and its view"
            )
        self.camera_pose_known = True

    async def detect(self, goal: ServerGoalHandle, cable_index: int) -> np.ndarray:
        """transform_grasp_to_world of the chosen cable, from a detection made after the arm came home."""
        self.feedback(goal, F.PHASE_DETECT_CABLE, 0, None)
        for attempt in range(self.config.detection_attempts):
            # Only an image taken after this moment counts: one taken while the arm was still moving
            # home may show the arm over the cable.
            since_ns = self.get_clock().now().nanoseconds

            def fresh(since: int = since_ns) -> list[CableDetection]:
                return [d for _, d in self.detections if stamp_ns(d.header) >= since]

            if not await self.wait_for(lambda: bool(fresh()), self.config.detection_timeout_s):
                raise GraspAbortedError(R.NO_CABLE_SEEN, "no cable_detection arrived: is dlo_detector_node running?")
            detection = fresh()[0]
            if detection.cable_found and detection.grasp_pose_world_valid and detection.cable_index == cable_index:
                pose = detection.grasp_pose_world.pose
                rotation = Rotation.from_quat(
                    [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
                ).as_matrix()
                return transform(rotation, np.array([pose.position.x, pose.position.y, pose.position.z]))
            self.get_logger().warning(f"detection {attempt + 1}: {detection.message or 'no grasp pose in the world'}")
        raise GraspAbortedError(R.NO_CABLE_SEEN, f"no cable seen in {self.config.detection_attempts} detections")

    async def close_and_read(self, goal: ServerGoalHandle, attempt: int) -> WireReading | None:
        self.feedback(goal, F.PHASE_CLOSE, attempt, None)
        state = await self.gripper_to(0.0, goal)
        if state.position_mm < self.config.missed_below_mm:
            return None  # closed on nothing
        self.feedback(goal, F.PHASE_EVALUATE, attempt, None)
        return await self.read_wire()

    async def grasp_at(self, target: np.ndarray, goal: ServerGoalHandle, attempt: int) -> WireReading | None:
        """Open, pre-grasp, straight approach, close, read. None: the cable was missed."""
        self.feedback(goal, F.PHASE_PLAN, attempt, None)
        await self.gripper_to(self.config.open_mm, goal)
        await self.move_to_pose(offset_along(target, -self.config.pre_grasp_distance_m), goal)
        self.feedback(goal, F.PHASE_APPROACH, attempt, None)
        # Approach the pose the pre-grasp IK chose (the twin, if it was flipped).
        reached = self.motion.tcp(self.current_q())
        await self.move_straight(offset_along(reached, self.config.pre_grasp_distance_m), goal)
        return await self.close_and_read(goal, attempt)

    async def carry_out(self, step: GraspAt | CorrectTo | ReturnTo, goal: ServerGoalHandle) -> StepResult:
        """Do what the re-grasp policy asks; a motion that cannot be planned is its result, not an error."""
        if isinstance(step, GraspAt | CorrectTo) and step.shown is not None:
            self.feedback(goal, F.PHASE_RELEASE, step.attempt, step.shown)
        try:
            if isinstance(step, GraspAt):
                if step.release_first:
                    await self.release(goal)
                reading = await self.grasp_at(step.target, goal, step.attempt)
            elif isinstance(step, CorrectTo):
                await self.gripper_to(self.config.regrasp_open_mm, goal)
                await self.sleep(self.config.release_settle_s)  # the cable springs back; move once it is still
                self.feedback(goal, F.PHASE_PLAN, step.attempt, step.shown)
                # No twin here: turning the open hand by pi about the cable would sweep the fingers through it.
                await self.move_to_pose(step.target, goal, twin=False)
                reading = await self.close_and_read(goal, step.attempt)
            else:
                await self.gripper_to(self.config.regrasp_open_mm, goal)
                await self.move_to_pose(step.target, goal, twin=False)
                return Moved(self.motion.tcp(self.current_q()))
        except GraspAbortedError as exc:
            if exc.outcome not in (R.PLANNING_FAILED, R.UNREACHABLE):
                raise
            return NotReachable(Outcome(exc.outcome), str(exc))
        return Missed() if reading is None else Felt(reading, self.motion.tcp(self.current_q()))

    async def release(self, goal: ServerGoalHandle) -> None:
        """Open, back off along the approach, go home: the end of every goal that does not hold the cable.

        Not cancellable: it is what a cancel ends with.
        """
        self.feedback(goal, F.PHASE_RELEASE, 0, None)
        if self.gripper is not None and self.gripper.error:
            # The fingers must open whatever happened: clear the latched error first, and say so.
            self.get_logger().warning(f"acknowledging PG70 error 0x{self.gripper.error_code:02X} to open the fingers")
            await self.call(self.ack_client, GripperTrigger.Request(), "gripper acknowledge")
            await self.wait_for(lambda: self.gripper is not None and not self.gripper.error, 2.0)
        await self.gripper_to(self.config.open_mm, None)
        self.feedback(goal, F.PHASE_RETREAT, 0, None)
        try:
            back = offset_along(self.motion.tcp(self.current_q()), -self.config.pre_grasp_distance_m)
            await self.move_straight(back, None)
        except GraspAbortedError as exc:
            self.get_logger().warning(f"straight retreat not possible ({exc}); going home directly")
        await self.move_home(None)

    async def _execute(self, goal: ServerGoalHandle) -> GraspCable.Result:
        self.busy = True
        request = goal.request
        result = R(
            first_pos_err_mm=math.nan, first_ang_err_rad=math.nan, final_pos_err_mm=math.nan, final_ang_err_rad=math.nan
        )
        tolerance = GraspTolerance(
            request.position_tolerance_mm or self.config.position_tolerance_mm,
            request.angle_tolerance_rad or self.config.angle_tolerance_rad,
        )
        holding = False
        try:
            # Right after start-up the arm may not have spoken yet, nor the PG70 finished referencing.
            def ready() -> bool:
                g = self.gripper
                return self.q is not None and g is not None and g.connected and (g.referenced or g.error)

            if not await self.wait_for(ready, 30.0):
                raise GraspAbortedError(
                    R.INTERNAL_ERROR,
                    "no joint_states, or no connected and referenced PG70, after 30 s: are sim_arm and pg70_node up?",
                )
            if self.gripper is not None and self.gripper.error:
                raise GraspAbortedError(
                    R.GRIPPER_ERROR,
                    f"the PG70 reports error 0x{self.gripper.error_code:02X} ({self.gripper.error_text}) since "
                    "before this goal; the fingers are opened after acknowledging it",
                )
            at_home = np.max(np.abs(self.current_q() - self.home)) <= 1e-3
            if request.release_only:
                if at_home:
                    await self.gripper_to(self.config.open_mm, goal)
                else:
                    await self.release(goal)
                result.outcome, result.message = R.SUCCESS, "released: the gripper open, the arm at home"
                holding = True  # nothing is held, but nothing is left to make safe either
                goal.succeed()
                return result
            if not at_home:
                await self.release(goal)  # still holding the last cable, or left elsewhere: let go, back off
            else:
                await self.gripper_to(self.config.open_mm, goal)
            if request.recompute_camera_pose or not self.camera_pose_known:
                await self.camera_pose(goal)
            await self.move_home(goal)
            grasp_frame = await self.detect(goal, int(request.cable_index))
            camera_target = tcp_for_grasp(grasp_frame)
            target = perturb_grasp(
                camera_target,
                self.rng,
                self.config.first_grasp_offset_mm,
                self.config.first_grasp_offset_rad,
            )
            options = RegraspOptions(
                tolerance=tolerance,
                max_regrasps=int(request.max_regrasps),
                search_offsets_mm=tuple(float(v) for v in self.config.search_offsets_mm),
                max_correction_mm=self.config.max_correction_mm,
                max_correction_rad=self.config.max_correction_rad,
                restart_from_camera=self.config.restart_from_camera,
            )
            policy = RegraspPolicy(options, camera_target, target)
            step = policy.first_step()
            while not isinstance(step, Finished):
                if step.why:
                    self.get_logger().warning(step.why)
                step = policy.next(await self.carry_out(step, goal))
            if step.why:
                self.get_logger().warning(step.why)
            if step.first is not None:
                result.first_pos_err_mm, result.first_ang_err_rad = step.first.errors
            if step.final is not None:
                result.final_pos_err_mm, result.final_ang_err_rad = step.final.errors
            result.regrasps = step.regrasps
            if step.outcome != Outcome.SUCCESS:
                raise GraspAbortedError(int(step.outcome), step.message)
            result.outcome, result.message = R.SUCCESS, step.message
            holding = True
            goal.succeed()
        except GraspAbortedError as exc:
            result.outcome, result.message = exc.outcome, str(exc)
        except GraspError as exc:
            result.outcome, result.message = R.INTERNAL_ERROR, f"internal error: {exc}"
        finally:
            if not holding:
                await self._safe_end(goal, result)
            self.busy = False
            self.get_logger().info(f"grasp_cable: outcome {result.outcome}: {result.message}")
        return result

    async def _safe_end(self, goal: ServerGoalHandle, result: GraspCable.Result) -> None:
        """After a failure: gripper open, arm home, then the goal's final state. After a cancel: nothing
        moves any more (the arm and the fingers were stopped where they were); the next goal backs off."""
        if result.outcome == R.CANCELED and goal.is_cancel_requested:
            result.message += "; the arm and the fingers stopped where they were"
            goal.canceled()
            return
        try:
            await self.release(goal)
        except GraspAbortedError as exc:
            self.get_logger().error(f"could not reach a safe pose after the failure: {exc}")
            result.message += f" (and then: {exc})"
        goal.abort()

    def destroy_node(self) -> None:
        for entity in (getattr(self, "server", None), getattr(self, "arm", None)):
            if entity is not None:
                entity.destroy()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    return run_node(
        GraspCoordinatorNode, PARAMS, __doc__.split("\n\n")[0] if __doc__ else "grasp_coordinator_node", argv
    )


if __name__ == "__main__":
    sys.exit(main())
