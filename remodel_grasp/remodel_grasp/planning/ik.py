"""Inverse kinematics of the Panda's TCP: damped least squares with joint limits and restarts.

The first attempt starts from the current configuration, so the solution it
finds is the one nearest to where the arm is; random restarts follow only when
that fails. Only collision-free solutions are returned. A parallel gripper
grasps the same way when turned by pi about its approach axis (the fingers
swap), so :func:`solve_grasp_ik` tries both and keeps the one closer to the
current configuration: both from the current configuration first (the twin's
seed has the flange turned by pi, which is that twin's nearest solution when the
last joint allows it), and random restarts, alternating the two, only when
neither converges there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from remodel_common.compiled import compiled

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
    # An attempt stops when its error has not fallen below stall_ratio of what it was stall_iterations ago.
    stall_iterations: int = 10
    stall_ratio: float = 0.9


@dataclass(frozen=True)
class IKSolution:
    q: FloatArray  # joint positions, rad
    iterations: int
    restarts: int  # random restarts used (0: converged from the seed)
    flipped: bool = False  # the solution reaches the pose turned by pi about the approach axis


@compiled
def _damped_step(
    jacobian: FloatArray,
    error: FloatArray,
    damping: float,
    max_step_rad: float,
    q: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
) -> None:
    """``q`` moved (in place) by the damped least-squares step J^T (J J^T + damping I)^-1 error, its largest
    joint motion capped at ``max_step_rad``, clipped to the limits. One compiled call: numpy's overhead on
    6 x 6 arrays was most of an iteration's time."""
    rows, dof = jacobian.shape
    # J J^T + damping I is symmetric positive definite: Cholesky, by hand (numba's LAPACK binding costs a
    # third of a second to load in every process).
    chol = np.zeros((rows, rows))
    for i in range(rows):
        for k in range(i + 1):
            total = damping if i == k else 0.0
            for j in range(dof):
                total += jacobian[i, j] * jacobian[k, j]
            for m in range(k):
                total -= chol[i, m] * chol[k, m]
            chol[i, k] = math.sqrt(total) if i == k else total / chol[k, k]
    y = np.empty(rows)
    for i in range(rows):  # L y = error, then L^T x = y
        total = error[i]
        for m in range(i):
            total -= chol[i, m] * y[m]
        y[i] = total / chol[i, i]
    for i in range(rows - 1, -1, -1):
        total = y[i]
        for m in range(i + 1, rows):
            total -= chol[m, i] * y[m]
        y[i] = total / chol[i, i]
    dq = np.zeros(dof)
    for j in range(dof):
        for i in range(rows):
            dq[j] += jacobian[i, j] * y[i]
    largest = np.max(np.abs(dq))
    scale = max_step_rad / largest if largest > max_step_rad else 1.0
    for j in range(dof):
        q[j] = min(max(q[j] + dq[j] * scale, lower[j]), upper[j])


def _converge(
    panda: PandaModel, target: pin.SE3, q0: FloatArray, options: IKOptions
) -> tuple[FloatArray, int, float, float]:
    """Damped least squares from ``q0``; returns (q, iterations, position error m, rotation error rad)."""
    model, data = panda.model, panda.data
    lower = panda.lower_limits + options.limit_margin_rad
    upper = panda.upper_limits - options.limit_margin_rad
    q = np.clip(q0, lower, upper)
    err_p = err_r = np.inf
    window = options.stall_iterations
    history = np.full(options.max_iterations + 1, np.inf)
    frame = panda.tcp_frame_id
    for iteration in range(1, options.max_iterations + 1):
        pin.framesForwardKinematics(model, data, q)
        error = pin.log6(data.oMf[frame].actInv(target)).vector  # in the TCP frame
        err_p, err_r = math.hypot(*error[:3]), math.hypot(*error[3:])
        if err_p < options.position_tolerance_m and err_r < options.rotation_tolerance_rad:
            return q, iteration, err_p, err_r
        # Stalled (pressed against a joint limit, or circling): a restart does better than more steps.
        history[iteration] = err_p + 0.1 * err_r
        if iteration > window and history[iteration] > options.stall_ratio * history[iteration - window]:
            return q, iteration, err_p, err_r
        jacobian = pin.computeFrameJacobian(model, data, q, frame, pin.ReferenceFrame.LOCAL)
        _damped_step(jacobian, error, options.damping, options.max_step_rad, q, lower, upper)
    return q, options.max_iterations, err_p, err_r


def _twin_seed(panda: PandaModel, q_current: FloatArray) -> FloatArray:
    """``q_current`` with the last joint turned by pi (the flange, hence the hand) where its limits allow."""
    seed = np.array(q_current, dtype=float)
    for turn in (np.pi, -np.pi):
        if panda.lower_limits[-1] <= seed[-1] + turn <= panda.upper_limits[-1]:
            seed[-1] += turn
            break
    return seed


def _solve(
    panda: PandaModel,
    goals: list[tuple[pin.SE3, FloatArray, bool]],
    q_current: FloatArray,
    rng: np.random.Generator,
    options: IKOptions,
) -> IKSolution:
    """The collision-free solution nearest ``q_current`` over ``goals`` (pose, seed, flipped): each goal from
    its seed first; then random restarts, every goal from each restart seed, until one attempt succeeds."""
    best_p = best_r = np.inf
    collisions: list[tuple[str, str]] = []
    total_iterations = 0
    for attempt in range(options.restarts + 1):
        random_seed = panda.random_configuration(rng) if attempt > 0 else None
        found: list[IKSolution] = []
        for pose, seed, flipped in goals:
            q, iterations, err_p, err_r = _converge(panda, pose, seed if random_seed is None else random_seed, options)
            total_iterations += iterations
            if err_p < options.position_tolerance_m and err_r < options.rotation_tolerance_rad:
                if not panda.in_collision(q):
                    found.append(IKSolution(q, total_iterations, attempt, flipped))
                elif not collisions:
                    collisions = panda.colliding_pairs(q)
            elif err_p + 0.1 * err_r < best_p + 0.1 * best_r:
                best_p, best_r = err_p, err_r
        if found:
            return min(found, key=lambda s: float(np.max(np.abs(s.q - q_current))))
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
    q_current = np.asarray(q_current, dtype=float)
    return _solve(panda, [(target, q_current, False)], q_current, rng, options)


def solve_grasp_ik(
    panda: PandaModel,
    target: pin.SE3,
    q_current: FloatArray,
    rng: np.random.Generator,
    options: IKOptions = IKOptions(),
) -> IKSolution:
    """As :func:`solve_ik`, trying the grasp and its twin turned by pi about the approach axis.

    Keeps the solution with the smaller largest joint motion from ``q_current`` among those of the
    first attempt that succeeds (module docstring); raises as :func:`solve_ik` if all fail.
    """
    q_current = np.asarray(q_current, dtype=float)
    goals = [(target, q_current, False), (target * FLIP_ABOUT_APPROACH, _twin_seed(panda, q_current), True)]
    return _solve(panda, goals, q_current, rng, options)
