"""The renderer's ground truth agrees with itself: masks, centrelines, grasp frame, 3D points, marker."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from remodel_vision.cable_model import fit_cable_spline, grasp_frame_in_image
from remodel_vision.marker_pose import marker_object_points
from sim_serial.synthetic import (
    BACKGROUNDS,
    DISTRACTORS,
    SceneSpec,
    _draw_distractor,
    render_empty_scene,
    render_scene,
)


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
    with pytest.raises(ValueError, match="cable_look"):
        SceneSpec(cable_look="glossy")
    with pytest.raises(ValueError, match="distractors"):
        SceneSpec(distractors=(3, 1))
    with pytest.raises(ValueError, match="shadow_fraction"):
        SceneSpec(shadow_fraction=1.5)
    with pytest.raises(ValueError, match="background_defocus_fraction"):
        SceneSpec(background_defocus_fraction=-0.1)
    with pytest.raises(ValueError, match="background_defocus_sigma_px"):
        SceneSpec(background_defocus_sigma_px=(6.0, 3.0))


def _sharpness(image, keep):
    """Mean absolute Laplacian of the grey image over the pixels in ``keep``."""
    import cv2

    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY).astype(np.float64)
    return float(np.abs(cv2.Laplacian(grey, cv2.CV_64F))[keep].mean())


def test_a_defocused_background_is_blurred_behind_sharp_cables():
    spec = replace(RANDOMISED, bundle_fraction=0.0, shadow_fraction=0.0, camera_effects=False, background="pattern")
    spec = replace(spec, blur_sigma_px=(0.0, 0.0), noise_std=(0.0, 0.0))
    sharp = render_scene(spec, np.random.default_rng(6))
    # Off, the option draws nothing: the same scene as a spec without it, whatever its sigma range.
    unused = render_scene(replace(spec, background_defocus_sigma_px=(5.0, 6.0)), np.random.default_rng(6))
    assert np.array_equal(sharp.image, unused.image)
    defocused = render_scene(replace(spec, background_defocus_fraction=1.0), np.random.default_rng(6))
    import cv2

    near_cable = cv2.dilate(sharp.mask_all.astype(np.uint8) | defocused.mask_all.astype(np.uint8), np.ones((9, 9)))
    background = near_cable == 0
    assert _sharpness(defocused.image, background) < 0.5 * _sharpness(sharp.image, background)
    # The cables themselves are drawn after the blur: their insides stay as crisp as without it.
    core = cv2.erode(defocused.mask_all.astype(np.uint8), np.ones((3, 3))) > 0
    edges = cv2.dilate(defocused.mask_all.astype(np.uint8), np.ones((3, 3))) - core.astype(np.uint8) > 0
    assert _sharpness(defocused.image, edges) > 2.0 * _sharpness(defocused.image, background)


RANDOMISED = SceneSpec(
    cables=2,
    cable_look="shaded",
    distractors=(2, 4),
    shadow_fraction=1.0,
    bundle_fraction=1.0,
    camera_effects=True,
    diameter_m=(0.004, 0.01),
)


def test_randomised_scenes_keep_their_truth_consistent():
    """Bundles, shading, shadows, distractors and camera effects: every cable still has its own exclusive mask
    along its centreline, and a bundle adds cables to the truth."""
    scene = render_scene(RANDOMISED, np.random.default_rng(2))
    cam = scene.camera
    assert len(scene.masks) > RANDOMISED.cables  # each cable came as a bundle of 2 to 4
    assert len(scene.masks) == len(scene.centrelines_px) == len(scene.points_camera_m) == len(scene.diameters_m)
    for k, mask in enumerate(scene.masks):
        assert not any(np.any(mask & other) for other in scene.masks[k + 1 :])
        line = scene.centrelines_px[k]
        on_mask = mask[np.rint(line[:, 1]).astype(int), np.rint(line[:, 0]).astype(int)]
        assert on_mask.mean() > 0.5  # bundle members run close together and hide parts of each other
    assert scene.image.shape == (cam.height, cam.width, 3) and scene.image.dtype == np.uint8


def test_a_thick_shaded_cable_has_a_mask_as_wide_as_its_diameter_and_a_lit_core():
    spec = SceneSpec(cable_look="shaded", diameter_m=(0.03, 0.03), background="plain", blur_sigma_px=(0, 0))
    spec = replace(spec, noise_std=(0.0, 0.0), sag_m=(0.0, 0.0))
    scene = render_scene(spec, np.random.default_rng(8))
    width_px = scene.camera.fx * 0.03 / float(np.median(scene.points_camera_m[0][:, 2]))
    # Mask area over the visible centreline length is the stroke's width.
    line = scene.centrelines_px[0]
    length = float(np.sum(np.hypot(*np.diff(line, axis=0).T)))
    assert scene.masks[0].sum() / length == pytest.approx(width_px, rel=0.15)
    # Across the cable at mid-span: brighter at the core than at the rim (a lit cylinder, not a flat band).
    x = int(np.rint(line[len(line) // 2, 0]))
    column = scene.image[:, x].astype(float).mean(axis=1)
    rows = np.flatnonzero(scene.masks[0][:, x])
    rim = (column[rows[0]] + column[rows[-1]]) / 2
    assert column[rows[len(rows) // 2 - 2 : len(rows) // 2 + 3]].max() > rim + 10


def test_each_distractor_draws_something_and_empty_scenes_have_no_cable():
    image = np.full((240, 320, 3), 128, np.uint8)
    for kind in DISTRACTORS:
        before = image.copy()
        _draw_distractor(image, kind, np.random.default_rng(5))
        assert np.any(image != before), kind
    empty = render_empty_scene(replace(RANDOMISED, background="photo"), np.random.default_rng(1), [image])
    assert empty.shape == (480, 640, 3) and empty.dtype == np.uint8


def test_an_empty_scene_keeps_the_marker_and_what_stands_in_front():
    """What a simulated camera sends once the cable has left its view: the table, the marker, the arm."""
    pose = render_scene(SceneSpec(marker=True), np.random.default_rng(9)).transform_marker_to_camera
    spec = SceneSpec(marker=True, background="plain")
    arm = np.zeros((480, 640), bool)
    arm[:, :40] = True

    def occluders(image):
        image[arm] = 0
        return arm

    def frame(**kwargs):
        return render_empty_scene(spec, np.random.default_rng(2), transform_marker_to_camera=pose, **kwargs).astype(int)

    bare, marked = frame(), frame(draw_marker=True, occluders=occluders)
    corners = render_scene(replace(spec, cables=1), np.random.default_rng(9), transform_marker_to_camera=pose)
    u, v = np.round(corners.marker_corners_px.mean(axis=0)).astype(int)
    assert np.abs(marked[v - 5 : v + 5, u - 5 : u + 5] - bare[v - 5 : v + 5, u - 5 : u + 5]).mean() > 20  # the marker
    assert marked[:, :30].mean() < 20 < bare[:, :30].mean()  # the arm, in front of the table
    assert np.array_equal(frame(), bare)  # the same seed, the same frame


def test_photo_backgrounds_come_from_the_photographs_given():
    photo = np.zeros((300, 500, 3), np.uint8)
    photo[..., 1] = 200  # all green
    spec = SceneSpec(background="photo", blur_sigma_px=(0, 0), noise_std=(0, 0))
    scene = render_scene(spec, np.random.default_rng(3), backgrounds=[photo])
    background = scene.image[~scene.mask_all].astype(float)
    assert background[:, 1].mean() > 3 * background[:, 0].mean() + 50  # green behind the cable
    with pytest.raises(ValueError, match="photographs"):
        render_scene(spec, np.random.default_rng(3))


def test_a_polyline_outside_the_image_is_far_from_every_pixel_without_overflow():
    """A highlight shifted wholly off the picture: its distances stay finite (they once overflowed float32)."""
    import warnings

    from sim_serial.synthetic import _distance_to_polyline

    outside = np.array([[-50.0, -50.0], [-40.0, -60.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning fails the test
        distance = _distance_to_polyline((480, 640), outside)
        highlight = np.exp(-((distance / 0.7) ** 2))
    assert np.isfinite(distance).all() and distance.min() >= 20.0 and distance.max() <= np.hypot(480, 640)
    assert highlight.max() == 0.0
    inside = _distance_to_polyline((480, 640), np.array([[10.0, 10.0], [100.0, 10.0]]))
    assert inside[10, 50] == 0.0 and inside[20, 50] == pytest.approx(10.0, abs=0.5)


def test_lattice_backgrounds_are_ruled_by_long_straight_seams():
    """The lattice background (walls, mats, grid paper, pegboards) is a hard negative of long straight lines
    that no cable casts: most of its frames hold several, the noise texture none."""
    import cv2
    from sim_serial.synthetic import _background

    def long_lines(image):
        edges = cv2.Canny(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), 50, 150)
        lines = cv2.HoughLinesP(edges, 1, np.pi / 180, 80, minLineLength=200, maxLineGap=5)
        return 0 if lines is None else len(lines)

    rng = np.random.default_rng(0)
    lattice = [_background("lattice", 480, 640, rng) for _ in range(20)]
    assert all(frame.shape == (480, 640, 3) and frame.dtype == np.uint8 for frame in lattice)
    assert sum(long_lines(frame) >= 2 for frame in lattice) >= 8
    assert all(long_lines(_background("texture", 480, 640, rng)) == 0 for _ in range(5))
    # The slant never leaves an unpainted corner: every frame's corners look like its middle's colours.
    assert all(frame.reshape(-1, 3).std(axis=0).max() > 3.0 for frame in lattice)
