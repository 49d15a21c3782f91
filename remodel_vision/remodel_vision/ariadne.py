"""From a cable mask to ordered cables, in the manner of ARIADNE (De Gregorio, Palli, Di Stefano 2019).

1. superpixels (SLIC, :mod:`remodel_vision.superpixels`) inside the mask;
2. the region adjacency graph of the superpixels (regions that touch);
3. endpoints: regions with one neighbour (or, for a closed walk, the two
   farthest apart);
4. a walk from each endpoint that, at every region, moves to the neighbour
   that bends the path least, so that at a crossing it keeps to its own cable;
   regions of an earlier walk may be crossed again, its endpoints not;
5. each walk's region centroids, in order, give a spline (s = 0 on the left).

Cables are returned left to right by the left end of their centreline (those that leave the image on
its left side first, top to bottom); each one's spline is fitted when first asked for. No rclpy here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import cv2
import numpy as np
import numpy.typing as npt

from .cable_model import CableSpline, fit_cable_spline, splinable_centreline
from .errors import NoCableError
from .superpixels import masked_slic, region_adjacency

FloatArray = npt.NDArray[np.float64]
# A cable whose centreline ends this close to the image's left side leaves the image there.
LEFT_EDGE_PX = 2.0


@dataclass(frozen=True)
class RegionGraph:
    """Superpixels of the mask and which of them touch."""

    labels: npt.NDArray[np.int32]  # 0 outside the mask, 1..N inside
    centroids_px: FloatArray  # (N + 1, 2) (u, v); row 0 unused
    sizes: npt.NDArray[np.int64]  # (N + 1,) pixels per region
    neighbours: list[set[int]]  # index 0 unused

    @property
    def region_count(self) -> int:
        return len(self.neighbours) - 1

    @cached_property
    def centroid_lists(self) -> tuple[list[float], list[float]]:
        """Centroid u and v as Python lists (for the walk's scalar arithmetic)."""
        return self.centroids_px[:, 0].tolist(), self.centroids_px[:, 1].tolist()


def region_graph(
    mask: npt.NDArray[np.bool_],
    image: npt.NDArray[np.uint8] | None = None,
    region_size_px: float = 10.0,
    slic_iterations: int = 5,
) -> RegionGraph:
    """SLIC superpixels restricted to ``mask`` and their adjacency (8-connected).

    Five SLIC iterations: on a thin mask the regions barely move after that.
    """
    if not mask.any():
        raise NoCableError("the mask is empty")
    labels, count = masked_slic(mask, region_size_px, image, iterations=slic_iterations)
    sizes, centroids, neighbours = region_adjacency(labels, count)
    return RegionGraph(labels, centroids, sizes, neighbours)


def _components(graph: RegionGraph) -> list[list[int]]:
    seen: set[int] = set()
    parts = []
    for start in range(1, graph.region_count + 1):
        if start in seen or graph.sizes[start] == 0:
            continue
        stack, part = [start], []
        seen.add(start)
        while stack:
            node = stack.pop()
            part.append(node)
            for nxt in graph.neighbours[node]:
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append(nxt)
        parts.append(part)
    return parts


def _endpoints(graph: RegionGraph, part: list[int]) -> list[int]:
    ends = [n for n in part if len(graph.neighbours[n]) == 1]
    if ends or len(part) < 2:
        return ends or part[:1]
    # No region with one neighbour (a closed or blob-like part): the two farthest regions.
    pts = graph.centroids_px[part]
    d = np.hypot(pts[:, None, 0] - pts[None, :, 0], pts[:, None, 1] - pts[None, :, 1])
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return [part[int(i)], part[int(j)]]


def walk(graph: RegionGraph, start: int, blocked: set[int], max_turn_rad: float = math.radians(70)) -> list[int]:
    """Regions from ``start`` onward, each time to the neighbour that turns least; never into ``blocked``.

    Plain floats, not numpy: a step looks at two to six neighbours, where
    numpy's per-call overhead cost more than the arithmetic.
    """
    us, vs = graph.centroid_lists
    path = [start]
    visited = {start}
    heading: tuple[float, float] | None = None
    current = start
    while True:
        here_u, here_v = us[current], vs[current]
        choice, best, best_unit = -1, math.inf, (0.0, 0.0)
        for n in graph.neighbours[current]:
            if n in visited or n in blocked:
                continue
            du, dv = us[n] - here_u, vs[n] - here_v
            length = max(math.hypot(du, dv), 1e-9)
            unit = (du / length, dv / length)
            if heading is None:
                score = -length  # first step: toward the bulk of the cable (the farthest neighbour)
            else:
                score = math.acos(min(max(unit[0] * heading[0] + unit[1] * heading[1], -1.0), 1.0))
            if score < best:
                choice, best, best_unit = n, score, unit
        if choice < 0 or (heading is not None and best > max_turn_rad):
            return path
        current = choice
        # Smooth the heading a little so one crooked region does not derail the walk.
        if heading is None:
            heading = best_unit
        else:
            hu, hv = 0.4 * heading[0] + 0.6 * best_unit[0], 0.4 * heading[1] + 0.6 * best_unit[1]
            norm = max(math.hypot(hu, hv), 1e-12)
            heading = (hu / norm, hv / norm)
        visited.add(current)
        path.append(current)


def _normalise(v: FloatArray) -> FloatArray:
    return v / max(float(np.hypot(v[0], v[1])), 1e-12)


def extend_to_mask_ends(points_px: FloatArray, mask: npt.NDArray[np.bool_], step_px: float = 1.0) -> FloatArray:
    """Prolong both ends of an ordered centreline along their tangent while still inside the mask.

    The walk ends at the centroid of the last region, about half a region
    short of where the cable leaves the image or ends; s is measured on the
    whole visible cable.
    """
    height, width = mask.shape
    out = [points_px]
    for end, inner in ((0, min(3, len(points_px) - 1)), (-1, max(-4, -len(points_px)))):
        tip = points_px[end]
        direction = _normalise(tip - points_px[inner])
        # Plain floats: a step is two additions and a look-up, where numpy's per-call overhead dominated.
        step_u, step_v = float(step_px * direction[0]), float(step_px * direction[1])
        probe_u, probe_v = float(tip[0]), float(tip[1])
        extra: list[tuple[float, float]] = []
        for _ in range(int(4 * width)):
            probe_u, probe_v = probe_u + step_u, probe_v + step_v
            u, v = round(probe_u), round(probe_v)
            if not (0 <= u < width and 0 <= v < height) or not mask[v, u]:
                break
            extra.append((probe_u, probe_v))
        if extra:
            block = np.array([*extra[:: max(int(4 / step_px), 1)], extra[-1]])
            out = [block[::-1], *out] if end == 0 else [*out, block]
    return np.concatenate(out)


def _end_direction(points_px: FloatArray, end: int, reach_px: float) -> FloatArray:
    """Unit vector out of the centreline at ``end`` (0 or -1), from the point ``reach_px`` back along it."""
    inward = points_px[::-1] if end == -1 else points_px  # from the tip into the cable
    steps = np.hypot(*np.diff(inward, axis=0).T)
    back = int(np.searchsorted(np.cumsum(steps), reach_px)) + 1
    return _normalise(inward[0] - inward[min(back, len(inward) - 1)])


def join_across_gaps(
    walks: list[tuple[list[int], FloatArray]],
    shape: tuple[int, int],
    max_gap_px: float,
    max_turn_rad: float = math.radians(30),
    reach_px: float = 20.0,
) -> list[tuple[list[int], FloatArray]]:
    """Join pieces of one cable that a gap in the mask split: pairs of ends at most ``max_gap_px`` apart
    whose centrelines each point at the other end, to within ``max_turn_rad``, nearest pairs first.

    ``walks`` are (regions, centreline in image pixels) pairs. An end on the image's border is where a
    cable leaves the image, never joined. A mask breaks a cable where something crosses over it, where
    its colour is the background's, or where it is thinner than the network resolves (thin cables on
    a busy print); each piece alone gives a grasp point far from the cable's middle.
    """
    height, width = shape
    pieces = list(walks)
    cos_turn = math.cos(max_turn_rad)

    def free(tip: FloatArray) -> bool:
        return bool(2.0 <= tip[0] <= width - 3.0 and 2.0 <= tip[1] <= height - 3.0)

    def ends_of(pts: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
        return [(pts[end], _end_direction(pts, end, reach_px)) for end in (0, -1)]

    ends = [ends_of(pts) for _, pts in pieces]  # a joined piece's outer ends are its pieces' ends
    while len(pieces) > 1:
        best: tuple[float, int, int, int, int] | None = None
        for i in range(len(pieces)):
            for j in range(i + 1, len(pieces)):
                for a in (0, 1):
                    tip_a, out_a = ends[i][a]
                    if not free(tip_a):
                        continue
                    for b in (0, 1):
                        tip_b, out_b = ends[j][b]
                        gap = tip_b - tip_a
                        distance = float(np.hypot(*gap))
                        if distance > max_gap_px or not free(tip_b):
                            continue
                        along = gap / max(distance, 1e-9)
                        turn_a, turn_b = float(out_a @ along), float(-(out_b @ along))
                        if distance > 1.0 and (turn_a < cos_turn or turn_b < cos_turn):
                            continue
                        if float(out_a @ -out_b) < cos_turn:
                            continue
                        cost = distance * (3.0 - turn_a - turn_b)  # near and straight on: cheapest
                        if best is None or cost < best[0]:
                            best = (cost, i, a, j, b)
        if best is None:
            return pieces
        _, i, a, j, b = best
        regions_i, pts_i = pieces[i]
        regions_j, pts_j = pieces[j]
        first = pts_i if a == 1 else pts_i[::-1]  # ends at the joined end
        second = pts_j if b == 0 else pts_j[::-1]  # starts at it
        joined = (regions_i + regions_j, np.concatenate([first, second]))
        joined_ends = [ends[i][1 - a], ends[j][1 - b]]  # first's start, second's end
        pieces = [piece for k, piece in enumerate(pieces) if k not in (i, j)] + [joined]
        ends = [e for k, e in enumerate(ends) if k not in (i, j)] + [joined_ends]
    return pieces


def typical_width_px(mask: npt.NDArray[np.bool_]) -> float:
    """The mask's typical stroke width, px: twice the median distance to the background along its ridges.

    (Ridge pixels: local maxima of the distance transform. A cable's width there is twice the distance.)
    """
    distance = cv2.distanceTransform(mask.astype(np.uint8), cv2.DIST_L2, 3)
    ridge = (distance > 0) & (distance >= cv2.dilate(distance, np.ones((3, 3), np.uint8)))
    return 2.0 * float(np.median(distance[ridge])) if ridge.any() else 0.0


@dataclass(frozen=True)
class DetectedCable:
    regions: list[int]
    centroids_px: FloatArray  # (N, 2) in walk order, left end first, prolonged to the mask's ends
    region_labels: npt.NDArray[np.int32] = field(repr=False)  # the graph's superpixels, at its work scale
    found_in: npt.NDArray[np.bool_] = field(repr=False)  # the mask the cable was found in, image pixels
    smoothing_px: float = 2.0  # the spline's RMS distance from the centreline points

    @cached_property
    def spline(self) -> CableSpline:
        """The smoothing B-spline through the centreline, by normalised arc length (s = 0 at the left).

        Fitted when first asked for: the grasp needs one cable's, and fitting every cable's took half
        of the graph walk's time (0.4 ms a cable, eight cables on a typical real mask).
        """
        return fit_cable_spline(self.centroids_px, smoothing_px=self.smoothing_px)

    @cached_property
    def mask(self) -> npt.NDArray[np.bool_]:
        """The pixels of its superpixels (the cable's instance mask), at the image's size.

        Made when first asked for: the grasp needs only the splines, and
        making every cable's mask took about a fifth of the graph walk's time.
        """
        in_path = np.zeros(int(self.region_labels.max()) + 1, dtype=bool)
        in_path[self.regions] = True
        instance = np.asarray(in_path[self.region_labels], dtype=bool)
        if instance.shape != self.found_in.shape:
            full_size = (self.found_in.shape[1], self.found_in.shape[0])
            instance = cv2.resize(instance.astype(np.uint8), full_size, interpolation=cv2.INTER_NEAREST) > 0
            instance &= self.found_in
        return instance


def detect_cables(
    mask: npt.NDArray[np.bool_],
    image: npt.NDArray[np.uint8] | None = None,
    region_size_px: float = 10.0,
    min_length_px: float = 40.0,
    work_scale: float = 0.5,
    regions_at_least_as_wide_as_cable: bool = True,
    max_gap_widths: float = 8.0,
) -> list[DetectedCable]:
    """Every cable in ``mask``, left to right. Raises NoCableError when there is none.

    The superpixel graph is built on the mask resized by ``work_scale`` (the
    segmentation network's own resolution by default: four times less work);
    centroids, splines and instance masks are in the full image's pixels.
    With ``regions_at_least_as_wide_as_cable``, superpixels are made at least
    as large as the mask's typical width (:func:`typical_width_px`): on a
    cable wider than ``region_size_px`` the regions lie side by side across
    it and the walk zig-zags between them (a 40 px cable's centreline came out
    15 px off with 10 px regions). Pieces of one cable that a gap in the mask split are joined where
    their ends are at most ``max_gap_widths`` typical widths apart and point at each other
    (:func:`join_across_gaps`; 0: never).
    """
    if not mask.any():
        raise NoCableError("the mask is empty")
    full_mask = mask
    cable_width_px = typical_width_px(mask)
    if regions_at_least_as_wide_as_cable:
        region_size_px = max(region_size_px, cable_width_px)
    if work_scale != 1.0:
        size = (max(round(mask.shape[1] * work_scale), 1), max(round(mask.shape[0] * work_scale), 1))
        mask = cv2.resize(mask.astype(np.float32), size, interpolation=cv2.INTER_AREA) > 0.25
        if image is not None:
            image = np.asarray(cv2.resize(image, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)
        region_size_px *= work_scale
        min_length_px *= work_scale
    graph = region_graph(mask, image, region_size_px)
    walks: list[tuple[list[int], FloatArray]] = []
    for part in _components(graph):
        ends = _endpoints(graph, part)
        used_ends: set[int] = set()
        taken: set[int] = set()
        # Leftmost endpoints first, so each walk starts at a cable's left end where it can.
        for start in sorted(ends, key=lambda n: graph.centroids_px[n, 0]):
            if start in used_ends:
                continue
            path = walk(graph, start, blocked=used_ends - {start})
            used_ends.add(start)
            if path[-1] in ends:
                used_ends.add(path[-1])
            if len(path) < 3:
                continue
            pts = graph.centroids_px[path]
            if float(np.sum(np.hypot(*np.diff(pts, axis=0).T))) < min_length_px:
                continue
            if len(set(path) - taken) < 0.5 * len(path):
                continue  # mostly regions of an earlier walk: the same cable walked back
            taken.update(path)
            walks.append((path, extend_to_mask_ends((pts + 0.5) / work_scale - 0.5, full_mask)))  # full size
    if max_gap_widths > 0 and len(walks) > 1:
        walks = join_across_gaps(walks, full_mask.shape, max_gap_widths * max(cable_width_px, 1.0))
    cables: list[DetectedCable] = []
    for path, pts in walks:
        try:
            splinable_centreline(pts)  # its spline is fitted when asked for; a cable must have one
        except NoCableError:
            continue
        ordered = pts if pts[0, 0] <= pts[-1, 0] else pts[::-1]
        cables.append(DetectedCable(path, ordered, graph.labels, full_mask))
    if not cables:
        raise NoCableError("no elongated region in the mask is long enough to be a cable")
    cables.sort(key=_left_to_right)
    return cables


def _left_to_right(cable: DetectedCable) -> tuple[float, float]:
    """Order by the centreline's left end; ends on the image's left edge (several cables leave it there,
    a pixel or so apart) first, top to bottom."""
    u, v = (float(c) for c in cable.centroids_px[0])
    return (-1.0, v) if u < LEFT_EDGE_PX else (u, v)
