"""The masked SLIC: regions tile the mask exactly, are connected, compact, and follow colour when given."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from remodel_vision.errors import NoCableError
from remodel_vision.superpixels import masked_slic
from scipy import ndimage


def thick_curve_mask(shape=(240, 320), width=6):
    mask = np.zeros(shape, np.uint8)
    u = np.arange(20, 300)
    v = (120 + 60 * np.sin(u / 45.0)).astype(np.int32)
    cv2.polylines(mask, [np.column_stack((u, v)).astype(np.int32)], False, 1, width)
    return mask > 0


def test_regions_tile_the_mask_and_are_connected():
    mask = thick_curve_mask()
    labels, count = masked_slic(mask, 5.0)
    assert labels.dtype == np.int32
    assert np.array_equal(labels > 0, mask)  # every mask pixel labelled, nothing outside
    assert set(np.unique(labels)) == set(range(count + 1))  # 1..N, no gaps
    for k in range(1, count + 1):
        _, pieces = ndimage.label(labels == k)  # 4-connected
        assert pieces == 1, f"region {k} is in {pieces} pieces"


def test_region_size_follows_the_parameter():
    mask = thick_curve_mask(width=10)
    sizes = {}
    for size_px in (4.0, 8.0):
        _, count = masked_slic(mask, size_px)
        sizes[size_px] = mask.sum() / count
    # Mean area about region_size^2 (a cell of the seed grid), and four times as big at twice the size.
    assert 0.5 * 16 < sizes[4.0] < 2.0 * 16
    assert 2.5 < sizes[8.0] / sizes[4.0] < 6.0


def test_colour_keeps_regions_on_one_side_of_an_edge():
    mask = np.zeros((60, 120), bool)
    mask[20:40, 5:115] = True
    image = np.zeros((60, 120, 3), np.uint8)
    edge = 26  # off the seed grid's lines (every 10 px), so only colour can put a boundary here
    image[:edge] = (220, 30, 30)  # the top of the band red, the rest blue
    image[edge:] = (30, 30, 220)

    def straddling(labels):
        return [
            k
            for k in range(1, labels.max() + 1)
            if np.nonzero(labels == k)[0].min() < edge <= np.nonzero(labels == k)[0].max()
        ]

    coloured, _ = masked_slic(mask, 10.0, image, compactness=1.0)
    assert straddling(coloured) == []
    plain, _ = masked_slic(mask, 10.0)  # without colour the regions ignore the edge
    assert straddling(plain)


def test_bad_input_is_refused_clearly():
    with pytest.raises(NoCableError, match="empty"):
        masked_slic(np.zeros((10, 10), bool), 4.0)
    with pytest.raises(ValueError, match="2-D"):
        masked_slic(np.ones((4, 4, 3), bool), 4.0)
    with pytest.raises(ValueError, match="differ"):
        masked_slic(np.ones((10, 10), bool), 4.0, np.zeros((5, 5, 3), np.uint8))


def test_a_one_pixel_line_still_gets_regions():
    mask = np.zeros((50, 200), bool)
    mask[25, 10:190] = True  # thinner than a quarter of any cell
    labels, count = masked_slic(mask, 10.0)
    assert np.array_equal(labels > 0, mask)
    assert 10 <= count <= 30


def test_region_adjacency_matches_a_direct_count():
    from remodel_vision.superpixels import region_adjacency

    labels, count = masked_slic(thick_curve_mask(width=9), 5.0)
    sizes, centroids, neighbours = region_adjacency(labels, count)
    expected: list[set[int]] = [set() for _ in range(count + 1)]
    for a, b in (
        (labels[:, :-1], labels[:, 1:]),
        (labels[:-1, :], labels[1:, :]),
        (labels[:-1, :-1], labels[1:, 1:]),
        (labels[:-1, 1:], labels[1:, :-1]),
    ):
        touching = (a != b) & (a > 0) & (b > 0)
        for p, q in zip(a[touching].tolist(), b[touching].tolist(), strict=True):
            expected[p].add(q)
            expected[q].add(p)
    assert neighbours == expected
    assert sizes[1:].tolist() == np.bincount(labels.ravel(), minlength=count + 1)[1:].tolist()  # 0 is outside
    vv, uu = np.nonzero(labels == 3)
    assert centroids[3] == pytest.approx([uu.mean(), vv.mean()])
