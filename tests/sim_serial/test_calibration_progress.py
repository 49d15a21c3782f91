"""The simulated rig says how far it is: a bar with the time left per finger, and a callback per pose."""

from __future__ import annotations

import pytest
from sim_serial.calibration_rig import RigOptions, record_device_fingers


def test_the_rig_reports_each_pose_and_draws_a_bar_with_the_time_left(capsys, tmp_path):
    recorded = record_device_fingers(["F001"], RigOptions(pose_count=25, port_dir=str(tmp_path)), progress=True)
    poses, frames = recorded["F001"]
    assert len(poses) == 25 and frames.shape == (25, 25)
    err = capsys.readouterr().err
    assert "rig: pressing F001: [" in err and "25/25 ETA 0 s" in err
    assert err.count("\r") >= 25  # redrawn after every pose


def test_the_rig_spends_a_share_of_its_poses_near_the_grasp_goal():
    import numpy as np
    from sim_serial.calibration_rig import NEAR_GOAL_ANGLE_RAD, NEAR_GOAL_OFFSET_MM, main, random_poses

    poses = random_poses(400, np.random.default_rng(3), near_goal_share=0.25)
    near = [abs(p.offset_mm) <= NEAR_GOAL_OFFSET_MM and abs(p.angle_rad) <= NEAR_GOAL_ANGLE_RAD for p in poses]
    assert sum(near[3::4]) == 100  # every fourth pose
    # ... and the rest still span the pad (a uniform draw lands near the goal about 1 % of the time).
    others = [p for p, n in zip(poses, near, strict=True) if not n]
    assert max(p.offset_mm for p in others) > 7.0 and min(p.offset_mm for p in others) < -7.0
    assert max(p.angle_rad for p in others) > 0.45 and min(p.angle_rad for p in others) < -0.45
    plain = random_poses(400, np.random.default_rng(3))
    assert sum(abs(p.offset_mm) <= NEAR_GOAL_OFFSET_MM and abs(p.angle_rad) <= NEAR_GOAL_ANGLE_RAD for p in plain) < 20
    assert RigOptions().near_goal_share == 0.0  # off by default (docs/BENCHMARKS.md)
    with pytest.raises(SystemExit) as refused:
        main(["--output", "x.json", "--near-goal-share", "0.9"])
    assert refused.value.code == 2
