"""Panda grasp planning: IK, OMPL planning, simplification and time parametrisation on 100 grasp targets.

The cable hangs between the two supports of config/scene.yaml (a parabola
sagging 5 cm). Each target is a grasp at a random s in [0.2, 0.8] along it,
offset by up to 1 cm and turned by up to 0.3 rad about the vertical and 0.2 rad
in tilt; the arm goes to the pre-grasp pose 8 cm above along the approach axis
from where the previous target left it (the first from the ready pose), as
the re-grasp loop does. Timed per target: grasp IK (both twins), joint
planning (straight line or RRTConnect, simplification), time parametrisation.
The Cartesian approach to the grasp is timed apart. Then --hard-moves moves
from low on one side of a support to low on the other, which the straight
line cannot do, time the planner itself. Every returned path is re-checked
against the meshes at 0.005 rad.

Then the scenes of bench/scenes (issue 18): the cell with a shelf over the
cable, with the cable in an open box under a lid, with a second cable on its
own supports, with the camera mount low, and all of them at once. In each,
--scene-pairs moves between random collision-free configurations (random TCP
poses over the cell, solved by IK) and --scene-regrasps re-grasp moves (from
the pre-grasp pose at one s along the cable to the pre-grasp at another), each
timed as IK + plan + shortcut + time parametrisation, and every returned path
and trajectory re-checked against the meshes at 0.005 rad. A plain baseline
runs in the same process on the same start and goal configurations: OMPL
RRTConnect with coal on the meshes, OMPL's default settings, simplified by
OMPL's default simplification; ``speedup_vs_baseline`` is its median planning
time over ours (planning only, both sides).

Prints a summary, then one JSON line.   python bench/planning.py [--targets 100]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from ompl import base as ob
from ompl import geometric as og
from remodel_common.progress import ProgressBar
from remodel_grasp.errors import PlanningError, TrajectoryError
from remodel_grasp.planning.ik import solve_grasp_ik, solve_ik
from remodel_grasp.planning.panda_model import ARM_JOINTS, READY_CONFIGURATION, PandaModel, load_scene
from remodel_grasp.planning.planner import COLLISION_MODELS, JointPlanner, PlannerOptions, cartesian_segment
from remodel_grasp.planning.trajectory import (
    PANDA_JERK_LIMITS_RAD_S3,
    JointTrajectory,
    SmoothingOptions,
    check_limits,
    jerk_limited_parametrize,
)

CABLE_END_A = np.array([0.55, -0.23, 0.40])
CABLE_END_B = np.array([0.55, 0.23, 0.40])
SAG_M = 0.05
PRE_GRASP_M = 0.08
SCENES = ("shelf", "lid", "second_supports", "camera_low", "cluttered")
SCENE_FOLDER = Path(__file__).with_name("scenes")
DENSE_CHECK_RAD = 0.005


def cable_point(s: float) -> tuple[np.ndarray, np.ndarray]:
    """Point (m) and unit tangent of the hanging cable at s in [0, 1]."""
    point = CABLE_END_A + (CABLE_END_B - CABLE_END_A) * s
    point[2] -= 4.0 * SAG_M * s * (1.0 - s)
    tangent = CABLE_END_B - CABLE_END_A
    tangent = tangent.copy()
    tangent[2] -= 4.0 * SAG_M * (1.0 - 2.0 * s)
    return point, tangent / np.linalg.norm(tangent)


def grasp_target(rng: np.random.Generator) -> pin.SE3:
    s = rng.uniform(0.2, 0.8)
    point, tangent = cable_point(s)
    x = tangent  # the pad's x-axis along the cable
    z = np.array([0.0, 0.0, -1.0])  # approach from above
    z = z - x * (z @ x)
    z /= np.linalg.norm(z)
    rotation = np.column_stack([x, np.cross(z, x), z])
    turn = pin.utils.rotate("z", rng.uniform(-0.3, 0.3)) @ pin.utils.rotate("x", rng.uniform(-0.2, 0.2))
    offset = rng.uniform(-0.01, 0.01, 3)
    return pin.SE3(rotation @ turn, point + offset)


@dataclass(frozen=True)
class Query:
    kind: str  # "random" or "regrasp"
    q_start: np.ndarray
    goal: pin.SE3  # transform_tcp_to_world


def parametrize(panda: PandaModel, planner: JointPlanner, waypoints: np.ndarray) -> JointTrajectory:
    """As the coordinator sends them: jerk-limited within Franka's limits, blends checked (issue 17)."""
    return jerk_limited_parametrize(
        waypoints,
        ARM_JOINTS,
        panda.velocity_limits,
        panda.acceleration_limits,
        options=SmoothingOptions(velocity_scale=0.5, acceleration_scale=0.5),
        is_path_valid=planner.path_valid,
    )


def breaks_limits(panda: PandaModel, trajectory: JointTrajectory) -> bool:
    """Whether any sample breaks a position, velocity, acceleration or jerk limit of the Panda."""
    return bool(
        check_limits(
            trajectory,
            panda.lower_limits,
            panda.upper_limits,
            panda.velocity_limits,
            panda.acceleration_limits,
            jerk_limits=PANDA_JERK_LIMITS_RAD_S3,
        )
    )


def random_pose(rng: np.random.Generator) -> pin.SE3:
    """A TCP pose over the cell: the approach axis within 0.6 rad of straight down, any turn about it."""
    position = rng.uniform([0.30, -0.40, 0.12], [0.70, 0.40, 0.70])
    axis = rng.normal(size=2)
    tilt = pin.exp3(np.array([*axis / np.linalg.norm(axis), 0.0]) * rng.uniform(0.0, 0.6))
    down = np.diag([1.0, -1.0, -1.0])
    return pin.SE3(tilt @ down @ pin.utils.rotate("z", rng.uniform(-np.pi, np.pi)), position)


def scene_queries(panda: PandaModel, rng: np.random.Generator, pairs: int, regrasps: int) -> list[Query]:
    """Moves between random reachable collision-free configurations, and re-grasp moves along the cable."""
    queries: list[Query] = []
    while sum(q.kind == "random" for q in queries) < pairs:
        try:
            start = solve_ik(panda, random_pose(rng), READY_CONFIGURATION, rng).q
            goal = random_pose(rng)
            solve_grasp_ik(panda, goal, start, rng)  # reachable and collision-free somewhere
        except PlanningError:
            continue
        queries.append(Query("random", start, goal))
    up = pin.SE3(np.eye(3), np.array([0.0, 0.0, -PRE_GRASP_M]))
    while sum(q.kind == "regrasp" for q in queries) < regrasps:
        try:
            start = solve_grasp_ik(panda, grasp_target(rng) * up, READY_CONFIGURATION, rng).q
            goal = grasp_target(rng) * up
            solve_grasp_ik(panda, goal, start, rng)
        except PlanningError:
            continue
        queries.append(Query("regrasp", start, goal))
    return queries


def baseline_plan(panda: PandaModel, q_start: np.ndarray, q_goal: np.ndarray, timeout_s: float) -> np.ndarray:
    """OMPL RRTConnect with coal on the meshes and OMPL's defaults (its own motion-check resolution and
    range), simplified by simplifySolution() without a time cap. Raises PlanningError when no path is found."""
    space = ob.RealVectorStateSpace(panda.dof)
    bounds = ob.RealVectorBounds(panda.dof)
    for k in range(panda.dof):
        bounds.setLow(k, float(panda.lower_limits[k]))
        bounds.setHigh(k, float(panda.upper_limits[k]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    q = np.zeros(panda.dof)

    def valid(state: ob.State) -> bool:
        q[:] = state[0 : panda.dof]
        return not panda.in_collision(q)

    setup.setStateValidityChecker(valid)
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    start, goal = space.allocState(), space.allocState()
    start[0 : panda.dof] = [float(v) for v in q_start]
    goal[0 : panda.dof] = [float(v) for v in q_goal]
    setup.setStartAndGoalStates(start, goal)
    setup.solve(timeout_s)
    if not setup.haveExactSolutionPath():
        raise PlanningError(f"the baseline found no path in {timeout_s} s")
    setup.simplifySolution()
    return np.array([list(s[0 : panda.dof]) for s in setup.getSolutionPath().getStates()], dtype=float)


def run_scene(name: str, args: argparse.Namespace, rng: np.random.Generator) -> dict[str, float | int]:
    """One scene: our planner and the baseline on the same queries; figures keyed without the scene name."""
    panda = PandaModel(load_scene(SCENE_FOLDER / f"{name}.yaml"))
    planner = JointPlanner(panda, PlannerOptions(collision_model=args.collision_model), seed=args.seed)
    queries = scene_queries(panda, rng, args.scene_pairs, args.scene_regrasps)
    total_ms, ik_ms, plan_ms, param_ms, baseline_ms = [], [], [], [], []
    planned_durations_s = []  # trajectories of the moves that needed more than a straight line
    failures: dict[str, int] = {}
    succeeded = colliding = needed_planner = baseline_failures = baseline_colliding = limit_breaks = 0
    bar = ProgressBar(f"scene {name}", len(queries))
    for k, query in enumerate(queries):
        bar.update(k)
        t0 = time.perf_counter()
        stage = "ik"
        try:
            solution = solve_grasp_ik(panda, query.goal, query.q_start, rng)
            t1 = time.perf_counter()
            stage = "plan"
            path = planner.plan(query.q_start, solution.q)
            t2 = time.perf_counter()
            stage = "time parametrisation"
            trajectory = parametrize(panda, planner, path.waypoints)
            t3 = time.perf_counter()
        except (PlanningError, TrajectoryError) as exc:
            reason = f"{query.kind} {stage}: {type(exc).__name__}"
            failures[reason] = failures.get(reason, 0) + 1
            continue
        succeeded += 1
        total_ms.append((t3 - t0) * 1e3)
        ik_ms.append((t1 - t0) * 1e3)
        plan_ms.append((t2 - t1) * 1e3)
        param_ms.append((t3 - t2) * 1e3)
        needed_planner += path.planner != "straight_line"
        if path.planner != "straight_line":
            planned_durations_s.append(trajectory.duration_s)
        colliding += not (
            panda.path_valid(path.waypoints, DENSE_CHECK_RAD)
            and panda.path_valid(trajectory.positions, DENSE_CHECK_RAD)
        )
        limit_breaks += breaks_limits(panda, trajectory)
        t4 = time.perf_counter()
        try:
            baseline = baseline_plan(panda, query.q_start, solution.q, args.baseline_timeout_s)
        except PlanningError:
            baseline_failures += 1
            continue
        baseline_ms.append((time.perf_counter() - t4) * 1e3)
        baseline_colliding += not panda.path_valid(baseline, DENSE_CHECK_RAD)
    bar.update(len(queries))
    median_plan = float(np.median(plan_ms)) if plan_ms else float("nan")
    median_baseline = float(np.median(baseline_ms)) if baseline_ms else float("nan")
    return {
        "queries": len(queries),
        "success_rate": succeeded / len(queries),
        "colliding_paths": colliding,
        "paths_breaking_limits": limit_breaks,
        "needed_planner": needed_planner,
        "total_ms_median": round(float(np.median(total_ms)), 3) if total_ms else float("nan"),
        "total_ms_p95": round(float(np.percentile(total_ms, 95)), 3) if total_ms else float("nan"),
        "ik_ms_median": round(float(np.median(ik_ms)), 3) if ik_ms else float("nan"),
        "plan_ms_median": round(median_plan, 3),
        "plan_ms_p95": round(float(np.percentile(plan_ms, 95)), 3) if plan_ms else float("nan"),
        "time_parametrisation_ms_median": round(float(np.median(param_ms)), 3) if param_ms else float("nan"),
        "failures": failures,  # type: ignore[dict-item]
        "baseline_ms_median": round(median_baseline, 3),
        "baseline_failures": baseline_failures,
        "baseline_colliding_paths": baseline_colliding,
        "speedup_vs_baseline": round(median_baseline / median_plan, 2),
        "planned_trajectory_s_mean": round(float(np.mean(planned_durations_s)), 3) if planned_durations_s else 0.0,
        "_planned_trajectory_s": planned_durations_s,  # type: ignore[dict-item]
        "_total_ms": total_ms,  # type: ignore[dict-item]
        "_plan_ms": plan_ms,  # type: ignore[dict-item]
        "_baseline_ms": baseline_ms,  # type: ignore[dict-item]
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--targets", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--planner", default="RRTConnect")
    parser.add_argument("--hard-moves", type=int, default=20, help="moves around a support, which need the planner")
    parser.add_argument("--collision-model", choices=COLLISION_MODELS, default="spheres")
    parser.add_argument("--scenes", nargs="*", default=list(SCENES), choices=SCENES, help="none: skip them")
    parser.add_argument("--scene-pairs", type=int, default=30, help="random moves per scene")
    parser.add_argument("--scene-regrasps", type=int, default=10, help="re-grasp moves per scene")
    parser.add_argument("--baseline-timeout-s", type=float, default=5.0)
    args = parser.parse_args()

    panda = PandaModel(load_scene())
    planner = JointPlanner(
        panda, PlannerOptions(planner=args.planner, collision_model=args.collision_model), seed=args.seed
    )
    rng = np.random.default_rng(args.seed)
    check = 0.005
    ik_ok = plan_ok = colliding = limit_breaks = approach_ok = 0
    total_ms, ik_ms, plan_ms, param_ms, approach_ms, lengths, durations = [], [], [], [], [], [], []
    planners: dict[str, int] = {}
    q_current = READY_CONFIGURATION.copy()
    bar = ProgressBar("grasp targets", args.targets)
    for k in range(args.targets):
        bar.update(k)
        grasp = grasp_target(rng)
        pre_grasp = grasp * pin.SE3(np.eye(3), np.array([0.0, 0.0, -PRE_GRASP_M]))
        t0 = time.perf_counter()
        try:
            solution = solve_grasp_ik(panda, pre_grasp, q_current, rng)
        except PlanningError:
            continue
        t1 = time.perf_counter()
        ik_ok += 1
        try:
            path = planner.plan(q_current, solution.q)
        except PlanningError:
            continue
        t2 = time.perf_counter()
        trajectory = parametrize(panda, planner, path.waypoints)
        t3 = time.perf_counter()
        plan_ok += 1
        ik_ms.append((t1 - t0) * 1e3)
        plan_ms.append((t2 - t1) * 1e3)
        param_ms.append((t3 - t2) * 1e3)
        total_ms.append((t3 - t0) * 1e3)
        lengths.append(path.length_rad)
        durations.append(trajectory.duration_s)
        planners[path.planner] = planners.get(path.planner, 0) + 1
        colliding += not panda.path_valid(path.waypoints, check)
        limit_breaks += breaks_limits(panda, trajectory)
        twin = grasp * pin.SE3(pin.utils.rotate("z", np.pi), np.zeros(3)) if solution.flipped else grasp
        t4 = time.perf_counter()
        try:
            cartesian_segment(panda, solution.q, twin)
            approach_ok += 1
        except PlanningError:
            pass
        approach_ms.append((time.perf_counter() - t4) * 1e3)
        q_current = solution.q

    # Moves that need the planner: low on one side of a support to low on the other.
    ompl_ms, ompl_ok, ompl_colliding, ompl_tries = [], 0, 0, 0
    ompl_failures: list[str] = []
    down_along_y = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    bar.update(args.targets)
    bar = ProgressBar("moves around a support", args.hard_moves)
    for k in range(args.hard_moves):
        bar.update(k)
        side = rng.choice([-1.0, 1.0])
        y_in, y_out = side * (0.17 + rng.uniform(0, 0.02)), side * (0.33 + rng.uniform(0, 0.02))
        z = rng.uniform(0.10, 0.16)
        try:
            q_a = solve_grasp_ik(panda, pin.SE3(down_along_y, np.array([0.55, y_in, z])), READY_CONFIGURATION, rng).q
            q_b = solve_grasp_ik(panda, pin.SE3(down_along_y, np.array([0.55, y_out, z])), q_a, rng).q
        except PlanningError:
            continue
        if panda.segment_valid(q_a, q_b, check):
            continue  # not a hard case after all
        ompl_tries += 1
        t0 = time.perf_counter()
        try:
            path = planner.plan(q_a, q_b)
        except PlanningError as exc:
            ompl_failures.append(type(exc).__name__ + ": " + str(exc))
            continue
        ompl_ms.append((time.perf_counter() - t0) * 1e3)
        ompl_ok += 1
        ompl_colliding += not panda.path_valid(path.waypoints, check)

    bar.update(args.hard_moves)
    scenes = {name: run_scene(name, args, rng) for name in args.scenes}
    n = args.targets
    figures = {
        "targets": n,
        "ik_success_rate": ik_ok / n,
        "plan_success_rate": plan_ok / max(ik_ok, 1),
        "colliding_paths": colliding,
        "paths_breaking_limits": limit_breaks,
        "total_ms_median": round(float(np.median(total_ms)), 3),
        "total_ms_p95": round(float(np.percentile(total_ms, 95)), 3),
        "ik_ms_median": round(float(np.median(ik_ms)), 3),
        "plan_ms_median": round(float(np.median(plan_ms)), 3),
        "plan_ms_p95": round(float(np.percentile(plan_ms, 95)), 3),
        "time_parametrisation_ms_median": round(float(np.median(param_ms)), 3),
        "path_length_rad_median": round(float(np.median(lengths)), 3),
        "trajectory_duration_s_median": round(float(np.median(durations)), 3),
        "planners_used": planners,
        "approach_success_rate": approach_ok / max(plan_ok, 1),
        "approach_ms_median": round(float(np.median(approach_ms)), 3),
        "hard_moves": ompl_tries,
        "hard_plan_success_rate": ompl_ok / max(ompl_tries, 1),
        "hard_colliding_paths": ompl_colliding,
        "hard_plan_failures": ompl_failures,
        "fine_replans": planner.fine_replans,
        "hard_plan_ms_median": round(float(np.median(ompl_ms)), 3) if ompl_ms else None,
        "hard_plan_ms_p95": round(float(np.percentile(ompl_ms, 95)), 3) if ompl_ms else None,
        "collision_model": args.collision_model,
        "machine": f"{platform.machine()} {platform.python_version()}",
    }
    if scenes:
        every = {
            key: [value for s in scenes.values() for value in s[key]]  # type: ignore[attr-defined]
            for key in ("_total_ms", "_plan_ms", "_baseline_ms", "_planned_trajectory_s")
        }
        queries = sum(int(s["queries"]) for s in scenes.values())
        figures["scene_success_rate"] = round(
            sum(float(s["success_rate"]) * int(s["queries"]) for s in scenes.values()) / queries, 4
        )
        figures["scene_colliding_paths"] = sum(int(s["colliding_paths"]) for s in scenes.values())
        figures["scene_paths_breaking_limits"] = sum(int(s["paths_breaking_limits"]) for s in scenes.values())
        figures["scene_needed_planner"] = sum(int(s["needed_planner"]) for s in scenes.values())
        figures["scene_failures"] = [
            f"{name}: {reason} x{count}" for name, s in scenes.items() for reason, count in s["failures"].items()
        ]  # type: ignore[union-attr]
        figures["scene_total_ms_median"] = round(float(np.median(every["_total_ms"])), 3)
        figures["scene_total_ms_p95"] = round(float(np.percentile(every["_total_ms"], 95)), 3)
        figures["scene_plan_ms_median"] = round(float(np.median(every["_plan_ms"])), 3)
        # Path quality beside the speed: the mean duration of the trajectories that needed the planner (s).
        figures["scene_planned_trajectory_s_mean"] = round(float(np.mean(every["_planned_trajectory_s"])), 3)
        figures["baseline_ms_median"] = round(float(np.median(every["_baseline_ms"])), 3)
        figures["baseline_colliding_paths"] = sum(int(s["baseline_colliding_paths"]) for s in scenes.values())
        figures["speedup_vs_baseline"] = round(figures["baseline_ms_median"] / figures["scene_plan_ms_median"], 2)
        for name, scene in scenes.items():
            for key, value in scene.items():
                if not key.startswith("_") and key != "failures":
                    figures[
                        f"scene_{key}_{name}"
                        if not key.startswith("baseline") and key != "speedup_vs_baseline"
                        else f"{key}_{name}"
                    ] = value
    print(f"Panda grasp planning, {n} targets along the hanging cable ({args.planner})")
    print(f"  IK success {ik_ok}/{n}, planning success {plan_ok}/{ik_ok}, colliding paths {colliding} (0.005 rad)")
    print(
        f"  IK + plan + simplify + time parametrisation: median {figures['total_ms_median']} ms, "
        f"p95 {figures['total_ms_p95']} ms (IK {figures['ik_ms_median']}, plan {figures['plan_ms_median']}, "
        f"parametrisation {figures['time_parametrisation_ms_median']} ms medians)"
    )
    print(f"  planners used: {planners}; median path {figures['path_length_rad_median']} rad")
    print(f"  Cartesian approach (8 cm): {approach_ok}/{plan_ok} ok, median {figures['approach_ms_median']} ms")
    print(
        f"  around a support ({args.planner} needed): {ompl_ok}/{ompl_tries} planned, {ompl_colliding} colliding, "
        f"median {figures['hard_plan_ms_median']} ms incl. simplification"
    )
    for name, scene in scenes.items():
        print(
            f"  scene {name}: {scene['success_rate']:.0%} of {scene['queries']} planned "
            f"({scene['needed_planner']} needed more than a straight line), {scene['colliding_paths']} colliding; "
            f"IK + plan + parametrisation median {scene['total_ms_median']} ms, p95 {scene['total_ms_p95']} ms; "
            f"(IK {scene['ik_ms_median']}, plan {scene['plan_ms_median']}, parametrisation "
            f"{scene['time_parametrisation_ms_median']} ms medians); the baseline's planning "
            f"{scene['baseline_ms_median']} ms ({scene['speedup_vs_baseline']}x ours), "
            f"{scene['baseline_colliding_paths']} of its paths colliding; failures {scene['failures'] or 'none'}"
        )
    if scenes:
        print(
            f"  all scenes: success {figures['scene_success_rate']:.1%}, {figures['scene_colliding_paths']} colliding, "
            f"median {figures['scene_total_ms_median']} ms, p95 {figures['scene_total_ms_p95']} ms, "
            f"{figures['speedup_vs_baseline']}x the baseline's planning ({figures['baseline_ms_median']} ms median)"
        )
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
