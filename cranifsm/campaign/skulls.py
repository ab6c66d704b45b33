"""Random skulls within a profile's ranges: thickness, an uneven lower surface, hard spots.

Deterministic in the seed. Every skull keeps the lower surface at 0 mm at the path's start (the entry
point is defined on it), at least ``MIN_UNEVENNESS_MM`` of unevenness and at least one hard spot.
"""

from __future__ import annotations

import numpy as np

from cranifsm.profiles import ProfileSkull
from drivers.world import SkullOverride

KNOTS = 4
"""Piecewise-linear tables get this many points along the path."""
THICKNESS_VARIATION = 0.1
"""Thickness varies by up to ±10 % around a skull's base thickness along the path."""
MIN_UNEVENNESS_MM = 0.3
HARD_SPOT_FACTOR = (1.3, 1.8)
HARD_SPOT_LENGTH_MM = (0.4, 1.0)
HARD_SPOTS = (1, 2)
"""Each skull has one or two hard spots."""
EDGE_MARGIN_MM = 1.0
"""Hard spots lie at least this far from both ends of the path."""


def random_skull(skull: ProfileSkull, seed: int) -> SkullOverride:
    """A skull drawn within ``skull``'s ranges (same path length), as a scenario override."""
    rng = np.random.default_rng([seed, 0x5C011])
    path = skull.path_mm
    low, high = skull.thickness_range_mm
    positions = np.linspace(0.0, path, KNOTS)
    base = rng.uniform(low, high)
    thickness = np.clip(
        base * (1.0 + rng.uniform(-THICKNESS_VARIATION, THICKNESS_VARIATION, KNOTS)), low, high
    )
    s_low, s_high = skull.surface_range_mm
    surface = np.zeros(KNOTS)
    span = min(s_high - s_low, 2.0 * max(abs(s_low), abs(s_high)))
    while np.ptp(surface) < min(MIN_UNEVENNESS_MM, span):
        surface[1:] = rng.uniform(s_low, s_high, KNOTS - 1)
    spots = []
    for _ in range(int(rng.integers(HARD_SPOTS[0], HARD_SPOTS[1] + 1))):
        length = rng.uniform(*HARD_SPOT_LENGTH_MM)
        start = rng.uniform(EDGE_MARGIN_MM, max(EDGE_MARGIN_MM, path - EDGE_MARGIN_MM - length))
        spots.append(
            (
                round(float(start), 3),
                round(float(start + length), 3),
                round(float(rng.uniform(*HARD_SPOT_FACTOR)), 3),
            )
        )
    return SkullOverride(
        thickness_mm=[
            (round(float(s), 3), round(float(h), 3)) for s, h in zip(positions, thickness, strict=True)
        ],
        surface_mm=[
            (round(float(s), 3), round(float(z), 3)) for s, z in zip(positions, surface, strict=True)
        ],
        hard_spots=sorted(spots),
    )
