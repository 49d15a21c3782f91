"""Refined wire estimator: a calibrated model fit of the whole tactile map.

The centroid method of Algorithm 1 is biased: near the pad's edges the
pressure profile is cut off, and between cells the centroid is pulled toward
the nearest row. This estimator instead fits all 25 cells with a line-load
profile

    dv_k = g_k * A * (1 + (delta_k / W)^2) ** -p,    delta_k = y_k cos(t) - x_k sin(t) - offset

by Levenberg-Marquardt over (offset, angle t, log A, log W), starting from the
seed estimate. The per-cell gains g_k, the profile exponent p, the silicone
spread s (W^2 = s^2 + (D/2)^2) and the force law A = k F^e (D/2.5)^d are not
known a priori: :func:`calibrate` learns them from recorded frames with known
poses, as one would on a bench rig. The estimator then also gives the wire
diameter (from W) and the contact force (from A).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt
from remodel_common.compiled import compiled
from remodel_common.errors import ConfigurationError

from .errors import InvalidValueError
from .layout import DEFAULT_LAYOUT, FloatArray, PadLayout
from .learned_fit import LearnedResponse, learn_response
from .wire_fit import SeedWireEstimator, WireFit


@dataclass(frozen=True)
class RefinedCalibration:
    """What :func:`calibrate` learns about one finger (saved per finger ID by :func:`save_calibration_file`)."""

    # Uncalibrated defaults: unit gains and a generic profile; calibrate() replaces them.
    gains: tuple[float, ...] = field(default_factory=lambda: (1.0,) * 25)
    profile_exponent: float = 2.0
    spread_mm: float = 2.5
    force_gain_v: float = 0.2  # k in A = k F^e (D / 2.5)^d, volts
    force_exponent: float = 1.0
    diameter_exponent: float = 0.0
    frames_used: int = 0
    note: str = "uncalibrated defaults"
    # The finger's response learned from the same frames (remodel_tactile.learned_fit), for the
    # learned estimator; None in files written before it existed.
    learned: LearnedResponse | None = None

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> RefinedCalibration:
        values = dict(data)
        values["gains"] = tuple(float(g) for g in values["gains"])  # type: ignore[attr-defined]
        learned = values.get("learned")
        if learned is not None:
            values["learned"] = LearnedResponse.from_dict(learned)  # type: ignore[arg-type]
        return cls(**values)  # type: ignore[arg-type]


def save_calibration_file(path: str | Path, calibrations: dict[str, RefinedCalibration]) -> None:
    """Write {finger_id: calibration} as JSON."""
    Path(path).write_text(json.dumps({fid: asdict(cal) for fid, cal in calibrations.items()}, indent=2) + "\n")


def load_calibration_file(path: str | Path) -> dict[str, RefinedCalibration]:
    """Read {finger_id: calibration}; an empty path gives {}. Raises ConfigurationError naming 'calibration_file'."""
    if not str(path):
        return {}
    try:
        data = json.loads(Path(path).read_text())
        return {str(fid): RefinedCalibration.from_dict(cal) for fid, cal in data.items()}
    except (OSError, ValueError, TypeError, KeyError, AttributeError) as exc:
        raise ConfigurationError("calibration_file", f"cannot read {path}: {exc}") from exc


@dataclass(frozen=True)
class RefinedFit:
    """Refined estimate for one frame (finger frame, mm, rad, N)."""

    in_contact: bool
    offset_mm: float
    angle_rad: float
    diameter_mm: float
    force_n: float
    amplitude_v: float
    width_mm: float
    iterations: int
    rms_residual_v: float
    seed: WireFit


def _wrap_angle(theta: float) -> float:
    """Map a line angle to (-pi/2, pi/2] (a line has no direction)."""
    theta = math.fmod(theta + math.pi / 2, math.pi)
    if theta <= 0:
        theta += math.pi
    return theta - math.pi / 2


class RefinedWireEstimator:
    """Calibrated Levenberg-Marquardt fit of the tactile map; see the module docstring."""

    def __init__(
        self,
        calibration: RefinedCalibration | None = None,
        layout: PadLayout = DEFAULT_LAYOUT,
        contact_threshold_v: float = 0.05,
        max_iterations: int = 8,
    ) -> None:
        self.calibration = calibration or RefinedCalibration()
        if len(self.calibration.gains) != layout.cell_count:
            raise ConfigurationError(
                "calibration_file", f"has {len(self.calibration.gains)} gains, pad has {layout.cell_count} cells"
            )
        self.layout = layout
        self.seed = SeedWireEstimator(layout, contact_threshold_v=contact_threshold_v)
        self.max_iterations = max_iterations
        self._x, self._y = layout.cell_xy_mm()
        self._gains = np.asarray(self.calibration.gains, dtype=np.float64)
        self._uncertainty_out = np.zeros(2)

    def estimate(self, delta_v: npt.ArrayLike, seed: WireFit | None = None) -> RefinedFit:
        """Fit one frame of offset-removed voltages (volts, cell order).

        ``seed``: Algorithm 1's result for this frame when the caller has it
        already (it is the starting point); computed here otherwise.
        """
        dv = np.asarray(delta_v, dtype=np.float64)
        if seed is None:
            seed = self.seed.estimate(dv)
        if not seed.in_contact:
            return RefinedFit(False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0.0, seed)
        cal = self.calibration
        offset, angle = seed.offset_mm, seed.angle_rad
        width = math.hypot(cal.spread_mm, 1.25)
        amplitude = max(float(np.max(dv / self._gains)), 1e-3)
        starts = [offset]
        # Near the pad's edge the cut-off profile has a second basin beyond
        # the last row: start there too and keep the better fit.
        edge_mm = 0.6 * float(np.max(np.abs(self.layout.row_y_mm)))
        if abs(offset) > edge_mm:
            starts.append(offset + math.copysign(self.layout.pitch_mm, offset))
        best: tuple[float, float, float, float, int, float] | None = None
        for start in starts:
            result = fit_profile(
                dv,
                self._x,
                self._y,
                self._gains,
                cal.profile_exponent,
                start,
                angle,
                amplitude,
                width,
                self.max_iterations,
            )
            if best is None or result[5] < best[5]:
                best = result
        assert best is not None
        offset, angle, amplitude, width, iterations, rms = best
        diameter = 2.0 * math.sqrt(max(width * width - cal.spread_mm**2, 0.0))
        force = 0.0
        if diameter > 0 and amplitude > 0:
            ratio = amplitude / (cal.force_gain_v * (diameter / 2.5) ** cal.diameter_exponent)
            force = ratio ** (1.0 / cal.force_exponent)
        return RefinedFit(True, offset, angle, diameter, force, amplitude, width, iterations, rms, seed)

    def uncertainty(self, delta_v: npt.ArrayLike, fit: RefinedFit) -> tuple[float, float]:
        """Standard deviations of the fit's offset (mm) and angle (rad), from the residual and the
        Jacobian at the solution (Gauss-Newton); NaN without contact or where the pose is not determined.

        They hold if the calibrated profile is the finger's: on a finger whose response differs, the
        errors are larger than these say (bench/wire_accuracy.py measures how often they hold).
        """
        if not fit.in_contact or fit.width_mm <= 0.0:
            return math.nan, math.nan
        dv = np.ascontiguousarray(delta_v, dtype=np.float64)
        out = self._uncertainty_out
        _uncertainty_kernel(
            dv, self._x, self._y, self._gains, self.calibration.profile_exponent,
            fit.offset_mm, fit.angle_rad, fit.amplitude_v, fit.width_mm, out,
        )  # fmt: skip
        return float(out[0]), float(out[1])


@compiled
def _uncertainty_kernel(dv, x, y, gains, p, offset, angle, amplitude, width, out):  # type: ignore[no-untyped-def]
    """out = standard deviations of offset and angle: sigma^2 (J^T J)^-1 at the solution, J over
    (offset, angle, amplitude, width); NaN where J^T J is singular."""
    n = dv.size
    c, s = math.cos(angle), math.sin(angle)
    jtj = np.zeros((4, 4))
    row = np.empty(4)
    squares = 0.0
    for k in range(n):
        r = (y[k] * c - x[k] * s - offset) / width
        one_r2 = 1.0 + r * r
        f = gains[k] * amplitude * one_r2**-p
        g = f * 2.0 * p * r / (one_r2 * width)
        row[0], row[1], row[2], row[3] = g, g * (y[k] * s + x[k] * c), f, f * 2.0 * p * r * r / one_r2
        for i in range(4):
            for j in range(4):
                jtj[i, j] += row[i] * row[j]
        squares += (dv[k] - f) ** 2
    sigma2 = squares / (n - 4)
    # Gauss-Jordan with partial pivoting for the first two diagonal entries of the inverse.
    inverse = np.eye(4)
    for col in range(4):
        pivot = col
        for r2 in range(col + 1, 4):
            if abs(jtj[r2, col]) > abs(jtj[pivot, col]):
                pivot = r2
        if abs(jtj[pivot, col]) < 1e-300:
            out[0] = out[1] = math.nan
            return
        for j in range(4):
            jtj[col, j], jtj[pivot, j] = jtj[pivot, j], jtj[col, j]
            inverse[col, j], inverse[pivot, j] = inverse[pivot, j], inverse[col, j]
        scale = 1.0 / jtj[col, col]
        for j in range(4):
            jtj[col, j] *= scale
            inverse[col, j] *= scale
        for r2 in range(4):
            if r2 != col:
                factor = jtj[r2, col]
                for j in range(4):
                    jtj[r2, j] -= factor * jtj[col, j]
                    inverse[r2, j] -= factor * inverse[col, j]
    out[0] = math.sqrt(max(sigma2 * inverse[0, 0], 0.0))
    out[1] = math.sqrt(max(sigma2 * inverse[1, 1], 0.0))


@compiled
def _lm_kernel(dv, x, y, gains, p, q, max_iterations, fix_pose):  # type: ignore[no-untyped-def]
    """Levenberg-Marquardt on q = (offset, angle, log A, log W), in place. Returns (iterations, cost)."""
    n = dv.size
    npar = 2 if fix_pose else 4
    f = np.empty(n)
    r = np.empty(n)
    e = np.empty(n)
    jac = np.empty((n, 4))
    trial = np.empty(4)

    def evaluate(qq, f, r, e):  # type: ignore[no-untyped-def]
        c = math.cos(qq[1])
        s = math.sin(qq[1])
        big_w = math.exp(qq[3])
        amp = math.exp(qq[2])
        cost = 0.0
        for k in range(n):
            rk = (y[k] * c - x[k] * s - qq[0]) / big_w
            r[k] = rk
            f[k] = gains[k] * amp * (1.0 + rk * rk) ** -p
            e[k] = dv[k] - f[k]
            cost += e[k] * e[k]
        return cost

    cost = evaluate(q, f, r, e)
    lam = 1e-3
    iterations = 0
    f_t = np.empty(n)
    r_t = np.empty(n)
    e_t = np.empty(n)
    for it in range(max_iterations):
        iterations = it + 1
        c = math.cos(q[1])
        s = math.sin(q[1])
        big_w = math.exp(q[3])
        for k in range(n):
            one_r2 = 1.0 + r[k] * r[k]
            d_logw = f[k] * 2.0 * p * r[k] * r[k] / one_r2
            if fix_pose:
                jac[k, 0] = f[k]
                jac[k, 1] = d_logw
            else:
                g = f[k] * 2.0 * p * r[k] / (one_r2 * big_w)
                jac[k, 0] = g
                jac[k, 1] = g * (y[k] * s + x[k] * c)
                jac[k, 2] = f[k]
                jac[k, 3] = d_logw
        jtj = np.zeros((npar, npar))
        jte = np.zeros(npar)
        for k in range(n):
            for a in range(npar):
                jte[a] += jac[k, a] * e[k]
                for b in range(npar):
                    jtj[a, b] += jac[k, a] * jac[k, b]
        improved = False
        step_size = 0.0
        for _ in range(6):
            lhs = jtj.copy()
            for a in range(npar):
                lhs[a, a] += lam * (jtj[a, a] + 1e-12)
            step = np.linalg.solve(lhs, jte)
            for a in range(4):
                trial[a] = q[a]
            if fix_pose:
                trial[2] += step[0]
                trial[3] += step[1]
            else:
                for a in range(4):
                    trial[a] += step[a]
            trial[3] = min(max(trial[3], -1.0), 2.5)  # W in [0.37, 12] mm
            cost_t = evaluate(trial, f_t, r_t, e_t)
            if cost_t < cost:
                for a in range(4):
                    q[a] = trial[a]
                f[:] = f_t
                r[:] = r_t
                e[:] = e_t
                cost = cost_t
                lam = max(lam * 0.3, 1e-7)
                improved = True
                step_size = np.max(np.abs(step))
                break
            lam *= 10.0
        if not improved or step_size < 1e-5:
            break
    return iterations, cost


def fit_profile(
    dv: FloatArray,
    x: FloatArray,
    y: FloatArray,
    gains: FloatArray,
    p: float,
    offset: float,
    angle: float,
    amplitude: float,
    width: float,
    max_iterations: int,
    *,
    fix_pose: bool = False,
) -> tuple[float, float, float, float, int, float]:
    """Levenberg-Marquardt on (offset, angle, log A, log W); with ``fix_pose`` only (log A, log W).

    Returns (offset_mm, angle_rad, amplitude_v, width_mm, iterations, rms_residual_v).
    """
    q = np.array([offset, angle, math.log(amplitude), math.log(width)])
    iterations, cost = _lm_kernel(
        np.ascontiguousarray(dv, dtype=np.float64), x, y, gains, float(p), q, int(max_iterations), bool(fix_pose)
    )
    rms = math.sqrt(cost / dv.size)
    return float(q[0]), _wrap_angle(float(q[1])), math.exp(q[2]), math.exp(q[3]), int(iterations), rms


def warm_up() -> None:
    """Compile the fit and uncertainty kernels (numba caches them on disk; `make setup` calls this once)."""
    estimator = RefinedWireEstimator()
    frame = np.zeros(DEFAULT_LAYOUT.cell_count)
    frame[10:15] = 0.5
    estimator.uncertainty(frame, estimator.estimate(frame))


@dataclass(frozen=True)
class KnownContact:
    """The known pose of a calibration frame (what the bench rig measured)."""

    offset_mm: float
    angle_rad: float
    diameter_mm: float
    force_n: float


def calibrate_finger(
    frames_v: Sequence[npt.ArrayLike] | FloatArray, poses: Sequence[KnownContact], layout: PadLayout = DEFAULT_LAYOUT
) -> RefinedCalibration:
    """:func:`calibrate`, with the finger's response also learned from the same frames (for the learned
    estimator): what tactile_calibrate writes."""
    calibration = calibrate(frames_v, poses, layout)
    table = np.array([[p.offset_mm, p.angle_rad] for p in poses], dtype=np.float64)
    frames = np.asarray(frames_v, dtype=np.float64)
    return dataclasses.replace(calibration, learned=learn_response(frames, table, layout))


def calibrate(
    frames_v: Sequence[npt.ArrayLike] | FloatArray,
    poses: Sequence[KnownContact],
    layout: PadLayout = DEFAULT_LAYOUT,
    exponents: Sequence[float] = tuple(np.round(np.arange(0.8, 3.01, 0.1), 2)),
    rounds: int = 3,
) -> RefinedCalibration:
    """Learn gains, profile exponent, spread and force law from frames with known poses.

    ``frames_v`` are offset-removed voltages (volts, cell order), one per pose.
    Alternates: per frame (amplitude, width) with the pose held; per-cell gains
    as the median ratio of measured to predicted response; the exponent by a
    grid search on the total residual. Then W^2 = s^2 + D^2/4 and
    log A = log k + e log F + d log(D/2.5) by linear least squares.
    """
    frames = np.asarray(frames_v, dtype=np.float64)
    if frames.ndim != 2 or frames.shape[1] != layout.cell_count or len(poses) != frames.shape[0]:
        raise InvalidValueError(
            f"need N frames of {layout.cell_count} cells and N poses, got {frames.shape} and {len(poses)}"
        )
    if frames.shape[0] < 20:
        raise InvalidValueError("calibration needs at least 20 frames")
    x, y = layout.cell_xy_mm()
    gains = np.ones(layout.cell_count)

    def fit_all(p: float, gains: FloatArray) -> tuple[FloatArray, FloatArray, float]:
        amps = np.empty(len(poses))
        widths = np.empty(len(poses))
        total = 0.0
        for idx, (dv, pose) in enumerate(zip(frames, poses, strict=True)):
            _, _, a, w, _, rms = fit_profile(
                dv,
                x,
                y,
                gains,
                p,
                pose.offset_mm,
                pose.angle_rad,
                max(float(dv.max()), 1e-3),
                2.5,
                12,
                fix_pose=True,
            )
            amps[idx], widths[idx] = a, w
            total += rms * rms
        return amps, widths, total

    def predicted(p: float, amps: FloatArray, widths: FloatArray) -> FloatArray:
        pred = np.empty_like(frames)
        for idx, pose in enumerate(poses):
            c, s = math.cos(pose.angle_rad), math.sin(pose.angle_rad)
            r = (y * c - x * s - pose.offset_mm) / widths[idx]
            pred[idx] = amps[idx] * (1.0 + r * r) ** -p
        return pred

    p = 1.5
    for _ in range(rounds):
        best = None
        for cand in exponents:
            _, _, total = fit_all(float(cand), gains)
            if best is None or total < best[1]:
                best = (float(cand), total)
        assert best is not None
        p = best[0]
        amps, widths, _ = fit_all(p, gains)
        pred = predicted(p, amps, widths)
        strong = pred > 0.3 * pred.max(axis=1, keepdims=True)
        ratios = np.where(strong, frames / np.maximum(pred, 1e-9), np.nan)
        new_gains = np.nanmedian(ratios, axis=0)
        new_gains = np.where(np.isfinite(new_gains), new_gains, 1.0)
        gains = new_gains / np.median(new_gains)
    amps, widths, _ = fit_all(p, gains)
    diam = np.array([pose.diameter_mm for pose in poses])
    force = np.array([pose.force_n for pose in poses])
    spread_sq = float(np.median(widths**2 - diam**2 / 4.0))
    spread = math.sqrt(max(spread_sq, 1e-6))
    design = np.column_stack((np.ones(len(poses)), np.log(force), np.log(diam / 2.5)))
    coef = np.linalg.lstsq(design, np.log(amps), rcond=None)[0]
    return RefinedCalibration(
        gains=tuple(float(g) for g in gains),
        profile_exponent=p,
        spread_mm=spread,
        force_gain_v=float(math.exp(coef[0])),
        force_exponent=float(coef[1]),
        diameter_exponent=float(coef[2]),
        frames_used=int(frames.shape[0]),
        note="calibrated from frames with known poses",
    )
