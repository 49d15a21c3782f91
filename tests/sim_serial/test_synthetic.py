"""The renderer's ground truth agrees with itself: masks, centrelines, grasp frame, 3D points, marker."""

from __future__ import annotations

import numpy as np
import pytest
from remodel_vision.cable_model import fit_cable_spline, grasp_frame_in_image
from remodel_vision.marker_pose import marker_object_points
from sim_serial.synthetic import BACKGROUNDS, SceneSpec, render_scene


@pytest.mark.parametrize("background", BACKGROUNDS)
def test_every_background_renders_with_consistent_truth(background):
    scene = render_scene(SceneSpec(background=background, cables=2, marker=True), np.random.default_rng(4))
    cam = scene.camera
    assert scene.image.shape == (cam.height, cam.width, 3) and scene.image.dtype == np.uint8
    assert not np.any(scene.masks[0] & scene.masks[1])  # instance masks are exclusive
    for mask, line, points in zip(scene.masks, scene.centrelines_px, scene.points_camera_m, strict=True):
        assert np.allclose(cam.project(points), line)  # the centreline is the projection of the 3D cable
        assert line[0, 0] < line[-1, 0]  # ordered from the left
        inside = (line[:, 0] >= 0) & (line[:, 0] < cam.width) & (line[:, 1] >= 0) & (line[:, 1] < cam.height)
        assert inside.all()
        on_mask = mask[np.rint(line[:, 1]).astype(int), np.rint(line[:, 0]).astype(int)]
        assert on_mask.mean() > 0.85  # a crossing or the marker plate may hide a little of it
    expected = grasp_frame_in_image(fit_cable_spline(scene.centrelines_px[0], smoothing_px=0.2))
    assert np.allclose(expected.origin_px, scene.grasp.origin_px)
    assert np.linalg.norm(cam.project(scene.grasp_point_camera_m)[0] - scene.grasp.origin_px) < 3.0


def test_marker_corners_follow_its_pose():
    scene = render_scene(SceneSpec(marker=True), np.random.default_rng(9))
    t = scene.transform_marker_to_camera
    corners = marker_object_points(scene.spec.marker_size_m) @ t[:3, :3].T + t[:3, 3]
    assert np.allclose(scene.camera.project(corners), scene.marker_corners_px)
    assert t[2, 2] < 0  # the marker faces the camera
    assert np.allclose(t[:3, :3] @ t[:3, :3].T, np.eye(3))


def test_same_seed_same_scene():
    a = render_scene(SceneSpec(cables=2), np.random.default_rng(1))
    b = render_scene(SceneSpec(cables=2), np.random.default_rng(1))
    assert np.array_equal(a.image, b.image) and np.array_equal(a.mask_all, b.mask_all)


def test_invalid_specs_are_refused():
    with pytest.raises(ValueError, match="background"):
        SceneSpec(background="fog")
    with pytest.raises(ValueError, match="cable"):
        SceneSpec(cables=0)
