"""The simulated finger: per-cell baselines and gains, a response that falls off with distance, the ADC."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from remodel_tactile.protocol import ADC_MAX_COUNT, VOLTS_PER_COUNT
from sim_serial.errors import DeviceConfigError
from sim_serial.tactile_physics import NO_CONTACT, FingerPhysics, WireContact


def test_cells_differ_and_are_reproducible():
    a, b = FingerPhysics(seed=3), FingerPhysics(seed=3)
    assert np.array_equal(a.baselines_v, b.baselines_v) and np.array_equal(a.gains, b.gains)
    assert np.ptp(a.baselines_v) > 0.1 and np.ptp(a.gains) > 0.05
    assert not np.array_equal(a.gains, FingerPhysics(seed=4).gains)


def test_response_peaks_on_the_wire_and_falls_off():
    physics = FingerPhysics(gain_spread=0.0)
    response = physics.response_v(WireContact(offset_mm=0.0, angle_rad=0.0)).reshape(5, 5)
    middle_column = response[:, 2]
    assert np.argmax(middle_column) == 2  # row 3 is y = 0
    assert middle_column[2] > middle_column[1] > middle_column[0] > 0
    assert np.allclose(response, response[:, :1])  # a horizontal wire presses every column alike


def test_thicker_wire_spreads_wider():
    physics = FingerPhysics(gain_spread=0.0)
    thin = physics.response_v(WireContact(diameter_mm=1.0)).reshape(5, 5)[:, 2]
    thick = physics.response_v(WireContact(diameter_mm=3.5)).reshape(5, 5)[:, 2]
    assert thick[1] / thick[2] > thin[1] / thin[2]


def test_curvature_bends_the_centreline():
    physics = FingerPhysics(gain_spread=0.0)
    straight = physics.distances_mm(WireContact(offset_mm=0.0)).reshape(5, 5)
    bent = physics.distances_mm(WireContact(offset_mm=0.0, curvature_per_mm=0.05)).reshape(5, 5)
    assert np.allclose(straight[2], 0.0)
    assert bent[2, 0] > 0.5 and bent[2, 2] == pytest.approx(0.0)


def test_no_contact_is_baseline_plus_small_noise():
    physics = FingerPhysics(seed=1)
    rng = np.random.default_rng(0)
    volts = np.array([physics.sample_volts(NO_CONTACT, rng) for _ in range(200)])
    assert np.allclose(volts.mean(axis=0), physics.baselines_v, atol=0.001)
    assert volts.std(axis=0).max() < 0.004


def test_quantisation_and_saturation():
    physics = FingerPhysics(
        seed=1, silicone=dataclasses.replace(FingerPhysics().silicone, noise_fraction=0.0, noise_floor_v=0.0)
    )
    rng = np.random.default_rng(0)
    counts = physics.sample_counts(NO_CONTACT, rng)
    assert np.all(np.abs(counts * VOLTS_PER_COUNT - physics.baselines_v) <= VOLTS_PER_COUNT / 2 + 1e-9)
    crushed = physics.sample_counts(WireContact(force_n=100.0), rng)
    assert crushed.max() == ADC_MAX_COUNT


@pytest.mark.parametrize("field, value", [("diameter_mm", 0.0), ("force_n", -1.0), ("offset_mm", 99.0)])
def test_invalid_contacts_are_refused_with_their_name(field, value):
    with pytest.raises(DeviceConfigError, match=field):
        WireContact(**{field: value}).validated()
