"""Inverse kinematics of the Panda's TCP: damped least squares with joint limits and restarts.

The first attempt starts from the current configuration, so the solution it
finds is the one nearest to where the arm is; random restarts follow only when
that fails. Only collision-free solutions are returned. A parallel gripper
grasps the same way when turned by pi about its approach axis (the fingers
swap), so :func:`solve_grasp_ik` tries both and keeps the one closer to the
current configuration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from remodel_grasp.errors import NoCollisionFreeIKError, UnreachablePoseError

from .panda_model import PandaModel

FloatArray = npt.NDArray[np.float64]
# Turn by pi about the TCP's z (approach) axis: the same grasp with the fingers swapped.
FLIP_ABOUT_APPROACH = pin.SE3(pin.utils.rotate("z", np.pi), np.zeros(3))


@dataclass(frozen=True)
class IKOptions:
    """Tolerances and budget of :func:`solve_ik`."""

    position_tolerance_m: float = 1e-4
    rotation_tolerance_rad: float = 1e-3
    max_iterations: int = 100
    restarts: int = 30
    damping: float = 1e-4  # lambda^2 of the damped pseudo-inverse
    max_step_rad: float = 0.4  # per iteration, per joint: keeps the linearisation honest
    limit_margin_rad: float = 1e-3


@dataclass(frozen=True)
class IKSolution:
    q: FloatArray  # joint positions, rad
    iterations: int
    restarts: int  # random restarts used (0: converged from the seed)
    flipped: bool = False  # the solution reaches the pose turned by pi about the approach axis


def _converge(
    panda: PandaModel, target: pin.SE3, q0: FloatArray, options: IKOptions
) -> tuple[FloatArray, int, float, float]:
    """Damped least squares from ``q0``; returns (q, iterations, position error m, rotation error rad)."""
    model, data = panda.model, panda.data
    lower = panda.lower_limits + options.limit_margin_rad
    upper = panda.upper_limits - options.limit_margin_rad
    q = np.clip(q0, lower, upper)
    err_p = err_r = np.inf
    for iteration in range(1, options.max_iterations + 1):
        pin.framesForwardKinematics(model, data, q)
        error = pin.log6(data.oMf[panda.tcp_frame_id].actInv(target)).vector  # in the TCP frame
        err_p, err_r = float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))
        if err_p < options.position_tolerance_m and err_r < options.rotation_tolerance_rad:
            return q, iteration, err_p, err_r
        jacobian = pin.computeFrameJacobian(model, data, q, panda.tcp_frame_id, pin.ReferenceFrame.LOCAL)
        jj = jacobian @ jacobian.T
        jj[np.diag_indices_from(jj)] += options.damping
        dq = jacobian.T @ np.linalg.solve(jj, error)
        largest = np.max(np.abs(dq))
        if largest > options.max_step_rad:
            dq *= options.max_step_rad / largest
        q = np.clip(q + dq, lower, upper)
    return q, options.max_iterations, err_p, err_r


def solve_ik(
    panda: PandaModel,
    target: pin.SE3,
    q_current: FloatArray,
    rng: np.random.Generator,
    options: IKOptions = IKOptions(),
) -> IKSolution:
    """A collision-free configuration putting the TCP at ``target`` (transform_tcp_to_world).

    Raises UnreachablePoseError when no attempt converges, NoCollisionFreeIKError when every
    converged solution collides.
    """
    best_p = best_r = np.inf
    collisions: list[tuple[str, str]] = []
    seeds = [np.asarray(q_current, dtype=float)]
    total_iterations = 0
    for attempt in range(options.restarts + 1):
        seed = seeds[0] if attempt == 0 else panda.random_configuration(rng)
        q, iterations, err_p, err_r = _converge(panda, target, seed, options)
        total_iterations += iterations
        if err_p < options.position_tolerance_m and err_r < options.rotation_tolerance_rad:
            if not panda.in_collision(q):
                return IKSolution(q, total_iterations, attempt)
            if not collisions:
                collisions = panda.colliding_pairs(q)
        elif err_p + 0.1 * err_r < best_p + 0.1 * best_r:
            best_p, best_r = err_p, err_r
    if collisions:
        raise NoCollisionFreeIKError(
            f"the pose is reachable but every solution found collides ({', '.join('-'.join(p) for p in collisions)})",
            collisions,
        )
    raise UnreachablePoseError(
        f"no joint configuration reaches the pose (best miss {best_p * 1e3:.1f} mm, {np.degrees(best_r):.1f} deg "
        f"after {options.restarts + 1} attempts): it is out of reach or past the joint limits",
        best_p,
        best_r,
    )


def solve_grasp_ik(
    panda: PandaModel,
    target: pin.SE3,
    q_current: FloatArray,
    rng: np.random.Generator,
    options: IKOptions = IKOptions(),
) -> IKSolution:
    """As :func:`solve_ik`, trying the grasp and its twin turned by pi about the approach axis.

    Keeps the solution with the smaller largest joint motion from ``q_current``; raises only if
    both fail (the first failure's error).
    """
    solutions: list[IKSolution] = []
    failures: list[Exception] = []
    for flipped, pose in ((False, target), (True, target * FLIP_ABOUT_APPROACH)):
        try:
            solution = solve_ik(panda, pose, q_current, rng, options)
        except (UnreachablePoseError, NoCollisionFreeIKError) as exc:
            failures.append(exc)
            continue
        solutions.append(IKSolution(solution.q, solution.iterations, solution.restarts, flipped))
    if not solutions:
        raise failures[0]
    return min(solutions, key=lambda s: float(np.max(np.abs(s.q - q_current))))
