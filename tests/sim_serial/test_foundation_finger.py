"""The foundation-pad finger (a second physical family for checking the estimators on)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from remodel_tactile.layout import DEFAULT_LAYOUT
from sim_serial.errors import DeviceConfigError
from sim_serial.foundation_finger import FOUNDATION_DESIGNS, FoundationFinger, FoundationMechanics
from sim_serial.tactile_physics import NO_CONTACT, WireContact

# Exact places, equal cells, optics far from saturation, no crown or tilt: the mechanics alone.
PLAIN = dict(
    placement_sigma_mm=0.0, span_spread=0.0, saturation_spread=0.0, crown=0.0, load_tilt=0.0, diagonal_crosstalk=0.0
)


def test_a_line_load_dies_off_as_exp_of_distance_over_the_foundation_length():
    mechanics = FoundationMechanics(2.0, 0.3, saturation_mm=5.0, **PLAIN)
    finger = FoundationFinger(mechanics)
    deflection = finger.deflection_mm(WireContact(offset_mm=0.0, angle_rad=0.0, force_n=2.0)).reshape(5, 5)
    middle = deflection[:, 2]  # the middle column: rows at 0, +-3.55 and +-7.1 mm from the wire
    assert middle[1] == pytest.approx(middle[3], rel=1e-9) and middle[0] == pytest.approx(middle[4], rel=1e-9)
    pitch = abs(DEFAULT_LAYOUT.row_y_mm[1] - DEFAULT_LAYOUT.row_y_mm[2])
    assert middle[0] / middle[1] == pytest.approx(math.exp(-pitch / 2.0), rel=0.1)
    # Twice the force, twice the deflection (linear springs); no contact, none.
    doubled = finger.deflection_mm(WireContact(offset_mm=0.0, angle_rad=0.0, force_n=4.0)).reshape(5, 5)
    assert np.allclose(doubled[2], 2.0 * deflection[2], rtol=0.05)
    assert not finger.deflection_mm(NO_CONTACT).any()


def test_the_crown_and_the_tilt_shape_the_load_along_the_wire():
    flat = FoundationFinger(FoundationMechanics(1.2, 0.5, saturation_mm=5.0, **PLAIN))
    crowned = FoundationFinger(FoundationMechanics(1.2, 0.5, saturation_mm=5.0, **(PLAIN | {"crown": 0.6})))
    wire = WireContact(offset_mm=0.0, angle_rad=0.0, force_n=2.0)
    row_flat, row_crowned = flat.deflection_mm(wire).reshape(5, 5)[2], crowned.deflection_mm(wire).reshape(5, 5)[2]
    # The same force, more of it in the middle of the chord: at 7.1 mm out the crown leaves
    # 1 - 0.6 (7.1 / 12.5)^2 = 0.81 of the middle's load (1.24 here; the flat pad's row is even).
    assert row_flat[2] / row_flat[0] == pytest.approx(1.0, abs=0.01)
    assert row_crowned[2] / row_crowned[0] > 1.15
    tilted = flat.deflection_mm(dataclasses.replace(wire, load_tilt=0.3)).reshape(5, 5)[2]
    assert tilted[4] > 1.3 * tilted[0]  # the load grows toward +x along the wire


def test_the_cells_saturate_and_the_adc_reads_counts():
    finger = FoundationFinger(FOUNDATION_DESIGNS["foundation_saturating"], seed=1)
    rng = np.random.default_rng(0)
    weak, strong = (
        finger.response_v(WireContact(offset_mm=0.0, angle_rad=0.0, force_n=f)).reshape(5, 5)[2, 2] for f in (0.5, 4.0)
    )
    assert 0.0 < weak < strong < finger.spans_v.reshape(5, 5)[2, 2]
    assert strong < 4.0 * weak  # eight times the force, far less than eight times the signal
    counts = finger.sample_counts(WireContact(offset_mm=1.0, angle_rad=0.1, force_n=3.0), rng)
    assert counts.dtype == np.uint16 and counts.shape == (25,) and counts.max() <= 4095
    rest = finger.sample_counts(NO_CONTACT, rng)
    assert np.abs(rest.astype(float) - finger.baselines_v / (3.3 / 4096)).max() < 40  # noise and drift only


def test_a_design_outside_its_ranges_is_refused_by_name():
    with pytest.raises(DeviceConfigError, match="crown"):
        FoundationFinger(FoundationMechanics(1.0, 0.5, 0.1, crown=1.5))
    with pytest.raises(DeviceConfigError, match="foundation_length_mm"):
        FoundationFinger(FoundationMechanics(50.0, 0.5, 0.1))
