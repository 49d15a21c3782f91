"""Marker pose round-trips through render and PnP; equation (1) gives the camera in the world."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from remodel_vision.marker_pose import (
    MarkerNotFoundError,
    average_transforms,
    camera_in_world,
    detect_marker,
    invert_transform,
    transform_error,
)
from sim_serial.synthetic import SceneSpec, render_scene


def pose(rvec, tvec):
    t = np.eye(4)
    t[:3, :3] = cv2.Rodrigues(np.asarray(rvec, float))[0]
    t[:3, 3] = tvec
    return t


def test_marker_pose_round_trips_through_render_and_pnp():
    rng = np.random.default_rng(21)
    for _ in range(8):
        scene = render_scene(SceneSpec(marker=True, background="drip"), rng)
        truth = scene.transform_marker_to_camera
        obs = detect_marker(scene.image, scene.camera, scene.spec.marker_id, scene.spec.marker_size_m)
        assert obs.reprojection_error_px < 1.0
        assert np.abs(obs.corners_px - scene.marker_corners_px).max() < 1.5
        assert transform_error(obs.transform_marker_to_camera, truth)[0] < 0.02
        # Planar ambiguity: without a prior, one of the two IPPE solutions is the true pose ...
        rotations = [transform_error(t, truth)[1] for t in (obs.transform_marker_to_camera, obs.alternative_transform)]
        assert min(rotations) < np.radians(5)
        # ... and a rough prior (here 9 degrees off) picks it.
        prior = truth[:3, :3] @ cv2.Rodrigues(np.array([0.1, -0.1, 0.05]))[0]
        chosen = detect_marker(scene.image, scene.camera, 7, scene.spec.marker_size_m, prior_rotation=prior)
        assert transform_error(chosen.transform_marker_to_camera, truth)[1] < np.radians(5)


def test_equation_1_gives_the_camera_in_the_world():
    camera_to_world = pose([0.3, -0.2, 1.1], [0.5, -0.4, 0.9])
    marker_to_world = pose([-1.0, 0.4, 0.2], [0.45, 0.1, 0.35])
    marker_to_camera = invert_transform(camera_to_world) @ marker_to_world  # what PnP would report
    assert np.allclose(camera_in_world(marker_to_world, marker_to_camera), camera_to_world)
    assert np.allclose(invert_transform(invert_transform(marker_to_world)), marker_to_world)


def test_averaging_poses_reduces_noise():
    truth = pose([0.1, 0.2, 0.3], [0.2, 0.1, 0.6])
    rng = np.random.default_rng(0)
    noisy = [truth @ pose(rng.normal(0, 0.02, 3), rng.normal(0, 0.004, 3)) for _ in range(30)]
    mean = average_transforms(noisy)
    assert np.allclose(mean[:3, :3] @ mean[:3, :3].T, np.eye(3))
    t_err, r_err = transform_error(mean, truth)
    worst = max(transform_error(n, truth)[0] for n in noisy)
    assert t_err < worst / 3 and r_err < 0.01


def test_missing_marker_is_a_clear_error():
    scene = render_scene(SceneSpec(marker=False), np.random.default_rng(3))
    with pytest.raises(MarkerNotFoundError, match="marker 7 not found"):
        detect_marker(scene.image, scene.camera, 7, 0.04)
