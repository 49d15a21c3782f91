"""A sphere model of the Panda and its cell, checked by compiled kernels: collision checks in microseconds.

The coal check of :class:`~remodel_grasp.planning.panda_model.PandaModel` on the meshes' convex hulls
costs about 25 microseconds a configuration, so a planner that checks every 0.005 rad spends its time
there. This model replaces each robot body by spheres that contain it, fitted once to points sampled
densely over the body's own hull (no hand-written sphere table: the spheres follow whatever URDF
``PandaModel`` loaded), and the scene by its boxes and cylinders. A configuration costs a few
microseconds, and a whole segment is checked in one call into compiled code.

**Why a segment check is continuous, not only at its samples.** Every sphere is the body's own
cover grown by ``padding_m``; a segment is sampled so finely that no point of the robot moves more
than ``padding_m`` between two samples (bounded by :attr:`SphereModel.reach_m`, each joint's
farthest distal point). If no grown sphere touches anything at the samples, the bodies themselves
touch nothing anywhere between them. The meshes stay the final word: :class:`SpherePlanner` checks
its returned path against them too.

The pairs checked are exactly those of ``PandaModel``: the SRDF's self-collision filter and each
scene object's ``touches`` carry over.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import numpy.typing as npt
from remodel_common.compiled import compiled, compiled_inline
from remodel_common.errors import ConfigurationError
from scipy.cluster.vq import kmeans2
from scipy.spatial import ConvexHull

from .panda_model import PandaModel

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

SHAPE_BOX = 0
SHAPE_CYLINDER = 1
# Probes inside a segment before it is walked: one per this much joint motion, at most seven.
_PROBE_SPACING_RAD = 0.15
_PROBE_FRACTIONS = (0.5, 0.25, 0.75, 0.125, 0.375, 0.625, 0.875)


@dataclass(frozen=True)
class SphereOptions:
    """How the sphere model is fitted."""

    padding_m: float = 0.01  # grown beyond the body's cover: the least step of a walk where they touch nothing
    sample_spacing_m: float = 0.004  # points on each body's hull the spheres must contain
    spheres_per_link: int = 10  # per arm link and the hand (meshes)
    spheres_per_box: int = 2  # per box of the fingers
    # Where the meshes decide, nearer than this counts as a collision: paths keep clear of everything
    # (and a walk creeping along an obstacle stops early). A planner may lower it for an end that is nearer.
    min_clearance_m: float = 0.005

    def validated(self) -> SphereOptions:
        for name in ("padding_m", "sample_spacing_m", "min_clearance_m"):
            if getattr(self, name) <= 0.0:
                raise ConfigurationError(name, f"{getattr(self, name)} must be positive")
        for name in ("spheres_per_link", "spheres_per_box"):
            if getattr(self, name) < 1:
                raise ConfigurationError(name, f"{getattr(self, name)} must be at least 1")
        return self


def _triangle_samples(a: FloatArray, b: FloatArray, c: FloatArray, spacing_m: float) -> FloatArray:
    """Points on the triangle abc (m) no farther apart than about ``spacing_m``."""
    longest = max(np.linalg.norm(b - a), np.linalg.norm(c - a), np.linalg.norm(c - b))
    n = max(int(np.ceil(longest / spacing_m)), 1)
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    u, v = i[keep] / n, j[keep] / n
    return a + np.outer(u, b - a) + np.outer(v, c - a)


def hull_surface_samples(geometry: coal.CollisionGeometry, spacing_m: float) -> FloatArray:
    """Points (body frame, m) covering the surface of a coal Convex or Box at ``spacing_m``."""
    if isinstance(geometry, coal.Box):
        h = np.asarray(geometry.halfSide, dtype=float)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float) * h
    elif isinstance(geometry, coal.ConvexBase):
        corners = np.asarray(geometry.points(), dtype=float)
    else:
        raise ConfigurationError("collision_geometry", f"{type(geometry).__name__} has no sphere fit (Convex or Box)")
    hull = ConvexHull(corners)
    points = [corners]
    for simplex in hull.simplices:
        a, b, c = corners[simplex]
        points.append(_triangle_samples(a, b, c, spacing_m))
    return np.concatenate(points)


def fit_spheres(surface: FloatArray, count: int, options: SphereOptions) -> tuple[FloatArray, FloatArray]:
    """``count`` spheres (centres (k, 3), radii (k,), m) whose union holds every surface point, grown.

    The body's inside (its convex hull, on a grid) is cut into ``count`` compact cells by k-means
    (seeded: the same spheres every time); each surface point belongs to the nearest cell centre, and
    each sphere reaches the farthest of its points plus the sample spacing (the gaps between samples)
    and the padding. Cells through the whole body keep the spheres close to its cross-section.
    """
    hull = ConvexHull(surface)
    low, high = surface.min(axis=0), surface.max(axis=0)
    step = max(float(np.max(high - low)) / 25.0, 1e-3)
    axes = [np.arange(a + step / 2.0, b, step) for a, b in zip(low, high, strict=True)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = grid[np.all(grid @ hull.equations[:, :3].T + hull.equations[:, 3] <= 0.0, axis=1)]
    if len(inside) < count:
        inside = surface
    centres, _ = kmeans2(inside, min(count, len(inside)), minit="++", seed=np.random.default_rng(0))
    nearest = np.argmin(np.linalg.norm(surface[:, None, :] - centres[None, :, :], axis=2), axis=1)
    kept, radii = [], []
    for k in range(len(centres)):
        members = surface[nearest == k]
        if len(members):
            kept.append(centres[k])
            radii.append(float(np.max(np.linalg.norm(members - centres[k], axis=1))))
    grow = options.sample_spacing_m + options.padding_m
    return np.array(kept), np.array(radii) + grow


@compiled
def _forward(
    q: FloatArray,
    joint_rotations: FloatArray,
    joint_translations: FloatArray,
    rotations: FloatArray,
    origins: FloatArray,
) -> None:
    """World rotation and origin of each joint frame at ``q`` (every joint revolute about its z-axis).

    Indexed element by element throughout: a row view (``rotations[j]``) in a compiled loop costs more
    than the arithmetic around it."""
    placed = np.empty((3, 3))
    for j in range(q.shape[0]):
        for r in range(3):
            if j == 0:  # the base frame is the world
                origins[j, r] = joint_translations[j, r]
                for col in range(3):
                    placed[r, col] = joint_rotations[j, r, col]
                continue
            moved = origins[j - 1, r]
            for m in range(3):
                moved += rotations[j - 1, r, m] * joint_translations[j, m]
            origins[j, r] = moved
            for col in range(3):
                total = 0.0
                for m in range(3):
                    total += rotations[j - 1, r, m] * joint_rotations[j, m, col]
                placed[r, col] = total
        c, s = np.cos(q[j]), np.sin(q[j])
        for r in range(3):
            rotations[j, r, 0] = placed[r, 0] * c + placed[r, 1] * s
            rotations[j, r, 1] = -placed[r, 0] * s + placed[r, 1] * c
            rotations[j, r, 2] = placed[r, 2]


@compiled_inline
def _place(
    joint: int, local: FloatArray, row: int, rotations: FloatArray, origins: FloatArray, out: FloatArray, out_row: int
) -> None:
    """World position (``out[out_row]``) of the point ``local[row]`` given in a joint frame (joint -1: the
    fixed base, already world)."""
    x, y, z = local[row, 0], local[row, 1], local[row, 2]
    if joint < 0:
        out[out_row, 0], out[out_row, 1], out[out_row, 2] = x, y, z
        return
    for r in range(3):
        out[out_row, r] = (
            origins[joint, r] + rotations[joint, r, 0] * x + rotations[joint, r, 1] * y + rotations[joint, r, 2] * z
        )


@compiled_inline
def _obstacle_gap(
    points: FloatArray,
    row: int,
    radius: float,
    o: int,
    shape: IntArray,
    rotation: FloatArray,
    translation: FloatArray,
    size: FloatArray,
) -> float:
    """Distance (m) from the sphere at ``points[row]`` to obstacle ``o``, a box (size: half extents) or a
    z-axis cylinder (size: radius, half length); negative only if it reaches inside (then the depth is not
    exact, only its sign)."""
    x = points[row, 0] - translation[o, 0]
    y = points[row, 1] - translation[o, 1]
    z = points[row, 2] - translation[o, 2]
    lx = rotation[o, 0, 0] * x + rotation[o, 1, 0] * y + rotation[o, 2, 0] * z  # rotation.T @ offset
    ly = rotation[o, 0, 1] * x + rotation[o, 1, 1] * y + rotation[o, 2, 1] * z
    lz = rotation[o, 0, 2] * x + rotation[o, 1, 2] * y + rotation[o, 2, 2] * z
    d2 = 0.0
    if shape[o] == 0:
        ex, ey, ez = abs(lx) - size[o, 0], abs(ly) - size[o, 1], abs(lz) - size[o, 2]
        if ex > 0.0:
            d2 += ex * ex
        if ey > 0.0:
            d2 += ey * ey
        if ez > 0.0:
            d2 += ez * ez
    else:
        radial = np.sqrt(lx * lx + ly * ly) - size[o, 0]
        axial = abs(lz) - size[o, 1]
        if radial > 0.0:
            d2 += radial * radial
        if axial > 0.0:
            d2 += axial * axial
    return float(np.sqrt(d2)) - radius


@compiled
def _safe_motion(
    q: FloatArray,
    padding: float,
    joint_rotations: FloatArray,
    joint_translations: FloatArray,
    body_joint: IntArray,
    body_centre: FloatArray,
    body_radius: FloatArray,
    body_first_sphere: IntArray,
    sphere_local: FloatArray,
    sphere_radius: FloatArray,
    body_pairs: IntArray,
    body_pair_id: IntArray,
    obstacle_pairs: IntArray,
    obstacle_pair_id: IntArray,
    obstacle_shape: IntArray,
    obstacle_rotation: FloatArray,
    obstacle_translation: FloatArray,
    obstacle_size: FloatArray,
    work: FloatArray,
    rotations: FloatArray,
    origins: FloatArray,
    bounds: FloatArray,
    touching: IntArray,
    cap_m: float,
) -> tuple[float, int]:
    """How far (m) every robot point may move from ``q`` before a pair whose spheres are apart can touch,
    and how many pairs' spheres touch already: their collision-pair ids are written to ``touching``. Pairs
    that could only allow more than ``cap_m`` (the motion left to walk) are not looked at closely.

    The bodies are the spheres shrunk by ``padding``: against a fixed obstacle a point may move the
    gap plus the padding; two moving bodies close their gap at most twice as fast. Bounding spheres
    give a lower bound of a pair's gap, which is all a safe motion needs.
    """
    _forward(q, joint_rotations, joint_translations, rotations, origins)
    bodies = body_joint.shape[0]
    for b in range(bodies):  # every centre up front: cheaper than deciding which are needed
        _place(body_joint[b], body_centre, b, rotations, origins, work, b)
        for k in range(body_first_sphere[b], body_first_sphere[b + 1]):
            _place(body_joint[b], sphere_local, k, rotations, origins, work, bodies + k)
    # Every pair's lower bound from the bounding spheres first; then the closest pair exactly, so that the
    # safe motion is small from the start and most pairs need no closer look.
    n_obstacle = obstacle_pairs.shape[0]
    closest, closest_bound = -1, cap_m
    for p in range(n_obstacle + body_pairs.shape[0]):
        if p < n_obstacle:
            b, o = obstacle_pairs[p, 0], obstacle_pairs[p, 1]
            gap = _obstacle_gap(work, b, body_radius[b], o, obstacle_shape, obstacle_rotation, obstacle_translation,
                                obstacle_size)  # fmt: skip
            bounds[p] = gap + padding
        else:
            a, b = body_pairs[p - n_obstacle, 0], body_pairs[p - n_obstacle, 1]
            d0, d1, d2 = work[a, 0] - work[b, 0], work[a, 1] - work[b, 1], work[a, 2] - work[b, 2]
            gap = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - body_radius[a] - body_radius[b]
            bounds[p] = (gap + 2.0 * padding) / 2.0
        if bounds[p] < closest_bound:
            closest, closest_bound = p, bounds[p]
    safe = cap_m
    count = 0
    for sweep in range(2):
        for p in range(n_obstacle + body_pairs.shape[0]):
            if (sweep == 0 and p != closest) or (sweep == 1 and p == closest) or bounds[p] >= safe:
                continue
            pair_safe = 1e9
            hit = False
            if p < n_obstacle:
                b, o = obstacle_pairs[p, 0], obstacle_pairs[p, 1]
                for k in range(body_first_sphere[b], body_first_sphere[b + 1]):
                    gap = _obstacle_gap(work, bodies + k, sphere_radius[k], o, obstacle_shape, obstacle_rotation,
                                        obstacle_translation, obstacle_size)  # fmt: skip
                    if gap < 0.0:
                        hit = True
                        break
                    pair_safe = min(pair_safe, gap + padding)
            else:
                a, b = body_pairs[p - n_obstacle, 0], body_pairs[p - n_obstacle, 1]
                for i in range(body_first_sphere[a], body_first_sphere[a + 1]):
                    for k in range(body_first_sphere[b], body_first_sphere[b + 1]):
                        e0 = work[bodies + i, 0] - work[bodies + k, 0]
                        e1 = work[bodies + i, 1] - work[bodies + k, 1]
                        e2 = work[bodies + i, 2] - work[bodies + k, 2]
                        gap = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2) - sphere_radius[i] - sphere_radius[k]
                        if gap < 0.0:
                            hit = True
                            break
                        pair_safe = min(pair_safe, (gap + 2.0 * padding) / 2.0)
                    if hit:
                        break
            if hit:
                touching[count] = obstacle_pair_id[p] if p < n_obstacle else body_pair_id[p - n_obstacle]
                count += 1
            else:
                safe = min(safe, pair_safe)
    return safe, count


@compiled
def _advance(path: FloatArray, reach: FloatArray, segment: int, t: float, distance_m: float) -> tuple[int, float]:
    """The place on the polyline ``path`` reached from (segment, t) when no robot point moves more than
    ``distance_m``; (last segment index + 1, 0) past its end."""
    last = path.shape[0] - 1
    budget = distance_m
    while segment < last:
        motion = 0.0  # largest point motion (m) over the whole segment
        for j in range(path.shape[1]):
            motion += abs(path[segment + 1, j] - path[segment, j]) * reach[j]
        remaining = (1.0 - t) * motion
        if budget < remaining:
            return segment, t + budget / motion
        budget -= remaining
        segment += 1
        t = 0.0
    return last, 0.0


@compiled
def _motion_left(path: FloatArray, reach: FloatArray, segment: int, t: float) -> float:
    """The bound (m) on any robot point's motion from (segment, t) to the end of the polyline."""
    total = 0.0
    for k in range(segment, path.shape[0] - 1):
        motion = 0.0
        for j in range(path.shape[1]):
            motion += abs(path[k + 1, j] - path[k, j]) * reach[j]
        total += motion * (1.0 - t) if k == segment else motion
    return total


@compiled
def _at(path: FloatArray, segment: int, t: float, q: FloatArray) -> None:
    if segment >= path.shape[0] - 1:
        q[:] = path[path.shape[0] - 1]
    else:
        for j in range(path.shape[1]):
            q[j] = path[segment, j] + (path[segment + 1, j] - path[segment, j]) * t


@compiled
def _local_reach(
    work: FloatArray,
    origins: FloatArray,
    body_joint: IntArray,
    body_radius: FloatArray,
    out: FloatArray,
) -> None:
    """Per joint, the farthest point it moves from the joint's origin (m), at the placed configuration, over
    the bodies' bounding spheres: ``out[J, j]`` over the bodies carried by joints ``j`` to ``J`` only (the
    chain up to joint ``J``; zero for ``j > J``), so the last row is over every body.

    While no robot point moves more than some delta, no point gets farther than this plus two deltas
    from the origin (both move), so a step bounded with that reach is sound: the walks use it in place
    of the configuration-free bound, which is about twice as large near the arm's reach.
    """
    out[:, :] = 0.0
    dof = out.shape[0]
    for b in range(body_joint.shape[0]):
        joint = body_joint[b]
        for j in range(joint + 1):  # work[b]: the body's bounding sphere, placed by _safe_motion
            d0 = work[b, 0] - origins[j, 0]
            d1 = work[b, 1] - origins[j, 1]
            d2 = work[b, 2] - origins[j, 2]
            reach = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) + body_radius[b]
            for chain in range(joint, dof):
                if reach > out[chain, j]:
                    out[chain, j] = reach


@compiled
def _step_reach(bound: FloatArray, local: FloatArray, delta: float, out: FloatArray) -> FloatArray:
    for j in range(bound.shape[0]):
        out[j] = min(bound[j], local[j] + 2.0 * delta)
    return out


@compiled
def _mesh_step(
    path: FloatArray,
    segment: int,
    t: float,
    reach: FloatArray,
    local_reach: FloatArray,
    safe_m: float,
    distances_m: FloatArray,
    pairs: IntArray,
    pair_chain: IntArray,
    chain_bound: FloatArray,
    floor_m: float,
) -> tuple[bool, int, float]:
    """From (segment, t), where the meshes of the touching ``pairs`` are ``distances_m`` apart and every
    other pair allows ``safe_m`` of motion: (blocked, and else the place the next step reaches).

    Two robot bodies close their gap at most twice as fast as either moves, so they bound every point's
    step with the other pairs. A body near an obstacle bounds the step of its own chain only (the bodies
    carried by the joints up to its own, ``pair_chain``): the joints beyond it do not move it, and the
    reach of the joints before it is measured to that chain, not to the farthest body (``chain_bound``
    and ``local_reach`` rows, as :func:`_local_reach` writes them). The nearer of the places."""
    dof = path.shape[1]
    delta = safe_m
    for i in range(pairs.shape[0]):
        if distances_m[i] <= floor_m:
            return True, segment, t
        if pair_chain[pairs[i]] < 0:
            delta = min(delta, distances_m[i] / 2.0)
    delta *= 0.98  # 2 % short: rounding never decides
    step_reach = np.empty(dof)
    for j in range(dof):
        step_reach[j] = min(reach[j], local_reach[dof - 1, j] + 2.0 * delta)
    segment_out, t_out = _advance(path, step_reach, segment, t, delta)
    for i in range(pairs.shape[0]):
        chain = pair_chain[pairs[i]]
        if chain < 0:
            continue
        gap = 0.98 * distances_m[i]
        for j in range(dof):
            step_reach[j] = min(chain_bound[chain, j], local_reach[chain, j] + 2.0 * gap)
        s_i, t_i = _advance(path, step_reach, segment, t, gap)
        if s_i < segment_out or (s_i == segment_out and t_i < t_out):
            segment_out, t_out = s_i, t_i
    return False, segment_out, t_out


@compiled
def _walk(
    path: FloatArray,
    segment: int,
    t: float,
    reach: FloatArray,
    padding: float,
    touching: IntArray,
    local_reach: FloatArray,
    joint_rotations: FloatArray,
    joint_translations: FloatArray,
    body_joint: IntArray,
    body_centre: FloatArray,
    body_radius: FloatArray,
    body_first_sphere: IntArray,
    sphere_local: FloatArray,
    sphere_radius: FloatArray,
    body_pairs: IntArray,
    body_pair_id: IntArray,
    obstacle_pairs: IntArray,
    obstacle_pair_id: IntArray,
    obstacle_shape: IntArray,
    obstacle_rotation: FloatArray,
    obstacle_translation: FloatArray,
    obstacle_size: FloatArray,
) -> tuple[bool, int, float, int, float, int]:
    """Walks the polyline ``path`` (rows) from (segment, t) to its last row, checked, in steps within which
    no robot point can reach anything. Returns (arrived, segment, t, configurations checked, safe motion m,
    touching pairs): where some pairs' spheres touch, the walk stops there with their ids in ``touching``,
    the safe motion of all the other pairs, and the reach of each joint there in ``local_reach`` (dof x dof, as
    :func:`_local_reach` writes it)."""
    work, rotations, origins = _scratch(body_joint.shape[0], sphere_radius.shape[0], path.shape[1])
    bounds = np.empty(obstacle_pairs.shape[0] + body_pairs.shape[0])
    step_reach = np.empty(path.shape[1])
    last = path.shape[0] - 1
    last_row = path.shape[1] - 1
    q = np.empty(path.shape[1])
    checks = 0
    while True:
        _at(path, segment, t, q)
        cap_m = _motion_left(path, reach, segment, t) + padding
        safe, count = _safe_motion(
            q,
            padding,
            joint_rotations,
            joint_translations,
            body_joint,
            body_centre,
            body_radius,
            body_first_sphere,
            sphere_local,
            sphere_radius,
            body_pairs,
            body_pair_id,
            obstacle_pairs,
            obstacle_pair_id,
            obstacle_shape,
            obstacle_rotation,
            obstacle_translation,
            obstacle_size,
            work,
            rotations,
            origins,
            bounds,
            touching,
            cap_m,
        )
        checks += 1
        if segment >= last and count == 0:
            return True, segment, t, checks, safe, 0
        _local_reach(work, origins, body_joint, body_radius, local_reach)
        if count > 0:
            return False, segment, t, checks, safe, count
        delta = 0.98 * safe  # 2 % short: rounding never decides
        segment, t = _advance(path, _step_reach(reach, local_reach[last_row], delta, step_reach), segment, t, delta)


@compiled
def _scratch(bodies: int, spheres: int, dof: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    return np.empty((bodies + spheres, 3)), np.empty((dof, 3, 3)), np.empty((dof, 3))


class SphereModel:
    """The spheres of a :class:`PandaModel`'s bodies and its scene, with the same checked pairs.

    Each robot body (a geometry of the URDF) has its spheres and a bounding sphere around them; a
    pair is looked at sphere by sphere only when the bounding spheres overlap.
    """

    def __init__(self, panda: PandaModel, options: SphereOptions = SphereOptions()) -> None:
        self.options = options.validated()
        model, geometry = panda.model, panda.geometry
        self.dof = panda.dof
        for j in range(1, model.njoints):
            if model.joints[j].shortname() != "JointModelRZ":
                raise ConfigurationError("robot_model", f"joint {model.names[j]} is not revolute about z")
        placements = [model.jointPlacements[j] for j in range(1, model.njoints)]
        self.joint_rotations = np.array([p.rotation for p in placements])
        self.joint_translations = np.array([p.translation for p in placements])

        scene_names = {o.name for o in panda.scene}
        body_of: dict[int, int] = {}  # geometry id -> body index
        body_joint: list[int] = []
        body_centre: list[FloatArray] = []
        body_radius: list[float] = []
        first = [0]
        locals_: list[FloatArray] = []
        radii: list[float] = []
        for gid, obj in enumerate(geometry.geometryObjects):
            if obj.name in scene_names:
                continue
            samples = hull_surface_samples(obj.geometry, self.options.sample_spacing_m)
            samples = samples @ obj.placement.rotation.T + obj.placement.translation  # into the joint frame
            count = (
                self.options.spheres_per_box if isinstance(obj.geometry, coal.Box) else self.options.spheres_per_link
            )
            centres, sphere_radii = fit_spheres(samples, count, self.options)
            middle = (centres.min(axis=0) + centres.max(axis=0)) / 2.0
            body_of[gid] = len(body_joint)
            body_joint.append(obj.parentJoint - 1)  # -1: the fixed base
            body_centre.append(middle)
            body_radius.append(float(np.max(np.linalg.norm(centres - middle, axis=1) + sphere_radii)))
            locals_ += list(centres)
            radii += list(sphere_radii)
            first.append(len(radii))
        self.body_names = tuple(geometry.geometryObjects[g].name for g in body_of)
        self.body_joint = np.array(body_joint, dtype=np.int64)
        self.body_centre = np.array(body_centre, dtype=float)
        self.body_radius = np.array(body_radius, dtype=float)
        self.body_first_sphere = np.array(first, dtype=np.int64)
        self.sphere_local = np.array(locals_, dtype=float)
        self.sphere_radius = np.array(radii, dtype=float)
        self.sphere_joint = np.repeat(self.body_joint, np.diff(self.body_first_sphere))

        scene_index: dict[int, int] = {}
        shapes: list[int] = []
        rotations: list[FloatArray] = []
        translations: list[FloatArray] = []
        sizes: list[FloatArray] = []
        for gid, g in enumerate(geometry.geometryObjects):
            if gid in body_of:
                continue
            scene_index[gid] = len(shapes)
            shape = g.geometry
            if isinstance(shape, coal.Box):
                shapes.append(SHAPE_BOX)
                sizes.append(np.asarray(shape.halfSide, dtype=float))
            elif isinstance(shape, coal.Cylinder):
                shapes.append(SHAPE_CYLINDER)
                sizes.append(np.array([shape.radius, shape.halfLength, 0.0]))
            else:
                raise ConfigurationError("scene", f"{g.name}: only boxes and cylinders have a sphere check")
            rotations.append(g.placement.rotation)
            translations.append(g.placement.translation)
        self.obstacle_shape = np.array(shapes, dtype=np.int64)
        self.obstacle_rotation = np.array(rotations, dtype=float).reshape(-1, 3, 3)
        self.obstacle_translation = np.array(translations, dtype=float).reshape(-1, 3)
        self.obstacle_size = np.array(sizes, dtype=float).reshape(-1, 3)

        body_pairs, obstacle_pairs, body_pair_id, obstacle_pair_id = [], [], [], []
        self.pair_is_self = np.zeros(len(geometry.collisionPairs), dtype=bool)
        for pair_id, pair in enumerate(geometry.collisionPairs):  # the SRDF filter and `touches` carry over
            a, b = pair.first, pair.second
            if a in body_of and b in body_of:
                body_pairs.append((body_of[a], body_of[b]))
                body_pair_id.append(pair_id)
                self.pair_is_self[pair_id] = True
            else:
                robot, scene = (a, b) if a in body_of else (b, a)
                obstacle_pairs.append((body_of[robot], scene_index[scene]))
                obstacle_pair_id.append(pair_id)
        self.body_pairs = np.array(body_pairs, dtype=np.int64).reshape(-1, 2)
        self.obstacle_pairs = np.array(obstacle_pairs, dtype=np.int64).reshape(-1, 2)
        self.body_pair_id = np.array(body_pair_id, dtype=np.int64)
        self.obstacle_pair_id = np.array(obstacle_pair_id, dtype=np.int64)
        self._touching = np.empty(len(geometry.collisionPairs), dtype=np.int64)
        self.reach_m = self._reach()
        self.chain_reach_m = np.array([self._reach(chain) for chain in range(self.dof)])
        # Per collision pair: the last joint carrying the robot body of an obstacle pair (the chain that moves
        # it); -1 for a pair of two robot bodies, and for the fixed base, which no joint moves.
        self.pair_chain = np.full(len(geometry.collisionPairs), -1, dtype=np.int64)
        self.pair_chain[self.obstacle_pair_id] = self.body_joint[self.obstacle_pairs[:, 0]]
        self.checks = 0  # configurations checked with the spheres, for benchmarks
        self.mesh_checks = 0  # ... and with the meshes, where the spheres touched something
        self.panda = panda
        self.path_free(np.zeros((1, self.dof)))  # compiles the kernels, or loads them, now: not in a first plan
        self.checks = self.mesh_checks = 0

    @property
    def sphere_count(self) -> int:
        return int(self.sphere_radius.shape[0])

    def _reach(self, last_joint: int | None = None) -> FloatArray:
        """Per joint, an upper bound (m) on the distance from its axis of any sphere point it moves (of the
        bodies carried by joints up to ``last_joint`` only, when given)."""
        link = np.linalg.norm(self.joint_translations, axis=1)
        reach = np.zeros(self.dof)
        last = self.dof - 1 if last_joint is None else last_joint
        for j in range(self.dof):
            for k in np.flatnonzero((self.sphere_joint >= j) & (self.sphere_joint <= last)):
                chain = float(np.sum(link[j + 1 : self.sphere_joint[k] + 1]))
                reach[j] = max(reach[j], chain + np.linalg.norm(self.sphere_local[k]) + self.sphere_radius[k])
        return reach

    def _arguments(self) -> tuple[Any, ...]:
        return (
            self.joint_rotations,
            self.joint_translations,
            self.body_joint,
            self.body_centre,
            self.body_radius,
            self.body_first_sphere,
            self.sphere_local,
            self.sphere_radius,
            self.body_pairs,
            self.body_pair_id,
            self.obstacle_pairs,
            self.obstacle_pair_id,
            self.obstacle_shape,
            self.obstacle_rotation,
            self.obstacle_translation,
            self.obstacle_size,
        )

    def configs_free(self, qs: FloatArray, min_clearance_m: float | None = None) -> npt.NDArray[np.bool_]:
        """For each row of ``qs`` (rad), whether the robot touches nothing: the spheres first, the meshes
        (at least ``min_clearance_m`` apart) for the pairs whose spheres touch."""
        return np.array([self.path_free(q[None, :], min_clearance_m) for q in np.atleast_2d(qs)], dtype=bool)

    def config_free(self, q: FloatArray, min_clearance_m: float | None = None) -> bool:
        return self.path_free(np.atleast_2d(q), min_clearance_m)

    def segment_free(self, q_from: FloatArray, q_to: FloatArray, min_clearance_m: float | None = None) -> bool:
        """Whether the straight joint segment, both ends included, is free everywhere, not only at samples."""
        return self.path_free(np.vstack([q_from, q_to]), min_clearance_m)

    def segment_probably_free(self, q_from: FloatArray, q_to: FloatArray, min_clearance_m: float | None = None) -> bool:
        """Whether ``q_to`` and a few configurations inside the segment (one per 0.15 rad of the largest joint
        motion, at most seven) are free: the cheap check of a lazy planner, which must still walk the segment
        (:meth:`segment_free`) before it relies on it."""
        floor_m = self.options.min_clearance_m if min_clearance_m is None else min_clearance_m
        return self.config_free(q_to, floor_m) and not self._probe_blocked(np.vstack([q_from, q_to]), floor_m)

    def clearance_m(self, q: FloatArray) -> float:
        """The meshes' smallest distance (m) over the checked pairs at ``q``; zero or less where they touch."""
        return self.panda.clearance_m(np.asarray(q, dtype=float))

    def clearance_at_least_m(self, q: FloatArray) -> float:
        """A lower bound (m) of :meth:`clearance_m`, exact where it is below the padding: the meshes are
        asked only about the pairs whose spheres touch (much cheaper than every pair)."""
        path = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
        local_reach = np.empty((path.shape[1], path.shape[1]))
        _, _, _, checked, _, count = _walk(
            path, 0, 0.0, self.reach_m, self.options.padding_m, self._touching, local_reach, *self._arguments()
        )
        self.checks += checked
        if count == 0:
            return self.options.padding_m  # the meshes are at least the padding inside their spheres
        self.mesh_checks += 1
        nearest_m = float(np.min(self.panda.pair_distances_m(path[0], self._touching[:count])))
        return min(nearest_m, self.options.padding_m)

    def path_free(self, path: FloatArray, min_clearance_m: float | None = None) -> bool:
        """Whether the polyline through the rows of ``path`` (rad), ends included, is free everywhere.

        Walks it in steps as long as the clearance allows: the spheres' gaps (at least the padding's
        worth of motion) where they are apart, so a path through open space costs a few checks; for the
        pairs whose spheres touch, the meshes' own distance (coal, exact for the convex hulls), down to
        ``min_clearance_m`` (the options' when not given).
        """
        floor_m = self.options.min_clearance_m if min_clearance_m is None else min_clearance_m
        path = np.ascontiguousarray(np.atleast_2d(path), dtype=float)
        if len(path) == 2 and self._probe_blocked(path, floor_m):
            return False
        segment, t = 0, 0.0
        arguments = self._arguments()
        q = np.empty(path.shape[1])
        local_reach = np.empty((path.shape[1], path.shape[1]))
        while True:
            arrived, segment, t, checked, safe_m, count = _walk(
                path, segment, t, self.reach_m, self.options.padding_m, self._touching, local_reach, *arguments
            )
            self.checks += checked
            if arrived:
                return True
            _at(path, segment, t, q)
            self.mesh_checks += 1
            pairs = self._touching[:count]
            distances_m = np.array(self.panda.pair_distances_m(q, pairs))
            if segment >= path.shape[0] - 1:
                return bool(np.all(distances_m > floor_m))
            blocked, segment, t = _mesh_step(
                path,
                segment,
                t,
                self.reach_m,
                local_reach,
                safe_m,
                distances_m,
                pairs,
                self.pair_chain,
                self.chain_reach_m,
                floor_m,
            )
            if blocked:
                return False

    def _touching_safe_m(self, q: FloatArray, count: int, floor_m: float) -> float:
        """The safe motion (m) from the meshes for the first ``count`` pairs of ``_touching``; -1 if one of
        them is nearer than ``floor_m``."""
        self.mesh_checks += 1
        safe_m = np.inf
        for pair, distance_m in zip(
            self._touching[:count], self.panda.pair_distances_m(q, self._touching[:count]), strict=True
        ):
            if distance_m <= floor_m:
                return -1.0
            # Two moving bodies close their gap at most twice as fast as either moves.
            safe_m = min(safe_m, distance_m / 2.0 if self.pair_is_self[pair] else distance_m)
        return float(safe_m)

    def _probe_blocked(self, segment: FloatArray, floor_m: float) -> bool:
        """Whether one of a few configurations inside a long segment (midpoint first) collides: most blocked
        segments are caught at a probe or two, before a walk that would creep up to the obstacle."""
        steps = min(int(np.max(np.abs(segment[1] - segment[0])) / _PROBE_SPACING_RAD), len(_PROBE_FRACTIONS))
        local_reach = np.empty((segment.shape[1], segment.shape[1]))
        for fraction in _PROBE_FRACTIONS[:steps]:
            q = segment[:1] + (segment[1:] - segment[:1]) * fraction
            arrived, _, _, checked, _, count = _walk(
                q, 0, 0.0, self.reach_m, self.options.padding_m, self._touching, local_reach, *self._arguments()
            )
            self.checks += checked
            if not arrived and self._touching_safe_m(q[0], count, floor_m) < 0.0:
                return True
        return False

    def sphere_centres(self, q: FloatArray) -> FloatArray:
        """World centres (m) of every sphere at ``q``, for drawings and tests."""
        rotations, origins = np.empty((self.dof, 3, 3)), np.empty((self.dof, 3))
        _forward(np.asarray(q, dtype=float), self.joint_rotations, self.joint_translations, rotations, origins)
        centres = self.sphere_local.copy()
        moving = self.sphere_joint >= 0
        j = self.sphere_joint[moving]
        centres[moving] = origins[j] + np.einsum("kab,kb->ka", rotations[j], self.sphere_local[moving])
        return centres


def warm_up() -> None:
    """Compile the kernels (numba caches them on disk; `make setup` calls this once)."""
    from .panda_model import load_scene

    spheres = SphereModel(PandaModel(load_scene()))
    q = np.zeros(spheres.dof)
    spheres.configs_free(q)
    spheres.segment_free(q, q + 0.01)
