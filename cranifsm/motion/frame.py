"""The path frame: origin at the entry point (the lower surface at the burr hole's edge), x along the
straight milling path, z up. The core's own estimate of where the cutter is comes from the arm's
forward kinematics through this frame; the controllers never see the world's ground truth."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.types import FloatArray

MM_PER_M = 1000.0


@dataclass(slots=True)
class PathPosition:
    """The cutter tip in the path frame (mm), from the arm's forward kinematics: ``s_mm`` along the
    path from the burr hole's edge, ``lateral_mm`` across it, ``height_mm`` above the entry point."""

    s_mm: float
    lateral_mm: float
    height_mm: float


class PathFrame:
    def __init__(self, entry_point_m: tuple[float, float, float], feed_direction: tuple[float, float, float]):
        self.origin_m = np.asarray(entry_point_m, dtype=float)
        x = np.asarray(feed_direction, dtype=float)
        self.x = x / np.linalg.norm(x)
        self.z = np.array([0.0, 0.0, 1.0])
        self.y = np.cross(self.z, self.x)
        # Rows are the path axes in the base frame: path = R @ (p - o).
        self._rotation = np.vstack((self.x, self.y, self.z))
        self._rows = tuple(tuple(float(c) for c in row) for row in self._rotation)
        self._origin = tuple(float(c) for c in self.origin_m)

    def to_path(self, position_m: FloatArray) -> PathPosition:
        """The base-frame point ``position_m`` as a path position in mm."""
        # On Python floats: for one 3-vector this is several times cheaper than numpy.
        return self.point_to_path(position_m.tolist())

    def point_to_path(self, position_m: tuple[float, float, float] | list[float]) -> PathPosition:
        """``to_path`` of a point given as three Python floats (m)."""
        px, py, pz = position_m
        ox, oy, oz = self._origin
        dx, dy, dz = (px - ox) * MM_PER_M, (py - oy) * MM_PER_M, (pz - oz) * MM_PER_M
        (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = self._rows
        return PathPosition(
            xx * dx + xy * dy + xz * dz, yx * dx + yy * dy + yz * dz, zx * dx + zy * dy + zz * dz
        )

    def force_to_path(self, force_n: tuple[float, float, float]) -> tuple[float, float, float]:
        """A base-frame force (N) as path-frame (feed, lateral, vertical) components."""
        fx, fy, fz = force_n
        (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = self._rows
        return (xx * fx + xy * fy + xz * fz, yx * fx + yy * fy + yz * fz, zx * fx + zy * fy + zz * fz)

    def to_base(self, s_mm: float, lateral_mm: float, height_mm: float) -> FloatArray:
        """The path position (mm) as a base-frame point (m)."""
        return self.origin_m + (self._rotation.T @ np.array((s_mm, lateral_mm, height_mm))) / MM_PER_M

    def velocity_to_base(self, feed_mm_s: float, lateral_mm_s: float, vertical_mm_s: float) -> FloatArray:
        """A path-frame velocity (mm/s) as a base-frame velocity (m/s)."""
        return np.array(self.velocity_to_base_m_s(feed_mm_s, lateral_mm_s, vertical_mm_s))

    def velocity_to_base_m_s(
        self, feed_mm_s: float, lateral_mm_s: float, vertical_mm_s: float
    ) -> tuple[float, float, float]:
        """:meth:`velocity_to_base` as Python floats (m/s), for the per-tick callers."""
        # R^T (feed, lateral, vertical) / 1000 on Python floats: for one 3-vector cheaper than numpy.
        (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = self._rows
        f, lat, v = feed_mm_s / MM_PER_M, lateral_mm_s / MM_PER_M, vertical_mm_s / MM_PER_M
        return (xx * f + yx * lat + zx * v, xy * f + yy * lat + zy * v, xz * f + yz * lat + zz * v)
