"""A wire estimator whose response is learned from a recording, not assumed (issue 14).

The refined estimator assumes one profile family, ``(1 + (d/W)^2)^-p``; a finger whose pad responds
otherwise (a layer bonded to a board dies off exponentially; a nearly incompressible one bulges beside
the wire) defeats it. This one learns the shape. Each cell's change is modelled as

    dv_k = g_k * sum_j a_j B_j(|d_k|),    d_k = (y_k + dy_k) cos t - (x_k + dx_k) sin t - offset

with d_k the signed distance of cell k from the wire's line, (dx_k, dy_k) the cell's learned shift from
its nominal place (photo-reflectors are not placed exactly), g_k a per-cell gain, B_1..B_J shared
response functions of the distance's size |d| (cubic B-splines over 0..15 mm, learned; even in d, so
that no mix of them can mimic a shifted wire, and flat at d = 0, as a pad's deflection is smooth across
the wire's line: a function of |d| with a slope at 0 has a cusp there, which biased fits whose wire lay
along a row of cells, near the grasp goal most of all), and a_1..a_J the frame's amplitudes (per frame:
force, diameter and saturation change the shape, which J = 2 functions follow; with 3, a mix could
stand in for a wire elsewhere). The amplitudes are held near those the recording had, by a Gaussian
prior with the recording's mean and covariance of them: left free, on a finger whose cells saturate,
ten to twenty times any second amplitude the recording had let the pair stand in for a wire 2 mm
further out (offsets past 4 mm on sim_serial.foundation_finger's saturating design).

A cell's reading also carries a share of its neighbours' signals (light from a neighbour's emitter, a
pad that couples them): readings = (I + sum_p c_p N_p) signals over four kinds of neighbour (row,
column, diagonal, anti-diagonal; :func:`neighbour_pairs`). The shares c_p are learned with the
response and taken out of every frame before its fit. Inside the pad a symmetric leak only widens the
response, which the functions absorb; at the pad's edges and for a wire at an angle it does not, and
there it biased the fit (bench/foreign_fingers.py's 12 % crosstalk design, validation contacts: 0.035
-> 0.030 and 0.029 mm near the goal).

:func:`learn_response` fits g, B and the shifts to a recording by alternating least squares (a per
frame with the rest held; B with a, g held, smoothed by a second-difference penalty; g with a, B held;
each cell's shift by a Gauss-Newton step on its own residuals, shrunk toward the nominal place; the
neighbours' shares with B, in one step). It then learns how far to trust the fit's own standard
deviations: k-fold over the recording, the 95th percentile of |error| / reported deviation on held-out
frames sets a scale, so that about 95 % of the errors fall inside the reported 2 sigma on a finger like
the recorded one. The offset's deviation follows the fit's misfit less than in proportion (its errors
are more the learned response's bias than noise); the angle's grows with the fitted load tilt (the
tilt's prior leaves part of a real tilt unfitted) and with the wire's angle (:class:`DeviationForm`).
The same held-out frames show the offset's bias where the learned response cannot follow the finger
(a crowned pad's load falls off toward its edge; the rig's uniform poses put it at every offset): as a
function of the estimated offset, linear between knots 1 mm apart, it is learned and taken off every
estimate, where a cross-validation over those frames finds it larger than the correction's own noise
(:func:`learn_bias_correction`); the offset's scale is then learned from the corrected held-out errors.

:class:`LearnedWireEstimator` finds (offset, angle) by variable projection: for a pose the amplitudes
are a linear least-squares solution, so the search is over two numbers only. A coarse grid (0.5 mm x
0.1 rad) ranks the poses; Gauss-Newton runs from the best few that are not grid neighbours (a narrow
response has narrow valleys that one start misses), a few iterations each, then the best on to
convergence. All of it is compiled (numba).

The load need not be even along the wire: a cable pulled to one side, a jaw not quite parallel or a
curved cable press one end of the chord harder. The final fit therefore has a third unknown, the
tilt, that scales each cell's response by 1 + tilt * u_k / 10 mm (u_k the cell's place along the
wire), found with the pose (the amplitudes still projected out) and held near an even load by a
weak prior; its uncertainty widens the pose's. Left out, a tilt of 0.3 biased the angle by about
0.01 rad near the goal.

A learned response misses a finger's strongest cells by more than its weak ones (saturating optics, a
layer that spreads a hard press differently): the recording's own residuals give that law, a misfit of
sqrt(floor^2 + (per_signal * v)^2) at a reading of v (:func:`misfit_law`), and the final fit weights
each cell by its inverse, so that the cells the response describes well decide more of the pose.

A cell driven to its converter's limit (the 12-bit ADC's top or bottom) reads the same value however
much harder it is pressed: such a reading says only that the signal went past. The recording shows
which cells get there, as a pile of frames at exactly one extreme reading (:func:`find_cut_offs`); the
response is learned without those readings, and a frame's final fit leaves out every cell that reads at
(within 10 mV of) its cut-off. A finger whose cells rest high in the converter's range otherwise had its
angle's p95 out of target (bench/foreign_fingers.py's ``thick_layer_adc_clipping``, docs/BENCHMARKS.md).
A cell stuck at one reading in every frame is cut off at both ends by the same rule, and never counts.

The starts run in the order of their grid cost and stop once one explains the frame down to the
calibration frames' own misfit (most frames need one); the grid's costs are computed in single
precision (they only rank the starts).

Choices made on a validation split (contacts of seed 777, not the benchmark's test contacts): learned
shifts, 0.5 mm knots, six starts of two iterations, the tilt in the final fit only (the starts' fits
keep an even load), its prior and when the starts stop, the functions' zero slope at the wire's line
and session 30's deviations' forms; the amplitudes' prior's weight, the neighbours' shares' ridge and
the present deviations' forms on the same contacts and more draws, and on fingers that are not the
presets (bench/foreign_fingers.py; docs/BENCHMARKS.md); the bias correction's knots, ridges and rule
on seeds 777 and 778 of both.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from remodel_common.compiled import compiled, compiled_fast

from .errors import InvalidValueError
from .layout import DEFAULT_LAYOUT, FloatArray, PadLayout
from .protocol import VOLTS_PER_COUNT
from .wire_fit import WireFit

SPAN_MM = 15.0  # the response functions are learned over distances 0..SPAN_MM from the wire's line
KNOT_SPACING_MM = 0.5
TILT_PER_MM = 0.1  # the load's tilt is stated per 10 mm along the wire
# The tilt's prior, as a fraction of the frame's energy per unit tilt squared. Session 15 chose 0.003 on
# the validation split (seed 777, the presets; against 0, 0.01, 0.03, 0.1, 0.3 and 1); session 38 chose
# 0.006 against 0.003, 0.0045 and 0.008 on the validation contacts of seeds 777 to 780 (against 0.012
# to 0.05 on 777 and 778), the presets and bench/foreign_fingers.py's designs: near the pad's edge,
# where the wire has cells on one side only, a tilt and a turn of the wire change the frame almost
# alike, and a weaker prior lets the tilt take part of the angle (docs/BENCHMARKS.md). Session 40 tried
# it the same for every frame (a share of the recording's mean energy), scaled with the frame's energy
# to the powers 0.5, -0.5 and -1, and as a Bayesian spread of the tilt against the frame's expected
# misfit (0.069 and 0.082) on the same draws: none better on both the targets missed and the shares.
TILT_PRIOR = 0.006
# Starts stop once one leaves no more misfit than the calibration frames had on average: chosen on the
# validation split (1.0 against 0, 0.8, 1.5, 2 and 3: 30 % less time, the same errors but for the
# profile finger's offset over the whole range, 0.024 -> 0.028 mm).
ENOUGH_RMS_FACTOR = 1.0
# The frame's amplitudes are held near those the calibration frames had (a Gaussian prior, their mean and
# covariance, weighted by this times the calibration's squared misfit per cell): free amplitudes let a
# large multiple of the second function stand in for a wire a few mm away on a finger whose cells
# saturate (an amplitude 10 to 20 times any the recording had, at offsets past 4 mm). Chosen on the
# validation contacts (seeds 777 and 778) of the presets and of bench/foreign_fingers.py's designs: 1
# against 0, 3 and 10 (3 and 10 bias the profile and thick-layer fingers; docs/BENCHMARKS.md).
AMPLITUDE_PRIOR_WEIGHT = 1.0
# The neighbours' light in each cell's reading is learned with the response (:func:`neighbour_pairs`),
# held toward none by a ridge of this share of its columns' mean energy: chosen on the validation
# contacts (seeds 777 and 778) of the presets and of bench/foreign_fingers.py's designs, 0.003 against 0
# and 0.01 (docs/BENCHMARKS.md).
CROSSTALK_RIDGE = 0.003
# A learned share of a neighbour's signal is kept inside +-this (the mixing stays far from singular).
MAX_NEIGHBOUR_LEAK = 0.2
# The kinds of neighbour whose share is learned, in the order of :func:`neighbour_pairs`.
NEIGHBOUR_KINDS = ("row", "column", "diagonal", "anti-diagonal")
# The estimates' bias as a function of the estimated offset (:func:`learn_bias_correction`): knots this far
# apart over the recording's offsets, values held toward zero by one of these ridges (a share of the
# frames' count), or no correction; chosen per recording by 5-fold cross-validation over the held-out
# frames, the most shrunk choice within one standard error of the best. The spacing, the ridges and the
# rule were chosen on the validation contacts (seeds 777 and 778) of the presets and of
# bench/foreign_fingers.py's designs: 1 mm against 2 mm, against a second-difference penalty, against
# the best choice without the standard-error margin (docs/BENCHMARKS.md).
CORRECTION_KNOT_SPACING_MM = 1.0
CORRECTION_RIDGES = (1.0, 0.1, 0.01, 0.001)
CORRECTION_FOLDS = 5
# A converter that cuts a cell off (the 12-bit ADC's top or bottom count) gives every such frame the very
# same offset-removed reading, its limit less the cell's offset; optics that only saturate spread theirs
# over the noise. A cell's extreme reading counts as a cut-off when at least this share of the frames (and
# 3) read it to within CUT_OFF_SAME_V, more than twice as many as read within the one converter step
# (the ADC's, protocol.VOLTS_PER_COUNT) inside it, and it lies at least CUT_OFF_MIN_V from zero (a cell that
# only ever reads noise piles up at its extremes too, a few mV from zero). In a frame to estimate, a cell
# reading within CUT_OFF_MARGIN_V of its cut-off is left out of the final fit: the offset at rest moves by
# a few mV between the calibration and use, and so does the cut-off in offset-removed volts.
CUT_OFF_MIN_SHARE = 0.01
CUT_OFF_SAME_V = 1e-6
CUT_OFF_MIN_V = 0.05
CUT_OFF_MARGIN_V = 0.01


@dataclass(frozen=True)
class DeviationForm:
    """How a reported standard deviation is made from the fit: ``scale * g**geometry_exponent *
    r**residual_exponent * (1 + per_tilt * |tilt|) * (1 + per_angle_rad * |angle|)``, with g the fit's
    deviation per volt of rms residual (the geometry: how sharply the frame pins the pose down), r the
    frame's rms residual (volts), tilt the fitted load tilt and angle the fitted wire's angle (rad).
    (1, 1, 0, 0) is the textbook deviation, g * r. The scale is learned from the
    calibration's held-out frames (:func:`learn_response`)."""

    geometry_exponent: float = 1.0
    residual_exponent: float = 1.0
    per_tilt: float = 0.0
    per_angle_rad: float = 0.0

    def __post_init__(self) -> None:
        if not (
            self.geometry_exponent > 0.0
            and self.residual_exponent > 0.0
            and self.per_tilt >= 0.0
            and self.per_angle_rad >= 0.0
        ):
            raise InvalidValueError(
                f"a deviation form needs positive exponents, per_tilt >= 0 and per_angle_rad >= 0, got {self}"
            )

    def shape(self, geometry: float, residual_v: float, tilt: float, angle_rad: float = 0.0) -> float:
        """The deviation before its scale."""
        return float(
            geometry**self.geometry_exponent
            * residual_v**self.residual_exponent
            * (1.0 + self.per_tilt * abs(tilt))
            * (1.0 + self.per_angle_rad * abs(angle_rad))
        )


# The reported deviations' forms, chosen on the validation split (four draws of validation contacts,
# seeds 777 to 780, 300 over the pad, 300 near the goal and 300 tilted near it, on the four presets and
# bench/foreign_fingers.py's six designs; geometry exponents 0.5 to 1.25, residual exponents 0.125 to 1,
# per_tilt 0 to 16, per_angle_rad 0 to 2, a term growing with |offset| too; the summed distance of the
# 120 shares per output from 90 to 98 %: offset 77 -> 52, angle 55 -> 26; docs/BENCHMARKS.md). The
# offset's errors follow the geometry, and the misfit less than in proportion (they are more the
# response's bias than noise); the angle's follow both, and grow with the fitted tilt (the tilt's prior
# leaves part of a real tilt unfitted, which the covariance does not see) and with the wire's angle. The
# residual exponent stays above zero so that a frame the response cannot explain is not reported as
# certain. Checked again in session 39 for the fit weighted by the misfit's law (the same draws and grid,
# geometry exponents to 1.5): still the best angle form (summed distance 25.7), the offset's within 1.3
# of the best (36.3 against 35.0 for a residual exponent of 0.125, inside the draws' noise): kept.
OFFSET_STD_FORM = DeviationForm(1.0, 0.25)
ANGLE_STD_FORM = DeviationForm(1.0, 1.0, 4.0, per_angle_rad=1.0)


def _bspline_basis(d: FloatArray, knots: FloatArray, slope: bool = False) -> FloatArray:
    """Cubic B-spline basis at ``d`` (any shape): shape d.shape + (len(knots) + 2,), zero outside the span;
    with ``slope``, its derivative in d."""
    h = knots[1] - knots[0]
    count = len(knots) + 2
    u = (np.clip(d, knots[0], knots[-1]) - knots[0]) / h
    cell = np.minimum(np.floor(u).astype(int), len(knots) - 2)
    t = u - cell
    if slope:
        weights = np.stack([-((1 - t) ** 2) / 2, (9 * t**2 - 12 * t) / 6, (-9 * t**2 + 6 * t + 3) / 6, t**2 / 2]) / h
    else:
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
    # Each cell's learned shift from its nominal place, (dx, dy) mm; empty: the nominal places.
    cell_shifts_mm: tuple[tuple[float, float], ...] = ()
    # What each deviation's form (below) is multiplied by, so that 95 % of the errors fall inside twice
    # the result on frames the response was not learned from (k-fold over the calibration frames).
    offset_std_scale: float = 1.0
    angle_std_scale: float = 1.0
    # The forms the scales were learned with (DeviationForm); files written before session 30 have none
    # and keep the meaning their scales were learned with, the textbook (1, 1, 0).
    offset_std_form: DeviationForm = DeviationForm()
    angle_std_form: DeviationForm = DeviationForm()
    # The frame's amplitudes' prior: adds (a - mean)^T precision (a - mean) to the fit's sum of squared
    # residuals (volts^2); empty (files written before session 31): amplitudes free.
    amplitude_mean: tuple[float, ...] = ()
    amplitude_precision: tuple[tuple[float, ...], ...] = ()
    # The share of each kind of neighbour's signal in a cell's reading (row, column, diagonal,
    # anti-diagonal: neighbour_pairs); the estimator takes it out of every frame first. Empty (files
    # written before session 32): none.
    neighbour_leak: tuple[float, ...] = ()
    # The offset's bias learned from the calibration's held-out frames (:func:`learn_bias_correction`):
    # its error (mm) at these estimated offsets (mm, increasing), linear between them and held at the
    # ends, subtracted from every estimate. Empty (files written before session 37, or no bias worth
    # its correction's noise): none.
    correction_knots_mm: tuple[float, ...] = ()
    offset_correction_mm: tuple[float, ...] = ()
    # How far a cell's reading is from the learned response, as the recording showed it
    # (:func:`misfit_law`): a deviation of sqrt(floor^2 + (per_signal * v)^2) volts at a reading of v
    # volts; the final fit weights each cell by its inverse. Zero per_signal (files written before
    # session 39, or a recording whose misfit does not grow with the signal): every cell alike.
    misfit_floor_v: float = 0.0
    misfit_per_signal: float = 0.0
    # Cells the recording shows cut off by the converter (:func:`find_cut_offs`): (cell index, the
    # offset-removed reading at the cut, volts, +1 at the converter's top or -1 at its bottom). The
    # response was learned without those readings, and the estimate leaves a cell out of its final fit
    # where it reads within CUT_OFF_MARGIN_V of its cut. Empty (files written before session 41, or a
    # finger that never reaches its converter's limits): none.
    cut_off_levels_v: tuple[tuple[int, float, int], ...] = ()

    @property
    def knots(self) -> FloatArray:
        return np.arange(0.0, self.span_mm + 1e-9, self.knot_spacing_mm)

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> LearnedResponse:
        """From its JSON form (lists for tuples); InvalidValueError when the shapes do not agree."""
        values = dict(data)
        values["gains"] = tuple(float(g) for g in values["gains"])  # type: ignore[attr-defined]
        values["coefficients"] = tuple(tuple(float(c) for c in row) for row in values["coefficients"])  # type: ignore[attr-defined]
        shifts = values.get("cell_shifts_mm", ())
        values["cell_shifts_mm"] = tuple((float(dx), float(dy)) for dx, dy in shifts)  # type: ignore[attr-defined]
        values["amplitude_mean"] = tuple(float(a) for a in values.get("amplitude_mean", ()))  # type: ignore[attr-defined]
        values["amplitude_precision"] = tuple(
            tuple(float(v) for v in row)
            for row in values.get("amplitude_precision", ())  # type: ignore[attr-defined]
        )
        leak = tuple(float(c) for c in values.get("neighbour_leak", ()))  # type: ignore[attr-defined]
        values["neighbour_leak"] = leak
        if leak and (len(leak) != len(NEIGHBOUR_KINDS) or not all(abs(c) <= MAX_NEIGHBOUR_LEAK for c in leak)):
            raise InvalidValueError(
                f"learned response: neighbour_leak needs {len(NEIGHBOUR_KINDS)} shares within "
                f"+-{MAX_NEIGHBOUR_LEAK}, got {leak}"
            )
        parsed: dict[str, tuple[float, ...]] = {}
        for key in ("correction_knots_mm", "offset_correction_mm"):
            parsed[key] = tuple(float(v) for v in values.get(key, ()))  # type: ignore[attr-defined]
            values[key] = parsed[key]
        knots = parsed["correction_knots_mm"]
        if knots and (len(knots) < 2 or not np.all(np.diff(knots) > 0.0)):
            raise InvalidValueError(
                f"learned response: correction_knots_mm must be 2 or more increasing offsets, got {knots}"
            )
        correction = parsed["offset_correction_mm"]
        if len(correction) != len(knots):
            raise InvalidValueError(
                f"learned response: offset_correction_mm needs one value per correction knot ({len(knots)}), "
                f"got {len(correction)}"
            )
        if not np.all(np.isfinite(correction)):
            raise InvalidValueError(f"learned response: offset_correction_mm must be finite, got {correction}")
        for key in ("offset_std_form", "angle_std_form"):
            if key in values:
                form = values[key]
                if not isinstance(form, dict):
                    raise InvalidValueError(f"learned response: {key} must be an object, got {form!r}")
                values[key] = DeviationForm(**{k: float(v) for k, v in form.items()})
        for key in ("misfit_floor_v", "misfit_per_signal"):
            value = float(values.get(key, 0.0))  # type: ignore[arg-type]
            if not (math.isfinite(value) and value >= 0.0):
                raise InvalidValueError(f"learned response: {key} must be finite and >= 0, got {value}")
            values[key] = value
        if values["misfit_per_signal"] and not values["misfit_floor_v"]:
            raise InvalidValueError("learned response: misfit_per_signal needs a misfit_floor_v above zero")
        if values["cell_shifts_mm"] and len(values["cell_shifts_mm"]) != len(values["gains"]):  # type: ignore[arg-type]
            raise InvalidValueError("learned response: cell_shifts_mm needs one (dx, dy) per gain")
        levels = []
        for item in values.get("cut_off_levels_v", ()):  # type: ignore[attr-defined]
            try:
                cell, level, side = item
                parsed_level = (int(cell), float(level), int(side))
            except (TypeError, ValueError) as exc:
                raise InvalidValueError(
                    f"learned response: cut_off_levels_v needs [cell, volts, +1 or -1] items, got {item!r}"
                ) from exc
            if not (
                0 <= parsed_level[0] < len(values["gains"])  # type: ignore[arg-type]
                and math.isfinite(parsed_level[1])
                and parsed_level[2] in (-1, 1)
            ):
                raise InvalidValueError(
                    f"learned response: cut_off_levels_v item {item!r} needs a cell index below "
                    f"{len(values['gains'])}, finite volts and a side of +1 or -1"  # type: ignore[arg-type]
                )
            levels.append(parsed_level)
        values["cut_off_levels_v"] = tuple(levels)
        response = cls(**values)  # type: ignore[arg-type]
        expected = len(response.knots) + 2
        if not response.coefficients or any(len(row) != expected for row in response.coefficients):
            raise InvalidValueError(f"learned response: each function needs {expected} spline coefficients")
        functions = len(response.coefficients)
        if response.amplitude_mean or response.amplitude_precision:
            precision = np.asarray(response.amplitude_precision, dtype=np.float64)
            if len(response.amplitude_mean) != functions or precision.shape != (functions, functions):
                raise InvalidValueError(
                    f"learned response: amplitude_mean needs {functions} values and amplitude_precision "
                    f"{functions} x {functions}"
                )
            if not np.allclose(precision, precision.T) or np.linalg.eigvalsh(precision).min() <= 0.0:
                raise InvalidValueError("learned response: amplitude_precision must be symmetric positive definite")
        return response


def neighbour_pairs(layout: PadLayout = DEFAULT_LAYOUT) -> FloatArray:
    """4 x K x K: entry [p, k, l] is 1 where cell l is cell k's neighbour of kind p (:data:`NEIGHBOUR_KINDS`):
    0 the cells left and right in its row, 1 above and below in its column, 2 on its diagonal (up-left,
    down-right), 3 on its anti-diagonal (up-right, down-left). A reading v = (I + sum_p c_p N_p) s carries
    the share c_p of each such neighbour's own signal s (light from a neighbour's emitter, a shared pad)."""
    n = layout.cell_count
    steps_of_kind = (((0, -1), (0, 1)), ((-1, 0), (1, 0)), ((-1, -1), (1, 1)), ((-1, 1), (1, -1)))
    pairs = np.zeros((len(NEIGHBOUR_KINDS), n, n))
    for k in range(n):
        row, col = divmod(k, layout.cols)
        for p, steps in enumerate(steps_of_kind):
            for dr, dc in steps:
                if 0 <= row + dr < layout.rows and 0 <= col + dc < layout.cols:
                    pairs[p, k, (row + dr) * layout.cols + col + dc] = 1.0
    return pairs


def mixing_matrix(leak: npt.ArrayLike, pairs: FloatArray) -> FloatArray:
    """K x K: readings = this @ signals, for the shares ``leak`` of the neighbour kinds in ``pairs``
    (:func:`neighbour_pairs`)."""
    return np.asarray(np.eye(pairs.shape[1]) + np.tensordot(np.asarray(leak, dtype=np.float64), pairs, 1))


def signed_distances(x: FloatArray, y: FloatArray, offset_mm: FloatArray, angle_rad: FloatArray) -> FloatArray:
    """d[i, k]: cell k's signed distance from the line of pose i (the same convention as the refined fit)."""
    o = np.asarray(offset_mm, dtype=np.float64)[..., None]
    t = np.asarray(angle_rad, dtype=np.float64)[..., None]
    return y * np.cos(t) - x * np.sin(t) - o


def find_cut_offs(frames_v: npt.ArrayLike) -> tuple[tuple[int, float, int], ...]:
    """The cells whose readings (N frames x cells, offset-removed volts) pile up at their largest or
    smallest value, as a converter that cuts them off makes them (see :data:`CUT_OFF_MIN_SHARE`):
    (cell index, that reading, +1 at the top or -1 at the bottom)."""
    frames = np.asarray(frames_v, dtype=np.float64)
    if frames.ndim != 2 or frames.shape[0] == 0:
        raise InvalidValueError(f"find_cut_offs needs N frames x cells, got shape {frames.shape}")
    needed = max(3, math.ceil(CUT_OFF_MIN_SHARE * frames.shape[0]))
    found: list[tuple[int, float, int]] = []
    for cell in range(frames.shape[1]):
        readings = frames[:, cell]
        if not np.all(np.isfinite(readings)):
            continue
        for side, extreme in ((1, float(readings.max())), (-1, float(readings.min()))):
            depth = side * (extreme - readings)  # how far inside the extreme each reading lies, volts
            at = int(np.sum(depth <= CUT_OFF_SAME_V))
            next_step = int(np.sum((depth > 0.5 * VOLTS_PER_COUNT) & (depth <= 1.5 * VOLTS_PER_COUNT)))
            if at >= needed and at > 2 * next_step and abs(extreme) >= CUT_OFF_MIN_V:
                found.append((cell, extreme, side))
    return tuple(found)


def _cut_off_limits(
    levels: tuple[tuple[int, float, int], ...], margin_v: float
) -> tuple[npt.NDArray[np.intp], FloatArray, FloatArray]:
    """The cut-off cells, their sides and the limits that side * reading must stay below to count (a reading
    within ``margin_v`` of its cut-off does not): the arrays :func:`_mark_cut_offs` takes."""
    cells = np.array([cell for cell, _, _ in levels], dtype=np.intp)
    sides = np.array([side for _, _, side in levels], dtype=np.float64)
    limits = np.array([side * level - margin_v for _, level, side in levels], dtype=np.float64)
    return cells, sides, limits


def learn_response(
    frames_v: npt.ArrayLike,
    poses: npt.ArrayLike,
    layout: PadLayout = DEFAULT_LAYOUT,
    functions: int = 2,
    rounds: int = 25,
    smoothing: float = 1e-2,
    learn_shifts: bool = True,
    shift_prior_mm: float = 0.3,
    uncertainty_folds: int = 4,
    knot_spacing_mm: float = KNOT_SPACING_MM,
    offset_std_form: DeviationForm = OFFSET_STD_FORM,
    angle_std_form: DeviationForm = ANGLE_STD_FORM,
    smooth_at_wire: bool = True,
    amplitude_prior_weight: float = AMPLITUDE_PRIOR_WEIGHT,
    learn_crosstalk: bool = True,
    crosstalk_ridge: float = CROSSTALK_RIDGE,
    bias_correction: bool = True,
    weight_by_misfit: bool = True,
    cut_offs: tuple[tuple[int, float, int], ...] | None = None,
) -> LearnedResponse:
    """Learn gains and response functions from frames (N x cells, volts, offset removed) at known poses
    (N x 2 or more: offset_mm, angle_rad, ...). ``offset_std_form``, ``angle_std_form``: how the reported
    deviations are made (:class:`DeviationForm`); their scales are learned with them.
    ``smooth_at_wire``: each function's slope is held at zero at |d| = 0 (off: a cusp there is allowed,
    as before session 30). ``amplitude_prior_weight``: how strongly a frame's amplitudes are held near
    the recording's (:data:`AMPLITUDE_PRIOR_WEIGHT`; 0: free). ``learn_crosstalk``: learn the share of
    each kind of neighbour's signal in a reading (:func:`neighbour_pairs`) with the response, held toward
    none by ``crosstalk_ridge`` (:data:`CROSSTALK_RIDGE`); off: cells read only their own signal.
    ``bias_correction``: learn the offset's bias from the held-out folds (:func:`learn_bias_correction`;
    needs ``uncertainty_folds``); off: none. ``weight_by_misfit``: learn how the response's misfit grows
    with a cell's signal (:func:`misfit_law`), which the estimator's final fit weights the cells by;
    off: every cell alike. ``cut_offs``: the cells the converter cuts off (:func:`find_cut_offs`); None:
    found in the frames. Their cut-off readings are left out of the learning."""
    if not amplitude_prior_weight >= 0.0:
        raise InvalidValueError(f"amplitude_prior_weight must be >= 0, got {amplitude_prior_weight}")
    if not crosstalk_ridge >= 0.0:
        raise InvalidValueError(f"crosstalk_ridge must be >= 0, got {crosstalk_ridge}")
    frames = np.asarray(frames_v, dtype=np.float64)
    pose = np.asarray(poses, dtype=np.float64)
    if frames.ndim != 2 or frames.shape[1] != layout.cell_count or pose.shape[0] != frames.shape[0]:
        raise InvalidValueError(
            f"need N frames of {layout.cell_count} cells and N poses, got {frames.shape}, {pose.shape}"
        )
    if frames.shape[0] < 20:
        raise InvalidValueError("learning a response needs at least 20 frames")
    if cut_offs is None:
        cut_offs = find_cut_offs(frames)
    # 1 where a reading counts, 0 where the converter cut it off (it says only that the signal went past).
    kept = np.ones_like(frames)
    if cut_offs:
        limits = _cut_off_limits(cut_offs, CUT_OFF_SAME_V)
        for frame, kept_cells in zip(frames, kept, strict=True):
            _mark_cut_offs(frame, *limits, kept_cells)
    kept_rows = kept.reshape(-1)
    x, y = layout.cell_xy_mm()
    knots = np.arange(0.0, SPAN_MM + 1e-9, knot_spacing_mm)
    # Functions of the distance's size: even in d, so that a mix of them cannot mimic a shifted wire.
    basis = _bspline_basis(np.abs(signed_distances(x, y, pose[:, 0], pose[:, 1])), knots)  # N x K x M
    n, cells, m = basis.shape
    shifts = np.zeros((cells, 2))
    cos_t, sin_t = np.cos(pose[:, 1])[:, None], np.sin(pose[:, 1])[:, None]
    gains = np.ones(cells)
    # Each function's coefficients = free @ its free ones: with smooth_at_wire the first equals the
    # third, which makes the slope zero at |d| = 0 (a pad's deflection is smooth across the wire's line).
    free = np.eye(m)
    if smooth_at_wire:
        free = free[:, 1:]
        free[0, 1] = 1.0
    # Start: one function, the frames' mean profile; the others small and distinct.
    coef = np.zeros((functions, m))
    flat = (basis.reshape(n * cells, m) @ free) * kept_rows[:, None]
    coef[0] = (
        free
        @ np.linalg.lstsq(
            flat.T @ flat + 1e-3 * np.eye(free.shape[1]), flat.T @ (frames.reshape(-1) * kept_rows), rcond=None
        )[0]
    )
    for j in range(1, functions):
        coef[j] = np.roll(coef[0], j) - np.roll(coef[0], -j)  # a different shape, to start from
        coef[j] *= 0.1 / max(np.abs(coef[j]).max(), 1e-12)
        coef[j] = free @ np.linalg.lstsq(free, coef[j], rcond=None)[0]
    penalty = np.diff(np.eye(m), 2, axis=0)
    penalty = free.T @ penalty.T @ penalty @ free
    free_all = np.kron(np.eye(functions), free)
    amplitudes = np.ones((n, functions))
    residual = math.nan
    # The readings as recorded; ``frames`` below are the cells' own signals, the neighbours' share
    # (leak, learned) taken out.
    readings = frames
    pairs = neighbour_pairs(layout)
    leak = np.zeros(len(pairs))
    for _ in range(rounds):
        responses = basis @ coef.T  # N x K x J
        design = gains[None, :, None] * responses
        for i in range(n):
            amplitudes[i] = np.linalg.lstsq(design[i] * kept[i, :, None], frames[i] * kept[i], rcond=None)[0]
        # Coefficients, with the amplitudes and gains held: rows (i, k), columns (j, m).
        rows = (gains[None, :, None, None] * amplitudes[:, None, :, None] * basis[:, :, None, :]).reshape(n * cells, -1)
        rows = rows @ free_all
        smooth = smoothing * n * np.kron(np.eye(functions), penalty)
        if learn_crosstalk:
            # Readings = mixing @ model, linear in the coefficients and in the leak: one Gauss-Newton step
            # in both together (alternating them crawls: inside the pad the leak and the shape's width
            # trade off, and only the pad's edges and the angles tell them apart).
            mixing = mixing_matrix(leak, pairs)
            model = np.einsum("nkj,nj->nk", design, amplitudes)
            # A cut-off cell's own signal still leaks into its neighbours' readings: mixed first, then the
            # cut-off readings left out.
            mixed_rows = np.einsum("kl,nlp->nkp", mixing, rows.reshape(n, cells, -1)).reshape(n * cells, -1)
            mixed_rows *= kept_rows[:, None]
            leak_rows = np.einsum("pkl,nl->nkp", pairs, model).reshape(n * cells, -1) * kept_rows[:, None]
            both = np.hstack([mixed_rows, leak_rows])
            q = mixed_rows.shape[1]
            ridge = crosstalk_ridge * float(np.sum(leak_rows * leak_rows)) / len(pairs)
            lhs = both.T @ both
            lhs[:q, :q] += smooth
            lhs[q:, q:] += ridge * np.eye(len(pairs))
            rhs = both.T @ (readings.reshape(-1) * kept_rows)
            rhs[q:] -= ridge * leak
            solved = np.linalg.solve(lhs + 1e-9 * np.eye(lhs.shape[0]), rhs)
            coef = np.asarray(free_all @ solved[:q], dtype=np.float64).reshape(functions, m)
            leak = np.clip(leak + solved[q:], -MAX_NEIGHBOUR_LEAK, MAX_NEIGHBOUR_LEAK)
            frames = readings @ np.linalg.inv(mixing_matrix(leak, pairs)).T
        else:
            rows *= kept_rows[:, None]
            lhs = rows.T @ rows + smooth
            solved = np.linalg.solve(lhs + 1e-9 * np.eye(lhs.shape[0]), rows.T @ (frames.reshape(-1) * kept_rows))
            coef = np.asarray(free_all @ solved, dtype=np.float64).reshape(functions, m)
        predicted = np.einsum("nkj,nj->nk", basis @ coef.T, amplitudes)
        gains = np.sum(kept * frames * predicted, axis=0) / np.maximum(
            np.sum(kept * predicted * predicted, axis=0), 1e-12
        )
        gains /= np.mean(gains)
        if learn_shifts:
            # Each cell's place, with the rest held: one Gauss-Newton step on its own residuals over all
            # frames, shrunk toward the nominal place (prior sigma shift_prior_mm).
            d = signed_distances(x + shifts[:, 0], y + shifts[:, 1], pose[:, 0], pose[:, 1])
            slopes = _bspline_basis(np.abs(d), knots, slope=True)
            slope = np.einsum("nkm,jm,nj->nk", slopes, coef, amplitudes) * np.sign(d) * gains
            jx, jy = -slope * sin_t * kept, slope * cos_t * kept  # d(model)/d(dx), d(model)/d(dy): N x K
            r = (frames - gains * np.einsum("nkm,jm,nj->nk", _bspline_basis(np.abs(d), knots), coef, amplitudes)) * kept
            prior = (residual if math.isfinite(residual) else 0.01) ** 2 / shift_prior_mm**2
            a00 = np.sum(jx * jx, axis=0) + prior
            a01 = np.sum(jx * jy, axis=0)
            a11 = np.sum(jy * jy, axis=0) + prior
            b0 = np.sum(jx * r, axis=0) - prior * shifts[:, 0]
            b1 = np.sum(jy * r, axis=0) - prior * shifts[:, 1]
            det = a00 * a11 - a01 * a01
            shifts[:, 0] += (a11 * b0 - a01 * b1) / det
            shifts[:, 1] += (a00 * b1 - a01 * b0) / det
            basis = _bspline_basis(
                np.abs(signed_distances(x + shifts[:, 0], y + shifts[:, 1], pose[:, 0], pose[:, 1])), knots
            )
            predicted = np.einsum("nkj,nj->nk", basis @ coef.T, amplitudes)
        residual = float(np.sqrt(np.sum(kept * (frames - gains * predicted) ** 2) / max(float(kept.sum()), 1.0)))
    prior_mean: tuple[float, ...] = ()
    prior_precision: tuple[tuple[float, ...], ...] = ()
    if amplitude_prior_weight > 0.0:
        # The amplitudes each frame has at its known pose under the final response; their spread sets
        # the prior (a small floor keeps the covariance invertible where a function hardly varies).
        design = gains[None, :, None] * (basis @ coef.T)
        final = np.array(
            [np.linalg.lstsq(design[i] * kept[i, :, None], frames[i] * kept[i], rcond=None)[0] for i in range(n)]
        )
        covariance = np.atleast_2d(np.cov(final.T)) + 1e-6 * np.eye(functions)
        precision = amplitude_prior_weight * residual**2 * np.linalg.inv(covariance)
        precision = 0.5 * (precision + precision.T)
        prior_mean = tuple(float(a) for a in final.mean(axis=0))
        prior_precision = tuple(tuple(float(v) for v in row) for row in precision)
    response = LearnedResponse(
        tuple(float(g) for g in gains),
        tuple(tuple(float(c) for c in row) for row in coef),
        knot_spacing_mm=knot_spacing_mm,
        frames_used=n,
        rms_residual_v=residual,
        cell_shifts_mm=tuple((float(dx), float(dy)) for dx, dy in shifts) if learn_shifts else (),
        amplitude_mean=prior_mean,
        amplitude_precision=prior_precision,
        neighbour_leak=tuple(float(c) for c in leak) if learn_crosstalk else (),
        cut_off_levels_v=tuple(cut_offs),
    )
    if weight_by_misfit:
        # The last round's model at the known poses (its residual is the misfit reported above).
        model = gains * predicted
        counted = kept > 0.0
        floor_v, per_signal = misfit_law((frames - model)[counted], model[counted])
        response = dataclasses.replace(response, misfit_floor_v=floor_v, misfit_per_signal=per_signal)
    if uncertainty_folds < 2 or n < 10 * uncertainty_folds:
        return response
    # How far off the fit's own deviations are on frames it did not learn from: k folds of the recording.
    # Per held-out frame found: estimated offset, angle, their deviations, true offset, angle.
    held_out: list[tuple[float, float, float, float, float, float]] = []
    fold_of = np.arange(n) % uncertainty_folds
    for fold in range(uncertainty_folds):
        held = fold_of == fold
        partial = learn_response(
            readings[~held],
            pose[~held],
            layout,
            functions,
            rounds,
            smoothing,
            learn_shifts,
            shift_prior_mm,
            0,
            knot_spacing_mm,
            smooth_at_wire=smooth_at_wire,
            amplitude_prior_weight=amplitude_prior_weight,
            learn_crosstalk=learn_crosstalk,
            crosstalk_ridge=crosstalk_ridge,
            weight_by_misfit=weight_by_misfit,
            cut_offs=cut_offs,
        )
        forms = dataclasses.replace(partial, offset_std_form=offset_std_form, angle_std_form=angle_std_form)
        estimator = LearnedWireEstimator(forms, layout)
        for frame, truth in zip(readings[held], pose[held], strict=True):
            fit = estimator.estimate(frame)
            if fit.in_contact and fit.offset_std_mm > 0 and fit.angle_std_rad > 0:
                found = (fit.offset_mm, fit.angle_rad, fit.offset_std_mm, fit.angle_std_rad)
                held_out.append((*found, float(truth[0]), float(truth[1])))
    if len(held_out) < 20:
        return response
    table = np.asarray(held_out)
    errors = table[:, :2] - table[:, 4:6]
    correction_knots: tuple[float, ...] = ()
    correction: tuple[float, ...] = ()
    if bias_correction:
        # The offset's only: the angle's, learned the same way, took the thick layer's angle over the pad
        # from 0.0047 to 0.0037 rad on the validation contacts but not near the goal, where the scale it
        # narrowed then held 82 % of the angle errors (96 % without).
        knots = correction_knots_for(pose[:, 0])
        values, errors[:, 0] = learn_bias_correction(table[:, 0], errors[:, 0], knots)
        if values is not None:
            correction_knots = tuple(float(k) for k in knots)
            correction = tuple(float(v) for v in values)
    # The scale from the held-out errors as corrected by corrections learned without them (the
    # cross-validation's own predictions), so that the correction's gain is not counted twice.
    offset_q, angle_q = np.quantile(np.abs(errors) / table[:, 2:4], 0.95, axis=0)
    return dataclasses.replace(
        response,
        offset_std_scale=float(offset_q / 2.0),
        angle_std_scale=float(angle_q / 2.0),
        offset_std_form=offset_std_form,
        angle_std_form=angle_std_form,
        correction_knots_mm=correction_knots,
        offset_correction_mm=correction,
    )


def misfit_law(residuals_v: npt.ArrayLike, signals_v: npt.ArrayLike) -> tuple[float, float]:
    """(floor_v, per_signal): the least-squares fit of residual^2 = floor^2 + (per_signal * signal)^2
    over every cell of every frame (volts; the response's residuals at the recording's known poses and
    its own prediction there). Where the squared residual does not grow with the signal, or the fit leaves
    no floor above zero, the answer is even: (the rms residual, 0)."""
    r2 = np.square(np.asarray(residuals_v, dtype=np.float64)).reshape(-1)
    s2 = np.square(np.asarray(signals_v, dtype=np.float64)).reshape(-1)
    if r2.size != s2.size or r2.size < 2:
        raise InvalidValueError(f"misfit_law needs as many residuals as signals, two or more; got {r2.size}, {s2.size}")
    rows = np.stack([np.ones_like(s2), s2], axis=1)
    (floor2, slope), *_ = np.linalg.lstsq(rows, r2, rcond=None)
    if slope <= 0.0 or floor2 <= 0.0:
        return float(math.sqrt(max(float(np.mean(r2)), 0.0))), 0.0
    return float(math.sqrt(floor2)), float(math.sqrt(slope))


def correction_knots_for(offsets_mm: npt.ArrayLike, spacing_mm: float = CORRECTION_KNOT_SPACING_MM) -> FloatArray:
    """Knots about ``spacing_mm`` apart from the smallest recorded offset to the largest (mm)."""
    offsets = np.asarray(offsets_mm, dtype=np.float64)
    low, high = float(offsets.min()), float(offsets.max())
    return np.linspace(low, high, max(2, round((high - low) / spacing_mm) + 1))


def _hat_basis(u: FloatArray, knots: FloatArray) -> FloatArray:
    """N x len(knots): linear interpolation between the knots as a matrix (held at the ends)."""
    basis = np.zeros((u.size, knots.size))
    place = np.interp(u, knots, np.arange(knots.size, dtype=np.float64))
    low = np.minimum(np.floor(place).astype(int), knots.size - 2)
    share = place - low
    rows = np.arange(u.size)
    basis[rows, low] = 1.0 - share
    basis[rows, low + 1] = share
    return basis


def learn_bias_correction(
    estimated_offset_mm: npt.ArrayLike,
    error: npt.ArrayLike,
    knots_mm: npt.ArrayLike,
    ridges: tuple[float, ...] = CORRECTION_RIDGES,
    folds: int = CORRECTION_FOLDS,
) -> tuple[FloatArray | None, FloatArray]:
    """An estimate's bias as a function of the estimated offset, from held-out frames: ``error`` (the
    estimate minus the truth, one quantity) at ``estimated_offset_mm``, values at ``knots_mm`` with linear
    interpolation between. Each choice (no correction, or one of ``ridges``: the values held toward zero
    by that share of the frames' count) is scored by its mean absolute error over ``folds`` folds; the
    most shrunk choice within one standard error of the best is kept, so that a finger whose estimates
    have no bias worth the correction's own noise gets none. Returns the values (None: no correction)
    and each frame's error as corrected by the choice learned without its fold."""
    offsets = np.asarray(estimated_offset_mm, dtype=np.float64)
    err = np.asarray(error, dtype=np.float64)
    knots = np.asarray(knots_mm, dtype=np.float64)
    basis = _hat_basis(offsets, knots)

    def solve(rows: FloatArray, target: FloatArray, ridge: float) -> FloatArray:
        lhs = rows.T @ rows + ridge * target.size * np.eye(knots.size)
        return np.asarray(np.linalg.solve(lhs, rows.T @ target), dtype=np.float64)

    fold_of = np.arange(err.size) % folds
    choices: list[float | None] = [None, *ridges]  # from the most shrunk (none) to the least
    corrected = {}
    for ridge in choices:
        residual = err.copy()
        if ridge is not None:
            for fold in range(folds):
                held = fold_of == fold
                residual[held] -= basis[held] @ solve(basis[~held], err[~held], ridge)
        corrected[ridge] = residual
    cost = {ridge: np.abs(corrected[ridge]) for ridge in choices}
    best = min(choices, key=lambda ridge: float(cost[ridge].mean()))
    chosen = best
    for ridge in choices:
        difference = cost[ridge] - cost[best]
        if difference.mean() <= difference.std(ddof=1) / math.sqrt(difference.size):
            chosen = ridge
            break
    if chosen is None:
        return None, err.copy()
    return solve(basis, err, chosen), corrected[chosen]


@dataclass(frozen=True)
class LearnedFit:
    """One frame's estimate: pose (finger frame, mm, rad), its standard deviations, the residual (the final
    fit's rms, volts; weighted by the response's misfit law where it has one, the weights' mean square 1)."""

    in_contact: bool
    offset_mm: float
    angle_rad: float
    offset_std_mm: float
    angle_std_rad: float
    rms_residual_v: float
    # How the load varies along the wire: the response's factor is 1 + load_tilt * u / 10 mm, u the place
    # along the wire from the pad's centre, toward +x at angle 0 (0 with follow_load_tilt off).
    load_tilt: float = 0.0


class LearnedWireEstimator:
    """Variable-projection fit of a frame against a :class:`LearnedResponse` (see the module docstring).

    The search runs in a compiled kernel (numba): the coarse grid's projected costs from designs and
    inverse Gram matrices computed once, then Gauss-Newton with Kaufman's analytic Jacobian of the
    projected residual. A wire is there when a cell's change reaches ``contact_threshold_v``
    (:meth:`estimate`), not only when Algorithm 1 finds one.
    """

    def __init__(
        self,
        response: LearnedResponse,
        layout: PadLayout = DEFAULT_LAYOUT,
        contact_threshold_v: float = 0.05,
        max_offset_mm: float = 10.0,
        iterations: int = 8,
        starts: int = 6,
        start_iterations: int = 2,
        grid_offset_step_mm: float = 0.5,
        grid_angle_step_rad: float = 0.1,
        follow_load_tilt: bool = True,
        tilt_prior: float = TILT_PRIOR,
        enough_rms_factor: float = ENOUGH_RMS_FACTOR,
    ) -> None:
        """The coarse grid spans +-``max_offset_mm`` and +-1.5 rad in the given steps. ``follow_load_tilt``:
        the final fit also finds how the load varies along the wire (see the module docstring), held
        near an even load by ``tilt_prior`` (the cost of a tilt of 1 per 10 mm, as a fraction of the
        frame's energy). The starts stop early once one leaves an rms residual within
        ``enough_rms_factor`` times the calibration's (0: every start runs)."""
        if len(response.gains) != layout.cell_count:
            raise InvalidValueError(f"the response has {len(response.gains)} gains, the pad {layout.cell_count} cells")
        if not tilt_prior >= 0.0:
            raise InvalidValueError(f"tilt_prior must be >= 0, got {tilt_prior}")
        if not enough_rms_factor >= 0.0:
            raise InvalidValueError(f"enough_rms_factor must be >= 0, got {enough_rms_factor}")
        self.response = response
        self.layout = layout
        if not contact_threshold_v > 0.0:
            raise InvalidValueError(f"contact_threshold_v must be positive, got {contact_threshold_v}")
        self.contact_threshold_v = float(contact_threshold_v)
        self.max_offset_mm = max_offset_mm
        self.iterations = iterations
        self.starts = starts
        self.start_iterations = start_iterations
        self._x, self._y = (np.array(v, dtype=np.float64) for v in layout.cell_xy_mm())
        if response.cell_shifts_mm:
            shifts = np.asarray(response.cell_shifts_mm, dtype=np.float64)
            self._x += shifts[:, 0]
            self._y += shifts[:, 1]
        self._gains = np.asarray(response.gains, dtype=np.float64)
        self._coef = np.ascontiguousarray(response.coefficients, dtype=np.float64)
        self._knots = response.knots
        offsets = np.arange(-max_offset_mm, max_offset_mm + 1e-9, grid_offset_step_mm)
        angles = np.arange(-1.5, 1.5 + 1e-9, grid_angle_step_rad)
        self._grid = np.array([(o, a) for o in offsets for a in angles])
        self._angles_per_offset = len(angles)
        # The amplitudes' prior as J pseudo-cells, rows prior_rows (P = L^T L) with targets L mean: their
        # squared residual is (a - mean)^T P (a - mean), so the fit stays a plain projection.
        functions = self._coef.shape[0]
        if response.amplitude_precision:
            self._prior_rows = np.ascontiguousarray(np.linalg.cholesky(np.asarray(response.amplitude_precision)).T)
        else:
            self._prior_rows = np.zeros((0, functions))
        # The frame's cells, then the prior's targets (fixed): the kernel's input, filled per frame.
        self._augmented = np.zeros(layout.cell_count + self._prior_rows.shape[0])
        if response.amplitude_precision:
            self._augmented[layout.cell_count :] = self._prior_rows @ np.asarray(response.amplitude_mean)
        # The design of every grid pose and its inverse Gram matrix, computed once: G x K x J, G x J x J
        # (the prior's pseudo-cells add P to every Gram matrix and P mean to every projection).
        design = self._design(self._grid[:, 0], self._grid[:, 1])
        # Stored (G * J) x K, pose-major: the grid's costs start with one matrix-vector product.
        self._grid_design = (
            np.ascontiguousarray(design.transpose(0, 2, 1)).reshape(-1, design.shape[1]).astype(np.float32)
        )
        gram = np.einsum("gkj,gkl->gjl", design, design) + self._prior_rows.T @ self._prior_rows
        self._grid_gram_inv = np.ascontiguousarray(np.linalg.inv(gram + 1e-9 * np.eye(gram.shape[1])))
        self._out = np.zeros(7)
        # What takes the neighbours' share out of a reading (none: the reading is the cell's own signal).
        self._unmix: FloatArray | None = None
        if response.neighbour_leak:
            mixing = mixing_matrix(response.neighbour_leak, neighbour_pairs(layout))
            self._unmix = np.ascontiguousarray(np.linalg.inv(mixing))
        # The kernel's switch: a negative weight leaves the tilt out.
        self._tilt_weight = tilt_prior if follow_load_tilt else -1.0
        # Starts stop once one explains the frame down to the misfit of the calibration frames.
        self._enough_rms_v = enough_rms_factor * response.rms_residual_v
        # The estimates' learned bias (LearnedResponse.correction_knots_mm), taken off each estimate.
        self._correction_knots = list(response.correction_knots_mm)
        self._offset_correction = list(response.offset_correction_mm)
        # The final fit's weights: each cell by the inverse of its expected misfit (none: all alike).
        self._misfit_floor2 = response.misfit_floor_v**2
        self._misfit_signal2 = response.misfit_per_signal**2
        # Which cells count in the final fit: all, unless a frame reads at a cell's cut-off.
        self._kept = np.ones(layout.cell_count)
        self._cut_cells, self._cut_sides, self._cut_limits = _cut_off_limits(
            response.cut_off_levels_v, CUT_OFF_MARGIN_V
        )

    def _design(self, offsets: FloatArray, angles: FloatArray) -> FloatArray:
        d = np.abs(signed_distances(self._x, self._y, offsets, angles))
        return np.asarray(self._gains[..., None] * (_bspline_basis(d, self._knots) @ self._coef.T), dtype=np.float64)

    def estimate(self, delta_v: npt.ArrayLike, seed: WireFit | None = None) -> LearnedFit:
        """The wire on a frame (volts, offset removed). A wire is there when a cell's change reaches
        ``contact_threshold_v`` (Algorithm 1's first test) and every value is finite. ``seed``:
        Algorithm 1's fit of the same frame, if the caller has it; where it found a wire, the test is
        not made again."""
        dv = np.ascontiguousarray(delta_v, dtype=np.float64)
        if dv.shape != (self.layout.cell_count,):
            raise InvalidValueError(f"a frame needs {self.layout.cell_count} cells, got shape {dv.shape}")
        # Algorithm 1 also answers "no wire" where fewer than two of its columns (rows) sum above
        # zero: a pad that bulges beside a pressed wire, or cells that saturate, give that with a wire
        # on it (13 % of the frames over the pad and 4 % near the goal on bench/foreign_fingers.py's
        # hard saturating layer). This fit needs no such sums, so it decides for itself.
        if not (seed is not None and seed.in_contact) and not (
            np.all(np.isfinite(dv)) and float(np.max(np.abs(dv))) >= self.contact_threshold_v
        ):
            return LearnedFit(False, 0.0, 0.0, math.nan, math.nan, 0.0, 0.0)
        out = self._out
        augmented = self._augmented
        kept = self._kept
        if self._cut_cells.size:
            _mark_cut_offs(dv, self._cut_cells, self._cut_sides, self._cut_limits, kept)
        if self._unmix is None:
            augmented[: dv.size] = dv
        else:
            np.dot(self._unmix, dv, out=augmented[: dv.size])
        _learned_kernel(
            augmented, self._prior_rows, self._x, self._y, self._gains, self._coef, self.response.knot_spacing_mm,
            self.response.span_mm, self._grid, self._angles_per_offset, self._grid_design, self._grid_gram_inv,
            self.iterations, self.starts, self.start_iterations, self._tilt_weight, TILT_PER_MM, self._enough_rms_v,
            self._misfit_floor2, self._misfit_signal2, kept, out,
        )  # fmt: skip
        offset, angle, offset_geometry, angle_geometry, rms, tilt = (float(v) for v in out[:6])
        response = self.response
        # The same line with the angle turned by pi has the opposite offset (and runs the other way).
        turns = math.floor((angle + math.pi / 2) / math.pi)
        angle -= turns * math.pi
        if turns % 2:
            offset, tilt = -offset, -tilt
        if self._correction_knots:
            # Linear between the knots, held at the ends (np.interp's rule; plain floats: a few us less).
            knots, values = self._correction_knots, self._offset_correction
            place = min(max(bisect.bisect_right(knots, offset) - 1, 0), len(knots) - 2)
            share = min(max((offset - knots[place]) / (knots[place + 1] - knots[place]), 0.0), 1.0)
            offset -= values[place] + share * (values[place + 1] - values[place])
        offset_std = response.offset_std_scale * response.offset_std_form.shape(offset_geometry, rms, tilt, angle)
        angle_std = response.angle_std_scale * response.angle_std_form.shape(angle_geometry, rms, tilt, angle)
        return LearnedFit(True, offset, angle, offset_std, angle_std, rms, tilt)


@compiled_fast
def _response_at(x, y, gains, coef, h, span, offset, angle, tilt, tilt_per_mm, design, d_design):  # type: ignore[no-untyped-def]
    """design[k, j] = g_k B_j(|d_k|) (1 + tilt * u_k * tilt_per_mm) at the pose, d_design[k, j] its
    derivative in d_k (signed); u_k is the cell's place along the wire, mm (the load varies along it)."""
    c, s = math.cos(angle), math.sin(angle)
    count = coef.shape[1]
    for k in range(x.size):
        d = y[k] * c - x[k] * s - offset
        a = abs(d)
        if a > span:
            for j in range(coef.shape[0]):
                design[k, j] = 0.0
                d_design[k, j] = 0.0
            continue
        u = a / h
        cell = min(int(u), count - 4)
        t = u - cell
        # The cubic B-spline's four weights and their derivatives in t (products, not powers: this runs
        # for every cell at every step).
        t2 = t * t
        t3 = t2 * t
        s1 = 1.0 - t
        s2 = s1 * s1
        w0, w1, w2, w3 = (
            s2 * s1 / 6.0,
            (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
            (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
            t3 / 6.0,
        )
        v0, v1, v2, v3 = -0.5 * s2, 1.5 * t2 - 2.0 * t, -1.5 * t2 + t + 0.5, 0.5 * t2
        gain = gains[k] * (1.0 + tilt * (x[k] * c + y[k] * s) * tilt_per_mm)
        slope_scale = gain / h if d >= 0.0 else -gain / h
        for j in range(coef.shape[0]):
            b0, b1, b2, b3 = coef[j, cell], coef[j, cell + 1], coef[j, cell + 2], coef[j, cell + 3]
            design[k, j] = gain * (w0 * b0 + w1 * b1 + w2 * b2 + w3 * b3)
            d_design[k, j] = slope_scale * (v0 * b0 + v1 * b1 + v2 * b2 + v3 * b3)


@compiled_fast
def _mark_cut_offs(dv, cells, sides, limits, kept):  # type: ignore[no-untyped-def]
    """kept[k] = 0 where cell k reads at its converter's cut-off (side * reading >= limit), else 1 (numpy's
    indexing of these few cells cost 7 us a frame)."""
    for k in range(kept.size):
        kept[k] = 1.0
    for i in range(cells.size):
        if not sides[i] * dv[cells[i]] < limits[i]:
            kept[cells[i]] = 0.0


@compiled_fast
def _cholesky_solve(factor, b):  # type: ignore[no-untyped-def]
    """Solve (L L^T) x = b in place, L the lower Cholesky factor in ``factor``."""
    m = b.size
    for j in range(m):
        for i in range(j):
            b[j] -= factor[j, i] * b[i]
        b[j] /= factor[j, j]
    for j in range(m - 1, -1, -1):
        for i in range(j + 1, m):
            b[j] -= factor[i, j] * b[i]
        b[j] /= factor[j, j]


@compiled_fast
def _project(dv, design, gram, amplitudes, residual):  # type: ignore[no-untyped-def]
    """Least-squares amplitudes of the design for dv (normal equations by Cholesky: J is 2 or 3), the
    residual; returns its sum of squares. ``gram`` is J x J scratch; it is left holding the Gram matrix's
    Cholesky factor."""
    n, m = design.shape
    for j in range(m):
        acc = 0.0
        for k in range(n):
            acc += design[k, j] * dv[k]
        amplitudes[j] = acc
        for i in range(j + 1):
            g = 0.0
            for k in range(n):
                g += design[k, i] * design[k, j]
            gram[j, i] = g
        gram[j, j] += 1e-9
    # Cholesky in place (lower), then the two triangular solves.
    for j in range(m):
        for i in range(j):
            gram[j, j] -= gram[j, i] * gram[j, i]
        gram[j, j] = math.sqrt(max(gram[j, j], 1e-300))
        for r in range(j + 1, m):
            for i in range(j):
                gram[r, j] -= gram[r, i] * gram[j, i]
            gram[r, j] /= gram[j, j]
    _cholesky_solve(gram, amplitudes)
    cost = 0.0
    for k in range(n):
        r = dv[k]
        for j in range(m):
            r -= design[k, j] * amplitudes[j]
        residual[k] = r
        cost += r * r
    return cost


@compiled_fast
def _grid_costs(dv, total, grid_design, grid_gram_inv, prior_rhs, costs):  # type: ignore[no-untyped-def]
    """costs[g]: the least-squares residual of dv (the K cells) at grid pose g, from its design ((G * J) x K,
    pose-major) and inverse Gram matrix (G x J x J); ``prior_rhs`` (J) is the amplitudes' prior's part of
    every projection, the same at every pose (zeros without a prior; ``total`` includes its energy)."""
    count, m = grid_gram_inv.shape[0], grid_gram_inv.shape[1]
    # One BLAS matrix-vector product, G * J dot products of K cells, in single precision: the grid
    # only ranks the poses to start from (half the memory to stream, the largest part of a frame's time).
    rhs = grid_design @ dv.astype(grid_design.dtype)
    for g in range(count):
        explained = 0.0
        for j in range(m):
            for i in range(m):
                explained += (rhs[g * m + j] + prior_rhs[j]) * grid_gram_inv[g, j, i] * (rhs[g * m + i] + prior_rhs[i])
        costs[g] = total - explained


@compiled_fast
def _choose_starts(costs, angles_per_offset, chosen):  # type: ignore[no-untyped-def]
    """chosen[c]: the grid pose of lowest cost that is no neighbour of chosen[:c] on the grid (-1 where
    none is left). Each pick sets its own and its neighbours' costs to infinity in a copy, so that
    every further pick is one plain arg-min (a neighbour test per pose cost more than the search)."""
    masked = costs.copy()
    offsets = costs.size // angles_per_offset
    for c in range(chosen.size):
        g = np.argmin(masked)
        if not masked[g] < np.inf:
            chosen[c:] = -1
            return
        chosen[c] = g
        io, ia = g // angles_per_offset, g % angles_per_offset
        for i in range(max(io - 1, 0), min(io + 2, offsets)):
            for j in range(max(ia - 1, 0), min(ia + 2, angles_per_offset)):
                masked[i * angles_per_offset + j] = np.inf


@compiled
def _learned_kernel(  # type: ignore[no-untyped-def]
    dv, prior_rows, x, y, gains, coef, h, span, grid, angles_per_offset, grid_design, grid_gram_inv, iterations, starts,
    start_iterations, tilt_weight, tilt_per_mm, enough_rms_v, misfit_floor2, misfit_signal2, kept, out,
):  # fmt: skip
    """out = (offset, angle, offset and angle deviations per volt of rms residual, rms residual, load tilt,
    the fit's whole cost): the coarse grid's projected cost, then
    Gauss-Newton from each of its ``starts`` best poses that are not neighbours on the grid; the lowest
    cost wins (a narrow response has narrow valleys that one start can miss). dv holds the cells, then the
    amplitudes' prior's targets (one per row of prior_rows, none without a prior). With misfit_signal2
    above zero the final fit weights cell k by 1 / sqrt(misfit_floor2 + misfit_signal2 * dv_k^2), scaled
    to a mean square of 1 (the starts stay unweighted: they only choose where it begins); a cell whose
    ``kept`` is 0 (read at its converter's cut-off) has no weight in the final fit."""
    total = dv @ dv
    cells = x.size
    energy = 0.0
    for k in range(cells):
        energy += dv[k] * dv[k]
    count = grid.shape[0]
    costs = np.empty(count)
    functions = coef.shape[0]
    prior_rhs = np.zeros(functions)  # P mean = L^T (L mean): the prior rows against their targets
    for i in range(dv.size - cells):
        for j in range(functions):
            prior_rhs[j] += prior_rows[i, j] * dv[cells + i]
    _grid_costs(dv[:cells], total, grid_design, grid_gram_inv, prior_rhs, costs)
    chosen = np.full(starts, -1)
    _choose_starts(costs, angles_per_offset, chosen)
    # A few iterations from each start, then the best on to convergence.
    trial = np.empty(7)
    scratch = _gauss_newton_scratch(dv.size, coef.shape[0])
    # The prior's pseudo-cells: fixed rows of the design, not moved by the pose.
    scratch[0][cells:, :] = prior_rows
    scratch[1][cells:, :] = 0.0
    out[6] = np.inf
    for c in range(starts):
        if chosen[c] < 0:
            break
        g = chosen[c]
        offset, angle = grid[g, 0], grid[g, 1]
        # Start at the minimum of a parabola through the grid costs on each side (where both exist).
        io, ia = g // angles_per_offset, g % angles_per_offset
        if 0 < io < count // angles_per_offset - 1:
            lo, hi = costs[g - angles_per_offset], costs[g + angles_per_offset]
            curvature = lo + hi - 2.0 * costs[g]
            if curvature > 0.0:
                offset += 0.5 * (lo - hi) / curvature * (grid[g + angles_per_offset, 0] - grid[g, 0])
        if 0 < ia < angles_per_offset - 1:
            lo, hi = costs[g - 1], costs[g + 1]
            curvature = lo + hi - 2.0 * costs[g]
            if curvature > 0.0:
                angle += 0.5 * (lo - hi) / curvature * (grid[g + 1, 1] - grid[g, 1])
        _gauss_newton(
            dv, x, y, gains, coef, h, span, offset, angle, -1.0, tilt_per_mm, start_iterations, False, scratch, trial
        )
        if trial[6] < out[6]:
            out[:] = trial
        if out[4] <= enough_rms_v:
            break  # explained down to the finger's own misfit: no later start can do much better
    counted = 0.0
    for k in range(cells):
        counted += kept[k]
    if misfit_signal2 > 0.0 or counted < cells:
        # A weighted fit is the plain one of the weighted frame against the weighted gains (the model is
        # linear in each cell's gain); the prior's pseudo-cells keep their weight, and the tilt's prior
        # stays a share of the frame's energy as read (of the weighted frame's, it loosened the tilt with
        # the strong cells' weight: the saturating foundation design's angle over the pad +11 % on the
        # validation contacts, against -3 %).
        weights = np.empty(cells)
        mean_square = 0.0
        for k in range(cells):
            if misfit_signal2 > 0.0:
                weights[k] = kept[k] / (misfit_floor2 + misfit_signal2 * dv[k] * dv[k])
            else:
                weights[k] = kept[k]
            mean_square += weights[k]
        mean_square /= max(counted, 1.0)
        dv = dv.copy()
        gains = gains.copy()
        for k in range(cells):
            weights[k] = math.sqrt(weights[k] / mean_square)
            dv[k] *= weights[k]
            gains[k] *= weights[k]
    # The tilt's prior scales with the frame's energy (a fraction of it per unit tilt squared).
    prior = tilt_weight * energy if tilt_weight >= 0.0 else -1.0
    _gauss_newton(dv, x, y, gains, coef, h, span, out[0], out[1], prior, tilt_per_mm, iterations, True, scratch, out)


@compiled_fast
def _solve_symmetric(a, b, p):  # type: ignore[no-untyped-def]
    """Solve a[:p, :p] x = b[:p] in place in b (Gaussian elimination, p <= 3, a positive definite);
    a is overwritten. Returns False where a pivot vanishes."""
    for i in range(p):
        if a[i, i] <= 1e-300:
            return False
        for r in range(i + 1, p):
            f = a[r, i] / a[i, i]
            for col in range(i, p):
                a[r, col] -= f * a[i, col]
            b[r] -= f * b[i]
    for i in range(p - 1, -1, -1):
        for col in range(i + 1, p):
            b[i] -= a[i, col] * b[col]
        b[i] /= a[i, i]
    return True


@compiled_fast
def _gauss_newton_scratch(n, m):  # type: ignore[no-untyped-def]
    """The work arrays of :func:`_gauss_newton`, made once per frame (allocating them at every start
    cost more than a Gauss-Newton step)."""
    return (
        np.empty((n, m)), np.empty((n, m)), np.empty(m), np.empty(n), np.empty(n), np.empty((m, m)),
        np.zeros((n, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty(3), np.empty(3), np.empty(m),
    )  # fmt: skip


@compiled_fast
def _gauss_newton(  # type: ignore[no-untyped-def]
    dv, x, y, gains, coef, h, span, offset, angle, tilt_weight, tilt_per_mm, iterations, covariance, scratch, out
):
    """Gauss-Newton on (offset, angle) from the given pose; out as in _learned_kernel (the deviations
    only with ``covariance``, NaN without). With ``tilt_weight`` >= 0 a third unknown, the load's tilt
    along the wire (the response times 1 + tilt * u * tilt_per_mm, u the place along the wire), held
    near 0 by a prior that adds tilt_weight * tilt^2 to the cost; its uncertainty widens the pose's.
    Rows of dv past the cells are the amplitudes' prior's pseudo-cells (their design rows set in scratch)."""
    n, m, cells = dv.size, coef.shape[0], x.size
    p = 3 if tilt_weight >= 0.0 else 2
    prior = max(tilt_weight, 0.0)
    design, d_design, amplitudes, residual, trial_residual, gram, jacobian, normal, inverse, rhs, move, projection = (
        scratch
    )
    tilt = 0.0
    _response_at(x, y, gains, coef, h, span, offset, angle, tilt, tilt_per_mm, design, d_design)
    cost = _project(dv, design, gram, amplitudes, residual)
    for _ in range(iterations + 1):
        if _ == iterations and not covariance:
            break  # the last pass would only refresh the Jacobian, for the covariance
        # d(residual_k)/d(pose) = -sum_j a_j dB_jk/dd * dd_k/d(pose); dd/doffset = -1,
        # dd/dangle = -y sin t - x cos t; then projected off the design's columns (the amplitudes
        # follow the pose: Kaufman's variable-projection Jacobian). The tilt's factor also turns with
        # the angle (du/dangle = y cos t - x sin t).
        c, s = math.cos(angle), math.sin(angle)
        for k in range(cells, n):
            for col in range(p):
                jacobian[k, col] = 0.0  # the prior's rows do not move with the pose (before projection)
        for k in range(cells):
            slope = 0.0
            fitted = 0.0
            for j in range(m):
                slope += d_design[k, j] * amplitudes[j]
                fitted += design[k, j] * amplitudes[j]
            jacobian[k, 0] = slope
            jacobian[k, 1] = slope * (y[k] * s + x[k] * c)
            if p == 3:
                along = (x[k] * c + y[k] * s) * tilt_per_mm
                untilted = fitted / (1.0 + tilt * along)
                jacobian[k, 1] -= untilted * tilt * (y[k] * c - x[k] * s) * tilt_per_mm
                jacobian[k, 2] = -untilted * along
        for col in range(p):
            for j in range(m):
                acc = 0.0
                for k in range(n):
                    acc += design[k, j] * jacobian[k, col]
                projection[j] = acc
            _cholesky_solve(gram, projection)
            for k in range(n):
                for j in range(m):
                    jacobian[k, col] -= design[k, j] * projection[j]
        if _ == iterations:
            break  # the last pass only refreshes the Jacobian, for the covariance
        for i in range(p):
            acc = 0.0
            for k in range(n):
                acc += jacobian[k, i] * residual[k]
            rhs[i] = acc
            for col in range(i, p):
                acc = 0.0
                for k in range(n):
                    acc += jacobian[k, i] * jacobian[k, col]
                normal[i, col] = acc
                normal[col, i] = acc
            normal[i, i] += 1e-12
        if p == 3:
            normal[2, 2] += prior
            rhs[2] += prior * tilt
        for i in range(p):
            move[i] = -rhs[i]
        if not _solve_symmetric(normal, move, p):
            break
        if p == 3:
            # Keep the tilted load positive over the pad (|u| * tilt_per_mm stays under about 1.8).
            move[2] = min(max(tilt + move[2], -0.5), 0.5) - tilt
        improved = False
        trial_cost = cost
        for _halving in range(2):
            _response_at(
                x, y, gains, coef, h, span, offset + move[0], angle + move[1], tilt + move[2] if p == 3 else 0.0,
                tilt_per_mm, design, d_design,
            )  # fmt: skip
            trial_cost = _project(dv, design, gram, amplitudes, trial_residual)
            if p == 3:
                trial_cost += prior * (tilt + move[2]) ** 2
            if trial_cost < cost:
                improved = True
                break
            for i in range(p):
                move[i] *= 0.5
        if not improved:
            _response_at(x, y, gains, coef, h, span, offset, angle, tilt, tilt_per_mm, design, d_design)
            _project(dv, design, gram, amplitudes, residual)
            iterations = _ + 1  # one more pass for the Jacobian at the kept pose, then stop
            continue
        offset += move[0]
        angle += move[1]
        if p == 3:
            tilt += move[2]
        cost = trial_cost
        residual[:] = trial_residual
        if abs(move[0]) < 1e-5 and abs(move[1]) < 1e-6:
            iterations = _ + 1
    squares = 0.0
    for k in range(cells):
        squares += residual[k] * residual[k]
    out[0], out[1] = offset, angle
    out[2] = out[3] = math.nan
    out[4] = math.sqrt(squares / cells)
    out[5] = tilt
    out[6] = cost
    if not covariance:
        return
    dof = max(cells - p - m, 1)
    # Deviations per volt of rms residual: times the rms, the textbook sqrt(squares / dof * inverse).
    per_rms2 = cells / dof
    # The pose's covariance: the inverse normal matrix (the tilt's prior included), its first 2 x 2.
    for i in range(p):
        for col in range(p):
            acc = 0.0
            for k in range(n):
                acc += jacobian[k, i] * jacobian[k, col]
            normal[i, col] = acc
    if p == 3:
        normal[2, 2] += prior
    for i in range(2):
        for col in range(p):
            move[col] = 1.0 if col == i else 0.0
        inverse[:, :] = normal
        if _solve_symmetric(inverse, move, p) and move[i] > 0.0:
            out[2 + i] = math.sqrt(per_rms2 * move[i])


def warm_up() -> None:
    """Compile the kernel now (seconds on a cold cache) rather than on the first frame."""
    layout = DEFAULT_LAYOUT
    response = LearnedResponse(
        tuple([1.0] * layout.cell_count), ((1.0,) * (len(np.arange(0.0, SPAN_MM + 1e-9, KNOT_SPACING_MM)) + 2),)
    )
    frame = np.zeros(layout.cell_count)
    frame[10:15] = 0.5
    LearnedWireEstimator(response).estimate(frame)
    # and the cut-off check, which only a finger that reaches its converter's limits uses
    LearnedWireEstimator(dataclasses.replace(response, cut_off_levels_v=((12, 2.0, 1),))).estimate(frame)
