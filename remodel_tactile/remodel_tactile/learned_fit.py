"""A wire estimator whose response is learned from a recording, not assumed (issue 14; experimental).

The refined estimator assumes one profile family, ``(1 + (d/W)^2)^-p``; a finger whose pad responds
otherwise (a layer bonded to a board dies off exponentially; a nearly incompressible one bulges beside
the wire) defeats it. This one learns the shape. Each cell's change is modelled as

    dv_k = g_k * sum_j a_j B_j(d_k),    d_k = y_k cos t - x_k sin t - offset

with d_k the signed distance of cell k from the wire's line (the pad's geometry only), g_k a per-cell
gain, B_1..B_J shared response functions of the distance's size |d| (cubic B-splines over 0..15 mm,
learned; even in d, so that no mix of them can mimic a shifted wire), and a_1..a_J the frame's
amplitudes (free per frame: force, diameter and saturation change the shape, which J = 2 functions
follow; with 3, a mix could stand in for a wire elsewhere, and near the goal 5 % of the estimates went
to the wrong side of a row on the profile model). :func:`learn_response` fits g and B to a recording by
alternating linear least squares (a per frame with g, B held; B with a, g held, smoothed by a
second-difference penalty; g with a, B held). :class:`LearnedWireEstimator` then finds (offset, angle)
by variable projection: for a pose the amplitudes are a linear least-squares solution, so the search is
over two numbers only: a coarse grid, then Gauss-Newton from its best point; the offset and angle
standard deviations come from the residual and the Jacobian there.

Experimental: measured in bench/wire_accuracy.py beside the other two; not yet used by
wire_params_node, and not yet fast enough for 500 Hz (numpy, no compiled kernel).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .errors import InvalidValueError
from .layout import DEFAULT_LAYOUT, FloatArray, PadLayout
from .wire_fit import SeedWireEstimator

SPAN_MM = 15.0  # the response functions are learned over distances 0..SPAN_MM from the wire's line
KNOT_SPACING_MM = 0.75


def _bspline_basis(d: FloatArray, knots: FloatArray) -> FloatArray:
    """Cubic B-spline basis at ``d`` (any shape): shape d.shape + (len(knots) + 2,), zero outside the span."""
    h = knots[1] - knots[0]
    count = len(knots) + 2
    u = (np.clip(d, knots[0], knots[-1]) - knots[0]) / h
    cell = np.minimum(np.floor(u).astype(int), len(knots) - 2)
    t = u - cell
    weights = np.stack(
        [(1 - t) ** 3 / 6, (3 * t**3 - 6 * t**2 + 4) / 6, (-3 * t**3 + 3 * t**2 + 3 * t + 1) / 6, t**3 / 6]
    )
    out = np.zeros((*np.shape(d), count))
    for j in range(4):
        np.put_along_axis(out, (cell + j)[..., None], weights[j][..., None], axis=-1)
    inside = (d >= knots[0]) & (d <= knots[-1])
    return np.asarray(out * inside[..., None], dtype=np.float64)


@dataclass(frozen=True)
class LearnedResponse:
    """What :func:`learn_response` learned: per-cell gains and the J response functions' spline coefficients."""

    gains: tuple[float, ...]
    coefficients: tuple[tuple[float, ...], ...]  # J x (knots + 2)
    knot_spacing_mm: float = KNOT_SPACING_MM
    span_mm: float = SPAN_MM
    frames_used: int = 0
    rms_residual_v: float = 0.0

    @property
    def knots(self) -> FloatArray:
        return np.arange(0.0, self.span_mm + 1e-9, self.knot_spacing_mm)


def signed_distances(x: FloatArray, y: FloatArray, offset_mm: FloatArray, angle_rad: FloatArray) -> FloatArray:
    """d[i, k]: cell k's signed distance from the line of pose i (the same convention as the refined fit)."""
    o = np.asarray(offset_mm, dtype=np.float64)[..., None]
    t = np.asarray(angle_rad, dtype=np.float64)[..., None]
    return y * np.cos(t) - x * np.sin(t) - o


def learn_response(
    frames_v: npt.ArrayLike,
    poses: npt.ArrayLike,
    layout: PadLayout = DEFAULT_LAYOUT,
    functions: int = 2,
    rounds: int = 25,
    smoothing: float = 1e-2,
) -> LearnedResponse:
    """Learn gains and response functions from frames (N x cells, volts, offset removed) at known poses
    (N x 2 or more: offset_mm, angle_rad, ...)."""
    frames = np.asarray(frames_v, dtype=np.float64)
    pose = np.asarray(poses, dtype=np.float64)
    if frames.ndim != 2 or frames.shape[1] != layout.cell_count or pose.shape[0] != frames.shape[0]:
        raise InvalidValueError(
            f"need N frames of {layout.cell_count} cells and N poses, got {frames.shape}, {pose.shape}"
        )
    if frames.shape[0] < 20:
        raise InvalidValueError("learning a response needs at least 20 frames")
    x, y = layout.cell_xy_mm()
    knots = np.arange(0.0, SPAN_MM + 1e-9, KNOT_SPACING_MM)
    # Functions of the distance's size: even in d, so that a mix of them cannot mimic a shifted wire.
    basis = _bspline_basis(np.abs(signed_distances(x, y, pose[:, 0], pose[:, 1])), knots)  # N x K x M
    n, cells, m = basis.shape
    gains = np.ones(cells)
    # Start: one function, the frames' mean profile; the others small and distinct.
    coef = np.zeros((functions, m))
    flat = basis.reshape(n * cells, m)
    coef[0] = np.linalg.lstsq(flat.T @ flat + 1e-3 * np.eye(m), flat.T @ frames.reshape(-1), rcond=None)[0]
    for j in range(1, functions):
        coef[j] = np.roll(coef[0], j) - np.roll(coef[0], -j)  # a different shape, to start from
        coef[j] *= 0.1 / max(np.abs(coef[j]).max(), 1e-12)
    penalty = np.diff(np.eye(m), 2, axis=0)
    penalty = penalty.T @ penalty
    amplitudes = np.ones((n, functions))
    residual = math.nan
    for _ in range(rounds):
        responses = basis @ coef.T  # N x K x J
        design = gains[None, :, None] * responses
        for i in range(n):
            amplitudes[i] = np.linalg.lstsq(design[i], frames[i], rcond=None)[0]
        # Coefficients, with the amplitudes and gains held: rows (i, k), columns (j, m).
        rows = (gains[None, :, None, None] * amplitudes[:, None, :, None] * basis[:, :, None, :]).reshape(n * cells, -1)
        lhs = rows.T @ rows + smoothing * n * np.kron(np.eye(functions), penalty)
        coef = np.linalg.solve(lhs + 1e-9 * np.eye(lhs.shape[0]), rows.T @ frames.reshape(-1)).reshape(functions, m)
        predicted = np.einsum("nkj,nj->nk", basis @ coef.T, amplitudes)
        gains = np.sum(frames * predicted, axis=0) / np.maximum(np.sum(predicted * predicted, axis=0), 1e-12)
        gains /= np.mean(gains)
        residual = float(np.sqrt(np.mean((frames - gains * predicted) ** 2)))
    return LearnedResponse(
        tuple(float(g) for g in gains),
        tuple(tuple(float(c) for c in row) for row in coef),
        frames_used=n,
        rms_residual_v=residual,
    )


@dataclass(frozen=True)
class LearnedFit:
    """One frame's estimate: pose (finger frame, mm, rad), its standard deviations, the residual."""

    in_contact: bool
    offset_mm: float
    angle_rad: float
    offset_std_mm: float
    angle_std_rad: float
    rms_residual_v: float


class LearnedWireEstimator:
    """Variable-projection fit of a frame against a :class:`LearnedResponse` (see the module docstring)."""

    def __init__(
        self,
        response: LearnedResponse,
        layout: PadLayout = DEFAULT_LAYOUT,
        contact_threshold_v: float = 0.05,
        max_offset_mm: float = 10.0,
        iterations: int = 8,
    ) -> None:
        if len(response.gains) != layout.cell_count:
            raise InvalidValueError(f"the response has {len(response.gains)} gains, the pad {layout.cell_count} cells")
        self.response = response
        self.layout = layout
        self.seed = SeedWireEstimator(layout, contact_threshold_v=contact_threshold_v)
        self.max_offset_mm = max_offset_mm
        self.iterations = iterations
        self._x, self._y = layout.cell_xy_mm()
        self._gains = np.asarray(response.gains)
        self._coef = np.asarray(response.coefficients)
        self._knots = response.knots
        offsets = np.arange(-max_offset_mm, max_offset_mm + 1e-9, 0.5)
        angles = np.arange(-1.5, 1.5 + 1e-9, 0.1)
        self._grid = np.array([(o, a) for o in offsets for a in angles])
        # The design of every grid pose, computed once: G x K x J.
        self._grid_design = self._design(self._grid[:, 0], self._grid[:, 1])

    def _design(self, offsets: FloatArray, angles: FloatArray) -> FloatArray:
        d = np.abs(signed_distances(self._x, self._y, offsets, angles))
        return np.asarray(self._gains[..., None] * (_bspline_basis(d, self._knots) @ self._coef.T), dtype=np.float64)

    def _residual(self, dv: FloatArray, offset: float, angle: float) -> FloatArray:
        design = self._design(np.array(offset), np.array(angle))
        amplitudes = np.linalg.lstsq(design, dv, rcond=None)[0]
        return np.asarray(dv - design @ amplitudes)

    def estimate(self, delta_v: npt.ArrayLike) -> LearnedFit:
        dv = np.asarray(delta_v, dtype=np.float64)
        if not self.seed.estimate(dv).in_contact:
            return LearnedFit(False, 0.0, 0.0, math.nan, math.nan, 0.0)
        # Coarse: the projected residual at every grid pose (normal equations, batched).
        design = self._grid_design
        gram = np.einsum("gkj,gkl->gjl", design, design) + 1e-9 * np.eye(design.shape[2])
        rhs = np.einsum("gkj,k->gj", design, dv)
        amplitudes = np.linalg.solve(gram, rhs[..., None])[..., 0]
        costs = np.sum((dv - np.einsum("gkj,gj->gk", design, amplitudes)) ** 2, axis=1)
        offset, angle = (float(v) for v in self._grid[int(np.argmin(costs))])
        # Fine: Gauss-Newton on (offset, angle), the Jacobian by central differences.
        step = np.array([1e-3, 1e-4])
        jacobian = np.zeros((dv.size, 2))
        r = self._residual(dv, offset, angle)
        for _ in range(self.iterations):
            for p in range(2):
                delta = np.zeros(2)
                delta[p] = step[p]
                jacobian[:, p] = (
                    self._residual(dv, offset + delta[0], angle + delta[1])
                    - self._residual(dv, offset - delta[0], angle - delta[1])
                ) / (2 * step[p])
            try:
                move = -np.linalg.lstsq(jacobian, r, rcond=None)[0]
            except np.linalg.LinAlgError:
                break
            trial = self._residual(dv, offset + move[0], angle + move[1])
            if trial @ trial >= r @ r:
                move *= 0.5
                trial = self._residual(dv, offset + move[0], angle + move[1])
                if trial @ trial >= r @ r:
                    break
            offset, angle, r = offset + float(move[0]), angle + float(move[1]), trial
            if abs(move[0]) < 1e-4 and abs(move[1]) < 1e-5:
                break
        functions = self._coef.shape[0]
        dof = max(dv.size - 2 - functions, 1)
        sigma2 = float(r @ r) / dof
        try:
            covariance = sigma2 * np.linalg.inv(jacobian.T @ jacobian)
            stds = (math.sqrt(max(covariance[0, 0], 0.0)), math.sqrt(max(covariance[1, 1], 0.0)))
        except np.linalg.LinAlgError:
            stds = (math.nan, math.nan)
        # The same line with the angle turned by pi has the opposite offset.
        turns = math.floor((angle + math.pi / 2) / math.pi)
        angle -= turns * math.pi
        offset *= -1.0 if turns % 2 else 1.0
        return LearnedFit(True, offset, angle, stds[0], stds[1], math.sqrt(float(r @ r) / dv.size))
