"""The skull along the path: tables, hard spots and the injected surface step and hard bone."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from drivers.sim.skull import Skull
from drivers.world import SkullSpec

SPEC = SkullSpec(
    path_mm=6.0,
    thickness_mm=[(0.0, 5.0), (6.0, 6.5)],
    surface_mm=[(0.0, 0.0), (6.0, 0.3)],
    hard_spots=[(2.0, 2.6, 1.5)],
)


def test_lookups_by_hand() -> None:
    skull = Skull(SPEC)
    # At 2 mm: surface 0.3 · 2/6 = 0.1 mm, thickness 5 + 1.5 · 2/6 = 5.5 mm, inside the hard spot.
    assert skull.at(2.0) == pytest.approx((0.1, 5.5, 1.5))
    assert skull.at(3.0) == pytest.approx((0.15, 5.75, 1.0))
    # Beyond the ends the tables hold their end values.
    assert skull.at(-1.0) == pytest.approx((0.0, 5.0, 1.0))
    assert skull.at(7.0) == pytest.approx((0.3, 6.5, 1.0))


def test_injections() -> None:
    skull = Skull(SPEC)
    skull.set_injections([(3.0, -0.5)], hard_bone_factor=3.0)
    assert skull.surface_mm(2.99) == pytest.approx(0.3 * 2.99 / 6)
    assert skull.surface_mm(3.0) == pytest.approx(0.15 - 0.5)
    assert skull.at(2.2)[2] == pytest.approx(4.5)  # hard spot 1.5 × hard bone 3
    skull.set_injections([], hard_bone_factor=1.0)
    assert skull.at(3.0) == pytest.approx((0.15, 5.75, 1.0))


@pytest.mark.parametrize("table", ["thickness_mm", "surface_mm"])
def test_an_empty_table_is_refused(table: str) -> None:
    fields = SPEC.model_dump() | {table: []}
    with pytest.raises(ValidationError, match=f"{table} needs at least one \\(position, value\\) point"):
        SkullSpec(**fields)
