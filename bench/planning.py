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
line cannot do, time the OMPL planner itself. Every returned path is
re-checked at 0.005 rad.

Prints a summary, then one JSON line.   python bench/planning.py [--targets 100]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import pinocchio as pin
from remodel_common.progress import ProgressBar
from remodel_grasp.errors import PlanningError
from remodel_grasp.planning.ik import solve_grasp_ik
from remodel_grasp.planning.panda_model import ARM_JOINTS, READY_CONFIGURATION, PandaModel, load_scene
from remodel_grasp.planning.planner import JointPlanner, PlannerOptions, cartesian_segment
from remodel_grasp.planning.trajectory import (
    PANDA_JERK_LIMITS_RAD_S3,
    SmoothingOptions,
    check_limits,
    jerk_limited_parametrize,
)

CABLE_END_A = np.array([0.55, -0.23, 0.40])
CABLE_END_B = np.array([0.55, 0.23, 0.40])
SAG_M = 0.05
PRE_GRASP_M = 0.08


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--targets", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--planner", default="RRTConnect")
    parser.add_argument("--hard-moves", type=int, default=20, help="moves around a support, which need the planner")
    args = parser.parse_args()

    panda = PandaModel(load_scene())
    planner = JointPlanner(panda, PlannerOptions(planner=args.planner), seed=args.seed)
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
        # As the coordinator sends them: jerk-limited within Franka's limits (issue 17).
        trajectory = jerk_limited_parametrize(
            path.waypoints,
            ARM_JOINTS,
            panda.velocity_limits,
            panda.acceleration_limits,
            options=SmoothingOptions(velocity_scale=0.5, acceleration_scale=0.5),
            is_path_valid=panda.path_valid,
        )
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
        limit_breaks += bool(
            check_limits(
                trajectory,
                panda.lower_limits,
                panda.upper_limits,
                panda.velocity_limits,
                panda.acceleration_limits,
                jerk_limits=PANDA_JERK_LIMITS_RAD_S3,
            )
        )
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
        "machine": f"{platform.machine()} {platform.python_version()}",
    }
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
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
