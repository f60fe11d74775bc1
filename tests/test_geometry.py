import math

import numpy as np
import pytest

from citynav.geometry import MapFrame, box_iou, heading_vector_px, polygon_centroid, rotated_square, wrap_angle


@pytest.mark.parametrize("mpp", [0.1, 0.25, 1.0, 3.7])
def test_pixel_world_round_trip(mpp):
    frame = MapFrame.from_bounds(256.67, 55.92, 400.07, 400.02, mpp)
    x = np.array([256.67, 300.0, 399.9])
    y = np.array([400.02, 123.4, 56.0])
    col, row = frame.to_pixel(x, y)
    back_x, back_y = frame.to_world(col, row)
    np.testing.assert_allclose(back_x, x, atol=1e-9)
    np.testing.assert_allclose(back_y, y, atol=1e-9)
    assert col[0] == pytest.approx(0) and row[0] == pytest.approx(0)  # top-left corner is (x_min, y_max)
    assert row[2] == pytest.approx((400.02 - 56.0) / mpp)


def test_official_convention_col_from_x_min_row_from_y_max():
    frame = MapFrame.from_bounds(0.0, 0.0, 400.0, 400.0)
    assert frame.size_px == (4000, 4000)
    col, row = frame.to_pixel(100.0, 300.0)
    assert (col, row) == (1000.0, 1000.0)


def test_pixel_budget_picks_the_finest_scale_that_fits():
    frame = MapFrame.from_bounds(0.0, 0.0, 384.8, 400.0)
    small = frame.within_pixel_budget(max_pixels=512 * 512)
    w, h = small.size_px
    assert w * h <= 512 * 512 and w * h > 0.98 * 512 * 512
    assert frame.within_pixel_budget(max_pixels=10**9).metres_per_pixel == 0.1
    assert frame.within_pixel_budget(metres_per_pixel=0.5, max_pixels=10**9).metres_per_pixel == 0.5


@pytest.mark.parametrize(
    "a, b, expected",
    [
        ([0, 0, 10, 10], [0, 0, 10, 10], 1.0),
        ([0, 0, 10, 10], [5, 0, 15, 10], 50 / 150),
        ([0, 0, 10, 10], [20, 20, 30, 30], 0.0),
        ([10, 10, 0, 0], [0, 0, 10, 10], 0.0),  # inverted: degenerate
        ([0, 0, 0, 10], [0, 0, 10, 10], 0.0),  # zero width
        ([0, 0, float("nan"), 10], [0, 0, 10, 10], 0.0),
        (["a", 0, 1, 1], [0, 0, 1, 1], 0.0),
    ],
)
def test_box_iou(a, b, expected):
    assert box_iou(a, b) == pytest.approx(expected)


def test_polygon_centroid():
    assert polygon_centroid([(0, 0), (4, 0), (4, 2), (0, 2)]) == pytest.approx((2.0, 1.0))


def test_fov_square_and_heading():
    corners = rotated_square(10.0, 20.0, 5.0, 0.0)
    assert corners[:, 0].min() == pytest.approx(5.0) and corners[:, 1].max() == pytest.approx(25.0)
    assert heading_vector_px(math.pi / 2) == pytest.approx((0.0, -1.0))
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
