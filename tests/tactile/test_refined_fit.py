"""The refined estimator: calibrated from frames with known poses, then less biased than Algorithm 1."""

from __future__ import annotations

import numpy as np
import pytest
from remodel_common.errors import ConfigurationError
from remodel_tactile.protocol import counts_to_volts
from remodel_tactile.refined_fit import (
    KnownContact,
    RefinedCalibration,
    RefinedWireEstimator,
    calibrate,
    load_calibration_file,
    save_calibration_file,
)
from remodel_tactile.wire_fit import SeedWireEstimator
from sim_serial.tactile_physics import NO_CONTACT, FingerPhysics, WireContact


def frames(physics: FingerPhysics, count: int, rng: np.random.Generator):
    offset = counts_to_volts(np.mean([physics.sample_counts(NO_CONTACT, rng) for _ in range(50)], axis=0))
    contacts = [
        WireContact(
            offset_mm=rng.uniform(-7, 7),
            angle_rad=rng.uniform(-0.5, 0.5),
            diameter_mm=float(rng.choice([1.0, 2.5, 3.5])),
            force_n=rng.uniform(1, 4),
        )
        for _ in range(count)
    ]
    dv = np.array([counts_to_volts(physics.sample_counts(c, rng)) - offset for c in contacts])
    return dv, contacts


@pytest.fixture(scope="module")
def calibrated():
    physics = FingerPhysics(seed=5)
    rng = np.random.default_rng(1)
    dv, contacts = frames(physics, 150, rng)
    known = [KnownContact(c.offset_mm, c.angle_rad, c.diameter_mm, c.force_n) for c in contacts]
    return physics, calibrate(dv, known)


def test_calibration_learns_the_finger_from_frames(calibrated):
    physics, cal = calibrated
    assert cal.frames_used == 150
    # Learned, not read: the gains it found track the finger's own.
    assert np.corrcoef(cal.gains, physics.gains)[0, 1] > 0.9
    assert 1.0 < cal.profile_exponent < 2.2


def test_refined_beats_algorithm_1_on_fresh_frames(calibrated):
    physics, cal = calibrated
    dv, contacts = frames(physics, 200, np.random.default_rng(2))
    refined, seed = RefinedWireEstimator(cal), SeedWireEstimator()
    ref_err = np.mean([abs(refined.estimate(v).offset_mm - c.offset_mm) for v, c in zip(dv, contacts, strict=True)])
    seed_err = np.mean([abs(seed.estimate(v).offset_mm - c.offset_mm) for v, c in zip(dv, contacts, strict=True)])
    ang_err = np.mean([abs(refined.estimate(v).angle_rad - c.angle_rad) for v, c in zip(dv, contacts, strict=True)])
    diam_err = np.mean(
        [abs(refined.estimate(v).diameter_mm - c.diameter_mm) for v, c in zip(dv, contacts, strict=True)]
    )
    assert ref_err < 0.15 and ref_err < seed_err / 3
    assert ang_err < 0.01
    assert diam_err < 0.5


def test_no_contact_passes_through(calibrated):
    _, cal = calibrated
    fit = RefinedWireEstimator(cal).estimate(np.zeros(25))
    assert not fit.in_contact and fit.offset_mm == 0.0


def test_calibration_file_round_trip(tmp_path, calibrated):
    _, cal = calibrated
    path = tmp_path / "cal.json"
    save_calibration_file(path, {"F001": cal})
    assert load_calibration_file(path) == {"F001": cal}
    assert load_calibration_file("") == {}
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigurationError, match="calibration_file"):
        load_calibration_file(tmp_path / "bad.json")


def test_calibration_needs_enough_frames():
    with pytest.raises(ValueError, match="at least 20"):
        calibrate(np.zeros((5, 25)), [KnownContact(0, 0, 2.5, 1)] * 5)
    with pytest.raises(ConfigurationError):
        RefinedWireEstimator(RefinedCalibration(gains=(1.0,) * 3))
