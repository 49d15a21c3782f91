"""The calibrated estimate both tactile nodes publish: which estimator, its fall-back, its numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from remodel_common.errors import ConfigurationError
from remodel_tactile.calibrated_estimate import CalibratedWireEstimator
from remodel_tactile.errors import InvalidValueError
from remodel_tactile.layout import PadLayout
from remodel_tactile.learned_fit import KNOT_SPACING_MM, SPAN_MM, LearnedResponse, LearnedWireEstimator
from remodel_tactile.refined_fit import RefinedCalibration, RefinedWireEstimator
from remodel_tactile.wire_fit import SeedWireEstimator


def learned_response() -> LearnedResponse:
    count = len(np.arange(0.0, SPAN_MM + 1e-9, KNOT_SPACING_MM)) + 2
    knots = np.arange(-1.0, SPAN_MM + 2.0, KNOT_SPACING_MM)[:count]
    return LearnedResponse((1.0,) * 25, (tuple(np.exp(-(knots**2) / 6.0)), tuple(0.1 * np.exp(-np.abs(knots)))))


def wire_frame() -> np.ndarray:
    grid = np.zeros((5, 5))
    grid[1], grid[2], grid[3] = 0.25, 0.6, 0.3
    return grid.reshape(-1)


def test_learned_where_the_calibration_holds_a_response_and_the_same_numbers_as_its_estimator():
    response = learned_response()
    estimator = CalibratedWireEstimator(RefinedCalibration(learned=response), "learned")
    assert estimator.kind == "learned" and not estimator.fell_back
    frame = wire_frame()
    seed = SeedWireEstimator().estimate(frame)
    got = estimator.estimate(frame, seed)
    expected = LearnedWireEstimator(response).estimate(frame, seed=seed)
    assert got.in_contact
    assert (got.offset_mm, got.angle_rad, got.load_tilt) == (expected.offset_mm, expected.angle_rad, expected.load_tilt)
    assert (got.offset_std_mm, got.angle_std_rad) == (expected.offset_std_mm, expected.angle_std_rad)


@pytest.mark.parametrize("calibration", [None, RefinedCalibration()], ids=["uncalibrated", "no learned response"])
def test_refined_with_its_deviations_where_there_is_no_learned_response(calibration):
    estimator = CalibratedWireEstimator(calibration, "learned")
    assert estimator.kind == "refined" and estimator.fell_back
    assert estimator.calibrated == (calibration is not None)
    frame = wire_frame()
    seed = SeedWireEstimator().estimate(frame)
    got = estimator.estimate(frame, seed)
    refined = RefinedWireEstimator(calibration)
    fit = refined.estimate(frame, seed=seed)
    assert (got.offset_mm, got.angle_rad, got.load_tilt) == (fit.offset_mm, fit.angle_rad, 0.0)
    assert (got.offset_std_mm, got.angle_std_rad) == refined.uncertainty(frame, fit)
    assert 0.0 < got.offset_std_mm < 1.0


def test_asked_for_refined_it_is_refined_without_a_fall_back():
    estimator = CalibratedWireEstimator(RefinedCalibration(learned=learned_response()), "refined")
    assert estimator.kind == "refined" and not estimator.fell_back


def test_no_contact_gives_zeros_and_no_deviation():
    estimator = CalibratedWireEstimator(None, "refined")
    frame = np.zeros(25)
    got = estimator.estimate(frame, SeedWireEstimator().estimate(frame))
    assert not got.in_contact and got.offset_mm == 0.0 and math.isnan(got.offset_std_mm)


def test_an_unknown_estimator_or_a_calibration_for_another_pad_is_refused():
    with pytest.raises(InvalidValueError, match="'fancy' is not one of learned, refined"):
        CalibratedWireEstimator(None, "fancy")
    with pytest.raises(ConfigurationError, match="25 gains, pad has 16 cells"):
        CalibratedWireEstimator(RefinedCalibration(), "refined", layout=PadLayout(4, 4))


def test_uncalibrated_it_fits_a_pad_of_any_size():
    layout = PadLayout(4, 6)
    estimator = CalibratedWireEstimator(None, "learned", layout=layout)
    assert estimator.kind == "refined" and not estimator.calibrated
    grid = np.zeros((4, 6))
    grid[1], grid[2] = 0.5, 0.5  # a wire along the rows, between rows 1 and 2
    frame = grid.reshape(-1)
    got = estimator.estimate(frame, SeedWireEstimator(layout).estimate(frame))
    assert got.in_contact and abs(got.angle_rad) < 0.05
    assert got.offset_mm == pytest.approx(float(np.mean(layout.row_y_mm[1:3])), abs=0.3)
