"""A tactile finger of another family: a pad on an elastic foundation (issue 14's check of generality).

:mod:`sim_serial.finger_mechanics` models the pad as an elastic layer bonded to a board; an estimator
whose choices were all made on those presets may hold there and nowhere else. This model is written
differently on purpose, in every part a lab's finger could differ:

- the pad is a two-parameter (Pasternak) foundation, springs of modulus ``k`` under a membrane in
  tension, so that a point load ``P`` deflects the surface by ``P K0(r / lam) / (2 pi lam^2 k)``
  (``K0`` the modified Bessel function, ``lam`` the foundation's length): a line load's deflection
  dies off as ``exp(-|d| / lam)``, with no bulge;
- the pad is crowned: the wire touches its middle first, so the load along the chord falls off with
  the distance from the pad's centre (``1 - crown (r / 12.5 mm)^2``), besides tilting end to end;
- across the wire the load spreads over the Hertz width, sampled at four points;
- each photo-reflector averages the deflection over a 3 x 3 patch of points (``spot_mm`` apart,
  Gaussian weights), at its place plus an error; its optics saturate exponentially,
  ``span (1 - exp(-w / saturation))``; light leaks in from the four diagonal neighbours;
- every frame carries a drift common to all cells (the LED supply), then per-cell noise and the
  12-bit ADC over 3.3 V.

Nothing here comes from remodel_tactile's estimators (a test checks the imports); the designs'
constants are typical magnitudes, not measurements. It is not one of the device's finger presets:
``bench/foreign_fingers.py`` calibrates the learned estimator on it and measures it there.
Lengths in mm, forces in N, voltages in volts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from remodel_tactile.layout import DEFAULT_LAYOUT, PAD_SIDE_MM, FloatArray, PadLayout
from remodel_tactile.protocol import ADC_FULL_SCALE_V, volts_to_counts
from scipy.special import k0

from .errors import DeviceConfigError
from .tactile_physics import WireContact

_CHORD_STEP_MM = 0.2  # sampling of the wire along its length
_CORE_MM = 0.2  # K0's logarithmic singularity is smoothed over this radius (a point load has no size)


@dataclass(frozen=True)
class FoundationMechanics:
    """The constants of one foundation-pad design (see :data:`FOUNDATION_DESIGNS`)."""

    foundation_length_mm: float  # lam = sqrt(membrane tension / spring modulus)
    spring_modulus_n_per_mm3: float  # k: pressure per unit deflection
    saturation_mm: float  # deflection at which a cell reaches 1 - 1/e = 63 % of its span
    contact_modulus_mpa: float = 0.5  # E* for the Hertz width across the wire
    crown: float = 0.5  # load falls off by this share at the pad's corner radius (12.5 mm)
    load_tilt: float = 0.1  # the design's own end-to-end variation of the load along the chord
    spot_mm: float = 0.5
    placement_sigma_mm: float = 0.12
    span_v: float = 1.3
    span_spread: float = 0.15
    saturation_spread: float = 0.2
    diagonal_crosstalk: float = 0.03  # share of the mean of its diagonal neighbours' signal a cell adds
    drift_v: float = 0.002  # per-frame drift common to every cell
    noise_v: float = 0.004

    def validated(self) -> FoundationMechanics:
        checks = (
            ("foundation_length_mm", 0.2 <= self.foundation_length_mm <= 10.0),
            ("spring_modulus_n_per_mm3", 0.0 < self.spring_modulus_n_per_mm3 <= 100.0),
            ("saturation_mm", 0.0 < self.saturation_mm <= 5.0),
            ("contact_modulus_mpa", 0.0 < self.contact_modulus_mpa <= 100.0),
            ("crown", 0.0 <= self.crown < 1.0),
            ("load_tilt", 0.0 <= self.load_tilt < 1.0),
            ("diagonal_crosstalk", 0.0 <= self.diagonal_crosstalk < 0.5),
        )
        for name, ok in checks:
            if not ok:
                raise DeviceConfigError(name, f"{getattr(self, name)} is outside its range")
        return self


FOUNDATION_DESIGNS: dict[str, FoundationMechanics] = {
    # A firm, narrow foundation: the deflection falls to 1/e within 1.2 mm of the wire.
    "foundation_narrow": FoundationMechanics(1.2, 0.5, 0.12),
    # A soft, wide one with weak signals (a few tenths of a volt) and a stronger tilt.
    "foundation_wide": FoundationMechanics(3.0, 0.15, 0.35, crown=0.3, load_tilt=0.2, noise_v=0.005),
    # Optics that saturate within a tenth of a mm, a strong crown and more light leaking in.
    "foundation_saturating": FoundationMechanics(1.8, 0.3, 0.06, crown=0.6, diagonal_crosstalk=0.08),
}


class FoundationFinger:
    """One finger of a :class:`FoundationMechanics` design; ``seed`` draws its cells (baselines, spans,
    saturations, placement errors). The same interface as the device's finger models."""

    def __init__(
        self,
        mechanics: FoundationMechanics,
        layout: PadLayout = DEFAULT_LAYOUT,
        seed: int = 0,
        baseline_range_v: tuple[float, float] = (0.5, 1.1),
    ) -> None:
        self.mechanics = m = mechanics.validated()
        self.layout = layout
        lo, hi = baseline_range_v
        if not 0 <= lo <= hi < ADC_FULL_SCALE_V:
            raise DeviceConfigError("baseline_range_v", f"{baseline_range_v} is not inside 0..3.3 V")
        rng = np.random.default_rng(seed)
        n = layout.cell_count
        x, y = layout.cell_xy_mm()
        self.cell_x_mm: FloatArray = x + rng.normal(0.0, m.placement_sigma_mm, n)
        self.cell_y_mm: FloatArray = y + rng.normal(0.0, m.placement_sigma_mm, n)
        self.baselines_v: FloatArray = rng.uniform(lo, hi, n)
        self.spans_v: FloatArray = m.span_v * (1.0 + rng.uniform(-m.span_spread, m.span_spread, n))
        self.saturations_mm: FloatArray = m.saturation_mm * (
            1.0 + rng.uniform(-m.saturation_spread, m.saturation_spread, n)
        )
        offsets = np.array([-1.0, 0.0, 1.0]) * m.spot_mm
        px, py = (v.ravel() for v in np.meshgrid(offsets, offsets))
        weights = np.exp(-0.5 * (px**2 + py**2) / m.spot_mm**2)
        self._patch_x = (self.cell_x_mm[:, None] + px[None, :]).ravel()
        self._patch_y = (self.cell_y_mm[:, None] + py[None, :]).ravel()
        self._patch_weights = weights / weights.sum()
        diagonal = np.zeros((n, n))
        for k in range(n):
            row, col = divmod(k, layout.cols)
            near = [
                r * layout.cols + c
                for r, c in ((row - 1, col - 1), (row - 1, col + 1), (row + 1, col - 1), (row + 1, col + 1))
                if 0 <= r < layout.rows and 0 <= c < layout.cols
            ]
            diagonal[k, near] = 1.0 / len(near)
        self._diagonal = diagonal

    def deflection_mm(self, contact: WireContact) -> FloatArray:
        """Patch-averaged surface deflection at every cell, mm."""
        n = self.layout.cell_count
        if not contact.in_contact or contact.force_n <= 0.0:
            return np.zeros(n)
        m, c, s = self.mechanics, math.cos(contact.angle_rad), math.sin(contact.angle_rad)
        half = PAD_SIDE_MM / 2.0
        u = np.arange(-2.0 * half, 2.0 * half, _CHORD_STEP_MM)
        bend = 0.5 * contact.curvature_per_mm * u * u
        x = -contact.offset_mm * s + u * c - bend * s
        y = contact.offset_mm * c + u * s + bend * c
        on = (np.abs(x) <= half) & (np.abs(y) <= half)
        if not on.any():
            return np.zeros(n)
        u, x, y = u[on], x[on], y[on]
        chord_mm = float(u[-1] - u[0]) + _CHORD_STEP_MM
        middle = 0.5 * (u[0] + u[-1])
        tilt = float(np.clip(m.load_tilt + contact.load_tilt, -0.95, 0.95))
        along = 1.0 + tilt * (u - middle) / max(0.5 * chord_mm, 1e-9)
        crowned = np.clip(1.0 - m.crown * (np.hypot(x, y) / half) ** 2, 0.05, None)
        load = along * crowned
        load *= contact.force_n / load.sum()  # N per sample point
        # The Hertz half-width across the wire, from the mean load per length; four points across it
        # with the elliptical pressure's weights.
        a = math.sqrt(
            4.0 * (contact.force_n / chord_mm) * (contact.diameter_mm / 2.0) / (math.pi * m.contact_modulus_mpa)
        )
        across = np.array([-0.75, -0.25, 0.25, 0.75]) * a
        across_weights = np.sqrt(1.0 - (across / a) ** 2)
        across_weights /= across_weights.sum()
        source_x = (x[:, None] - s * across[None, :]).ravel()
        source_y = (y[:, None] + c * across[None, :]).ravel()
        source_load = (load[:, None] * across_weights[None, :]).ravel()
        r = np.hypot(self._patch_x[:, None] - source_x[None, :], self._patch_y[:, None] - source_y[None, :])
        lam = m.foundation_length_mm
        green = k0(np.sqrt(r * r + _CORE_MM**2) / lam) / (2.0 * math.pi * lam * lam * m.spring_modulus_n_per_mm3)
        surface = green @ source_load
        return np.asarray(surface.reshape(n, -1) @ self._patch_weights, dtype=np.float64)

    def response_v(self, contact: WireContact) -> FloatArray:
        """Noise-free voltage change of every cell, volts."""
        optical = self.spans_v * (1.0 - np.exp(-self.deflection_mm(contact) / self.saturations_mm))
        leak = self.mechanics.diagonal_crosstalk
        return np.asarray((1.0 - leak) * optical + leak * (self._diagonal @ optical), dtype=np.float64)

    def sample_volts(self, contact: WireContact, rng: np.random.Generator) -> FloatArray:
        """Noisy analogue voltages before the ADC (volts): baseline, response, common drift, noise."""
        m = self.mechanics
        drift = rng.normal(0.0, m.drift_v)
        return self.baselines_v + self.response_v(contact) + drift + rng.normal(0.0, m.noise_v, self.layout.cell_count)

    def sample_counts(self, contact: WireContact, rng: np.random.Generator) -> npt.NDArray[np.uint16]:
        """One ADC sample: 12-bit counts over 3.3 V, saturated."""
        return volts_to_counts(self.sample_volts(contact, rng))
