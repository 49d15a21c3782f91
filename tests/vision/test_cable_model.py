"""The cable spline and the grasp frame on simple cases computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest
from remodel_vision.cable_model import (
    PinholeCamera,
    fit_cable_spline,
    grasp_frame_in_image,
    grasp_pose_in_camera,
)
from remodel_vision.errors import NoCableError

CAMERA = PinholeCamera(fx=500.0, fy=500.0, cx=320.0, cy=240.0, width=640, height=480)


def test_s_runs_from_the_left_of_the_image():
    points = np.column_stack((np.linspace(500, 100, 30), np.full(30, 240.0)))  # given right to left
    spline = fit_cable_spline(points)
    assert spline.points(0.0)[0] == pytest.approx([100, 240], abs=0.5)
    assert spline.points(1.0)[0] == pytest.approx([500, 240], abs=0.5)
    assert spline.length_px == pytest.approx(400, rel=1e-3)


def test_grasp_frame_on_a_horizontal_cable():
    spline = fit_cable_spline(np.column_stack((np.linspace(100, 500, 30), np.full(30, 240.0))))
    frame = grasp_frame_in_image(spline)
    assert frame.origin_px == pytest.approx([100 + 0.45 * 400, 240], abs=0.5)
    assert frame.axis_point_px == pytest.approx([100 + 0.55 * 400, 240], abs=0.5)
    assert frame.x_axis == pytest.approx([1, 0], abs=1e-6)
    assert frame.y_axis == pytest.approx([0, -1], abs=1e-6)  # image up: (x, y, toward camera) right-handed
    assert frame.angle_rad == pytest.approx(0.0, abs=1e-6)


def test_grasp_frame_on_a_diagonal_cable():
    spline = fit_cable_spline(np.column_stack((np.linspace(100, 400, 40), np.linspace(100, 400, 40))))
    frame = grasp_frame_in_image(spline)
    assert frame.origin_px == pytest.approx([235, 235], abs=0.5)
    assert frame.x_axis == pytest.approx([math.sqrt(0.5), math.sqrt(0.5)], abs=1e-6)
    assert frame.y_axis == pytest.approx([math.sqrt(0.5), -math.sqrt(0.5)], abs=1e-6)
    assert frame.angle_rad == pytest.approx(math.pi / 4, abs=1e-6)


def test_s_is_normalised_arc_length_on_a_curve():
    t = np.linspace(0, math.pi, 60)
    points = np.column_stack((320 - 150 * np.cos(t), 300 - 150 * np.sin(t)))  # a half circle, radius 150
    spline = fit_cable_spline(points, smoothing_px=0.1)
    assert spline.length_px == pytest.approx(math.pi * 150, rel=5e-3)
    s, pts = spline.sample(201)
    arc = np.concatenate(([0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))))
    assert arc / arc[-1] == pytest.approx(s, abs=5e-3)
    assert spline.points(0.5)[0] == pytest.approx([320, 150], abs=1.0)  # the top of the arc


def test_grasp_pose_in_the_camera_frame():
    spline = fit_cable_spline(np.column_stack((np.linspace(100, 500, 30), np.full(30, 240.0))))
    position, rotation = grasp_pose_in_camera(grasp_frame_in_image(spline), CAMERA, depth_m=0.8)
    assert position == pytest.approx([(280 - 320) / 500 * 0.8, 0.0, 0.8], abs=1e-3)
    assert rotation[:, 0] == pytest.approx([1, 0, 0], abs=1e-6)  # x along the cable
    assert rotation[:, 1] == pytest.approx([0, -1, 0], abs=1e-6)  # y up in the image
    assert rotation[:, 2] == pytest.approx([0, 0, -1], abs=1e-6)  # z toward the camera
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    assert CAMERA.project(position)[0] == pytest.approx([280, 240], abs=0.5)


def test_degenerate_centrelines_are_no_cable():
    with pytest.raises(NoCableError, match="at least 4"):
        fit_cable_spline([[1, 1], [1, 1], [2, 2], [2, 2], [3, 3]])
    with pytest.raises(ValueError):
        grasp_pose_in_camera(
            grasp_frame_in_image(fit_cable_spline(np.column_stack((np.linspace(0, 50, 10), np.zeros(10))))), CAMERA, 0.0
        )
