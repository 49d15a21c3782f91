"""A simulated tactile finger built from mechanics, not from the estimators' response family (issue 14).

The pad is an elastic layer of thickness ``h`` bonded to a rigid board. A wire
(a cylinder of diameter D) pressed into it with force F loads the layer only
along the chord of the wire that lies over the 25 mm pad, with a load per unit
length that varies along the chord; across the wire the load spreads over the
Hertz contact width ``2a``, ``a = sqrt(4 q R / (pi E*))``. The surface
deflection is the load convolved with the layer's surface Green's function,
computed with a 2-D FFT on a grid: in Fourier space a bonded layer, frictionless
on top, has the surface compliance (plane strain, wavenumber k, t = |k| h,
kappa = 3 - 4 nu)

    C(k) = 2 (1 - nu^2) / (E |k|) * (2 kappa sinh 2t - 4t) / (2 kappa cosh 2t + kappa^2 + 1 + 4 t^2)

whose two limits are checked by tests/sim_serial/test_finger_mechanics.py: for
short waves the half-space's 2 (1 - nu^2) / (E |k|), for long waves a thin
layer in uniaxial strain, h (1 + nu)(1 - 2 nu) / (E (1 - nu)). A nearly
incompressible layer is stiff for long waves and bulges up beside the wire.

Each photo-reflector sees the deflection averaged over a Gaussian spot, at its
nominal position plus a placement error; its optical response saturates
(``span tanh(delta / saturation)``, span and saturation differing per cell);
each cell picks up a fraction of its neighbours' signal (crosstalk); the
deflection creeps towards its final value after contact (viscoelastic, one time
constant); then noise, the per-cell baseline, and the 12-bit ADC over 3.3 V.

Nothing here is taken from remodel_tactile's estimators (wire_fit, refined_fit):
a test checks that this module does not import them. The constants of the presets
are typical magnitudes for moulded silicone pads and photo-reflectors, not
measurements of the REMODEL finger: docs/tactile_finger_models.md says where each
comes from. Lengths in mm, forces in N, moduli in MPa (N/mm^2), voltages in volts.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from remodel_tactile.layout import DEFAULT_LAYOUT, PAD_SIDE_MM, FloatArray, PadLayout
from remodel_tactile.protocol import ADC_FULL_SCALE_V, volts_to_counts
from scipy.special import j1

from .errors import DeviceConfigError
from .tactile_physics import FingerPhysics, SiliconeModel, WireContact


@dataclass(frozen=True)
class PadMechanics:
    """The constants of one physical finger design (see :data:`PRESETS`)."""

    layer_thickness_mm: float
    youngs_modulus_mpa: float
    poisson_ratio: float
    spot_sigma_mm: float = 0.6  # photo-reflector spot on the deflected surface (Gaussian sigma)
    placement_sigma_mm: float = 0.1  # each reflector's position error
    saturation_mm: float = 0.15  # deflection at which a cell reaches tanh(1) = 76 % of its span
    saturation_spread: float = 0.15  # per-cell relative spread of saturation_mm
    span_v: float = 1.2  # a cell's voltage span
    span_spread: float = 0.12  # per-cell relative spread of span_v
    crosstalk: float = 0.04  # fraction of the mean of its 4 neighbours' signal a cell adds
    creep_fraction: float = 0.08  # share of the deflection still to come right after contact
    creep_time_s: float = 0.3
    noise_v: float = 0.003  # per-cell noise, volts (before the ADC)
    load_tilt: float = 0.15  # load per unit length varies by +-this along the chord, end to end
    grid_mm: float = 0.25  # FFT grid spacing
    domain_mm: float = 64.0  # FFT domain side (the pad is 25 mm; the layer's response dies within ~2 h)

    def validated(self) -> PadMechanics:
        checks = (
            ("layer_thickness_mm", 0.2 <= self.layer_thickness_mm <= 20.0),
            ("youngs_modulus_mpa", 0.01 <= self.youngs_modulus_mpa <= 50.0),
            ("poisson_ratio", 0.0 <= self.poisson_ratio < 0.5),
            ("spot_sigma_mm", 0.0 < self.spot_sigma_mm <= 5.0),
            ("saturation_mm", 0.0 < self.saturation_mm <= 5.0),
            ("crosstalk", 0.0 <= self.crosstalk < 0.5),
            ("creep_fraction", 0.0 <= self.creep_fraction < 1.0),
            ("load_tilt", 0.0 <= self.load_tilt < 1.0),
            ("domain_mm", self.domain_mm >= PAD_SIDE_MM + 4.0 * self.layer_thickness_mm),
        )
        for name, ok in checks:
            if not ok:
                raise DeviceConfigError(name, f"{getattr(self, name)} is outside its range")
        return self

    @property
    def plane_strain_modulus_mpa(self) -> float:
        """E* = E / (1 - nu^2)."""
        return self.youngs_modulus_mpa / (1.0 - self.poisson_ratio**2)


PRESETS: dict[str, PadMechanics] = {
    # A 2 mm layer of a firm silicone (Shore ~20A) on the board: the load spreads over about 2 mm.
    "thin_layer": PadMechanics(layer_thickness_mm=2.0, youngs_modulus_mpa=0.6, poisson_ratio=0.45),
    # A 6 mm layer of a soft silicone (Shore ~00-50): wide, soft response, reaching cells two rows away.
    "thick_layer": PadMechanics(
        layer_thickness_mm=6.0, youngs_modulus_mpa=0.15, poisson_ratio=0.45, saturation_mm=0.4, spot_sigma_mm=0.9
    ),
    # A 4 mm solid block of nearly incompressible silicone (nu 0.495): stiff, narrow, with a bulge beside it.
    "solid_silicone": PadMechanics(
        layer_thickness_mm=4.0, youngs_modulus_mpa=1.0, poisson_ratio=0.495, saturation_mm=0.08, crosstalk=0.06
    ),
}
"""The mechanical presets; ``profile`` (sim_serial.tactile_physics.FingerPhysics) is the fourth model."""

FINGER_MODELS = ("profile", *PRESETS)

OUTSIDE_PRESETS: dict[str, PadMechanics] = {
    # Noisy cells (7 mV), strong crosstalk, cells far from their places, spans differing by +-30 %.
    "layer_noisy_crosstalk": PadMechanics(
        layer_thickness_mm=3.0,
        youngs_modulus_mpa=0.5,
        poisson_ratio=0.46,
        noise_v=0.007,
        crosstalk=0.12,
        placement_sigma_mm=0.25,
        span_spread=0.3,
    ),
    # An 8 mm layer of a very soft silicone seen through wide spots.
    "layer_soft_8mm": PadMechanics(
        layer_thickness_mm=8.0,
        youngs_modulus_mpa=0.1,
        poisson_ratio=0.4,
        spot_sigma_mm=1.2,
        saturation_mm=0.5,
        load_tilt=0.05,
    ),
    # A hard 1.5 mm layer whose optics saturate within 40 um, and a strongly uneven load.
    "layer_hard_saturating": PadMechanics(
        layer_thickness_mm=1.5,
        youngs_modulus_mpa=2.0,
        poisson_ratio=0.49,
        saturation_mm=0.04,
        saturation_spread=0.3,
        load_tilt=0.3,
    ),
}
"""Layer designs whose constants lie outside the presets', for bench/foreign_fingers.py's check that the
learned estimator is not fitted to the presets (a validation set; not finger models of the device)."""


def layer_compliance(k_per_mm: FloatArray, mechanics: PadMechanics) -> FloatArray:
    """Surface compliance C(|k|) of the bonded layer, mm^3/N (deflection = C * pressure in Fourier space)."""
    h, nu, e = mechanics.layer_thickness_mm, mechanics.poisson_ratio, mechanics.youngs_modulus_mpa
    kappa = 3.0 - 4.0 * nu
    k = np.abs(np.asarray(k_per_mm, dtype=np.float64))
    t = np.minimum(k * h, 30.0)  # beyond this the layer is a half-space to double precision
    small = t < 1e-6
    t_safe = np.where(small, 1.0, t)
    ratio = (2 * kappa * np.sinh(2 * t_safe) - 4 * t_safe) / (
        2 * kappa * np.cosh(2 * t_safe) + kappa**2 + 1 + 4 * t_safe**2
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        compliance = 2.0 * (1.0 - nu**2) / (e * np.where(small, 1.0, k)) * ratio
    thin_limit = h * (1.0 + nu) * (1.0 - 2.0 * nu) / (e * (1.0 - nu))
    return np.where(
        small, thin_limit, np.where(t >= 30.0, 2.0 * (1.0 - nu**2) / (e * np.maximum(k, 1e-12)), compliance)
    )


class MechanicalFinger:
    """One finger of a :class:`PadMechanics` design; its per-cell deviations drawn once from ``seed``.

    Offers what the virtual board needs of a finger model (``layout``, ``response_v``,
    ``sample_volts``, ``sample_counts``), like :class:`~sim_serial.tactile_physics.FingerPhysics`.
    """

    cache_size = 512  # noise-free responses kept, by contact: the board asks at 500 Hz for the same contact

    def __init__(
        self,
        mechanics: PadMechanics,
        layout: PadLayout = DEFAULT_LAYOUT,
        seed: int = 0,
        baseline_range_v: tuple[float, float] = (0.45, 1.2),
    ) -> None:
        self.mechanics = mechanics.validated()
        self.layout = layout
        rng = np.random.default_rng(seed)
        n = layout.cell_count
        lo, hi = baseline_range_v
        if not 0 <= lo <= hi < ADC_FULL_SCALE_V:
            raise DeviceConfigError("baseline_range_v", f"{baseline_range_v} is not inside 0..3.3 V")
        self.baselines_v: FloatArray = rng.uniform(lo, hi, n)
        m = self.mechanics
        self.spans_v: FloatArray = m.span_v * (1.0 + rng.uniform(-m.span_spread, m.span_spread, n))
        self.saturations_mm: FloatArray = m.saturation_mm * (
            1.0 + rng.uniform(-m.saturation_spread, m.saturation_spread, n)
        )
        x, y = layout.cell_xy_mm()
        self.cell_x_mm: FloatArray = x + rng.normal(0.0, m.placement_sigma_mm, n)
        self.cell_y_mm: FloatArray = y + rng.normal(0.0, m.placement_sigma_mm, n)
        self._neighbours = _neighbour_matrix(layout)
        # The grid and the parts of the transfer function that do not depend on the contact.
        count = round(m.domain_mm / m.grid_mm)
        self._count = count + count % 2
        self._grid = m.domain_mm / self._count
        k = 2.0 * np.pi * np.fft.fftfreq(self._count, d=self._grid)
        kx, ky = np.meshgrid(k, k, indexing="xy")
        self._k = np.hypot(kx, ky)
        spot = np.exp(-0.5 * (self._k * m.spot_sigma_mm) ** 2)
        self._transfer = layer_compliance(self._k, m) * spot
        self._cache: OrderedDict[WireContact, FloatArray] = OrderedDict()

    # -- the mechanics --------------------------------------------------------------------------
    def _line_load(self, contact: WireContact) -> tuple[FloatArray, float]:
        """The wire's load on the grid, N per grid cell, and the mean load per unit length, N/mm."""
        m, c, s = self.mechanics, math.cos(contact.angle_rad), math.sin(contact.angle_rad)
        half = PAD_SIDE_MM / 2.0
        u = np.arange(-2.0 * half, 2.0 * half, 0.05)  # along the wire, mm (0.05 mm steps)
        w = 0.5 * contact.curvature_per_mm * u * u
        # Wire frame -> finger frame: the centreline passes through offset * (-sin, cos).
        x = -contact.offset_mm * s + u * c - w * s
        y = contact.offset_mm * c + u * s + w * c
        on_pad = (np.abs(x) <= half) & (np.abs(y) <= half)
        if not on_pad.any():
            return np.zeros((self._count, self._count)), 0.0
        u_on = u[on_pad]
        chord_mm = float(u_on[-1] - u_on[0]) + 0.05
        centre = 0.5 * (u_on[0] + u_on[-1])
        # The design's own variation along the chord, and the contact's (where the physics put the load).
        tilt = float(np.clip(m.load_tilt + contact.load_tilt, -0.95, 0.95))
        shape = 1.0 + tilt * (u_on - centre) / max(0.5 * chord_mm, 1e-9)
        weights = shape / shape.sum() * contact.force_n  # N per sample point
        grid = np.zeros((self._count, self._count))
        # Bilinear deposit on the grid (origin at the domain centre).
        gx = x[on_pad] / self._grid + self._count / 2.0
        gy = y[on_pad] / self._grid + self._count / 2.0
        ix, iy = np.floor(gx).astype(int), np.floor(gy).astype(int)
        fx, fy = gx - ix, gy - iy
        for dx, dy, wgt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
            np.add.at(grid, ((iy + dy) % self._count, (ix + dx) % self._count), weights * wgt)
        return grid, contact.force_n / chord_mm

    def deflection_mm(self, contact: WireContact) -> FloatArray:
        """The spot-averaged surface deflection seen at every cell (final, after creep), mm."""
        if not contact.in_contact or contact.force_n <= 0.0:
            return np.zeros(self.layout.cell_count)
        load, per_length = self._line_load(contact)
        if per_length == 0.0:
            return np.zeros(self.layout.cell_count)
        # Hertz half-width of a cylinder on the layer (taken as a half-space locally), and the
        # transform of its elliptical pressure profile across the wire: 2 J1(k a) / (k a).
        radius = contact.diameter_mm / 2.0
        a = math.sqrt(4.0 * per_length * radius / (math.pi * self.mechanics.plane_strain_modulus_mpa))
        ka = np.maximum(self._k * a, 1e-9)
        hertz = np.where(ka < 1e-6, 1.0, 2.0 * j1(ka) / ka)
        pressure_hat = np.fft.fft2(load / self._grid**2)
        surface = np.real(np.fft.ifft2(pressure_hat * self._transfer * hertz))
        return _bilinear(
            surface, self.cell_x_mm / self._grid + self._count / 2.0, self.cell_y_mm / self._grid + self._count / 2.0
        )

    # -- what the board reads ---------------------------------------------------------------------
    def response_v(self, contact: WireContact, time_since_contact_s: float = math.inf) -> FloatArray:
        """Noise-free voltage change of every cell (volts), ``time_since_contact_s`` after the wire
        settled on the pad (creep; infinite: the final value)."""
        key = contact
        steady = self._cache.get(key)
        if steady is None:
            delta = self.deflection_mm(contact)
            optical = self.spans_v * np.tanh(delta / self.saturations_mm)
            steady = (1.0 - self.mechanics.crosstalk) * optical + self.mechanics.crosstalk * (
                self._neighbours @ optical
            )
            self._cache[key] = steady
            while len(self._cache) > self.cache_size:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
        if math.isinf(time_since_contact_s):
            return steady.copy()
        m = self.mechanics
        creep = 1.0 - m.creep_fraction * math.exp(-max(time_since_contact_s, 0.0) / m.creep_time_s)
        return steady * creep

    def sample_volts(
        self, contact: WireContact, rng: np.random.Generator, time_since_contact_s: float = math.inf
    ) -> FloatArray:
        """Noisy analogue voltages before the ADC (volts)."""
        response = self.response_v(contact, time_since_contact_s)
        return self.baselines_v + response + rng.normal(0.0, self.mechanics.noise_v, self.layout.cell_count)

    def sample_counts(
        self, contact: WireContact, rng: np.random.Generator, time_since_contact_s: float = math.inf
    ) -> npt.NDArray[np.uint16]:
        """One ADC sample: 12-bit counts over 3.3 V, saturated."""
        return volts_to_counts(self.sample_volts(contact, rng, time_since_contact_s))


def _neighbour_matrix(layout: PadLayout) -> FloatArray:
    """Row k: the mean over cell k's 4-neighbours (those that exist)."""
    n = layout.cell_count
    matrix = np.zeros((n, n))
    for k in range(n):
        row, col = divmod(k, layout.cols)
        near = [
            r * layout.cols + c
            for r, c in ((row - 1, col), (row + 1, col), (row, col - 1), (row, col + 1))
            if 0 <= r < layout.rows and 0 <= c < layout.cols
        ]
        matrix[k, near] = 1.0 / len(near)
    return matrix


def _bilinear(field: FloatArray, gx: FloatArray, gy: FloatArray) -> FloatArray:
    """``field`` (rows y, columns x) at fractional grid coordinates."""
    ix, iy = np.floor(gx).astype(int), np.floor(gy).astype(int)
    fx, fy = gx - ix, gy - iy
    n = field.shape[0]
    ix0, iy0, ix1, iy1 = ix % n, iy % n, (ix + 1) % n, (iy + 1) % n
    return np.asarray(
        field[iy0, ix0] * (1 - fx) * (1 - fy)
        + field[iy0, ix1] * fx * (1 - fy)
        + field[iy1, ix0] * (1 - fx) * fy
        + field[iy1, ix1] * fx * fy,
        dtype=np.float64,
    )


FingerModel = FingerPhysics | MechanicalFinger


def make_finger_model(
    model: str, layout: PadLayout = DEFAULT_LAYOUT, seed: int = 0, silicone: SiliconeModel | None = None
) -> FingerModel:
    """A finger model by name: ``profile`` (FingerPhysics, with ``silicone``) or one of :data:`PRESETS`."""
    if model == "profile":
        return FingerPhysics(layout, silicone, seed=seed)
    if model not in PRESETS:
        raise DeviceConfigError("finger_model", f"'{model}' is none of {', '.join(FINGER_MODELS)}")
    return MechanicalFinger(PRESETS[model], layout, seed=seed)
