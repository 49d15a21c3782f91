"""The simulated rig says how far it is: a bar with the time left per finger, and a callback per pose."""

from __future__ import annotations

from sim_serial.calibration_rig import RigOptions, record_device_fingers


def test_the_rig_reports_each_pose_and_draws_a_bar_with_the_time_left(capsys, tmp_path):
    recorded = record_device_fingers(["F001"], RigOptions(pose_count=25, port_dir=str(tmp_path)), progress=True)
    poses, frames = recorded["F001"]
    assert len(poses) == 25 and frames.shape == (25, 25)
    err = capsys.readouterr().err
    assert "rig: pressing F001: [" in err and "25/25 ETA 0 s" in err
    assert err.count("\r") >= 25  # redrawn after every pose
