"""Joint-space motion planning for the Panda, and Cartesian approach segments.

:class:`JointPlanner` first tries the straight joint-space line (most moves in
the open cell need nothing more), then plans. With ``collision_model="spheres"``
(the default) both run over the sphere model of ``planning.spheres`` and its
RRT-Connect (``planning.sphere_planner``): every edge is checked continuously,
the meshes decide wherever the spheres touch something, and the returned path is
checked against the meshes once more. With ``collision_model="meshes"`` OMPL
plans (RRTConnect by default) with coal on the meshes, the path is simplified
under a time cap and checked again at ``check_resolution_rad`` between its
waypoints, independently of OMPL's own motion checks.

OMPL 2.0.1 (nanobind) API facts used here: states come from
``space.allocState()`` and are read and written with explicit slices; an
approximate solution also makes ``solve()`` true, so
``haveExactSolutionPath()`` is what counts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou
from remodel_common.errors import ConfigurationError

from remodel_grasp.errors import GoalInCollisionError, PlanningError, PlanningTimeoutError, StartInCollisionError

from .ik import IKOptions, solve_ik
from .panda_model import PandaModel
from .sphere_planner import SpherePlanner, SpherePlannerOptions
from .spheres import SphereModel, SphereOptions

FloatArray = npt.NDArray[np.float64]
PLANNERS: dict[str, Callable[[ob.SpaceInformation], ob.Planner]] = {
    "RRTConnect": og.RRTConnect,
    "RRT": og.RRT,
    "RRTstar": og.RRTstar,
    "PRM": og.PRM,
    "KPIECE1": og.KPIECE1,
    "BKPIECE1": og.BKPIECE1,
    "LBKPIECE1": og.LBKPIECE1,
    "BITstar": og.BITstar,
}

COLLISION_MODELS = ("spheres", "meshes")
SPHERE_PLANNER = "SphereRRTConnect"


@dataclass(frozen=True)
class PlannerOptions:
    planner: str = "RRTConnect"
    timeout_s: float = 1.0
    simplify_time_s: float = 0.02  # cap on OMPL's path simplification
    check_resolution_rad: float = 0.005  # re-check of every returned path
    # OMPL's own motion checks: a fraction of the space's extent (MoveIt's Panda default is 0.005).
    longest_valid_segment_fraction: float = 0.005
    # "spheres": the sphere model and its RRT-Connect (planner and the OMPL settings unused); "meshes": OMPL.
    collision_model: str = "spheres"
    spheres: SphereOptions = field(default_factory=SphereOptions)
    sphere_planner: SpherePlannerOptions = field(default_factory=SpherePlannerOptions)

    def validated(self) -> PlannerOptions:
        if self.collision_model not in COLLISION_MODELS:
            raise ConfigurationError(
                "collision_model", f"'{self.collision_model}' is not one of {', '.join(COLLISION_MODELS)}"
            )
        if self.planner not in PLANNERS:
            raise ConfigurationError("planner", f"'{self.planner}' is not one of {', '.join(PLANNERS)}")
        for name in ("timeout_s", "check_resolution_rad", "longest_valid_segment_fraction"):
            if getattr(self, name) <= 0.0:
                raise ConfigurationError(name, f"{getattr(self, name)} must be positive")
        if self.simplify_time_s < 0.0:
            raise ConfigurationError("simplify_time_s", f"{self.simplify_time_s} must not be negative")
        return self


@dataclass(frozen=True)
class PlannedPath:
    """Waypoints in joint space (rows, rad), collision-free between them at the check resolution."""

    waypoints: FloatArray
    planner: str  # "straight_line", "SphereRRTConnect" or the OMPL planner's name
    plan_time_s: float
    simplify_time_s: float

    @property
    def length_rad(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1)))


class JointPlanner:
    """Plans collision-free joint paths for a :class:`PandaModel` (not thread-safe: one plan at a time)."""

    def __init__(self, panda: PandaModel, options: PlannerOptions = PlannerOptions(), seed: int = 0) -> None:
        self.panda = panda
        self.options = options.validated()
        ou.setLogLevel(ou.LogLevel.LOG_WARN)
        ou.RNG.setSeed(seed + 1)  # OMPL refuses 0
        self.fine_replans = 0  # paths that failed the fine re-check and were planned again
        self.sphere_planner: SpherePlanner | None = None
        if self.options.collision_model == "spheres":
            self.sphere_planner = SpherePlanner(
                panda, SphereModel(panda, self.options.spheres), self.options.sphere_planner, seed=seed
            )
        # OMPL's objects only where they plan: with the spheres they would sit unused, and OMPL's bindings
        # report every object still alive at exit as a leak.
        self._ompl: tuple[ob.RealVectorStateSpace, og.SimpleSetup] | None = None

    def _ompl_setup(self) -> tuple[ob.RealVectorStateSpace, og.SimpleSetup]:
        """OMPL's state space and SimpleSetup over the Panda's joint limits, made at first use."""
        if self._ompl is not None:
            return self._ompl
        panda, dof = self.panda, self.panda.dof
        space = ob.RealVectorStateSpace(dof)
        bounds = ob.RealVectorBounds(dof)
        for k in range(dof):
            bounds.setLow(k, float(panda.lower_limits[k]))
            bounds.setHigh(k, float(panda.upper_limits[k]))
        space.setBounds(bounds)
        setup = og.SimpleSetup(space)
        q_scratch = np.zeros(dof)

        def state_valid(state: ob.State) -> bool:
            # A closure over the model, not a bound method: the setup must not hold the planner in a cycle.
            q_scratch[:] = state[0:dof]
            return not panda.in_collision(q_scratch)

        setup.setStateValidityChecker(state_valid)
        info = setup.getSpaceInformation()
        info.setStateValidityCheckingResolution(self.options.longest_valid_segment_fraction)
        setup.setPlanner(PLANNERS[self.options.planner](info))
        self._ompl = (space, setup)
        return self._ompl

    def path_valid(self, path: FloatArray, resolution_rad: float) -> bool:
        """Whether the polyline through ``path`` (rows, rad) is within the limits and collision-free: checked
        continuously by the sphere model, or at ``resolution_rad`` on the meshes with ``collision_model="meshes"``."""
        path = np.asarray(path, dtype=float)
        if np.any(path < self.panda.lower_limits) or np.any(path > self.panda.upper_limits):
            return False
        if self.sphere_planner is not None:
            return self.sphere_planner.spheres.path_free(path)
        return self.panda.path_valid(path, resolution_rad)

    def _state(self, q: FloatArray) -> ob.State:
        state = self._ompl_setup()[0].allocState()
        state[0 : self.panda.dof] = [float(v) for v in q]
        return state

    def check_endpoint(self, q: FloatArray, which: str) -> None:
        """Raise StartInCollisionError / GoalInCollisionError when ``q`` collides or breaks a limit."""
        error = StartInCollisionError if which == "start" else GoalInCollisionError
        if not self.panda.within_limits(q):
            raise error(f"the {which} configuration is outside the joint limits: {np.round(q, 4).tolist()}", [])
        if self.panda.in_collision(q):
            pairs = self.panda.colliding_pairs(q)
            raise error(f"the {which} configuration collides: {', '.join('-'.join(p) for p in pairs)}", pairs)

    def plan(self, q_start: FloatArray, q_goal: FloatArray, timeout_s: float | None = None) -> PlannedPath:
        """A collision-free path from ``q_start`` to ``q_goal`` (rad). Raises a PlanningError subclass."""
        q_start, q_goal = np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float)
        self.check_endpoint(q_start, "start")
        self.check_endpoint(q_goal, "goal")
        resolution = self.options.check_resolution_rad
        t0 = time.perf_counter()
        if self.sphere_planner is not None:
            waypoints = self.sphere_planner.plan(q_start, q_goal, float(timeout_s or self.options.timeout_s))
            name = "straight_line" if len(waypoints) == 2 else SPHERE_PLANNER
            return PlannedPath(waypoints, name, time.perf_counter() - t0, 0.0)
        if self.panda.segment_valid(q_start, q_goal, resolution):
            return PlannedPath(np.stack([q_start, q_goal]), "straight_line", time.perf_counter() - t0, 0.0)

        budget_s = float(timeout_s or self.options.timeout_s)
        info = self._ompl_setup()[1].getSpaceInformation()
        fine_fraction = resolution / info.getMaximumExtent()
        simplify_total_s = 0.0
        # OMPL checks motions at its own, coarser resolution (fast); a corner it cut too closely is
        # caught by the fine re-check, and then the problem is solved again with OMPL checking as finely.
        for fraction in (self.options.longest_valid_segment_fraction, fine_fraction):
            info.setStateValidityCheckingResolution(fraction)
            try:
                waypoints, _plan_s, simplify_s = self._solve(q_start, q_goal, budget_s)
            finally:
                info.setStateValidityCheckingResolution(self.options.longest_valid_segment_fraction)
            simplify_total_s += simplify_s
            if self.panda.path_valid(waypoints, resolution):
                elapsed_s = time.perf_counter() - t0
                return PlannedPath(waypoints, self.options.planner, elapsed_s - simplify_total_s, simplify_total_s)
            self.fine_replans += 1
        raise PlanningError(
            f"the path from {self.options.planner} collides when re-checked at {resolution} rad, even when planned "
            "at that resolution; not returned"
        )

    def _solve(self, q_start: FloatArray, q_goal: FloatArray, budget_s: float) -> tuple[FloatArray, float, float]:
        """One OMPL solve and simplification: (waypoints, plan time s, simplification time s)."""
        setup = self._ompl_setup()[1]
        setup.clear()
        setup.setStartAndGoalStates(self._state(q_start), self._state(q_goal))
        t0 = time.perf_counter()
        setup.solve(budget_s)
        plan_time = time.perf_counter() - t0
        if not setup.haveExactSolutionPath():
            raise PlanningTimeoutError(
                f"{self.options.planner} found no path in {budget_s:.2f} s "
                "(the goal may be enclosed by obstacles; try a longer timeout or another planner)"
            )
        t1 = time.perf_counter()
        if self.options.simplify_time_s > 0.0:
            setup.simplifySolution(self.options.simplify_time_s)
        simplify_time = time.perf_counter() - t1
        waypoints = self._waypoints(setup.getSolutionPath())
        waypoints[0], waypoints[-1] = q_start, q_goal
        return waypoints, plan_time, simplify_time

    def _waypoints(self, path: og.PathGeometric) -> FloatArray:
        dof = self.panda.dof
        return np.array([list(state[0:dof]) for state in path.getStates()], dtype=float)


def cartesian_segment(
    panda: PandaModel,
    q_start: FloatArray,
    target: pin.SE3,
    step_m: float = 0.005,
    max_joint_step_rad: float = 0.1,
    check_resolution_rad: float = 0.005,
) -> FloatArray:
    """Joint waypoints moving the TCP in a straight line (and slerped orientation) to ``target``.

    For the last centimetres before a grasp and the retreat after it. Each waypoint is an IK
    solution seeded by the previous one; a jump larger than ``max_joint_step_rad`` between
    waypoints (a branch switch, or a singularity) or a collision raises PlanningError.
    """
    start = panda.tcp_pose(q_start)
    distance = float(np.linalg.norm(target.translation - start.translation))
    angle = float(np.linalg.norm(pin.log3(start.rotation.T @ target.rotation)))
    steps = max(int(np.ceil(max(distance / step_m, angle / 0.05))), 1)
    rng = np.random.default_rng(0)
    options = IKOptions(restarts=0)
    waypoints = [np.asarray(q_start, dtype=float)]
    rotation_delta = pin.log3(start.rotation.T @ target.rotation)
    for k in range(1, steps + 1):
        f = k / steps  # straight translation, orientation slerped
        pose = pin.SE3(
            start.rotation @ pin.exp3(rotation_delta * f),
            start.translation + (target.translation - start.translation) * f,
        )
        try:
            q = solve_ik(panda, pose, waypoints[-1], rng, options).q
        except PlanningError as exc:
            raise PlanningError(f"the straight TCP line breaks off at {k / steps:.0%}: {exc}") from exc
        if np.max(np.abs(q - waypoints[-1])) > max_joint_step_rad:
            raise PlanningError(f"the straight TCP line needs a joint jump at {k / steps:.0%} (near a singularity?)")
        if not panda.segment_valid(waypoints[-1], q, check_resolution_rad):
            raise PlanningError(f"the straight TCP line collides at {k / steps:.0%}")
        waypoints.append(q)
    return np.array(waypoints)
