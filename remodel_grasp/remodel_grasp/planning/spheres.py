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
# Within a walk, pairs are placed again only once their bound could be under this many times the last
# step (at least the padding): steps can grow by this factor from one check to the next.
_HORIZON_GROWTH = 4.0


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
    # Near an obstacle a walk steps by the meshes' distance. Each query to the meshes also gives the plane
    # that separates the pair; with separating_planes the walk goes on with how far apart the bodies' hull
    # vertices lie across that plane (a lower bound of their distance, in compiled code) while it is at
    # least plane_refresh_ratio of the distance the meshes gave, and asks the meshes again below it.
    # False: every step near an obstacle asks the meshes.
    separating_planes: bool = True
    plane_refresh_ratio: float = 0.7

    def validated(self) -> SphereOptions:
        for name in ("padding_m", "sample_spacing_m", "min_clearance_m"):
            if getattr(self, name) <= 0.0:
                raise ConfigurationError(name, f"{getattr(self, name)} must be positive")
        if not 0.0 <= self.plane_refresh_ratio <= 1.0:
            raise ConfigurationError("plane_refresh_ratio", f"{self.plane_refresh_ratio} must be in [0, 1]")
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
    corners = hull_vertices(geometry)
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
    stamps: FloatArray,
    walked_m: float,
    horizon_m: float,
    touching: IntArray,
    cap_m: float,
) -> tuple[float, int]:
    """How far (m) every robot point may move from ``q`` before a pair whose spheres are apart can touch,
    and how many pairs' spheres touch already: their collision-pair ids are written to ``touching``. Pairs
    that could only allow more than ``cap_m`` (the motion left to walk) are not looked at closely.

    The bodies are the spheres shrunk by ``padding``: against a fixed obstacle a point may move the
    gap plus the padding; two moving bodies close their gap at most twice as fast. Bounding spheres
    give a lower bound of a pair's gap, which is all a safe motion needs.

    Within a walk the pairs far apart are not placed again at every step: ``bounds[p]`` is pair ``p``'s
    bound when its bodies were last placed, after ``stamps[p]`` of the walk's motion, and since no point
    has moved more than ``walked_m - stamps[p]`` since, it still bounds the pair with that taken off.
    A pair whose bound left is ``horizon_m`` or more is not placed again, and the safe motion returned
    is at most ``horizon_m``. ``stamps[p] = -inf``: never placed.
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
        if bounds[p] - (walked_m - stamps[p]) >= horizon_m:
            continue
        stamps[p] = walked_m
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
    safe = min(cap_m, horizon_m)
    count = 0
    for sweep in range(2):
        for p in range(n_obstacle + body_pairs.shape[0]):
            if (sweep == 0 and p != closest) or (sweep == 1 and p == closest):
                continue
            if bounds[p] - (walked_m - stamps[p]) >= safe:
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
                    # Against the other body's bounding sphere first: most of a's spheres are far from b.
                    e0 = work[bodies + i, 0] - work[b, 0]
                    e1 = work[bodies + i, 1] - work[b, 1]
                    e2 = work[bodies + i, 2] - work[b, 2]
                    gap = np.sqrt(e0 * e0 + e1 * e1 + e2 * e2) - sphere_radius[i] - body_radius[b]
                    if gap >= 0.0 and (gap + 2.0 * padding) / 2.0 >= min(safe, pair_safe):
                        continue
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
    rotations: FloatArray,
    origins: FloatArray,
    body_joint: IntArray,
    body_radius: FloatArray,
    out: FloatArray,
) -> None:
    """Per joint, the farthest point it moves from the joint's axis (m), at the placed configuration, over
    the bodies' bounding spheres: ``out[J, j]`` over the bodies carried by joints ``j`` to ``J`` only (the
    chain up to joint ``J``; zero for ``j > J``), so the last row is over every body.

    A point turns about joint ``j``'s axis at its distance from that axis, and the distance depends only
    on the joints beyond ``j`` (turning about the axis itself keeps it): while no robot point moves more
    than some delta, no point gets farther from the axis than this plus that delta (the walks add two),
    so a step bounded with that reach is sound. The walks use it in place of the configuration-free
    bound, which is about twice as large near the arm's reach; the distance from the axis rather than
    from the joint's origin makes the steps along an obstacle longer.
    """
    out[:, :] = 0.0
    dof = out.shape[0]
    for b in range(body_joint.shape[0]):
        joint = body_joint[b]
        for j in range(joint + 1):  # work[b]: the body's bounding sphere, placed by _safe_motion
            d0 = work[b, 0] - origins[j, 0]
            d1 = work[b, 1] - origins[j, 1]
            d2 = work[b, 2] - origins[j, 2]
            # The axis is the frame's z-axis: column 2 of its world rotation.
            along = d0 * rotations[j, 0, 2] + d1 * rotations[j, 1, 2] + d2 * rotations[j, 2, 2]
            reach = np.sqrt(max(d0 * d0 + d1 * d1 + d2 * d2 - along * along, 0.0)) + body_radius[b]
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
) -> tuple[bool, int, float, float]:
    """From (segment, t), where the meshes of the touching ``pairs`` are ``distances_m`` apart and every
    other pair allows ``safe_m`` of motion: (blocked, and else the place the next step reaches, and the
    most (m) any robot point moves on the way there).

    Two robot bodies close their gap at most twice as fast as either moves, so they bound every point's
    step with the other pairs. A body near an obstacle bounds the step of its own chain only (the bodies
    carried by the joints up to its own, ``pair_chain``): the joints beyond it do not move it, and the
    reach of the joints before it is measured to that chain, not to the farthest body (``chain_bound``
    and ``local_reach`` rows, as :func:`_local_reach` writes them). The nearer of the places."""
    dof = path.shape[1]
    delta = safe_m
    for i in range(pairs.shape[0]):
        if distances_m[i] <= floor_m:
            return True, segment, t, 0.0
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
    return False, segment_out, t_out, delta


@compiled_inline
def _body_extent(
    n0: float,
    n1: float,
    n2: float,
    body: int,
    body_joint: IntArray,
    vertex_local: FloatArray,
    body_first_vertex: IntArray,
    rotations: FloatArray,
    origins: FloatArray,
) -> tuple[float, float]:
    """The least and greatest of n . x (m) over the world positions x of the body's hull vertices."""
    joint = body_joint[body]
    if joint < 0:  # the fixed base: its frame is the world
        l0, l1, l2, offset = n0, n1, n2, 0.0
    else:  # n . (R x_local + o) = (R^T n) . x_local + n . o
        l0 = rotations[joint, 0, 0] * n0 + rotations[joint, 1, 0] * n1 + rotations[joint, 2, 0] * n2
        l1 = rotations[joint, 0, 1] * n0 + rotations[joint, 1, 1] * n1 + rotations[joint, 2, 1] * n2
        l2 = rotations[joint, 0, 2] * n0 + rotations[joint, 1, 2] * n1 + rotations[joint, 2, 2] * n2
        offset = origins[joint, 0] * n0 + origins[joint, 1] * n1 + origins[joint, 2] * n2
    low, high = np.inf, -np.inf
    for k in range(body_first_vertex[body], body_first_vertex[body + 1]):
        along = l0 * vertex_local[k, 0] + l1 * vertex_local[k, 1] + l2 * vertex_local[k, 2]
        low = min(low, along)
        high = max(high, along)
    return low + offset, high + offset


@compiled_inline
def _obstacle_extent(
    n0: float,
    n1: float,
    n2: float,
    o: int,
    shape: IntArray,
    rotation: FloatArray,
    translation: FloatArray,
    size: FloatArray,
) -> tuple[float, float]:
    """The least and greatest of n . x (m) over the points x of obstacle ``o`` (a box or a z-axis cylinder)."""
    l0 = rotation[o, 0, 0] * n0 + rotation[o, 1, 0] * n1 + rotation[o, 2, 0] * n2
    l1 = rotation[o, 0, 1] * n0 + rotation[o, 1, 1] * n1 + rotation[o, 2, 1] * n2
    l2 = rotation[o, 0, 2] * n0 + rotation[o, 1, 2] * n1 + rotation[o, 2, 2] * n2
    centre = translation[o, 0] * n0 + translation[o, 1] * n1 + translation[o, 2] * n2
    if shape[o] == 0:
        half = abs(l0) * size[o, 0] + abs(l1) * size[o, 1] + abs(l2) * size[o, 2]
    else:
        half = abs(l2) * size[o, 1] + np.sqrt(l0 * l0 + l1 * l1) * size[o, 0]
    return centre - half, centre + half


@compiled
def _plane_bound(
    pair: int,
    normal: FloatArray,
    pair_kind: IntArray,
    pair_first: IntArray,
    pair_second: IntArray,
    body_joint: IntArray,
    vertex_local: FloatArray,
    body_first_vertex: IntArray,
    obstacle_shape: IntArray,
    obstacle_rotation: FloatArray,
    obstacle_translation: FloatArray,
    obstacle_size: FloatArray,
    rotations: FloatArray,
    origins: FloatArray,
) -> float:
    """A lower bound (m) of the distance between the two bodies of collision pair ``pair`` at the placed
    configuration: how far apart they lie along the unit ``normal[pair]`` (either way round). Exact when
    the normal is that of their nearest points; any unit direction gives a bound (negative: none)."""
    n0, n1, n2 = normal[pair, 0], normal[pair, 1], normal[pair, 2]
    a_low, a_high = _body_extent(n0, n1, n2, pair_first[pair], body_joint, vertex_local, body_first_vertex,
                                 rotations, origins)  # fmt: skip
    if pair_kind[pair] == 0:
        b_low, b_high = _obstacle_extent(n0, n1, n2, pair_second[pair], obstacle_shape, obstacle_rotation,
                                         obstacle_translation, obstacle_size)  # fmt: skip
    else:
        b_low, b_high = _body_extent(n0, n1, n2, pair_second[pair], body_joint, vertex_local, body_first_vertex,
                                     rotations, origins)  # fmt: skip
    return max(b_low - a_high, a_low - b_high)


@compiled
def _walk(
    path: FloatArray,
    segment: int,
    t: float,
    reach: FloatArray,
    padding: float,
    touching: IntArray,
    local_reach: FloatArray,
    floor_m: float,
    refresh_ratio: float,
    pair_normal: FloatArray,
    pair_exact_m: FloatArray,
    pair_known: npt.NDArray[np.bool_],
    plane_m: FloatArray,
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
    pair_kind: IntArray,
    pair_first: IntArray,
    pair_second: IntArray,
    pair_chain: IntArray,
    chain_bound: FloatArray,
    vertex_local: FloatArray,
    body_first_vertex: IntArray,
) -> tuple[bool, int, float, int, float, int, int]:
    """Walks the polyline ``path`` (rows) from (segment, t) to its last row, checked, in steps within which
    no robot point can reach anything. Returns (arrived, segment, t, configurations checked, safe motion m,
    touching pairs, steps taken on separating planes).

    Where some pairs' spheres touch, each of them whose separating plane is known (``pair_known``, with
    ``pair_normal`` and the meshes' distance ``pair_exact_m`` where it was found) is bounded by the plane
    (:func:`_plane_bound`); while every bound is above ``floor_m`` and at least ``refresh_ratio`` of its
    pair's distance, the walk steps on by them as :func:`_mesh_step` does. Otherwise it stops there with
    the pairs' ids in ``touching``, the safe motion of all the other pairs, and the reach of each joint
    there in ``local_reach`` (dof x dof, as :func:`_local_reach` writes it), for the meshes to decide."""
    work, rotations, origins = _scratch(body_joint.shape[0], sphere_radius.shape[0], path.shape[1])
    bounds = np.zeros(obstacle_pairs.shape[0] + body_pairs.shape[0])
    stamps = np.full(bounds.shape[0], -np.inf)
    walked_m, horizon_m = 0.0, np.inf  # the first check places every pair
    step_reach = np.empty(path.shape[1])
    last = path.shape[0] - 1
    last_row = path.shape[1] - 1
    q = np.empty(path.shape[1])
    checks = 0
    planes = 0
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
            stamps,
            walked_m,
            horizon_m,
            touching,
            cap_m,
        )
        checks += 1
        if segment >= last and count == 0:
            return True, segment, t, checks, safe, 0, planes
        _local_reach(work, rotations, origins, body_joint, body_radius, local_reach)
        if count > 0:
            for i in range(count):
                pair = touching[i]
                if not pair_known[pair]:
                    return False, segment, t, checks, safe, count, planes
                plane_m[i] = _plane_bound(pair, pair_normal, pair_kind, pair_first, pair_second, body_joint,
                                          vertex_local, body_first_vertex, obstacle_shape, obstacle_rotation,
                                          obstacle_translation, obstacle_size, rotations, origins)  # fmt: skip
                if plane_m[i] <= floor_m or plane_m[i] < refresh_ratio * pair_exact_m[pair]:
                    return False, segment, t, checks, safe, count, planes
            planes += 1
            if segment >= last:
                return True, segment, t, checks, safe, 0, planes
            _, segment, t, moved = _mesh_step(path, segment, t, reach, local_reach, safe, plane_m[:count],
                                              touching[:count], pair_chain, chain_bound, floor_m)  # fmt: skip
            walked_m += moved
            horizon_m = max(_HORIZON_GROWTH * moved, padding)
            continue
        delta = 0.98 * safe  # 2 % short: rounding never decides
        segment, t = _advance(path, _step_reach(reach, local_reach[last_row], delta, step_reach), segment, t, delta)
        walked_m += delta
        horizon_m = max(_HORIZON_GROWTH * delta, padding)


@compiled
def _first_touching(
    configs: FloatArray,
    start: int,
    padding: float,
    touching: IntArray,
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
) -> tuple[int, int, int]:
    """The first of the rows ``configs[start:]`` (each on its own, not the motion between them) at which some
    pairs' spheres touch: (its index, how many pairs, their ids in ``touching``; rows checked); index -1
    if none. The checks of a lazy planner's probes in one call."""
    work, rotations, origins = _scratch(body_joint.shape[0], sphere_radius.shape[0], configs.shape[1])
    bounds = np.zeros(obstacle_pairs.shape[0] + body_pairs.shape[0])
    stamps = np.empty(bounds.shape[0])
    for i in range(start, configs.shape[0]):
        stamps[:] = -np.inf
        _, count = _safe_motion(configs[i], padding, joint_rotations, joint_translations, body_joint, body_centre,
                                body_radius, body_first_sphere, sphere_local, sphere_radius, body_pairs, body_pair_id,
                                obstacle_pairs, obstacle_pair_id, obstacle_shape, obstacle_rotation,
                                obstacle_translation, obstacle_size, work, rotations, origins, bounds, stamps, 0.0,
                                np.inf, touching, padding)  # fmt: skip
        if count > 0:
            return i, count, i - start + 1
    return -1, 0, configs.shape[0] - start


@compiled
def _scratch(bodies: int, spheres: int, dof: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    return np.empty((bodies + spheres, 3)), np.empty((dof, 3, 3)), np.empty((dof, 3))


class _Planes:
    """The separating planes a walk has from the meshes, per collision pair: unit normal, the distance (m)
    where it was found; ``bound_m`` is the kernels' scratch."""

    def __init__(self, pairs: int, floor_m: float) -> None:
        self.floor_m = floor_m
        self.normal = np.zeros((pairs, 3))
        self.exact_m = np.zeros(pairs)
        self.known = np.zeros(pairs, dtype=bool)
        self.bound_m = np.empty(pairs)

    def remember(self, pair_ids: IntArray, distances_m: FloatArray, normals: FloatArray) -> None:
        _remember(pair_ids, distances_m, normals, self.normal, self.exact_m, self.known)


@compiled
def _remember(
    pair_ids: IntArray, distances_m: FloatArray, normals: FloatArray, normal: FloatArray, exact_m: FloatArray,
    known: npt.NDArray[np.bool_],
) -> None:  # fmt: skip
    # A plain loop: numpy's fancy indexing costs more than the check that found these distances.
    for k in range(pair_ids.shape[0]):
        if distances_m[k] > 0.0:  # a pair in contact has no separating plane; it blocks the walk anyway
            pair = pair_ids[k]
            normal[pair, 0], normal[pair, 1], normal[pair, 2] = normals[k, 0], normals[k, 1], normals[k, 2]
            exact_m[pair] = distances_m[k]
            known[pair] = True


def hull_vertices(geometry: coal.CollisionGeometry) -> FloatArray:
    """The vertices (body frame, m) of a coal Convex, or the corners of a Box."""
    if isinstance(geometry, coal.Box):
        half_m: FloatArray = np.asarray(geometry.halfSide, dtype=float)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float) * half_m
    if isinstance(geometry, coal.ConvexBase):
        return np.asarray(geometry.points(), dtype=float)
    raise ConfigurationError("collision_geometry", f"{type(geometry).__name__} has no sphere fit (Convex or Box)")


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
        vertex_local: list[FloatArray] = []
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
            # The hull's vertices in the joint frame, for the separating planes' bounds (a box: its corners).
            vertices = hull_vertices(obj.geometry)
            vertex_local.append(vertices @ obj.placement.rotation.T + obj.placement.translation)
        self.body_names = tuple(geometry.geometryObjects[g].name for g in body_of)
        self.body_joint = np.array(body_joint, dtype=np.int64)
        self.body_centre = np.array(body_centre, dtype=float)
        self.body_radius = np.array(body_radius, dtype=float)
        self.body_first_sphere = np.array(first, dtype=np.int64)
        self.sphere_local = np.array(locals_, dtype=float)
        self.sphere_radius = np.array(radii, dtype=float)
        self.sphere_joint = np.repeat(self.body_joint, np.diff(self.body_first_sphere))
        self.vertex_local = np.concatenate(vertex_local)
        self.body_first_vertex = np.concatenate([[0], np.cumsum([len(v) for v in vertex_local])]).astype(np.int64)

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
        # Per collision pair, its two bodies in the coordinates of the compiled kernels: kind 0, a robot body
        # and an obstacle; kind 1, two robot bodies.
        pairs = len(geometry.collisionPairs)
        self.pair_kind = np.zeros(pairs, dtype=np.int64)
        self.pair_first = np.zeros(pairs, dtype=np.int64)
        self.pair_second = np.zeros(pairs, dtype=np.int64)
        self.pair_kind[self.body_pair_id] = 1
        self.pair_first[self.body_pair_id], self.pair_second[self.body_pair_id] = self.body_pairs.T
        self.pair_first[self.obstacle_pair_id], self.pair_second[self.obstacle_pair_id] = self.obstacle_pairs.T
        self._touching = np.empty(len(geometry.collisionPairs), dtype=np.int64)
        self.reach_m = self._reach()
        self.chain_reach_m = np.array([self._reach(chain) for chain in range(self.dof)])
        # Per collision pair: the last joint carrying the robot body of an obstacle pair (the chain that moves
        # it); -1 for a pair of two robot bodies, and for the fixed base, which no joint moves.
        self.pair_chain = np.full(len(geometry.collisionPairs), -1, dtype=np.int64)
        self.pair_chain[self.obstacle_pair_id] = self.body_joint[self.obstacle_pairs[:, 0]]
        self.checks = 0  # configurations checked with the spheres, for benchmarks
        self.mesh_checks = 0  # ... and with the meshes, where the spheres touched something
        self.plane_checks = 0  # ... and on separating planes instead of the meshes
        self.panda = panda
        # The kernels' arguments: the spheres and obstacles (every kernel), then what only the walk uses.
        self._sphere_arguments = self._arguments()
        self._model_arguments = (
            *self._sphere_arguments,
            self.pair_kind,
            self.pair_first,
            self.pair_second,
            self.pair_chain,
            self.chain_reach_m,
            self.vertex_local,
            self.body_first_vertex,
        )
        self.path_free(np.zeros((1, self.dof)))  # compiles the kernels, or loads them, now: not in a first plan
        self.checks = self.mesh_checks = self.plane_checks = 0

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

    def _walk_from(self, path: FloatArray, segment: int, t: float, local_reach: FloatArray, planes: _Planes) -> Any:
        result = _walk(path, segment, t, self.reach_m, self.options.padding_m, self._touching, local_reach,
                       planes.floor_m, self.options.plane_refresh_ratio, planes.normal, planes.exact_m, planes.known,
                       planes.bound_m, *self._model_arguments)  # fmt: skip
        self.checks += result[3]
        self.plane_checks += result[6]
        return result

    def configs_free(self, qs: FloatArray, min_clearance_m: float | None = None) -> npt.NDArray[np.bool_]:
        """For each row of ``qs`` (rad), whether the robot touches nothing: the spheres first, the meshes
        (at least ``min_clearance_m`` apart) for the pairs whose spheres touch."""
        return np.array([self.path_free(q[None, :], min_clearance_m) for q in np.atleast_2d(qs)], dtype=bool)

    def config_free(self, q: FloatArray, min_clearance_m: float | None = None) -> bool:
        floor_m = self.options.min_clearance_m if min_clearance_m is None else min_clearance_m
        return not self._any_blocked(np.ascontiguousarray(np.atleast_2d(q), dtype=float), floor_m)

    def segment_free(self, q_from: FloatArray, q_to: FloatArray, min_clearance_m: float | None = None) -> bool:
        """Whether the straight joint segment, both ends included, is free everywhere, not only at samples."""
        return self.path_free(np.vstack([q_from, q_to]), min_clearance_m)

    def segment_probably_free(self, q_from: FloatArray, q_to: FloatArray, min_clearance_m: float | None = None) -> bool:
        """Whether ``q_to`` and a few configurations inside the segment (one per 0.15 rad of the largest joint
        motion, at most seven) are free: the cheap check of a lazy planner, which must still walk the segment
        (:meth:`segment_free`) before it relies on it."""
        floor_m = self.options.min_clearance_m if min_clearance_m is None else min_clearance_m
        segment = np.vstack([q_from, q_to]).astype(float)
        return not self._any_blocked(np.vstack([segment[1:], self._probes(segment)]), floor_m)

    def clearance_m(self, q: FloatArray) -> float:
        """The meshes' smallest distance (m) over the checked pairs at ``q``; zero or less where they touch."""
        return self.panda.clearance_m(np.asarray(q, dtype=float))

    def clearance_at_least_m(self, q: FloatArray) -> float:
        """A lower bound (m) of :meth:`clearance_m`, exact where it is below the padding: the meshes are
        asked only about the pairs whose spheres touch (much cheaper than every pair)."""
        path = np.ascontiguousarray(np.atleast_2d(q), dtype=float)
        local_reach = np.empty((path.shape[1], path.shape[1]))
        _, _, _, _, _, count, _ = self._walk_from(path, 0, 0.0, local_reach, _Planes(self._touching.shape[0], 0.0))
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
        if len(path) == 2 and self._any_blocked(self._probes(path), floor_m):
            return False
        segment, t = 0, 0.0
        q = np.empty(path.shape[1])
        local_reach = np.empty((path.shape[1], path.shape[1]))
        planes = _Planes(self._touching.shape[0], floor_m)
        while True:
            arrived, segment, t, _, safe_m, count, _ = self._walk_from(path, segment, t, local_reach, planes)
            if arrived:
                return True
            _at(path, segment, t, q)
            self.mesh_checks += 1
            pairs = self._touching[:count]
            distances_m, normals = self.panda.pair_separations_m(q, pairs)
            if self.options.separating_planes:
                planes.remember(pairs, distances_m, normals)
            if segment >= path.shape[0] - 1:
                return bool(np.all(distances_m > floor_m))
            blocked, segment, t, _ = _mesh_step(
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

    @staticmethod
    def _probes(segment: FloatArray) -> FloatArray:
        """A few configurations inside a long segment (midpoint first), one per 0.15 rad of its largest joint
        motion, at most seven: most blocked segments are caught at a probe or two, before a walk that would
        creep up to the obstacle."""
        steps = min(int(np.max(np.abs(segment[1] - segment[0])) / _PROBE_SPACING_RAD), len(_PROBE_FRACTIONS))
        fractions = np.array(_PROBE_FRACTIONS[:steps])
        return np.ascontiguousarray(segment[0] + (segment[1] - segment[0]) * fractions[:, None])

    def _any_blocked(self, configs: FloatArray, floor_m: float) -> bool:
        """Whether the robot, at one of the rows of ``configs`` (each on its own), touches something or comes
        nearer than ``floor_m`` to it: the spheres first, the meshes for the pairs whose spheres touch."""
        start = 0
        while start < len(configs):
            index, count, checked = _first_touching(
                configs, start, self.options.padding_m, self._touching, *self._sphere_arguments
            )
            self.checks += checked
            if index < 0:
                return False
            self.mesh_checks += 1
            if min(self.panda.pair_distances_m(configs[index], self._touching[:count])) <= floor_m:
                return True
            start = index + 1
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
