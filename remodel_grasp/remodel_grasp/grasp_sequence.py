"""The pure steps of the grasp / re-grasp sequence (deliverable, Section 3.6), without ROS.

:class:`MotionPlanner` turns TCP goals into time-parametrised joint
trajectories (IK with the grasp twin, joint planning, Cartesian approach);
the rest judges a grasp from the tactile estimate, draws the first grasp's
offsets, and lists the arm poses that show the marker to the camera.
grasp_coordinator_node sequences these with the devices.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from remodel_common.frames import rotation_about, transform

from .errors import InvalidValueError, StartInCollisionError
from .grasp_geometry import grasp_errors, offset_along
from .planning.ik import IKSolution, solve_grasp_ik, solve_ik
from .planning.panda_model import PandaModel
from .planning.planner import JointPlanner, PlannedPath, cartesian_segment
from .planning.trajectory import JointTrajectory, SmoothingOptions, jerk_limited_parametrize, spline_parametrize

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class GraspTolerance:
    position_mm: float = 0.5
    angle_rad: float = 0.02


@dataclass(frozen=True)
class WireReading:
    """The wire on the pad, averaged over several tactile estimates (pad frame, mm, rad)."""

    offset_mm: float
    angle_rad: float
    samples: int

    @property
    def errors(self) -> tuple[float, float]:
        """(|n| mm, |atan m| rad): the deliverable's position and angular grasp errors."""
        return grasp_errors(self.offset_mm, self.angle_rad)

    def within(self, tolerance: GraspTolerance) -> bool:
        position, angle = self.errors
        return position <= tolerance.position_mm and angle <= tolerance.angle_rad


@dataclass
class CorrectionPolicy:
    """How far to trust the next touch correction, and when to start over from the camera.

    ``step`` is the fraction of the measured correction to apply: 1, halved
    after a correction that was unreachable or lost the cable. After two such
    failures in a row, or a reading worse than the one before by
    ``diverged_mm`` or ``diverged_rad`` (the pad misread a wire near its
    edge and the correction went the wrong way), :attr:`wants_restart` asks
    once per grasp for a re-grasp where the camera saw the cable.
    """

    restart_allowed: bool = True
    diverged_mm: float = 2.0
    diverged_rad: float = 0.2
    step: float = 1.0
    failures: int = 0
    diverged: bool = False

    @property
    def wants_restart(self) -> bool:
        return self.restart_allowed and (self.failures >= 2 or self.diverged)

    def correction_failed(self) -> None:
        """The corrected pose was unreachable, or the fingers lost the cable there."""
        self.step /= 2.0
        self.failures += 1

    def new_reading(self, before: WireReading, after: WireReading) -> None:
        """A correction gave ``after`` (from ``before``)."""
        self.diverged = (
            after.errors[0] > before.errors[0] + self.diverged_mm
            or after.errors[1] > before.errors[1] + self.diverged_rad
        )
        self.step, self.failures = 1.0, 0

    def restarted(self) -> None:
        """The re-grasp from the camera's target was done: no second one, full corrections again."""
        self.restart_allowed = False
        self.step, self.failures, self.diverged = 1.0, 0, False


def mean_wire(offsets_mm: Sequence[float], angles_rad: Sequence[float]) -> WireReading:
    """Mean of several line estimates; angles are averaged on the doubled angle (a line has no direction)."""
    if not offsets_mm or len(offsets_mm) != len(angles_rad):
        raise InvalidValueError("mean_wire needs as many offsets as angles, at least one")
    doubled = np.asarray(angles_rad, dtype=float) * 2.0
    angle = 0.5 * math.atan2(float(np.sin(doubled).sum()), float(np.cos(doubled).sum()))
    # Offsets flip sign with the direction: bring each to the mean angle's direction first.
    signs = np.sign(np.cos(np.asarray(angles_rad, dtype=float) - angle))
    offset = float(np.mean(np.asarray(offsets_mm, dtype=float) * np.where(signs == 0, 1.0, signs)))
    return WireReading(offset, angle, len(offsets_mm))


def perturb_grasp(
    transform_tcp_to_world: FloatArray, rng: np.random.Generator, offset_mm: float, angle_rad: float
) -> FloatArray:
    """The TCP shifted along its approach by up to ``offset_mm`` and turned about the closing axis by up to
    ``angle_rad`` (uniform): the deliverable's "cable location plus small random offsets" for a first grasp."""
    shift = rng.uniform(-offset_mm, offset_mm) / 1000.0
    turn = rng.uniform(-angle_rad, angle_rad)
    return offset_along(transform_tcp_to_world, shift) @ transform(rotation_about("y", turn))


def marker_view_poses(
    camera_position_m: Sequence[float], distance_m: float = 0.42, spread_m: float = 0.08, tilt_rad: float = 0.25
) -> list[FloatArray]:
    """TCP poses that hold the finger's marker up toward a camera looking down from ``camera_position_m``.

    The TCP's +y (the sensing finger's outer face, where the marker is) points up, the approach along
    the world's x; four poses spread around the point ``distance_m`` below the camera and tilted, so
    that the marker corners of all of them together pin the camera's pose down far better than any one
    view (in simulation, with the views at 0.5 m: about 1 mm and 0.13 deg, against several degrees from
    one face-on view; at 0.42 m, in make demo, the camera's position within 0.5 mm).

    Held so, the hand stands on its side and reaches about 10 cm below the TCP: at 0.5 m below the
    camera it came down to the cable's height (0.37 to 0.41 m) beside it, and in the physical cell the
    moves between the views knocked the cable off its supports; 0.42 m keeps it 4 cm above.
    """
    camera = np.asarray(camera_position_m, dtype=float)
    base_rotation = np.column_stack([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # x = y_w, y = z_w, z = x_w
    centre = camera - np.array([0.04, 0.0, distance_m])  # in the middle of the view
    poses = []
    for k, (dx, dy, tilt) in enumerate(((0, -1, 1), (0, 1, -1), (-1, 0, -1), (1, 0, 1))):
        rotation = base_rotation @ rotation_about("x" if k < 2 else "z", tilt * tilt_rad)
        poses.append(transform(rotation, centre + np.array([dx, dy, 0.0]) * spread_m))
    return poses


@dataclass(frozen=True)
class PlannedMotion:
    trajectory: JointTrajectory
    goal: FloatArray  # the joint configuration it ends in
    ik: IKSolution | None
    path: PlannedPath | None


class MotionPlanner:
    """IK, planning and time parametrisation for the coordinator (one plan at a time)."""

    def __init__(
        self,
        panda: PandaModel,
        planner: JointPlanner,
        rng: np.random.Generator,
        velocity_scale: float = 0.5,
        acceleration_scale: float = 0.5,
        approach_scale: float = 0.15,
        keep_out_planner: JointPlanner | None = None,
    ) -> None:
        """``keep_out_planner``: a planner whose Panda has the scene's keep-out regions as obstacles; the
        free-space motions (:meth:`to_configuration`, :meth:`to_pose`) plan with it where both their ends
        lie outside every keep-out region."""
        self.panda = panda
        self.planner = planner
        self.keep_out_planner = keep_out_planner
        self.keep_out_names = (
            {o.name for o in keep_out_planner.panda.scene if o.keep_out} if keep_out_planner is not None else set()
        )
        self.rng = rng
        self.velocity_scale = velocity_scale
        self.acceleration_scale = acceleration_scale
        self.approach_scale = approach_scale
        self.sample_period_s = 0.02  # of the trajectories sent to the arm (tests sample at the Panda's 1 kHz)

    def _options(self, scale: float) -> SmoothingOptions:
        """The time parametrisation's options at ``scale`` of the limits (capped by the arm's own scales)."""
        return SmoothingOptions(
            velocity_scale=min(self.velocity_scale, scale),
            acceleration_scale=min(self.acceleration_scale, scale),
            sample_period_s=self.sample_period_s,
        )

    def _parametrize(
        self, waypoints: FloatArray, scale: float, blend: bool = True, planner: JointPlanner | None = None
    ) -> JointTrajectory:
        """Jerk-limited, within the Panda's limits (planning.trajectory); with ``blend``, through inner
        waypoints without stopping where the blend stays inside the joint limits and collision-free (for
        ``planner``, the one that planned the path: a blend must keep out of what the path kept out of)."""
        panda = self.panda
        planner = planner or self.planner
        return jerk_limited_parametrize(
            waypoints,
            panda.joint_names,
            panda.velocity_limits,
            panda.acceleration_limits,
            options=self._options(scale),
            is_path_valid=planner.path_valid if blend else None,
        )

    def _free_space_path(self, q_start: FloatArray, q_goal: FloatArray) -> tuple[PlannedPath, JointPlanner]:
        """A path around the keep-out regions too, unless an end lies inside one (a correction at the cable);
        and the planner that planned it."""
        if self.keep_out_planner is not None:
            try:
                return self.keep_out_planner.plan(q_start, q_goal), self.keep_out_planner
            except StartInCollisionError as exc:  # the start or the goal collides
                if not any(name in self.keep_out_names for pair in exc.pairs for name in pair):
                    raise
        return self.planner.plan(q_start, q_goal), self.planner

    def to_configuration(self, q_start: FloatArray, q_goal: FloatArray) -> PlannedMotion:
        path, planner = self._free_space_path(q_start, q_goal)
        return PlannedMotion(self._parametrize(path.waypoints, 1.0, planner=planner), q_goal, None, path)

    def to_pose(
        self, q_start: FloatArray, transform_tcp_to_world: FloatArray, allow_twin: bool = True
    ) -> PlannedMotion:
        """A motion that puts the TCP at the pose (or its twin turned by pi about the approach axis)."""
        target = pin.SE3(transform_tcp_to_world[:3, :3], transform_tcp_to_world[:3, 3])
        solve = solve_grasp_ik if allow_twin else solve_ik
        ik = solve(self.panda, target, q_start, self.rng)
        path, planner = self._free_space_path(q_start, ik.q)
        return PlannedMotion(self._parametrize(path.waypoints, 1.0, planner=planner), ik.q, ik, path)

    def straight_to(self, q_start: FloatArray, transform_tcp_to_world: FloatArray) -> PlannedMotion:
        """The TCP along a straight line to the pose (approach and retreat), slowly."""
        target = pin.SE3(transform_tcp_to_world[:3, :3], transform_tcp_to_world[:3, 3])
        waypoints = cartesian_segment(self.panda, q_start, target)
        # Through the waypoints without stopping, on a spline that keeps to the line as closely as they do;
        # where it cannot, at rest at each one, on the checked straight joint segments. (Ruckig's per-joint
        # blends left the line and gave more re-grasps in the physical cell: BENCHMARKS.)
        panda = self.panda
        trajectory = spline_parametrize(
            waypoints,
            panda.joint_names,
            panda.velocity_limits,
            panda.acceleration_limits,
            options=self._options(self.approach_scale),
            is_path_valid=self.planner.path_valid,
        )
        if trajectory is None:
            trajectory = self._parametrize(waypoints, self.approach_scale, blend=False)
        return PlannedMotion(trajectory, waypoints[-1], None, None)

    def tcp(self, q: FloatArray) -> FloatArray:
        """transform_tcp_to_world at ``q``."""
        return np.asarray(self.panda.tcp_pose(q).homogeneous, dtype=np.float64)
