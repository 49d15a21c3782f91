"""Stereo depth: epipolar geometry, triangulation, and the grasp frame from two rendered views."""

from __future__ import annotations

import math

import numpy as np
import pytest
from remodel_vision.cable_model import fit_cable_spline, grasp_frame_in_image, grasp_pose_in_camera
from remodel_vision.stereo import StereoError, StereoRig, grasp_pose_stereo, match_on_spline, triangulate
from sim_serial.synthetic import DEFAULT_CAMERA, SceneSpec, render_stereo_pair


def rig_with_offset(offset_m, yaw_rad=0.0, pitch_rad=0.0):
    transform = np.eye(4)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    yaw = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # turned about the camera's y axis
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    pitch = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])  # and about its x axis
    transform[:3, :3] = yaw @ pitch
    transform[:3, 3] = offset_m
    return StereoRig(DEFAULT_CAMERA, DEFAULT_CAMERA, transform)


# The second camera 12 cm above the first (optical y points down), tilted down to the same cable.
ABOVE = (0.0, -0.12, 0.0)
TILT_DOWN = -math.atan2(0.12, 0.6)


def test_epipolar_constraint_and_triangulation_of_known_points():
    rig = rig_with_offset((0.05, -0.12, 0.01), yaw_rad=0.1)
    rng = np.random.default_rng(3)
    points = np.column_stack((rng.uniform(-0.2, 0.2, 20), rng.uniform(-0.15, 0.15, 20), rng.uniform(0.4, 0.9, 20)))
    left_px = DEFAULT_CAMERA.project(points)
    in_right = (points - rig.transform_right_to_left[:3, 3]) @ rig.transform_right_to_left[:3, :3]
    right_px = DEFAULT_CAMERA.project(in_right)
    f = rig.fundamental()
    for a, b, point in zip(left_px, right_px, points, strict=True):
        assert abs(np.append(b, 1) @ f @ np.append(a, 1)) < 1e-6 * np.linalg.norm(f)
        assert triangulate(rig, a, b) == pytest.approx(point, abs=1e-6)


def test_stereo_grasp_recovers_the_depth_one_camera_cannot_see():
    rng = np.random.default_rng(5)
    spec = SceneSpec(cables=1, depth_spread_m=0.08, sag_m=(0.02, 0.08))
    rig = rig_with_offset(ABOVE, pitch_rad=TILT_DOWN)
    mono_mm, stereo_mm, axis_deg = [], [], []
    for _ in range(5):
        left, right = render_stereo_pair(spec, rng, rig.transform_right_to_left)
        frame = grasp_frame_in_image(fit_cable_spline(left.centrelines_px[0], smoothing_px=0.2))
        right_spline = fit_cable_spline(right.centrelines_px[0], smoothing_px=0.2)
        grasp = grasp_pose_stereo(frame, right_spline, rig)
        truth = left.grasp_point_camera_m
        stereo_mm.append(1000 * np.linalg.norm(grasp.position_m - truth))
        mono, _ = grasp_pose_in_camera(frame, left.camera, spec.distance_m)
        mono_mm.append(1000 * np.linalg.norm(mono - truth))
        # x runs along the cable in 3D: toward the true point at s = 0.55 of the left view.
        samples = left.points_camera_m[0]
        direction = samples[-1] - samples[0]
        axis_deg.append(math.degrees(math.acos(abs(grasp.rotation[:, 0] @ direction / np.linalg.norm(direction)))))
        assert np.allclose(grasp.rotation.T @ grasp.rotation, np.eye(3), atol=1e-9)
        assert np.linalg.det(grasp.rotation) == pytest.approx(1.0)
    assert np.median(stereo_mm) < 2.0, stereo_mm
    assert np.median(mono_mm) > 5.0, mono_mm  # the supports are up to 8 cm off the known distance
    assert np.median(axis_deg) < 20.0


def test_a_baseline_along_the_cable_is_refused_with_advice():
    rng = np.random.default_rng(8)
    spec = SceneSpec(cables=1, sag_m=(0.0, 0.005))  # nearly straight and horizontal
    rig = rig_with_offset((0.12, 0.0, 0.0))  # side by side: epipolar lines run along the cable
    left, right = render_stereo_pair(spec, rng, rig.transform_right_to_left)
    frame = grasp_frame_in_image(fit_cable_spline(left.centrelines_px[0], smoothing_px=0.2))
    right_spline = fit_cable_spline(right.centrelines_px[0], smoothing_px=0.2)
    with pytest.raises(StereoError, match=r"across the cable|does not cross"):
        match_on_spline(rig, frame.origin_px, right_spline, 0.45)


def test_a_rig_without_baseline_or_rotation_is_refused():
    with pytest.raises(ValueError, match="baseline"):
        StereoRig(DEFAULT_CAMERA, DEFAULT_CAMERA, np.eye(4))
    bad = np.eye(4)
    bad[:3, :3] *= 2
    bad[0, 3] = 0.1
    with pytest.raises(ValueError, match="rigid"):
        StereoRig(DEFAULT_CAMERA, DEFAULT_CAMERA, bad)
