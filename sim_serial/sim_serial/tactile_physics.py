"""Physics of a simulated optoelectronic tactile finger pressed by a wire.

Each cell's voltage is its own baseline (hand-moulded silicone: baselines and
gains differ per cell) plus a response that falls off smoothly with the
distance d from the cell centre to the wire centreline,

    dv_k = gain_k * A(F, D) * (1 + (d_k / w)^2) ** -1.5,   w = sqrt(s^2 + (D/2)^2)

(the deflection profile of an elastic layer under a line load, with s the
silicone's spread), then Gaussian noise, 12-bit quantisation over 3.3 V and
saturation. The wire centreline may be curved (a parabola in the wire's own
frame). Lengths in mm, forces in N, voltages in volts. No clock is read here:
the caller owns the random generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from remodel_tactile.layout import DEFAULT_LAYOUT, PAD_SIDE_MM, FloatArray, PadLayout
from remodel_tactile.protocol import ADC_FULL_SCALE_V, volts_to_counts

from .errors import DeviceConfigError


@dataclass(frozen=True)
class WireContact:
    """A wire on the pad, in the finger frame (same line convention as remodel_tactile.wire_fit).

    The centreline passes through ``offset_mm * (-sin a, cos a)`` with
    direction ``(cos a, sin a)``, bending by ``curvature_per_mm`` (a parabola
    w = curvature/2 * u^2 in the wire's frame).
    """

    in_contact: bool = True
    offset_mm: float = 0.0
    angle_rad: float = 0.0
    curvature_per_mm: float = 0.0
    diameter_mm: float = 2.5
    force_n: float = 2.0
    # How the load per unit length varies along the chord over the pad: linear, this much above its
    # mean at the chord's end toward +u (the direction (cos a, sin a)) and as much below at the other.
    load_tilt: float = 0.0

    def validated(self) -> WireContact:
        """Return self, or raise DeviceConfigError naming the out-of-range field."""
        if not 0.1 <= self.diameter_mm <= 10.0:
            raise DeviceConfigError("diameter_mm", f"{self.diameter_mm} is outside 0.1..10 mm")
        if not 0.0 <= self.force_n <= 100.0:
            raise DeviceConfigError("force_n", f"{self.force_n} is outside 0..100 N")
        if not abs(self.offset_mm) <= 50.0:
            raise DeviceConfigError("offset_mm", f"{self.offset_mm} is outside -50..50 mm")
        if not abs(self.curvature_per_mm) <= 1.0:
            raise DeviceConfigError("curvature_per_mm", f"{self.curvature_per_mm} is outside -1..1 per mm")
        if not math.isfinite(self.angle_rad):
            raise DeviceConfigError("angle_rad", "must be finite")
        if not abs(self.load_tilt) < 1.0:
            raise DeviceConfigError("load_tilt", f"{self.load_tilt} is outside -1..1 (exclusive)")
        return self


NO_CONTACT = WireContact(in_contact=False)


@dataclass(frozen=True)
class SiliconeModel:
    """Material and electronics constants shared by every cell of a finger."""

    spread_mm: float = 2.0
    """Width of the silicone's deflection under a thin line load, mm."""
    volts_per_newton: float = 0.22
    """Response amplitude per N^force_exponent for a 2.5 mm wire, volts."""
    force_exponent: float = 0.8
    diameter_exponent: float = 0.3
    noise_fraction: float = 0.01
    """Noise standard deviation as a fraction of the peak contact response."""
    noise_floor_v: float = 0.002
    """Noise standard deviation without contact, volts."""

    def width_mm(self, diameter_mm: float) -> float:
        return math.hypot(self.spread_mm, diameter_mm / 2.0)

    def amplitude_v(self, force_n: float, diameter_mm: float) -> float:
        return float(
            self.volts_per_newton
            * max(force_n, 0.0) ** self.force_exponent
            * (diameter_mm / 2.5) ** self.diameter_exponent
        )


class FingerPhysics:
    """One simulated finger: per-cell baselines and gains, drawn once from ``seed``."""

    def __init__(
        self,
        layout: PadLayout = DEFAULT_LAYOUT,
        silicone: SiliconeModel | None = None,
        seed: int = 0,
        baseline_range_v: tuple[float, float] = (0.45, 1.2),
        gain_spread: float = 0.12,
    ) -> None:
        if not 0 <= gain_spread < 1:
            raise DeviceConfigError("gain_spread", f"{gain_spread} is outside [0, 1)")
        lo, hi = baseline_range_v
        if not 0 <= lo <= hi < ADC_FULL_SCALE_V:
            raise DeviceConfigError("baseline_range_v", f"{baseline_range_v} is not inside 0..3.3 V")
        self.layout = layout
        self.silicone = silicone or SiliconeModel()
        rng = np.random.default_rng(seed)
        self.baselines_v: FloatArray = rng.uniform(lo, hi, layout.cell_count)
        self.gains: FloatArray = rng.uniform(1 - gain_spread, 1 + gain_spread, layout.cell_count)
        self._cell_x, self._cell_y = layout.cell_xy_mm()

    def _wire_frame(self, contact: WireContact) -> tuple[FloatArray, FloatArray]:
        """Every cell centre in the wire's frame, mm: u along the wire, w across it, origin on the centreline."""
        c, s = math.cos(contact.angle_rad), math.sin(contact.angle_rad)
        dx = self._cell_x + contact.offset_mm * s
        dy = self._cell_y - contact.offset_mm * c
        return dx * c + dy * s, -dx * s + dy * c

    def distances_mm(self, contact: WireContact) -> FloatArray:
        """Distance of every cell centre from the wire centreline, mm."""
        u, w = self._wire_frame(contact)
        k = contact.curvature_per_mm
        if k == 0.0:
            return np.abs(w)
        # First-order distance to the parabola w = k/2 u^2.
        return np.abs(w - 0.5 * k * u * u) / np.sqrt(1.0 + (k * u) ** 2)

    def response_v(self, contact: WireContact) -> FloatArray:
        """Noise-free voltage variation of every cell (volts), gains included."""
        if not contact.in_contact or contact.force_n <= 0:
            return np.zeros(self.layout.cell_count)
        width = self.silicone.width_mm(contact.diameter_mm)
        amplitude = self.silicone.amplitude_v(contact.force_n, contact.diameter_mm)
        r2 = (self.distances_mm(contact) / width) ** 2
        response = self.gains * amplitude * (1.0 + r2) ** -1.5
        if contact.load_tilt:
            # The load per unit length under each cell (linear along the pad), through the same force law.
            u, _ = self._wire_frame(contact)
            local = np.clip(1.0 + contact.load_tilt * u / (PAD_SIDE_MM / 2.0), 0.0, None)
            response = response * local**self.silicone.force_exponent
        return response

    def sample_volts(self, contact: WireContact, rng: np.random.Generator) -> FloatArray:
        """Noisy analogue voltages before the ADC (volts)."""
        response = self.response_v(contact)
        sigma = self.silicone.noise_floor_v
        if contact.in_contact and contact.force_n > 0:
            peak = self.silicone.amplitude_v(contact.force_n, contact.diameter_mm)
            sigma = math.hypot(sigma, self.silicone.noise_fraction * peak)
        return self.baselines_v + response + rng.normal(0.0, sigma, self.layout.cell_count)

    def sample_counts(self, contact: WireContact, rng: np.random.Generator) -> npt.NDArray[np.uint16]:
        """One ADC sample: 12-bit counts over 3.3 V, saturated."""
        return volts_to_counts(self.sample_volts(contact, rng))
