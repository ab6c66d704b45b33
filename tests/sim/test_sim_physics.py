"""The pure force laws against values worked by hand (DESIGN.md section 4)."""

from __future__ import annotations

import math

import pytest

from drivers.sim.physics import (
    BURR_HOLE_EDGE_TOLERANCE_MM,
    COLLISION_STIFFNESS_N_PER_MM,
    bone_block_face,
    collision_force_n,
    contact_forces_n,
    cutting_force_target_n,
    cutting_noise_std_n,
    dura_force_n,
    lag_fraction,
    next_engagement,
    sheath_force_n,
    stall_force_n,
)
from drivers.sim.tables import PiecewiseLinear

K_N_PER_MM = 5.75
EXPONENT = 0.8
SHEATH = PiecewiseLinear([(0.0, 2.0), (1.5, 5.0)])


def test_cutting_force_dog_and_goat() -> None:
    # 5.75 · 5.5 · 0.1^0.8 = 31.625 · 0.158489 = 5.0122 N; 5.75 · 10 · 0.2^0.8 = 57.5 · 0.275946 = 15.867 N.
    assert cutting_force_target_n(K_N_PER_MM, 5.5, 1.0, 0.1, EXPONENT) == pytest.approx(-5.0122, abs=1e-3)
    assert cutting_force_target_n(K_N_PER_MM, 10.0, 1.0, 0.2, EXPONENT) == pytest.approx(-15.867, abs=1e-3)


def test_cutting_force_hard_spot_and_no_feed() -> None:
    assert cutting_force_target_n(K_N_PER_MM, 5.5, 1.5, 0.1, EXPONENT) == pytest.approx(-7.5183, abs=1e-3)
    assert cutting_force_target_n(K_N_PER_MM, 5.5, 1.0, 0.0, EXPONENT) == 0.0
    assert cutting_force_target_n(K_N_PER_MM, 5.5, 1.0, -0.1, EXPONENT) == 0.0
    # At 1 mm/s the force is k · h exactly.
    assert cutting_force_target_n(K_N_PER_MM, 4.0, 1.0, 1.0, EXPONENT) == pytest.approx(-23.0)


def test_cutting_noise_scales_with_force_and_velocity() -> None:
    assert cutting_noise_std_n(0.01, -16.0, 0.2) == pytest.approx(0.16)
    assert cutting_noise_std_n(0.01, -16.0, 0.1) == pytest.approx(0.08)
    assert cutting_noise_std_n(0.01, -16.0, 0.0) == 0.0
    # A cutter moving back while the lagged force is still up makes no cutting noise (never a negative std).
    assert cutting_noise_std_n(0.01, -16.0, -0.1) == 0.0


def test_lag_fraction() -> None:
    assert lag_fraction(0.15, 0.15) == pytest.approx(1.0 - math.exp(-1.0))  # 63.2 % after τ
    # Four 5 ms steps compound to one 20 ms step.
    assert 1.0 - (1.0 - lag_fraction(0.005, 0.02)) ** 4 == pytest.approx(lag_fraction(0.02, 0.02))


def test_sheath_force_table_interior_rows_and_beyond() -> None:
    assert sheath_force_n(0.75, SHEATH) == pytest.approx(0.75 * 3.5)  # 2.625 N, between rows
    assert sheath_force_n(1.5, SHEATH) == pytest.approx(7.5)  # at the last row
    assert sheath_force_n(2.0, SHEATH) == pytest.approx(10.0)  # beyond: k stays 5 N/mm
    assert sheath_force_n(0.0, SHEATH) == 0.0
    assert sheath_force_n(-0.5, SHEATH) == 0.0


def test_dura_force() -> None:
    assert dura_force_n(-1.0, 2.0) == pytest.approx(-2.0)
    assert dura_force_n(-3.12, 2.0) == pytest.approx(-6.24)
    assert dura_force_n(0.5, 2.0) == 0.0


def test_stall_and_collision() -> None:
    assert stall_force_n(3.1, 3.0, 200.0) == pytest.approx(-20.0)
    assert stall_force_n(2.9, 3.0, 200.0) == 0.0
    assert collision_force_n(5.4, 5.5) == pytest.approx(COLLISION_STIFFNESS_N_PER_MM * 0.1)


def test_engagement_latch() -> None:
    path = 6.0
    assert next_engagement(False, 1.0, -0.1, path)  # below the surface over the bone: hooks under
    assert not next_engagement(False, 1.0, 0.1, path)  # above it, not yet
    assert next_engagement(True, 1.0, 0.8, path)  # stays engaged while pressing up
    assert not next_engagement(True, 6.01, 0.8, path)  # past the end: the path ends in a hole
    assert next_engagement(False, -0.4, -0.1, path)  # the foot catches the edge within the tolerance
    assert not next_engagement(False, -BURR_HOLE_EDGE_TOLERANCE_MM - 0.1, -0.1, path)
    assert not next_engagement(True, -BURR_HOLE_EDGE_TOLERANCE_MM - 0.1, 0.5, path)


def _vertical(engaged: bool, s_mm: float, height_mm: float, cut_front_mm: float = 0.0) -> float:
    vertical_n, _ = contact_forces_n(
        engaged=engaged,
        s_mm=s_mm,
        height_mm=height_mm,
        surface_mm=0.0,
        top_mm=5.5,
        cut_front_mm=cut_front_mm,
        path_mm=6.0,
        stiffness_n_per_mm=SHEATH,
        dura_stiffness_n_per_mm=2.0,
        stall_stiffness_n_per_mm=200.0,
    )
    return vertical_n


def test_vertical_force_cases() -> None:
    assert _vertical(True, 2.0, 0.75) == pytest.approx(2.625)
    assert _vertical(True, 2.0, -1.0) == pytest.approx(-2.0)
    assert _vertical(False, -2.0, -1.0) == pytest.approx(-2.0)  # the dura under the burr hole
    assert _vertical(False, 3.0, 5.4) == pytest.approx(20.0)  # collision 0.1 mm into uncut bone
    assert _vertical(False, 3.0, 5.6) == 0.0  # above the bone
    assert _vertical(False, 0.3, 5.4) == 0.0  # over the burr hole's edge zone
    assert _vertical(False, 3.0, 5.4, cut_front_mm=4.0) == 0.0  # in the milled kerf
    assert _vertical(False, 6.5, 2.0) == 0.0  # past the path: the end hole


def _wall(s_mm: float, height_mm: float, *, engaged: bool = False, cut_front_mm: float = 0.0) -> float:
    _, wall_n = contact_forces_n(
        engaged=engaged,
        s_mm=s_mm,
        height_mm=height_mm,
        surface_mm=0.0,
        top_mm=5.5,
        cut_front_mm=cut_front_mm,
        path_mm=6.0,
        stiffness_n_per_mm=SHEATH,
        dura_stiffness_n_per_mm=2.0,
        stall_stiffness_n_per_mm=200.0,
    )
    return wall_n


def test_a_sideways_entry_into_uncut_bone_meets_the_wall_not_the_top() -> None:
    # Envelope seed 1060: out of the edge zone (0.5 mm) 1.2 mm above the lower surface, 0.0003 mm into
    # the wall. Before, the top pushed up with 200 N/mm · (5.5 − 1.2) mm = 860 N; the wall pushes back
    # along the feed with 200 N/mm · 0.0003 mm = 0.06 N, and nothing pushes up.
    s_mm = BURR_HOLE_EDGE_TOLERANCE_MM + 0.0003
    assert _vertical(False, s_mm, 1.2) == 0.0
    assert _wall(s_mm, 1.2) == pytest.approx(-0.06)
    # Out of the milled kerf the same way: the wall is the cut front.
    assert _vertical(False, 3.01, 1.2, cut_front_mm=3.0) == 0.0
    assert _wall(3.01, 1.2, cut_front_mm=3.0) == pytest.approx(-2.0)


def test_the_face_with_the_smaller_penetration_pushes() -> None:
    # 0.1 mm under the top, 2.5 mm past the wall: it came down onto the bone, the top pushes up.
    assert bone_block_face(
        engaged=False, s_mm=3.0, height_mm=5.4, surface_mm=0.0, top_mm=5.5, cut_front_mm=0.0, path_mm=6.0
    ) == ("top", pytest.approx(0.1))
    assert _wall(3.0, 5.4) == 0.0
    # 2 mm under the top, 0.01 mm past the wall: it came in sideways.
    assert bone_block_face(
        engaged=False, s_mm=0.51, height_mm=3.5, surface_mm=0.0, top_mm=5.5, cut_front_mm=0.0, path_mm=6.0
    ) == ("wall", pytest.approx(0.01))
    # Where the two depths meet the push keeps its magnitude and turns (k_coll = k_stall here).
    depth_mm = 0.2
    assert _vertical(False, 0.5 + depth_mm + 1e-6, 5.5 - depth_mm) == pytest.approx(200.0 * depth_mm)
    assert _wall(0.5 + depth_mm + 1e-6, 5.5 - depth_mm) == 0.0
    assert _wall(0.5 + depth_mm, 5.5 - depth_mm - 1e-6) == pytest.approx(-200.0 * depth_mm)
    assert _vertical(False, 0.5 + depth_mm, 5.5 - depth_mm - 1e-6) == 0.0


def test_no_wall_outside_the_uncut_bone() -> None:
    assert _wall(0.4, 1.2) == 0.0  # in the edge zone
    assert _wall(2.0, 1.2, cut_front_mm=3.0) == 0.0  # in the kerf
    assert _wall(3.0, 6.0) == 0.0  # above the top
    assert _wall(3.0, -0.1) == 0.0  # under the lower surface (the dura)
    assert _wall(6.5, 1.2) == 0.0  # past the path: the end hole
    assert _wall(3.0, 1.2, engaged=True) == 0.0  # engaged: the stall spring's, in the cutting law
