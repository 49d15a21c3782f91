"""The learned-response estimator: it learns a finger's response from rig frames and finds new wires."""

from __future__ import annotations

import numpy as np
import pytest
from remodel_tactile.errors import InvalidValueError
from remodel_tactile.learned_fit import (
    LearnedWireEstimator,
    _bspline_basis,
    learn_response,
    mixing_matrix,
    neighbour_pairs,
)
from remodel_tactile.protocol import counts_to_volts
from sim_serial.calibration_rig import RigOptions, random_poses, record_device_fingers
from sim_serial.finger_mechanics import MechanicalFinger, PadMechanics, make_finger_model
from sim_serial.tactile_physics import NO_CONTACT, WireContact


def _in_process_recording(finger, rng, pose_count):  # type: ignore[no-untyped-def]
    """A rig's recording of ``finger`` sampled in-process: the offset at rest (30 samples), then
    ``pose_count`` rig poses' offset-removed frames (volts) and their (offset_mm, angle_rad)."""
    rest = np.mean([counts_to_volts(finger.sample_counts(NO_CONTACT, rng)) for _ in range(30)], axis=0)
    rig = random_poses(pose_count, rng)
    frames = np.array([counts_to_volts(finger.sample_counts(c, rng)) - rest for c in rig], dtype=np.float64)
    return rest, frames, np.array([[c.offset_mm, c.angle_rad] for c in rig])


def _off_centre_contact(rng, min_offset_mm, max_offset_mm, max_angle_rad):  # type: ignore[no-untyped-def]
    """A contact min..max mm off the pad's centre line on either side, wires of 1, 2.5 and 3.5 mm."""
    return WireContact(
        offset_mm=rng.choice([-1, 1]) * rng.uniform(min_offset_mm, max_offset_mm),
        angle_rad=rng.uniform(-max_angle_rad, max_angle_rad),
        force_n=rng.uniform(1, 4),
        diameter_mm=float(rng.choice([1.0, 2.5, 3.5])),
    )


def test_the_spline_basis_is_a_partition_of_unity_inside_its_span():
    knots = np.arange(0.0, 15.0 + 1e-9, 0.75)
    d = np.linspace(0.0, 15.0, 301)
    basis = _bspline_basis(d, knots)
    assert basis.shape == (301, len(knots) + 2)
    assert np.allclose(basis.sum(axis=1), 1.0) and np.all(basis >= 0)
    assert np.all(_bspline_basis(np.array([15.5, 40.0]), knots) == 0.0)


@pytest.fixture(scope="module")
def thick_layer_rig():
    """400 rig frames of the thick-layer finger (a response unlike any profile family), and the finger."""
    options = RigOptions(seed=0, pose_count=400, finger_model="thick_layer")
    poses, frames = record_device_fingers(["F001"], options)["F001"]
    table = np.array([[p.offset_mm, p.angle_rad] for p in poses])
    return learn_response(frames, table), make_finger_model("thick_layer", seed=0)


def test_new_contacts_near_the_goal_are_found_on_a_finger_it_learned(thick_layer_rig):
    response, finger = thick_layer_rig
    estimator = LearnedWireEstimator(response)
    rng = np.random.default_rng(8)
    rest = counts_to_volts(np.mean([finger.sample_counts(NO_CONTACT, rng) for _ in range(50)], axis=0))
    errors = []
    for _ in range(40):
        truth = WireContact(offset_mm=rng.uniform(-1, 1), angle_rad=rng.uniform(-0.05, 0.05), force_n=rng.uniform(1, 4))
        fit = estimator.estimate(counts_to_volts(finger.sample_counts(truth, rng)) - rest)
        assert fit.in_contact and np.isfinite(fit.offset_std_mm)
        errors.append((abs(fit.offset_mm - truth.offset_mm), abs(fit.angle_rad - truth.angle_rad)))
    offset_mae, angle_mae = np.mean(errors, axis=0)
    assert offset_mae < 0.08 and angle_mae < 0.015  # the refined fit: 0.47 mm here (docs/BENCHMARKS.md)


def test_a_free_pad_is_no_contact_and_bad_input_is_refused(thick_layer_rig):
    response, _ = thick_layer_rig
    assert not LearnedWireEstimator(response).estimate(np.zeros(25)).in_contact
    with pytest.raises(InvalidValueError, match="at least 20 frames"):
        learn_response(np.zeros((5, 25)), np.zeros((5, 2)))
    with pytest.raises(InvalidValueError, match="25 cells"):
        learn_response(np.zeros((30, 24)), np.zeros((30, 2)))


def test_frames_made_by_a_learned_response_are_inverted_to_their_poses(thick_layer_rig):
    """The compiled search finds the pose that made a noise-free frame of its own model: at any amplitudes
    with the amplitudes free, and at the prior's mean amplitudes with the prior."""
    import dataclasses

    response, _ = thick_layer_rig
    assert len(response.amplitude_mean) == 2  # learned with its prior (the default)
    # The search alone: the learned bias correction (a change of the answer after it) left out.
    response = dataclasses.replace(response, correction_knots_mm=(), offset_correction_mm=())
    free = LearnedWireEstimator(dataclasses.replace(response, amplitude_mean=(), amplitude_precision=()))
    with_prior = LearnedWireEstimator(response)
    # The model's readings: the cells' signals with the learned share of their neighbours' added.
    mixing = mixing_matrix(response.neighbour_leak, neighbour_pairs())
    assert response.neighbour_leak and not np.allclose(mixing, np.eye(25))
    rng = np.random.default_rng(3)
    for k in range(30):
        offset, angle = rng.uniform(-6, 6), rng.uniform(-0.6, 0.6)
        design = free._design(np.array(offset), np.array(angle))
        if k % 2:
            estimator, amplitudes = free, np.array([rng.uniform(0.6, 1.4), rng.uniform(-0.2, 0.2)])
        else:
            estimator, amplitudes = with_prior, np.array(response.amplitude_mean)
        fit = estimator.estimate(mixing @ design @ amplitudes)
        assert fit.in_contact
        assert fit.offset_mm == pytest.approx(offset, abs=1e-4) and fit.angle_rad == pytest.approx(angle, abs=1e-5)
        assert fit.rms_residual_v < 1e-6
    with pytest.raises(InvalidValueError, match="25 cells"):
        with_prior.estimate(np.zeros(24))


def test_the_amplitude_prior_is_the_recordings_spread_and_keeps_a_saturating_finger_from_mimicry():
    """The prior's mean and precision are those of the recording's amplitudes at their known poses. On a
    finger of another family whose optics saturate (sim_serial.foundation_finger), free amplitudes let
    a large multiple of the second function stand in for a wire 2 mm further out; with the prior, none."""
    from remodel_tactile.learned_fit import AMPLITUDE_PRIOR_WEIGHT
    from sim_serial.foundation_finger import FOUNDATION_DESIGNS, FoundationFinger

    finger = FoundationFinger(FOUNDATION_DESIGNS["foundation_saturating"], seed=3)
    rng = np.random.default_rng(5)
    rest, frames, poses = _in_process_recording(finger, rng, 300)
    response = learn_response(frames, poses, uncertainty_folds=0)
    free = learn_response(frames, poses, uncertainty_folds=0, amplitude_prior_weight=0.0)
    assert free.amplitude_mean == () and free.amplitude_precision == ()
    free_estimator = LearnedWireEstimator(free)
    design = free_estimator._design(poses[:, 0], poses[:, 1])
    # The amplitudes of the cells' own signals (the neighbours' learned share taken out, as in the fit).
    assert free_estimator._unmix is not None and free.neighbour_leak == response.neighbour_leak
    signals = frames @ free_estimator._unmix.T
    amplitudes = np.array([np.linalg.lstsq(d, f, rcond=None)[0] for d, f in zip(design, signals, strict=True)])
    assert np.allclose(response.amplitude_mean, amplitudes.mean(axis=0))
    expected = AMPLITUDE_PRIOR_WEIGHT * response.rms_residual_v**2 * np.linalg.inv(np.cov(amplitudes.T))
    assert np.allclose(response.amplitude_precision, expected, rtol=1e-3)
    errors: dict[str, list[float]] = {"prior": [], "free": []}
    estimators = {"prior": LearnedWireEstimator(response), "free": LearnedWireEstimator(free)}
    for _ in range(60):
        truth = _off_centre_contact(rng, 4.0, 6.5, 0.1)
        frame = counts_to_volts(finger.sample_counts(truth, rng)) - rest
        for name, estimator in estimators.items():
            errors[name].append(abs(estimator.estimate(frame).offset_mm - truth.offset_mm))
    assert np.mean(np.array(errors["free"]) > 1.0) > 0.05  # 17 % here: the failure is real
    assert max(errors["prior"]) < 0.5 and np.mean(errors["prior"]) < 0.08  # 0.16 and 0.04 mm here


def test_a_learned_response_survives_the_calibration_file_and_a_broken_one_is_refused(thick_layer_rig, tmp_path):
    import dataclasses

    from remodel_common.errors import ConfigurationError
    from remodel_tactile.refined_fit import RefinedCalibration, load_calibration_file, save_calibration_file

    response, _ = thick_layer_rig
    path = tmp_path / "cal.json"
    save_calibration_file(path, {"F001": RefinedCalibration(learned=response), "F002": RefinedCalibration()})
    loaded = load_calibration_file(path)
    assert loaded["F001"].learned == response and loaded["F002"].learned is None
    broken = dataclasses.replace(response, coefficients=((1.0, 2.0),))
    save_calibration_file(path, {"F001": RefinedCalibration(learned=broken)})
    with pytest.raises(ConfigurationError, match="spline coefficients"):
        load_calibration_file(path)


def test_a_load_tilted_along_the_wire_is_found_with_the_pose(thick_layer_rig):
    """A noise-free frame of the response times 1 + tilt * u / 10 mm (u along the wire) gives back the pose
    and the tilt (with no prior holding the tilt back; the analytic Jacobian is what makes it exact);
    without following the tilt the pose is off."""
    import dataclasses

    response, _ = thick_layer_rig
    # The search alone: the learned bias correction (a change of the answer after it) left out.
    response = dataclasses.replace(response, correction_knots_mm=(), offset_correction_mm=())
    estimator = LearnedWireEstimator(response, tilt_prior=0.0)
    even = LearnedWireEstimator(response, follow_load_tilt=False)
    x, y = estimator._x, estimator._y
    mixing = mixing_matrix(response.neighbour_leak, neighbour_pairs())
    rng = np.random.default_rng(5)
    even_errors = []
    for _ in range(20):
        offset, angle, tilt = rng.uniform(-3, 3), rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4)
        along = x * np.cos(angle) + y * np.sin(angle)
        # At the amplitudes' prior mean, so that the prior does not pull them (and the pose) away.
        amplitudes = np.array(response.amplitude_mean)
        signals = (estimator._design(np.array(offset), np.array(angle)) @ amplitudes) * (1 + tilt * along / 10)
        frame = mixing @ signals  # the readings: the neighbours' learned share added
        fit = estimator.estimate(frame)
        assert fit.offset_mm == pytest.approx(offset, abs=1e-3) and fit.angle_rad == pytest.approx(angle, abs=1e-4)
        assert fit.load_tilt == pytest.approx(tilt, abs=2e-3)
        if abs(tilt) > 0.2:
            even_errors.append(abs(even.estimate(frame).angle_rad - angle))
    assert len(even_errors) > 5 and np.mean(even_errors) > 20 * 1e-4
    with pytest.raises(InvalidValueError, match="tilt_prior"):
        LearnedWireEstimator(response, tilt_prior=-1.0)


def test_the_reported_deviations_follow_their_forms_and_grow_with_misfit_and_tilt(thick_layer_rig):
    """A reported deviation is scale * g**a * r**b * (1 + c |tilt|) * (1 + e |angle|), g the textbook
    deviation over the rms residual r; a noisier frame of the same pose gets wider deviations (the
    residual's exponent is above zero), and so does a more tilted load. A calibration written before the
    forms existed keeps the textbook form; a bad form is refused."""
    import dataclasses

    from remodel_tactile.learned_fit import ANGLE_STD_FORM, OFFSET_STD_FORM, DeviationForm, LearnedResponse

    response, _ = thick_layer_rig
    assert response.offset_std_form == OFFSET_STD_FORM and response.angle_std_form == ANGLE_STD_FORM
    shipped = dataclasses.replace(response, offset_std_scale=1.0, angle_std_scale=1.0)
    textbook = dataclasses.replace(shipped, offset_std_form=DeviationForm(), angle_std_form=DeviationForm())
    estimator, plain = LearnedWireEstimator(shipped), LearnedWireEstimator(textbook)
    x, y = estimator._x, estimator._y
    rng = np.random.default_rng(2)

    def frame(tilt, noise_v):
        along = x * np.cos(0.02) + y * np.sin(0.02)
        clean = (estimator._design(np.array(0.3), np.array(0.02)) @ np.array([1.0, 0.1])) * (1 + tilt * along / 10)
        return clean + rng.normal(0.0, noise_v, clean.shape)

    for tilt, noise_v in ((0.0, 0.005), (0.3, 0.005), (0.0, 0.02)):
        dv = frame(tilt, noise_v)
        fit, fit_plain = estimator.estimate(dv), plain.estimate(dv)
        assert fit.offset_mm == fit_plain.offset_mm and fit.rms_residual_v > 0
        for form, std, std_plain in (
            (OFFSET_STD_FORM, fit.offset_std_mm, fit_plain.offset_std_mm),
            (ANGLE_STD_FORM, fit.angle_std_rad, fit_plain.angle_std_rad),
        ):
            shape = form.shape(std_plain / fit.rms_residual_v, fit.rms_residual_v, fit.load_tilt, fit.angle_rad)
            assert std == pytest.approx(shape)
    even, tilted, noisy = (estimator.estimate(frame(t, n)) for t, n in ((0.0, 0.005), (0.3, 0.005), (0.0, 0.02)))
    assert abs(tilted.load_tilt) > abs(even.load_tilt) + 0.05
    assert tilted.angle_std_rad > even.angle_std_rad and tilted.offset_std_mm > even.offset_std_mm
    assert noisy.offset_std_mm > even.offset_std_mm and noisy.angle_std_rad > even.angle_std_rad
    old_file = {k: v for k, v in dataclasses.asdict(response).items() if not k.endswith("_std_form")}
    assert LearnedResponse.from_dict(old_file).angle_std_form == DeviationForm()
    with pytest.raises(InvalidValueError, match="positive exponents"):
        DeviationForm(0.0, 1.0)
    with pytest.raises(InvalidValueError, match="per_angle_rad >= 0"):
        DeviationForm(1.0, 1.0, per_angle_rad=-0.1)
    # The angle's deviation grows with the wire's angle (its form's angle term), all else equal.
    assert ANGLE_STD_FORM.per_angle_rad > 0
    assert ANGLE_STD_FORM.shape(1.0, 0.01, 0.0, -0.4) > ANGLE_STD_FORM.shape(1.0, 0.01, 0.0, 0.0)
    with pytest.raises(InvalidValueError, match="offset_std_form must be an object"):
        LearnedResponse.from_dict({**old_file, "offset_std_form": [1, 1, 0]})


def test_the_amplitude_prior_survives_its_json_form_and_a_broken_one_is_refused(thick_layer_rig):
    """The prior is read back as written; a file without it (written before session 31) leaves the
    amplitudes free; a prior of the wrong shape or not positive definite is refused."""
    import dataclasses
    import json

    from remodel_tactile.learned_fit import LearnedResponse

    response, _ = thick_layer_rig
    as_json = json.loads(json.dumps(dataclasses.asdict(response)))
    assert LearnedResponse.from_dict(as_json) == response and response.amplitude_precision
    old_file = {k: v for k, v in as_json.items() if not k.startswith("amplitude_")}
    old = LearnedResponse.from_dict(old_file)
    assert old.amplitude_mean == () and LearnedWireEstimator(old)._prior_rows.shape == (0, 2)
    with pytest.raises(InvalidValueError, match="amplitude_precision must be symmetric positive definite"):
        LearnedResponse.from_dict(as_json | {"amplitude_precision": [[1.0, 0.0], [0.0, -1.0]]})
    with pytest.raises(InvalidValueError, match="amplitude_mean needs 2 values"):
        LearnedResponse.from_dict(as_json | {"amplitude_mean": [1.0]})
    with pytest.raises(InvalidValueError, match="amplitude_prior_weight"):
        learn_response(np.zeros((30, 25)), np.zeros((30, 2)), amplitude_prior_weight=-1.0)


def test_the_neighbours_share_is_learned_and_taken_out_of_each_frame():
    """A layer whose cells read 12 % of their four neighbours' mean: the share of the neighbours above and
    below (across a wire at angle 0) comes out of the recording, larger than the diagonals'; taking it
    out makes near-goal offsets better than the same recording learned without it."""
    finger = MechanicalFinger(
        PadMechanics(layer_thickness_mm=3.0, youngs_modulus_mpa=0.5, poisson_ratio=0.46, crosstalk=0.12), seed=1
    )
    rng = np.random.default_rng(6)
    rest = counts_to_volts(np.mean([finger.sample_counts(NO_CONTACT, rng) for _ in range(30)], axis=0))
    rig = random_poses(300, rng)
    frames = np.array([counts_to_volts(finger.sample_counts(c, rng)) - rest for c in rig])
    poses = np.array([[c.offset_mm, c.angle_rad] for c in rig])
    truth = [
        WireContact(offset_mm=rng.uniform(-1, 1), angle_rad=rng.uniform(-0.05, 0.05), force_n=rng.uniform(1, 4))
        for _ in range(80)
    ]
    test = [counts_to_volts(finger.sample_counts(c, rng)) - rest for c in truth]
    errors = {}
    for learn in (True, False):
        response = learn_response(frames, poses, uncertainty_folds=0, learn_crosstalk=learn)
        estimator = LearnedWireEstimator(response)
        errors[learn] = np.mean(
            [abs(estimator.estimate(v).offset_mm - c.offset_mm) for v, c in zip(test, truth, strict=True)]
        )
        if learn:
            _row, column, diagonal, anti_diagonal = response.neighbour_leak
            assert 0.02 < column < 0.08 and abs(diagonal) < column and abs(anti_diagonal) < column
        else:
            assert response.neighbour_leak == ()
    assert errors[True] < 0.85 * errors[False]


def test_a_broken_neighbour_share_is_refused_and_an_old_file_has_none(thick_layer_rig):
    import dataclasses
    import json

    from remodel_tactile.learned_fit import LearnedResponse

    response, _ = thick_layer_rig
    as_json = json.loads(json.dumps(dataclasses.asdict(response)))
    assert LearnedResponse.from_dict(as_json) == response and len(response.neighbour_leak) == 4
    old = LearnedResponse.from_dict({k: v for k, v in as_json.items() if k != "neighbour_leak"})
    assert old.neighbour_leak == () and LearnedWireEstimator(old)._unmix is None
    for broken in ([0.01, 0.02, 0.03], [0.0, 0.5, 0.0, 0.0]):
        with pytest.raises(InvalidValueError, match="neighbour_leak needs 4 shares"):
            LearnedResponse.from_dict(as_json | {"neighbour_leak": broken})
    with pytest.raises(InvalidValueError, match="crosstalk_ridge"):
        learn_response(np.zeros((30, 25)), np.zeros((30, 2)), crosstalk_ridge=-1.0)


def test_the_response_is_flat_at_the_wire_and_that_helps_a_narrow_finger_near_the_goal():
    """Each learned function has zero slope at |d| = 0 (its first spline coefficient equals its third);
    allowed a cusp there, the thin layer's near-goal offsets are worse."""
    options = RigOptions(seed=0, pose_count=300, finger_model="thin_layer")
    poses, frames = record_device_fingers(["F001"], options)["F001"]
    table = np.array([[p.offset_mm, p.angle_rad] for p in poses])
    smooth = learn_response(frames, table, uncertainty_folds=0)
    cusped = learn_response(frames, table, uncertainty_folds=0, smooth_at_wire=False)
    for row in smooth.coefficients:
        assert row[0] == pytest.approx(row[2], abs=1e-12)
    assert max(abs(row[0] - row[2]) for row in cusped.coefficients) > 1e-3
    finger = make_finger_model("thin_layer", seed=0)
    rng = np.random.default_rng(4)
    rest = counts_to_volts(np.mean([finger.sample_counts(NO_CONTACT, rng) for _ in range(50)], axis=0))
    errors = {"smooth": [], "cusped": []}
    estimators = {"smooth": LearnedWireEstimator(smooth), "cusped": LearnedWireEstimator(cusped)}
    for _ in range(60):
        truth = WireContact(offset_mm=rng.uniform(-1, 1), angle_rad=rng.uniform(-0.05, 0.05), force_n=rng.uniform(1, 4))
        frame = counts_to_volts(finger.sample_counts(truth, rng)) - rest
        for name, estimator in estimators.items():
            errors[name].append(abs(estimator.estimate(frame).offset_mm - truth.offset_mm))
    assert np.mean(errors["smooth"]) < 0.9 * np.mean(errors["cusped"])


def test_the_scales_are_learned_for_the_forms_given():
    """The deviations' scales are learned with the forms they go with: on its own held-out frames each
    form's scale puts about 95 % of the errors inside 2 sigma, so different forms get different scales,
    and the response records the forms."""
    from remodel_tactile.learned_fit import DeviationForm

    options = RigOptions(seed=0, pose_count=200, finger_model="thick_layer")
    poses, frames = record_device_fingers(["F001"], options)["F001"]
    table = np.array([[p.offset_mm, p.angle_rad] for p in poses])
    textbook = DeviationForm()
    shipped = learn_response(frames, table)
    plain = learn_response(frames, table, offset_std_form=textbook, angle_std_form=textbook)
    assert plain.offset_std_form == plain.angle_std_form == textbook
    assert shipped.offset_std_scale != pytest.approx(plain.offset_std_scale, rel=0.05)
    assert shipped.angle_std_scale != pytest.approx(plain.angle_std_scale, rel=0.05)


def test_contacts_whose_load_varies_along_the_wire_keep_their_angle():
    """On a simulated finger whose load varies along the chord (as a cable pulled to one side loads it),
    the estimate that follows the tilt keeps the angle near the goal; the even-load fit is biased."""
    options = RigOptions(seed=0, pose_count=300, finger_model="profile")
    poses, frames = record_device_fingers(["F001"], options)["F001"]
    response = learn_response(frames, np.array([[p.offset_mm, p.angle_rad] for p in poses]))
    from sim_serial.tactile_physics import FingerPhysics, SiliconeModel

    finger = FingerPhysics(seed=0, silicone=SiliconeModel(noise_fraction=0.01))
    rng = np.random.default_rng(21)
    rest = counts_to_volts(np.mean([finger.sample_counts(NO_CONTACT, rng) for _ in range(50)], axis=0))
    followed, even, signs = [], [], []
    tilting, flat = LearnedWireEstimator(response), LearnedWireEstimator(response, follow_load_tilt=False)
    for _ in range(40):
        tilt = rng.choice([-1, 1]) * rng.uniform(0.2, 0.4)
        truth = WireContact(
            offset_mm=rng.uniform(-1, 1), angle_rad=rng.uniform(-0.05, 0.05), force_n=rng.uniform(1, 4), load_tilt=tilt
        )
        frame = counts_to_volts(finger.sample_counts(truth, rng)) - rest
        fit = tilting.estimate(frame)
        followed.append(abs(fit.angle_rad - truth.angle_rad))
        even.append(abs(flat.estimate(frame).angle_rad - truth.angle_rad))
        signs.append(np.sign(fit.load_tilt) == np.sign(tilt))
    assert np.mean(followed) < 0.008 and np.mean(even) > 2 * np.mean(followed)
    assert np.mean(signs) > 0.9


def test_a_wire_that_algorithm_1_cannot_place_is_still_found():
    """Algorithm 1 answers "no wire" where fewer than two of its columns (rows) sum above zero, which a
    hard layer that bulges beside the wire, with optics that saturate, gives under a pressed wire. The
    learned fit decides contact on the cells' change alone and places those wires; a free pad, a frame
    under the threshold and a frame with a NaN stay "no wire", also when Algorithm 1's fit is passed."""
    from remodel_tactile.wire_fit import SeedWireEstimator
    from sim_serial.finger_mechanics import OUTSIDE_PRESETS

    finger = MechanicalFinger(OUTSIDE_PRESETS["layer_hard_saturating"], seed=3)
    rng = np.random.default_rng(21)
    rest, frames, poses = _in_process_recording(finger, rng, 300)
    response = learn_response(frames, poses, uncertainty_folds=0)
    estimator, algorithm_1 = LearnedWireEstimator(response), SeedWireEstimator()
    errors = []
    while len(errors) < 8:
        truth = WireContact(offset_mm=rng.uniform(-8, 8), angle_rad=rng.uniform(-0.5, 0.5), force_n=rng.uniform(1, 4))
        frame = counts_to_volts(finger.sample_counts(truth, rng)) - rest
        seed = algorithm_1.estimate(frame)
        if seed.in_contact:
            continue
        assert "positive sum" in seed.reason and np.max(np.abs(frame)) >= 0.05
        for fit in (estimator.estimate(frame), estimator.estimate(frame, seed=seed)):
            assert fit.in_contact and np.isfinite(fit.offset_std_mm)
        errors.append(abs(fit.offset_mm - truth.offset_mm))
    assert np.mean(errors) < 0.05 and max(errors) < 0.15  # 0.0085 mm over 81 such frames in a validation draw
    quiet = np.full(25, 0.049)
    broken = frames[0].copy()
    broken[3] = np.nan
    for frame in (np.zeros(25), quiet, broken):
        assert not estimator.estimate(frame).in_contact
        assert not estimator.estimate(frame, seed=algorithm_1.estimate(frame)).in_contact
    with pytest.raises(InvalidValueError, match="contact_threshold_v"):
        LearnedWireEstimator(response, contact_threshold_v=0.0)


def test_a_bias_correction_follows_a_smooth_bias_and_is_left_out_for_noise():
    """:func:`learn_bias_correction` on held-out errors: a bias that varies with the estimated offset is
    found at the knots and its corrected errors (each fold's correction learned without it) are smaller;
    errors that are noise alone get no correction and come back unchanged."""
    from remodel_tactile.learned_fit import correction_knots_for, learn_bias_correction

    rng = np.random.default_rng(4)
    offsets = rng.uniform(-8.0, 8.0, 400)
    knots = correction_knots_for(offsets)
    assert knots[0] == offsets.min() and knots[-1] == offsets.max() and 0.9 < np.diff(knots).mean() < 1.1
    bias = 0.04 * np.sin(offsets / 1.5)
    values, corrected = learn_bias_correction(offsets, bias + rng.normal(0.0, 0.01, 400), knots)
    assert values is not None and np.max(np.abs(values - 0.04 * np.sin(knots / 1.5))) < 0.012
    assert np.mean(np.abs(corrected)) < 0.5 * np.mean(np.abs(bias))
    noise = rng.normal(0.0, 0.02, 400)
    values, corrected = learn_bias_correction(offsets, noise, knots)
    assert values is None and np.array_equal(corrected, noise)


def test_a_bias_learned_from_the_recording_makes_a_crowned_saturating_finger_better_over_the_pad():
    """On sim_serial.foundation_finger's saturating design, whose estimates read out 0.04 mm too far at
    2 to 4 mm and up to 0.1 mm too near past 6 mm, the correction learned from the calibration's own
    held-out frames takes part of that off fresh contacts; it survives the calibration's JSON form, a
    file without it has none, and a broken one is refused."""
    import dataclasses
    import json

    from remodel_tactile.learned_fit import LearnedResponse
    from sim_serial.foundation_finger import FOUNDATION_DESIGNS, FoundationFinger

    finger = FoundationFinger(FOUNDATION_DESIGNS["foundation_saturating"], seed=3)
    rng = np.random.default_rng(31)
    rest, frames, poses = _in_process_recording(finger, rng, 400)
    corrected = learn_response(frames, poses)
    plain = learn_response(frames, poses, bias_correction=False)
    assert plain.correction_knots_mm == () and corrected.offset_correction_mm
    assert len(corrected.offset_correction_mm) == len(corrected.correction_knots_mm)
    errors: dict[str, list[float]] = {"corrected": [], "plain": []}
    estimators = {"corrected": LearnedWireEstimator(corrected), "plain": LearnedWireEstimator(plain)}
    for _ in range(150):
        truth = _off_centre_contact(rng, 2.0, 8.0, 0.5)
        frame = counts_to_volts(finger.sample_counts(truth, rng)) - rest
        fits = {name: estimator.estimate(frame) for name, estimator in estimators.items()}
        for name, fit in fits.items():
            errors[name].append(abs(fit.offset_mm - truth.offset_mm))
        # The same fit, less the learned bias at the estimated offset (the responses are the same).
        bias = np.interp(fits["plain"].offset_mm, corrected.correction_knots_mm, corrected.offset_correction_mm)
        assert fits["corrected"].offset_mm == pytest.approx(fits["plain"].offset_mm - bias, abs=1e-9)
    assert np.mean(errors["corrected"]) < 0.92 * np.mean(errors["plain"])  # 0.049 against 0.057 mm here
    as_json = json.loads(json.dumps(dataclasses.asdict(corrected)))
    assert LearnedResponse.from_dict(as_json) == corrected
    old = LearnedResponse.from_dict({k: v for k, v in as_json.items() if "correction" not in k})
    assert old.correction_knots_mm == () and not LearnedWireEstimator(old)._correction_knots
    with pytest.raises(InvalidValueError, match="one value per correction knot"):
        LearnedResponse.from_dict(as_json | {"offset_correction_mm": [0.0, 0.1]})
    with pytest.raises(InvalidValueError, match="increasing offsets"):
        LearnedResponse.from_dict(as_json | {"correction_knots_mm": [1.0, 0.0]})


def test_the_misfit_law_is_read_from_residuals_and_a_flat_one_has_no_slope():
    from remodel_tactile.learned_fit import misfit_law

    rng = np.random.default_rng(5)
    signal = rng.uniform(0.0, 1.5, (400, 25))
    growing = rng.normal(0.0, np.sqrt(0.004**2 + (0.02 * signal) ** 2))
    floor_v, per_signal = misfit_law(growing, signal)
    assert floor_v == pytest.approx(0.004, rel=0.1) and per_signal == pytest.approx(0.02, rel=0.1)
    floor_v, per_signal = misfit_law(rng.normal(0.0, 0.004, signal.shape), signal)
    assert floor_v == pytest.approx(0.004, rel=0.1) and per_signal < 0.002
    with pytest.raises(InvalidValueError, match="as many residuals"):
        misfit_law(np.zeros(10), np.zeros(9))


def test_a_misfit_that_grows_with_the_signal_weights_the_final_fit_and_keeps_a_tilted_loads_angle(thick_layer_rig):
    """The thick layer's learned response misses its strongest cells most (its misfit grows with the
    signal); the fit that weights the cells by the misfit the recording showed keeps the angle of
    contacts near the goal whose load varies along the wire better than the fit that weighs them
    alike. The law survives the calibration's JSON form; a broken one is refused, a file without it
    weighs every cell alike."""
    import dataclasses
    import json

    from remodel_tactile.learned_fit import LearnedResponse

    response, finger = thick_layer_rig
    assert response.misfit_floor_v > 0.0 and response.misfit_per_signal > 0.0
    alike = dataclasses.replace(response, misfit_per_signal=0.0)
    estimators = {"weighted": LearnedWireEstimator(response), "alike": LearnedWireEstimator(alike)}
    rng = np.random.default_rng(17)
    rest = counts_to_volts(np.mean([finger.sample_counts(NO_CONTACT, rng) for _ in range(50)], axis=0))
    errors: dict[str, list[float]] = {name: [] for name in estimators}
    for _ in range(80):
        truth = WireContact(
            offset_mm=rng.uniform(-1, 1),
            angle_rad=rng.uniform(-0.05, 0.05),
            force_n=rng.uniform(1, 4),
            load_tilt=rng.uniform(-0.3, 0.3),
        )
        frame = counts_to_volts(finger.sample_counts(truth, rng)) - rest
        for name, estimator in estimators.items():
            errors[name].append(abs(estimator.estimate(frame).angle_rad - truth.angle_rad))
    assert np.mean(errors["weighted"]) < 0.9 * np.mean(errors["alike"])
    as_json = json.loads(json.dumps(dataclasses.asdict(response)))
    assert LearnedResponse.from_dict(as_json) == response
    old = LearnedResponse.from_dict({k: v for k, v in as_json.items() if not k.startswith("misfit")})
    assert old.misfit_per_signal == 0.0 and LearnedWireEstimator(old)._misfit_signal2 == 0.0
    with pytest.raises(InvalidValueError, match="misfit_per_signal must be finite"):
        LearnedResponse.from_dict({**as_json, "misfit_per_signal": -0.1})
    with pytest.raises(InvalidValueError, match="needs a misfit_floor_v"):
        LearnedResponse.from_dict({**as_json, "misfit_floor_v": 0.0})


def test_cut_off_cells_are_found_where_readings_pile_up_at_a_limit_and_nowhere_else():
    from remodel_tactile.learned_fit import find_cut_offs
    from remodel_tactile.protocol import VOLTS_PER_COUNT

    rng = np.random.default_rng(5)
    step = VOLTS_PER_COUNT
    frames = np.zeros((400, 25))
    # Cell 0: a signal that the converter cuts off at 0.9 V (12 % of the frames read exactly that).
    frames[:, 0] = np.minimum(rng.uniform(0.0, 1.02, 400), 0.9)
    # Cell 1: optics that saturate, with noise, in the converter's steps: a spread, no pile.
    frames[:, 1] = np.round((1.2 * np.tanh(rng.uniform(0.0, 3.0, 400)) + rng.normal(0, 0.002, 400)) / step) * step
    # Cell 2: no wire ever near it, only noise a few steps wide (its extremes repeat, a few mV from zero).
    frames[:, 2] = np.round(rng.normal(0, 0.0015, 400) / step) * step
    # Cell 3: a converter's bottom, 0.7 V under the offset (a finger whose readings fall as it is pressed).
    frames[:, 3] = np.maximum(-rng.uniform(0.0, 0.8, 400), -0.7)
    # Cell 4: stuck, one reading in every frame: cut off at both ends, so it never counts.
    frames[:, 4] = 0.4
    found = find_cut_offs(frames)
    assert [(cell, side) for cell, _, side in found] == [(0, 1), (3, -1), (4, 1), (4, -1)]
    assert found[0][1] == pytest.approx(0.9) and found[1][1] == pytest.approx(-0.7)
    with pytest.raises(InvalidValueError, match="N frames x cells"):
        find_cut_offs(np.zeros(25))


def test_readings_cut_off_by_the_converter_are_left_out_and_that_mends_a_finger_that_reaches_its_top():
    """The thick layer's pad on cells resting at 2.0 to 2.6 V: firm presses reach 3.3 V, the ADC's top."""
    finger = MechanicalFinger(make_finger_model("thick_layer", seed=0).mechanics, seed=0, baseline_range_v=(2.0, 2.6))
    rng = np.random.default_rng(11)
    rest, frames, poses = _in_process_recording(finger, rng, 300)
    assert np.mean(frames + rest >= counts_to_volts(np.array([4095]))[0] - 1e-9) > 0.02
    handled = learn_response(frames, poses, uncertainty_folds=0)
    ignored = learn_response(frames, poses, uncertainty_folds=0, cut_offs=())
    assert len(handled.cut_off_levels_v) >= 5 and ignored.cut_off_levels_v == ()
    assert all(side == 1 for _, _, side in handled.cut_off_levels_v)
    # Learned without its cut-off readings, the response explains the rest better.
    assert handled.rms_residual_v < 0.7 * ignored.rms_residual_v
    errors = {}
    for name, response in (("handled", handled), ("ignored", ignored)):
        estimator = LearnedWireEstimator(response)
        check = np.random.default_rng(12)
        rows = []
        for _ in range(150):
            contact = _off_centre_contact(check, 0.0, 7.0, 0.4)
            fit = estimator.estimate(counts_to_volts(finger.sample_counts(contact, check)) - rest)
            assert fit.in_contact
            rows.append((abs(fit.offset_mm - contact.offset_mm), abs(fit.angle_rad - contact.angle_rad)))
        errors[name] = np.mean(rows, axis=0)
    assert errors["handled"][0] < 0.8 * errors["ignored"][0] and errors["handled"][1] < 0.8 * errors["ignored"][1]


def test_cut_off_levels_survive_the_calibration_file_and_broken_ones_are_refused(thick_layer_rig):
    import dataclasses
    import json

    from remodel_tactile.learned_fit import LearnedResponse

    response, _ = thick_layer_rig
    assert response.cut_off_levels_v == ()  # the presets rest low in the converter's range
    with_cuts = dataclasses.replace(response, cut_off_levels_v=((3, 0.95, 1), (7, -0.6, -1)))
    as_json = json.loads(json.dumps(dataclasses.asdict(with_cuts)))
    assert LearnedResponse.from_dict(as_json) == with_cuts
    old = LearnedResponse.from_dict({k: v for k, v in as_json.items() if k != "cut_off_levels_v"})
    assert old.cut_off_levels_v == ()
    for broken in ([[25, 0.9, 1]], [[3, 0.9, 0]], [[3, "x", 1]], [[3, 0.9]], [[3, float("inf"), 1]]):
        with pytest.raises(InvalidValueError, match="cut_off_levels_v"):
            LearnedResponse.from_dict(as_json | {"cut_off_levels_v": broken})
