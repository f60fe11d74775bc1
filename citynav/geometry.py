"""World metres <-> map pixels, and the shapes that live in either: the ONE place where units change.

CityNav's world is metric (local SensatUrban coordinates, x east, y north, z up, yaw counter-clockwise from
+x). Its rasters are orthophotos with north up: ``col = (x - x_min) / metres_per_pixel`` and
``row = (y_max - y) / metres_per_pixel`` (10 px/m, i.e. 0.1 m/px, in the official files). Everything in the
domain model stays in metres; pixels appear only at the rendering / prompt / reward boundary, always through a
``MapFrame`` carrying the image's own metres-per-pixel, so a downscaled map's pixels mean what they say.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

OFFICIAL_METRES_PER_PIXEL = 0.1


@dataclass(frozen=True)
class Pose:
    """A UAV pose: position in metres and heading in radians (counter-clockwise from +x, i.e. from east)."""

    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float = 0.0

    def distance_2d_m(self, x_m: float, y_m: float) -> float:
        return math.hypot(self.x_m - x_m, self.y_m - y_m)


@dataclass(frozen=True)
class MapFrame:
    """A north-up image of the world rectangle ``[x_min, x_min + width] x [y_max - height, y_max]`` (metres).

    Args:
        x_min_m (`float`): World x of the image's left edge.
        y_max_m (`float`): World y of the image's top edge.
        width_m (`float`), height_m (`float`): Extent covered.
        metres_per_pixel (`float`): Ground sampling distance of this image (0.1 for the official rasters).
    """

    x_min_m: float
    y_max_m: float
    width_m: float
    height_m: float
    metres_per_pixel: float = OFFICIAL_METRES_PER_PIXEL

    def __post_init__(self):
        if not self.metres_per_pixel > 0:
            raise ValueError(f"metres_per_pixel must be > 0, got {self.metres_per_pixel}.")
        if not (self.width_m > 0 and self.height_m > 0):
            raise ValueError(f"A map frame needs a positive extent, got {self.width_m} x {self.height_m} m.")

    @classmethod
    def from_bounds(cls, x_min_m, y_min_m, x_max_m, y_max_m, metres_per_pixel=OFFICIAL_METRES_PER_PIXEL):
        return cls(x_min_m, y_max_m, x_max_m - x_min_m, y_max_m - y_min_m, metres_per_pixel)

    @property
    def size_px(self) -> tuple[int, int]:
        """``(width, height)`` of the image in pixels."""
        return (
            max(1, int(round(self.width_m / self.metres_per_pixel))),
            max(1, int(round(self.height_m / self.metres_per_pixel))),
        )

    def with_metres_per_pixel(self, metres_per_pixel: float) -> MapFrame:
        return MapFrame(self.x_min_m, self.y_max_m, self.width_m, self.height_m, metres_per_pixel)

    def within_pixel_budget(self, max_pixels: int | None = None, metres_per_pixel: float | None = None) -> MapFrame:
        """The same extent at the finest scale that is at least ``metres_per_pixel`` and fits ``max_pixels``."""
        mpp = max(self.metres_per_pixel, metres_per_pixel or 0.0)
        if max_pixels is not None:
            if max_pixels < 1:
                raise ValueError(f"max_pixels must be >= 1, got {max_pixels}.")
            mpp = max(mpp, math.sqrt(self.width_m * self.height_m / max_pixels))
            frame = self.with_metres_per_pixel(mpp)
            while frame.size_px[0] * frame.size_px[1] > max_pixels:  # rounding can overshoot by a row
                mpp *= 1.001
                frame = self.with_metres_per_pixel(mpp)
            return frame
        return self.with_metres_per_pixel(mpp)

    # -- points ------------------------------------------------------------------------------------------------
    def to_pixel(self, x_m, y_m):
        """World metres -> ``(col, row)`` pixel coordinates (floats; arrays broadcast)."""
        return (np.asarray(x_m) - self.x_min_m) / self.metres_per_pixel, (
            self.y_max_m - np.asarray(y_m)
        ) / self.metres_per_pixel

    def to_world(self, col_px, row_px):
        """``(col, row)`` pixel coordinates -> world metres ``(x, y)``."""
        return self.x_min_m + np.asarray(col_px) * self.metres_per_pixel, self.y_max_m - np.asarray(
            row_px
        ) * self.metres_per_pixel

    def metres_to_pixels(self, length_m: float) -> float:
        return length_m / self.metres_per_pixel

    # -- shapes ------------------------------------------------------------------------------------------------
    def polygon_to_pixels(self, polygon_m) -> np.ndarray:
        """``[[x, y], ...]`` in metres -> ``(n, 2)`` float array of ``[col, row]``."""
        p = np.asarray(polygon_m, dtype=np.float64).reshape(-1, 2)
        cols, rows = self.to_pixel(p[:, 0], p[:, 1])
        return np.stack([cols, rows], axis=1)

    def box_to_pixels(self, box_m) -> list[float]:
        """A world box ``[x1, y1, x2, y2]`` (any corner order) -> pixel box ``[col1, row1, col2, row2]``, sorted."""
        x1, y1, x2, y2 = box_m
        cols, rows = self.to_pixel(np.array([x1, x2]), np.array([y1, y2]))
        return [float(cols.min()), float(rows.min()), float(cols.max()), float(rows.max())]


def pixel_distance_m(a_px, b_px, metres_per_pixel: float) -> float:
    """Ground distance in metres between two pixel positions of an image drawn at ``metres_per_pixel``."""
    return math.hypot(float(a_px[0]) - float(b_px[0]), float(a_px[1]) - float(b_px[1])) * float(metres_per_pixel)


def polygon_box(polygon) -> list[float]:
    """Axis-aligned bounding box ``[x1, y1, x2, y2]`` of a polygon, in the polygon's own units."""
    p = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    return [float(p[:, 0].min()), float(p[:, 1].min()), float(p[:, 0].max()), float(p[:, 1].max())]


def polygon_centroid(polygon) -> tuple[float, float]:
    """Area centroid of a simple polygon (vertex mean when its area is ~0)."""
    p = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    x, y = p[:, 0], p[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = cross.sum() / 2.0
    if abs(area) < 1e-9:
        return float(x.mean()), float(y.mean())
    return float(((x + np.roll(x, -1)) * cross).sum() / (6 * area)), float(
        ((y + np.roll(y, -1)) * cross).sum() / (6 * area)
    )


def box_from_centre(x, y, dx, dy) -> list[float]:
    """Box ``[x1, y1, x2, y2]`` of size ``dx x dy`` centred on ``(x, y)`` (CityRefer's position +- dimension / 2)."""
    return [x - dx / 2.0, y - dy / 2.0, x + dx / 2.0, y + dy / 2.0]


def box_iou(a, b) -> float:
    """Intersection over union of boxes ``[x1, y1, x2, y2]``; 0.0 for degenerate, inverted or non-finite boxes."""
    try:
        ax1, ay1, ax2, ay2 = (float(v) for v in a)
        bx1, by1, bx2, by2 = (float(v) for v in b)
    except (TypeError, ValueError):
        return 0.0
    if not all(math.isfinite(v) for v in (ax1, ay1, ax2, ay2, bx1, by1, bx2, by2)):
        return 0.0
    area_a = (ax2 - ax1) * (ay2 - ay1)
    area_b = (bx2 - bx1) * (by2 - by1)
    if ax2 <= ax1 or ay2 <= ay1 or bx2 <= bx1 or by2 <= by1:
        return 0.0
    iw = min(ax2, bx2) - max(ax1, bx1)
    ih = min(ay2, by2) - max(ay1, by1)
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    return float(inter / (area_a + area_b - inter))


def rotated_square(x_m: float, y_m: float, half_side_m: float, yaw_rad: float) -> np.ndarray:
    """Corners (metres) of a square centred on ``(x, y)``, rotated by ``yaw``: the UAV's nadir field of view."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    corners = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=np.float64) * half_side_m
    rotation = np.array([[c, -s], [s, c]])
    return corners @ rotation.T + np.array([x_m, y_m])


def heading_vector_px(yaw_rad: float) -> tuple[float, float]:
    """Unit heading in pixel axes: rows grow southwards, so a north-pointing yaw (pi/2) is ``(0, -1)``."""
    return math.cos(yaw_rad), -math.sin(yaw_rad)


def compass_sector(dx_m: float, dy_m: float) -> int:
    """Which of 8 compass sectors a direction falls in: 0 east, 1 north-east, 2 north, ... 7 south-east."""
    return int(round(math.atan2(dy_m, dx_m) / (math.pi / 4))) % 8


def wrap_angle(angle_rad: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    wrapped = math.fmod(angle_rad + math.pi, 2 * math.pi)
    if wrapped <= 0:
        wrapped += 2 * math.pi
    return wrapped - math.pi
