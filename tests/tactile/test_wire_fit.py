"""Algorithm 1 (equations 5 to 8) against hand-computed cases, and its no-contact behaviour."""

from __future__ import annotations

import math

import numpy as np
import pytest
from remodel_common.pad_line import MainDirection, line_offset_angle
from remodel_tactile.layout import DEFAULT_LAYOUT, PITCH_MM
from remodel_tactile.wire_fit import SeedWireEstimator

P = PITCH_MM
X = np.array([-2 * P, -P, 0.0, P, 2 * P])


def grid(rows: dict[tuple[int, int], float]) -> np.ndarray:
    """Δv grid from {(row index, column index): volts}, 0-based, row 0 on top (y = +7.1 mm)."""
    g = np.zeros((5, 5))
    for (i, j), value in rows.items():
        g[i, j] = value
    return g.reshape(-1)


def test_layout_matches_figures_14_and_17():
    x, y = DEFAULT_LAYOUT.cell_xy_mm()
    assert (x[0], y[0]) == (pytest.approx(-7.1), pytest.approx(7.1))  # cell 1: top left
    assert (x[24], y[24]) == (pytest.approx(7.1), pytest.approx(-7.1))  # cell 25: bottom right
    assert (x[12], y[12]) == (0.0, 0.0)  # cell 13: pad centre


def test_horizontal_wire_between_two_rows():
    # Row 2 (y = 3.55) at 1.0 V and row 3 (y = 0) at 0.5 V in every column.
    dv = grid({**{(1, j): 1.0 for j in range(5)}, **{(2, j): 0.5 for j in range(5)}})
    fit = SeedWireEstimator().estimate(dv)
    assert fit.in_contact and fit.main_direction is MainDirection.HORIZONTAL
    assert fit.h == pytest.approx(1.5) and fit.v == pytest.approx(0.0)  # (5), (6)
    expected = (P * 1.0 + 0.0 * 0.5) / 1.5  # (7)
    assert fit.centroid_y_mm == pytest.approx([expected] * 5)
    assert fit.centroid_x_mm == pytest.approx(X)
    assert (fit.m, fit.n) == (pytest.approx(0.0, abs=1e-12), pytest.approx(expected))
    assert (fit.a, fit.b, fit.c) == (
        pytest.approx(0.0, abs=1e-12),
        pytest.approx(0.0, abs=1e-12),
        pytest.approx(expected),
    )


def test_tilted_wire_gives_the_slope():
    # Centroids at y = 3.55, 1.775, 0, -1.775, -3.55 along x: y = -0.5 x.
    dv = grid({(1, 0): 1.0, (1, 1): 0.5, (2, 1): 0.5, (2, 2): 1.0, (2, 3): 0.5, (3, 3): 0.5, (3, 4): 1.0})
    fit = SeedWireEstimator().estimate(dv)
    assert fit.main_direction is MainDirection.HORIZONTAL
    assert fit.centroid_y_mm == pytest.approx([P, P / 2, 0, -P / 2, -P])
    assert fit.m == pytest.approx(-0.5) and fit.n == pytest.approx(0.0, abs=1e-12)
    assert fit.angle_rad == pytest.approx(math.atan(-0.5))


def test_parabola_through_column_centroids():
    # y_c = 3.55, 0.8875, 0, 0.8875, 3.55 = x^2 / 14.2: a = 1/14.2, b = c = 0; the line is its mean.
    dv = grid({(1, 0): 1.0, (1, 1): 0.25, (2, 1): 0.75, (2, 2): 1.0, (1, 3): 0.25, (2, 3): 0.75, (1, 4): 1.0})
    fit = SeedWireEstimator().estimate(dv)
    assert fit.a == pytest.approx(1 / 14.2)
    assert fit.b == pytest.approx(0.0, abs=1e-12) and fit.c == pytest.approx(0.0, abs=1e-12)
    assert fit.m == pytest.approx(0.0, abs=1e-12) and fit.n == pytest.approx((2 * P + 2 * P / 4) / 5)


def test_vertical_wire_uses_row_centroids_and_equation_4():
    dv = grid({**{(i, 1): 1.0 for i in range(5)}, **{(i, 2): 0.5 for i in range(5)}})
    fit = SeedWireEstimator().estimate(dv)
    assert fit.main_direction is MainDirection.VERTICAL
    assert fit.v == pytest.approx(1.5) and fit.h == pytest.approx(0.0)
    expected = (-P * 1.0 + 0.0) / 1.5  # (8)
    assert fit.centroid_x_mm == pytest.approx([expected] * 5)
    assert fit.centroid_y_mm == pytest.approx(X[::-1])
    assert (fit.m, fit.n) == (pytest.approx(0.0, abs=1e-12), pytest.approx(expected))  # x = m y + n
    assert fit.angle_rad == pytest.approx(math.pi / 2)
    assert fit.offset_mm == pytest.approx(-expected)  # normal (-1, 0) at 90 degrees


def test_no_contact_below_threshold():
    fit = SeedWireEstimator(contact_threshold_v=0.05).estimate(np.full(25, 0.049))
    assert not fit.in_contact and "under 0.05" in fit.reason
    assert (fit.m, fit.n, fit.a, fit.b, fit.c) == (0, 0, 0, 0, 0)


@pytest.mark.parametrize("dv", [np.full(25, -0.2), np.where(np.arange(25) == 12, 1.0, -0.3), np.full(25, np.nan)])
def test_degenerate_maps_give_no_contact_not_nan(dv):
    fit = SeedWireEstimator().estimate(dv)
    assert not fit.in_contact
    assert fit.reason
    assert all(math.isfinite(v) for v in (fit.m, fit.n, fit.a, fit.b, fit.c, fit.offset_mm, fit.angle_rad))


def test_two_valid_columns_still_fit_a_line():
    dv = grid(
        {
            (1, 0): 1.0,
            (1, 1): 1.0,
            (2, 0): -0.1,
            (3, 2): -2.0,
            (3, 3): -2.0,
            (3, 4): -2.0,
            (1, 2): 0.5,
            (1, 3): 0.5,
            (1, 4): 0.5,
        }
    )
    fit = SeedWireEstimator().estimate(dv)
    assert fit.in_contact and fit.centroid_x_mm.size == 2
    assert (fit.a, fit.b, fit.c) == (0.0, pytest.approx(fit.m), pytest.approx(fit.n))


@pytest.mark.parametrize("angle", [-1.2, -0.3, 0.0, 0.4, 1.5])
def test_line_offset_angle_round_trip(angle):
    offset = 2.0
    # The line through offset * (-sin, cos) with direction (cos, sin), in both parametrisations.
    c, s = math.cos(angle), math.sin(angle)
    if abs(c) > abs(s):
        got = line_offset_angle(MainDirection.HORIZONTAL, s / c, offset / c)
    else:
        got = line_offset_angle(MainDirection.VERTICAL, c / s, -offset / s)
    assert got[1] == pytest.approx(angle)
    assert got[0] == pytest.approx(offset)


def test_random_frames_follow_equations_5_to_8_and_least_squares():
    """The compiled pass against the equations written out with numpy, on frames where some columns (rows)
    have no centroid, in both float widths."""
    estimator = SeedWireEstimator()
    rng = np.random.default_rng(7)
    x_mm, y_mm = DEFAULT_LAYOUT.column_x_mm, DEFAULT_LAYOUT.row_y_mm
    seen = set()
    for k in range(400):
        dv = rng.normal(0.1, 0.4, 25) * (rng.random(25) < rng.uniform(0.2, 1.0))
        dv = dv.astype(np.float32) if k % 2 else dv
        fit = estimator.estimate(dv)
        g = dv.astype(np.float64).reshape(5, 5)
        h, v = g.sum(axis=0).min(), g.sum(axis=1).min()  # (5), (6)
        horizontal = h > v
        sums = g.sum(axis=0) if horizontal else g.sum(axis=1)
        valid = sums > estimator.min_sum_v
        if np.abs(g).max() < estimator.contact_threshold_v or valid.sum() < 2:
            assert not fit.in_contact
            continue
        assert fit.in_contact and (fit.main_direction is MainDirection.HORIZONTAL) == horizontal
        assert (fit.h, fit.v) == (pytest.approx(h), pytest.approx(v))
        if horizontal:  # (7)
            t, centroids = x_mm[valid], (y_mm @ g)[valid] / sums[valid]
            assert fit.centroid_x_mm == pytest.approx(t) and fit.centroid_y_mm == pytest.approx(centroids)
        else:  # (8)
            t, centroids = y_mm[valid], (g @ x_mm)[valid] / sums[valid]
            assert fit.centroid_y_mm == pytest.approx(t) and fit.centroid_x_mm == pytest.approx(centroids)
        assert (fit.m, fit.n) == tuple(pytest.approx(p, abs=1e-9) for p in np.polyfit(t, centroids, 1))
        expected = np.polyfit(t, centroids, 2) if t.size >= 3 else (0.0, *np.polyfit(t, centroids, 1))
        assert (fit.a, fit.b, fit.c) == tuple(pytest.approx(p, abs=1e-9) for p in expected)
        seen.add((horizontal, int(valid.sum())))
    assert {n for _, n in seen} == {2, 3, 4, 5} and {d for d, _ in seen} == {True, False}
