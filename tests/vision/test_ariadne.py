"""The superpixel graph walk orders cables, keeps to its own cable at a crossing, and fails clearly."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from remodel_vision.ariadne import DetectedCable, _left_to_right, detect_cables, region_graph, typical_width_px
from remodel_vision.cable_model import grasp_frame_in_image
from remodel_vision.errors import NoCableError
from sim_serial.synthetic import SceneSpec, render_scene


def line_mask(*segments, width=7, shape=(480, 640)):
    mask = np.zeros(shape, np.uint8)
    for (u0, v0), (u1, v1) in segments:
        cv2.line(mask, (u0, v0), (u1, v1), 1, width)
    return mask > 0


def distance_to_segment(points, a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    t = np.clip(((points - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
    return np.hypot(*(points - (a + t[:, None] * (b - a))).T)


def test_region_graph_of_a_straight_cable_is_a_chain():
    graph = region_graph(line_mask(((50, 240), (590, 240))))
    degrees = [len(graph.neighbours[n]) for n in range(1, graph.region_count + 1)]
    assert graph.region_count > 5
    assert degrees.count(1) == 2  # two ends


def test_one_straight_cable():
    cables = detect_cables(line_mask(((590, 200), (50, 280))))
    assert len(cables) == 1
    spline = cables[0].spline
    assert spline.points(0.0)[0] == pytest.approx([50, 280], abs=6)  # s = 0 on the left
    _, pts = spline.sample(50)
    assert distance_to_segment(pts[1:-1], (50, 280), (590, 200)).max() < 2.5
    assert distance_to_segment(pts[[0, -1]], (50, 280), (590, 200)).max() < 5  # the mask's round caps
    frame = grasp_frame_in_image(spline)
    assert frame.origin_px == pytest.approx([50 + 0.45 * 540, 280 - 0.45 * 80], abs=4)


def test_cables_come_left_to_right_and_each_spline_is_fitted_when_asked_for():
    right, left = ((300, 60), (600, 90)), ((40, 400), (560, 380))  # listed right first
    cables = detect_cables(line_mask(right, left))
    assert len(cables) == 2
    assert [c.centroids_px[0, 0] for c in cables] == sorted(c.centroids_px[0, 0] for c in cables)
    assert "spline" not in vars(cables[0]) and "spline" not in vars(cables[1])  # nothing fitted yet
    first = cables[0].spline
    assert cables[0].spline is first  # fitted once
    assert "spline" not in vars(cables[1])
    assert first.points(0.0)[0] == pytest.approx(left[0], abs=6)
    assert cables[1].spline.points(0.0)[0] == pytest.approx(right[0], abs=6)
    assert cables[0].spline.points(0.0)[0, 0] < cables[1].spline.points(0.0)[0, 0]


def test_cables_leaving_the_image_on_the_left_come_first_top_to_bottom():
    middle, low, high, inner = (
        ((0, 240), (600, 250)),
        ((0, 420), (600, 400)),
        ((0, 60), (600, 80)),
        ((150, 150), (600, 160)),
    )
    cables = detect_cables(line_mask(inner, middle, low, high))
    assert len(cables) == 4
    left_ends = [tuple(c.centroids_px[0]) for c in cables]
    assert [round(v / 10) for _, v in left_ends[:3]] == [6, 24, 42]  # top to bottom along the left side
    assert all(u < 2.0 for u, _ in left_ends[:3]) and left_ends[3][0] > 100
    # The rule itself, on ends a pixel apart at the edge (where the walk's sub-pixel ends would decide).
    ends = [(0.9, 300.0), (0.1, 100.0), (1.5, 200.0), (50.0, 10.0), (20.0, 400.0)]
    labels, found = np.zeros((4, 4), np.int32), np.zeros((4, 4), bool)
    unordered = [DetectedCable([1], np.array([end, (end[0] + 100, end[1])]), labels, found) for end in ends]
    ordered = sorted(unordered, key=_left_to_right)
    assert [tuple(c.centroids_px[0]) for c in ordered] == [ends[1], ends[2], ends[0], ends[4], ends[3]]


def test_two_crossing_cables_are_walked_straight_through():
    a, b = ((40, 100), (600, 380)), ((40, 380), (600, 100))
    cables = detect_cables(line_mask(a, b))
    assert len(cables) == 2
    for cable in cables:
        _, pts = cable.spline.sample(60)
        err = min(distance_to_segment(pts, *a).max(), distance_to_segment(pts, *b).max())
        assert err < 4.0, "the walk turned onto the other cable at the crossing"


@pytest.mark.parametrize("work_scale", [0.5, 1.0])
def test_each_cable_s_mask_is_its_own_line_at_the_image_s_size(work_scale):
    top, bottom = ((40, 120), (600, 140)), ((80, 360), (600, 330))  # left ends apart: cables come left to right
    mask = line_mask(top, bottom)
    cables = detect_cables(mask, work_scale=work_scale)
    assert len(cables) == 2
    for cable, line in zip(cables, (top, bottom), strict=True):
        own = line_mask(line)
        assert cable.mask.shape == mask.shape
        assert not (cable.mask & ~mask).any()  # nothing outside the mask it was found in
        assert (cable.mask & own).sum() > 0.9 * own.sum()
        assert not (cable.mask & ~own).any()  # nothing of the other cable
    assert cables[0].mask is cables[0].mask  # made once


def test_grasp_point_on_rendered_scenes():
    rng = np.random.default_rng(11)
    errors = []
    for _ in range(6):
        scene = render_scene(SceneSpec(cables=1), rng)
        (cable,) = detect_cables(scene.mask_all)
        errors.append(np.hypot(*(grasp_frame_in_image(cable.spline).origin_px - scene.grasp.origin_px)))
    assert np.median(errors) < 3.0


def test_no_cable_is_a_clear_error():
    with pytest.raises(NoCableError, match="empty"):
        detect_cables(np.zeros((100, 100), bool))
    blob = np.zeros((100, 100), bool)
    blob[40:48, 40:48] = True
    with pytest.raises(NoCableError):
        detect_cables(blob)


@pytest.mark.parametrize("width_px", [20, 30, 40])
def test_a_thick_cable_is_one_cable_on_its_centreline(width_px):
    """Superpixels as wide as the cable: thick cables (issue 15: 15 to 40 px) are walked along, not across."""
    rng = np.random.default_rng(width_px)
    errors = []
    for _ in range(4):
        spec = SceneSpec(cables=1, cable_look="shaded", diameter_m=(width_px / 1000, width_px / 1000))
        scene = render_scene(spec, rng)
        assert typical_width_px(scene.mask_all) == pytest.approx(width_px, rel=0.2)
        cables = detect_cables(scene.mask_all)
        assert len(cables) == 1
        _, points = cables[0].spline.sample(200)
        truth = scene.centrelines_px[0]
        errors.append(np.min(np.hypot(*(points[:, None] - truth[None]).transpose(2, 0, 1)), axis=1).mean())
    assert np.mean(errors) < 3.0  # 10 px regions alone: 5 to 12 px off, sometimes two cables


def test_pieces_of_a_cable_split_by_a_gap_in_the_mask_are_joined_and_side_by_side_ones_are_not():
    split = line_mask(((50, 240), (290, 244)), ((320, 245), (590, 250)))  # 23 px between the round caps
    (cable,) = detect_cables(split)
    _, pts = cable.spline.sample(50)
    assert pts[0] == pytest.approx([50, 240], abs=6) and pts[-1] == pytest.approx([590, 250], abs=6)
    assert grasp_frame_in_image(cable.spline).origin_px == pytest.approx([50 + 0.45 * 540, 244], abs=6)
    assert len(cable.regions) == len(set(cable.regions))  # both pieces' regions, each once
    assert len(detect_cables(split, max_gap_widths=0)) == 2  # not joining: the two pieces
    assert len(detect_cables(split, max_gap_widths=2)) == 2  # a gap wider than allowed (2 widths) stays a gap
    # Ends as near, but not pointing at each other (offset sideways): two cables.
    offset = line_mask(((50, 240), (290, 240)), ((320, 280), (590, 280)))
    assert len(detect_cables(offset)) == 2
    # Two cables that leave the image through its right side a few pixels apart are not one.
    leaving = line_mask(((50, 200), (639, 236)), ((50, 280), (639, 250)))
    assert len(detect_cables(leaving)) == 2
