"""Calibration recordings (CSV): written by the rig, calibrated from, estimated offline; bad files refused."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from remodel_tactile.errors import RecordingError
from remodel_tactile.recording import (
    POSE_COLUMNS,
    check_for_calibration,
    read_recording,
    voltage_columns,
    write_recording,
)
from remodel_tactile.tactile_estimate import OUTPUT_COLUMNS
from remodel_tactile.tactile_estimate import main as tactile_estimate
from sim_serial.calibration_rig import main as tactile_calibrate


def a_recording(rows: int = 30, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    poses = np.column_stack(
        [rng.uniform(-5, 5, rows), rng.uniform(-0.4, 0.4, rows), np.full(rows, 2.5), rng.uniform(1, 3, rows)]
    )
    return rng.normal(0.0, 0.1, (rows, 25)), poses


def test_a_recording_round_trips_with_the_documented_header(tmp_path):
    frames, poses = a_recording()
    path = tmp_path / "rig.csv"
    write_recording(path, frames, poses)
    with open(path, newline="") as handle:
        header = next(csv.reader(handle))
    assert header == [*POSE_COLUMNS, *[f"v{k:02d}" for k in range(1, 26)]]
    recording = read_recording(path)
    assert np.array_equal(recording.frames_v, frames) and np.array_equal(recording.poses, poses)
    check_for_calibration(recording)  # 30 frames over 10 mm and 0.8 rad: usable


def test_columns_in_another_order_and_without_poses_are_read_by_name(tmp_path):
    frames, _ = a_recording(rows=3)
    path = tmp_path / "frames.csv"
    columns = list(reversed(voltage_columns()))
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["note", *columns])
        for frame in frames:
            writer.writerow(["x", *reversed(frame.tolist())])
    recording = read_recording(path, need_poses=False)
    assert np.allclose(recording.frames_v, frames) and recording.poses is None
    with pytest.raises(RecordingError, match=r"line 1: the header lacks the column.s. offset_mm"):
        read_recording(path)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda rows: [rows[0][:-1], *(r[:-1] for r in rows[1:])], r"line 1: the header lacks the column\(s\) v25"),
        (lambda rows: [rows[0], rows[1], [*rows[2][:10], "nan", *rows[2][11:]], *rows[3:]], r"line 3, column v07: nan"),
        (
            lambda rows: [rows[0], rows[1], [*rows[2][:5], "high", *rows[2][6:]], *rows[3:]],
            r"line 3, column v02: 'high'",
        ),
        (lambda rows: [rows[0], rows[1], rows[2][:-3], *rows[3:]], r"line 3: 26 values, the header has 29"),
        (lambda rows: [rows[0]], r"no frames after the header"),
        (lambda rows: [], r"the file is empty"),
    ],
)
def test_a_bad_file_is_refused_saying_what_and_where(tmp_path, edit, message):
    frames, poses = a_recording(rows=5)
    good = tmp_path / "good.csv"
    write_recording(good, frames, poses)
    with open(good, newline="") as handle:
        rows = list(csv.reader(handle))
    bad = tmp_path / "bad.csv"
    with open(bad, "w", newline="") as handle:
        csv.writer(handle).writerows(edit(rows))
    with pytest.raises(RecordingError, match=message):
        read_recording(bad)


def test_a_recording_that_cannot_calibrate_is_refused(tmp_path):
    frames, poses = a_recording(rows=30)
    few = tmp_path / "few.csv"
    write_recording(few, frames[:10], poses[:10])
    with pytest.raises(RecordingError, match="10 frames; a calibration needs at least 20"):
        check_for_calibration(read_recording(few))
    narrow = poses.copy()
    narrow[:, 0] = np.linspace(-1.0, 1.0, 30)  # the wire only near the centre
    path = tmp_path / "narrow.csv"
    write_recording(path, frames, narrow)
    with pytest.raises(RecordingError, match=r"offsets span 2\.00 mm"):
        check_for_calibration(read_recording(path))
    still = poses.copy()
    still[:, 1] = 0.1
    write_recording(path, frames, still)
    with pytest.raises(RecordingError, match=r"angles span 0\.000 rad"):
        check_for_calibration(read_recording(path))


def test_the_rig_writes_a_recording_that_calibrates_and_estimates_offline(tmp_path, capsys):
    recording, calibration, estimates = tmp_path / "rig.csv", tmp_path / "cal.json", tmp_path / "out.csv"
    assert (
        tactile_calibrate(["--write-recording", str(recording), "--poses", "60", "--output", str(tmp_path / "a.json")])
        == 0
    )
    capsys.readouterr()
    # The same file, calibrated from as a real rig's would be; it says what the learned estimator took.
    assert tactile_calibrate(["--recording", str(recording), "--output", str(calibration)]) == 0
    said = capsys.readouterr().out
    assert "learned response, rms misfit" in said and "neighbours' share row" in said and "offset bias " in said
    assert "of the reading on strong ones" in said or "even over the signal" in said
    assert "converter cut-offs none" in said
    assert (
        tactile_estimate(["--calibration", str(calibration), "--recording", str(recording), "--output", str(estimates)])
        == 0
    )
    truth = read_recording(recording).poses
    with open(estimates, newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == list(OUTPUT_COLUMNS) and len(rows) == 61
    values = np.array([[float(v) for v in row] for row in rows[1:]])
    touching = values[:, 4] == 1
    assert touching.sum() >= 55
    assert np.median(np.abs(values[touching, 0] - truth[touching, 0])) < 0.2  # offsets, mm
    assert np.all(values[touching, 2] > 0) and np.all(np.isfinite(values[touching, 3]))  # stds given
    assert all(math.isnan(v) for v in values[~touching, 0])


def test_estimate_needs_a_finger_id_where_the_calibration_holds_several_and_writes_nothing_on_error(tmp_path, capsys):
    from remodel_tactile.refined_fit import RefinedCalibration, save_calibration_file

    calibration = tmp_path / "two.json"
    save_calibration_file(calibration, {"F001": RefinedCalibration(), "F002": RefinedCalibration()})
    frames, poses = a_recording(rows=5)
    recording = tmp_path / "in.csv"
    write_recording(recording, frames, poses)
    output = tmp_path / "out.csv"
    assert (
        tactile_estimate(["--calibration", str(calibration), "--recording", str(recording), "--output", str(output)])
        == 1
    )
    assert "choose one with --finger-id" in capsys.readouterr().err and not output.exists()
    args = ["--calibration", str(calibration), "--recording", str(recording), "--output", str(output)]
    assert tactile_estimate([*args, "--finger-id", "F007"]) == 1 and not output.exists()
    assert tactile_estimate([*args, "--finger-id", "F002"]) == 0 and output.exists()
    assert [p.name for p in Path(tmp_path).iterdir() if p.name.startswith(".")] == []  # no temporary left


def test_a_recording_whose_cells_reach_the_converters_top_says_which_and_the_file_keeps_them(tmp_path, capsys):
    """A lab's finger whose cells rest high in the ADC's range: firm presses read its top, 3.3 V."""
    import json

    from remodel_tactile.protocol import counts_to_volts
    from sim_serial.calibration_rig import random_poses
    from sim_serial.finger_mechanics import MechanicalFinger, make_finger_model
    from sim_serial.tactile_physics import NO_CONTACT

    finger = MechanicalFinger(make_finger_model("thick_layer", seed=0).mechanics, seed=0, baseline_range_v=(2.0, 2.6))
    rng = np.random.default_rng(4)
    rest = np.mean([counts_to_volts(finger.sample_counts(NO_CONTACT, rng)) for _ in range(30)], axis=0)
    poses = random_poses(200, rng)
    frames = np.array([counts_to_volts(finger.sample_counts(c, rng)) - rest for c in poses], dtype=np.float64)
    table = np.array([[c.offset_mm, c.angle_rad, c.diameter_mm, c.force_n] for c in poses])
    recording, calibration = tmp_path / "lab.csv", tmp_path / "cal.json"
    write_recording(recording, frames, table)
    assert tactile_calibrate(["--recording", str(recording), "--output", str(calibration)]) == 0
    said = capsys.readouterr().out
    line = next(row for row in said.splitlines() if "converter cut-offs" in row)
    assert "at its top (those readings left out)" in line and "bottom" not in line
    (learned,) = [cal["learned"] for cal in json.loads(calibration.read_text()).values()]
    levels = learned["cut_off_levels_v"]
    assert levels and all(side == 1 for _, _, side in levels)
    assert all(f"v{cell + 1:02d}" in line for cell, _, _ in levels)
