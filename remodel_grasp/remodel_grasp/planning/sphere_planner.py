"""RRT-Connect over the sphere model: joint paths around obstacles in milliseconds.

Bidirectional RRT (Kuffner and LaValle's RRT-Connect: one tree grows from each end, each new node
pulls the other tree towards it) in plain numpy. Edges are checked lazily (as in lazy PRM and
LazyRRT): while the trees grow, a new edge is checked only at its end and at a few probes inside;
once the trees join, the edges of the joining path are walked continuously by
:meth:`SphereModel.path_free` (one call into compiled code each), and a blocked one is cut from its
tree with everything grown from it, and the trees grow on. Most edges never lie on a joining path,
and near an obstacle a continuous walk costs tens of steps. The path found is shortened by shortcuts
(each walked the same way) and finally checked against the meshes with coal, so the sphere model
can only ever make the planner more careful, never let a collision through.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from remodel_common.errors import ConfigurationError

from remodel_grasp.errors import PlanningError, PlanningTimeoutError

from .panda_model import PandaModel
from .spheres import SphereModel

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SpherePlannerOptions:
    """Budget and step sizes of :class:`SpherePlanner`."""

    range_rad: float = 1.0  # longest extension of a tree (joint-space Euclidean)
    timeout_s: float = 1.0
    # After the greedy pass, each corner cut at the first of these fractions of its legs that is free.
    corner_fractions: tuple[float, ...] = (0.7, 0.35)
    # Then random shortcuts for at most this long (s), stopping after shortcut_misses in a row that collide.
    # Off by default: after the corner cuts they made the trajectories longer, not shorter (each adds two
    # waypoints for the parametrisation to blend), and cost milliseconds near obstacles.
    shortcut_time_s: float = 0.0
    shortcut_misses: int = 8
    # Lazy tree growth: a new edge is checked at its end and at a few probes inside; edges are walked
    # continuously only once they lie on a path joining the two trees (a blocked one is cut with all grown
    # from it). False: every edge walked as it is added.
    lazy_edges: bool = True
    # The final check of the returned path against the meshes (coal), independent of the spheres' walk.
    mesh_check_resolution_rad: float = 0.25

    def validated(self) -> SpherePlannerOptions:
        for name in ("range_rad", "timeout_s", "mesh_check_resolution_rad"):
            if getattr(self, name) <= 0.0:
                raise ConfigurationError(name, f"{getattr(self, name)} must be positive")
        if self.shortcut_time_s < 0.0:
            raise ConfigurationError("shortcut_time_s", f"{self.shortcut_time_s} must not be negative")
        if any(not 0.0 < f <= 1.0 for f in self.corner_fractions):
            raise ConfigurationError("corner_fractions", f"{self.corner_fractions}: each must be in (0, 1]")
        if self.shortcut_misses < 0:
            raise ConfigurationError("shortcut_misses", f"{self.shortcut_misses} must not be negative")
        return self


class _Tree:
    """Nodes (rows, rad) and their parents, in arrays that grow by doubling."""

    def __init__(self, root: FloatArray) -> None:
        self.nodes = np.empty((64, root.shape[0]))
        self.parents = np.empty(64, dtype=np.int64)
        self.nodes[0], self.parents[0] = root, -1
        self.size = 1

    def add(self, q: FloatArray, parent: int) -> int:
        if self.size == len(self.parents):
            self.nodes = np.concatenate([self.nodes, np.empty_like(self.nodes)])
            self.parents = np.concatenate([self.parents, np.empty_like(self.parents)])
        self.nodes[self.size], self.parents[self.size] = q, parent
        self.size += 1
        return self.size - 1

    def nearest(self, q: FloatArray) -> int:
        return int(np.argmin(np.sum((self.nodes[: self.size] - q) ** 2, axis=1)))

    def cut(self, index: int) -> None:
        """Removes node ``index`` and everything grown from it: their rows are set to infinity, so that
        :meth:`nearest` never picks them (a parent always has a lower index than its children)."""
        gone = np.zeros(self.size, dtype=bool)
        gone[index] = True
        for k in range(index + 1, self.size):
            gone[k] = gone[self.parents[k]]
        self.nodes[: self.size][gone] = np.inf

    def branch(self, index: int) -> list[FloatArray]:
        """The nodes from ``index`` back to the root."""
        branch = []
        while index >= 0:
            branch.append(self.nodes[index])
            index = int(self.parents[index])
        return branch


class SpherePlanner:
    """Plans with the sphere model of ``panda``; not thread-safe (one plan at a time)."""

    def __init__(
        self,
        panda: PandaModel,
        spheres: SphereModel | None = None,
        options: SpherePlannerOptions = SpherePlannerOptions(),
        seed: int = 0,
    ) -> None:
        self.panda = panda
        self.spheres = spheres if spheres is not None else SphereModel(panda)
        self.options = options.validated()
        self.rng = np.random.default_rng(seed)
        self.iterations = 0  # tree extensions in the last plan, for benchmarks
        self.cut_edges = 0  # ... and lazy edges found blocked when walked (each cut with its subtree)
        self._floor_m = self.spheres.options.min_clearance_m  # the clearance the current plan keeps

    def _free(self, q_from: FloatArray, q_to: FloatArray) -> bool:
        return self.spheres.segment_free(q_from, q_to, self._floor_m)

    def plan(self, q_start: FloatArray, q_goal: FloatArray, timeout_s: float | None = None) -> FloatArray:
        """Waypoints (rows, rad) from ``q_start`` to ``q_goal``, free for the spheres and the meshes.

        The path keeps the sphere model's ``min_clearance_m`` from everything, or half the clearance of
        an end that is nearer than that. Raises PlanningTimeoutError when no path is found in the
        budget, PlanningError when the meshes refuse the path (which the sphere model's cover rules out
        unless the model is wrong).
        """
        q_start, q_goal = np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float)
        deadline = time.perf_counter() + float(timeout_s or self.options.timeout_s)
        # Paths keep the spheres' clearance, except that an end nearer than that may be left: half its own.
        ends_m = min(self.spheres.clearance_at_least_m(q_start), self.spheres.clearance_at_least_m(q_goal))
        self._floor_m = max(min(self.spheres.options.min_clearance_m, ends_m / 2.0), 0.0)
        if self._free(q_start, q_goal):
            path = np.stack([q_start, q_goal])
        else:
            path = self._shortcut(self._connect(q_start, q_goal, deadline))
        if not self.panda.path_valid(path, self.options.mesh_check_resolution_rad):
            raise PlanningError(
                "a path free for the sphere model touches the meshes: the sphere model does not cover the robot; "
                "not returned"
            )
        return path

    def _steer(self, q_from: FloatArray, q_to: FloatArray) -> tuple[FloatArray, bool]:
        """The point at most ``range_rad`` from ``q_from`` towards ``q_to``; whether it is ``q_to``."""
        delta = q_to - q_from
        distance = float(np.linalg.norm(delta))
        if distance <= self.options.range_rad:
            return q_to, True
        return q_from + delta * (self.options.range_rad / distance), False

    def _connect(self, q_start: FloatArray, q_goal: FloatArray, deadline: float) -> FloatArray:
        trees = (_Tree(q_start), _Tree(q_goal))
        self.cut_edges = 0
        # Nodes whose edge to their parent has been walked and found free, per tree.
        walked: tuple[set[int], set[int]] = (set(), set())
        lazy = self.options.lazy_edges

        def edge_ok(q_from: FloatArray, q_to: FloatArray) -> bool:
            if lazy:
                return self.spheres.segment_probably_free(q_from, q_to, self._floor_m)
            return self._free(q_from, q_to)

        growing = 0
        low, high = self.panda.lower_limits, self.panda.upper_limits
        self.iterations = 0
        while time.perf_counter() < deadline:
            self.iterations += 1
            tree, other = trees[growing], trees[1 - growing]
            sample = self.rng.uniform(low, high)
            near = tree.nearest(sample)
            q_new, _ = self._steer(tree.nodes[near], sample)
            if edge_ok(tree.nodes[near], q_new):
                new = tree.add(q_new, near)
                if not lazy:
                    walked[growing].add(new)
                # Pull the other tree towards the new node, one range at a time, until blocked or joined.
                reach = other.nearest(q_new)
                while True:
                    q_next, arrived = self._steer(other.nodes[reach], q_new)
                    if not edge_ok(other.nodes[reach], q_next):
                        break
                    reach = other.add(q_next, reach)
                    if not lazy:
                        walked[1 - growing].add(reach)
                    if arrived:
                        ends = (new, reach) if growing == 0 else (reach, new)
                        path = self._walk_joined(trees, walked, ends)
                        if path is not None:
                            return path
                        break
            growing = 1 - growing
        raise PlanningTimeoutError(
            f"RRT-Connect over the sphere model found no path in {self.iterations} extensions "
            "(the goal may be enclosed by obstacles; try a longer timeout)"
        )

    def _walk_joined(
        self, trees: tuple[_Tree, _Tree], walked: tuple[set[int], set[int]], ends: tuple[int, int]
    ) -> FloatArray | None:
        """The path through the joined trees (``ends``: the node of each where they meet) if every edge on it
        is free when walked; else None, with the first blocked edge's child and everything grown from it cut
        from its tree. Edges walked once are remembered in ``walked``."""
        for side in (0, 1):
            tree, index = trees[side], ends[side]
            chain = []
            while tree.parents[index] >= 0:
                chain.append(index)
                index = int(tree.parents[index])
            for child in reversed(chain):  # from the root out: a blocked edge near the root cuts most
                if child in walked[side]:
                    continue
                if not self._free(tree.nodes[int(tree.parents[child])], tree.nodes[child]):
                    tree.cut(child)
                    self.cut_edges += 1
                    return None
                walked[side].add(child)
        from_start, from_goal = trees[0].branch(ends[0]), trees[1].branch(ends[1])
        return np.array(from_start[::-1] + from_goal[1:])

    def _shortcut(self, path: FloatArray) -> FloatArray:
        """Greedy: from each kept waypoint, jump to the farthest one a free segment reaches; then the corners
        cut; then, for ``shortcut_time_s``, random shortcuts between points along the path."""
        kept = [0]
        while kept[-1] < len(path) - 1:
            i = kept[-1]
            j = len(path) - 1
            while j > i + 1 and not self._free(path[i], path[j]):
                j -= 1
            kept.append(j)
        path = path[kept]
        if self.options.corner_fractions:
            path = self._cut_corners(path)
        stop = time.perf_counter() + self.options.shortcut_time_s
        misses = 0
        while len(path) > 2 and misses < self.options.shortcut_misses and time.perf_counter() < stop:
            a, b = sorted(self.rng.uniform(0.0, len(path) - 1, 2))
            i, j = int(a), int(b)
            if i == j:
                continue
            q_a = path[i] + (path[i + 1] - path[i]) * (a - i)
            q_b = path[j] + (path[min(j + 1, len(path) - 1)] - path[j]) * (b - j)
            if self._free(q_a, q_b):
                path = _drop_repeats(np.vstack([path[: i + 1], q_a, q_b, path[j + 1 :]]))
                misses = 0
            else:
                misses += 1
        return path

    def _cut_corners(self, path: FloatArray) -> FloatArray:
        """Each inner waypoint's corner cut, once, where the segment between the points at a fraction of its
        two legs is free (``corner_fractions``, the first free one kept): a sharp turn at a waypoint makes
        the arm stop there, two gentler ones can be blended."""
        out = [path[0]]
        for i in range(1, len(path) - 1):
            before, here, after = out[-1], path[i], path[i + 1]
            for fraction in self.options.corner_fractions:
                q_a = here + (before - here) * fraction
                q_b = here + (after - here) * fraction
                if self._free(q_a, q_b):
                    out += [q_a, q_b]
                    break
            else:
                out.append(here)
        out.append(path[-1])
        return _drop_repeats(np.array(out))


def _drop_repeats(path: FloatArray) -> FloatArray:
    keep = np.ones(len(path), dtype=bool)
    keep[1:] = np.max(np.abs(np.diff(path, axis=0)), axis=1) > 1e-9
    return path[keep]
