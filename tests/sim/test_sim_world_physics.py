"""The world's physics through the devices: the tool is moved by the arm driver, forces read from the
ground truth, expected values worked by hand from DESIGN.md section 4's laws and defaults."""

from __future__ import annotations

import math

import pytest
from simrig import DOG_SKULL, GOAT_SKULL, QUIET_CUTTING, Rig, make_rig, scenario

from drivers.world import SkullSpec

RISE_TO_MM = 0.5
FEED_START_S = 0.6
START_S_MM = 0.2
INSTANT_SPINDLE = {"spin_up_s": 0.0, "spin_down_s": 0.0}


def feed_run(rig: Rig, v_mm_s: float, duration_s: float, *, start_s_mm: float = START_S_MM) -> None:
    """Engagement then a feed at ``v_mm_s`` from ``FEED_START_S``: rise to +0.5 mm, spindle on."""
    rig.world.enter_phase("engagement", rig.world.t_s)

    def tick(t: float) -> None:
        rig.spin()
        if t < FEED_START_S:
            rig.move(start_s_mm, RISE_TO_MM)
        else:
            rig.move(start_s_mm + v_mm_s * (t - FEED_START_S), RISE_TO_MM, v_s_mm_s=v_mm_s)

    rig.run(duration_s, tick)


def test_steady_feed_force_dog_skull() -> None:
    rig = make_rig(skull=DOG_SKULL, scenario=scenario(cutting=QUIET_CUTTING, spindle=INSTANT_SPINDLE))
    feed_run(rig, 0.1, FEED_START_S + 3.0)  # 3 s = 20 time constants of the cutting lag
    truth = rig.world.truth()
    assert truth.feed_velocity_mm_s == pytest.approx(0.1, rel=1e-3)
    # −5.75 · 5.5 · 0.1^0.8 = −5.012 N
    assert truth.feed_force_n == pytest.approx(-5.012, abs=0.02)
    # The sheath at +0.5 mm: k_c(0.5) = 2 + 3 · 0.5 / 1.5 = 3 N/mm → 1.5 N.
    assert truth.deformation_mm == pytest.approx(0.5, abs=1e-3)
    assert truth.vertical_force_n == pytest.approx(1.5, abs=0.01)
    assert truth.sheath_engaged and not truth.dura_contact
    # The cut front follows the cutter: 0.2 mm + 0.3 mm fed.
    assert truth.milled_mm == pytest.approx(0.5, abs=0.01)


def test_steady_feed_force_goat_skull() -> None:
    rig = make_rig(skull=GOAT_SKULL, scenario=scenario(cutting=QUIET_CUTTING, spindle=INSTANT_SPINDLE))
    feed_run(rig, 0.2, FEED_START_S + 3.0)
    # −5.75 · 10 · 0.2^0.8 = −15.867 N
    assert rig.world.truth().feed_force_n == pytest.approx(-15.867, abs=0.05)


def test_hard_spot_multiplies_the_feed_force() -> None:
    skull = DOG_SKULL.model_copy(update={"hard_spots": [(0.0, 6.0, 1.5)]})
    rig = make_rig(skull=skull, scenario=scenario(cutting=QUIET_CUTTING, spindle=INSTANT_SPINDLE))
    feed_run(rig, 0.1, FEED_START_S + 3.0)
    assert rig.world.truth().feed_force_n == pytest.approx(-1.5 * 5.012, abs=0.03)


def test_thickness_table_is_followed() -> None:
    # Thickness 4 mm at 0, 8 mm at 4 mm: at s = 0.8 mm it is 4.8 mm → −5.75 · 4.8 · 0.2^0.8 = −7.616 N.
    skull = SkullSpec(path_mm=6, thickness_mm=[(0, 4.0), (4, 8.0)], surface_mm=[(0, 0), (6, 0)])
    rig = make_rig(skull=skull, scenario=scenario(cutting=QUIET_CUTTING, spindle=INSTANT_SPINDLE))
    feed_run(rig, 0.2, FEED_START_S + 3.0)
    truth = rig.world.truth()
    assert truth.path_position_mm == pytest.approx(0.8, abs=0.01)
    # The lag trails a force that grows by 5.75 · 1 · 0.2^0.8 · 0.2 mm/s = 0.32 N/s by τ: 0.05 N.
    assert truth.feed_force_n == pytest.approx(-7.616 + 0.048, abs=0.03)


def test_cutting_lag_reaches_63_percent_after_one_time_constant() -> None:
    # A hard_bone fault triples the target at once while the feed runs steadily.
    faults = [{"kind": "hard_bone", "phase": "milling", "at_s": 0.0, "magnitude": 3.0}]
    rig = make_rig(scenario=scenario(cutting=QUIET_CUTTING, spindle=INSTANT_SPINDLE, faults=faults))
    feed_run(rig, 0.1, FEED_START_S + 3.0)
    f0 = rig.world.truth().feed_force_n
    assert f0 == pytest.approx(-5.012, abs=0.02)
    t_on = rig.world.t_s
    rig.world.enter_phase("milling", t_on)
    tau_s = 0.15
    feed_run_continue(rig, 0.1, tau_s)
    # F(τ) = F0 + (3F0 − F0)(1 − e^(−1)) = F0 · (1 + 2 · 0.632) = 2.264 F0
    assert rig.world.truth().feed_force_n == pytest.approx(f0 * (1 + 2 * (1 - math.exp(-1))), rel=0.01)


def feed_run_continue(rig: Rig, v_mm_s: float, duration_s: float) -> None:
    t_start = rig.world.t_s
    s_start = rig.world.truth().path_position_mm

    def tick(t: float) -> None:
        rig.spin()
        rig.move(s_start + v_mm_s * (t - t_start), RISE_TO_MM, v_s_mm_s=v_mm_s)

    rig.run(duration_s, tick)


def test_stall_spring_when_the_spindle_stops_while_feeding() -> None:
    # Beyond the burr hole's edge zone (0.5 mm), where the bone is uncut.
    rig = make_rig(scenario=scenario(cutting=QUIET_CUTTING, spindle=INSTANT_SPINDLE), start_s_mm=1.0)
    feed_run(rig, 0.1, FEED_START_S + 2.0, start_s_mm=1.0)
    s_stop = rig.world.truth().path_position_mm
    t_stop = rig.world.t_s

    def tick(t: float) -> None:
        rig.cutter.stop()  # spin-down 0 s: the burr stops at the next step
        rig.move(s_stop + 0.1 * (t - t_stop), RISE_TO_MM, v_s_mm_s=0.1)

    rig.run(1.0, tick)
    truth = rig.world.truth()
    assert truth.spindle_speed_rpm == 0.0
    extra_mm = truth.path_position_mm - s_stop
    assert extra_mm == pytest.approx(0.1, abs=0.002)
    # −200 N/mm · 0.1 mm = −20 N; the cutting force has decayed by e^(−1/0.15) to about −0.006 N.
    assert truth.feed_force_n == pytest.approx(-20.0, abs=0.5)
    assert truth.milled_mm == pytest.approx(s_stop, abs=0.001)


def test_no_feed_force_past_the_path_end() -> None:
    rig = make_rig(
        scenario=scenario(cutting=QUIET_CUTTING, spindle=INSTANT_SPINDLE),
        start_s_mm=5.7,
        start_height_mm=-0.3,
    )
    feed_run(rig, 0.2, FEED_START_S + 1.0, start_s_mm=5.7)
    truth = rig.world.truth()
    assert 5.7 < truth.path_position_mm < 6.0
    assert truth.feed_force_n < -5.0 and truth.sheath_engaged
    feed_run_continue(rig, 0.2, 1.5)  # to about 6.2 mm: past the end
    truth = rig.world.truth()
    assert truth.path_position_mm > 6.1
    assert truth.feed_force_n == 0.0
    assert not truth.sheath_engaged
    assert truth.vertical_force_n == 0.0  # the sheath came free in the end hole
    assert truth.milled_mm == 6.0


def test_no_feed_force_in_the_air_over_the_path() -> None:
    """A cutter at speed moving along the path above the skull (never under it, so not engaged) cuts
    nothing: no cutting force, no stall spring, however much uncut bone lies below it."""
    rig = make_rig(
        scenario=scenario(cutting=QUIET_CUTTING, spindle=INSTANT_SPINDLE),
        start_s_mm=START_S_MM,
        start_height_mm=10.0,  # the dog skull's top is 5.5 mm above its lower surface
    )
    rig.world.enter_phase("engagement", rig.world.t_s)
    v_mm_s = 0.2

    def tick(t: float) -> None:
        rig.spin()
        rig.move(START_S_MM + v_mm_s * t, 10.0, v_s_mm_s=v_mm_s)

    rig.run(5.0, tick)
    truth = rig.world.truth()
    assert truth.spindle_speed_rpm > 0.0
    assert truth.path_position_mm == pytest.approx(START_S_MM + 1.0, abs=0.01)
    assert not truth.sheath_engaged
    assert truth.feed_force_n == 0.0 and truth.vertical_force_n == 0.0
    assert truth.milled_mm == 0.0


def sheath_at(height_mm: float, *, sheath: dict[str, object] | None = None) -> Rig:
    rig = make_rig(scenario=scenario(sheath=sheath or {}), start_s_mm=2.0, start_height_mm=-0.3)
    rig.run(1.0, lambda t: rig.move(2.0, height_mm))
    return rig


@pytest.mark.parametrize(
    ("height_mm", "expected_n"),
    [
        (0.75, 0.75 * 3.5),  # between the table's rows: k = 2 + 3 · 0.75 / 1.5 = 3.5 N/mm
        (1.5, 7.5),  # at its last row: 5 N/mm
        (2.0, 10.0),  # beyond its end: k stays 5 N/mm
        (-1.0, -2.0),  # below the lower surface: the dura, 2 N/mm
    ],
)
def test_vertical_force_at_deformations(height_mm: float, expected_n: float) -> None:
    truth = sheath_at(height_mm).world.truth()
    assert truth.deformation_mm == pytest.approx(height_mm, abs=1e-3)
    assert truth.vertical_force_n == pytest.approx(expected_n, abs=0.01)
    assert truth.dura_contact is (height_mm < 0)


def test_vertical_force_in_a_three_row_table_interior() -> None:
    sheath = {"stiffness_n_per_mm": [[0.0, 2.0], [1.0, 4.0], [2.0, 5.0]]}
    # z = 1.5: k = 4 + 0.5 · 1 = 4.5 N/mm → 6.75 N
    truth = sheath_at(1.5, sheath=sheath).world.truth()
    assert truth.vertical_force_n == pytest.approx(6.75, abs=0.01)


def test_collision_when_descending_onto_uncut_bone() -> None:
    # Start 1 mm above the 5.5 mm bone at s = 3 mm, not engaged, and go down to 0.1 mm into it.
    rig = make_rig(start_s_mm=3.0, start_height_mm=6.5)
    rig.run(1.0, lambda t: rig.move(3.0, 5.4))
    truth = rig.world.truth()
    assert not truth.sheath_engaged
    assert truth.vertical_force_n == pytest.approx(200.0 * 0.1, abs=0.3)


def test_a_sideways_move_out_of_the_edge_zone_meets_the_wall() -> None:
    """Envelope seed 1060's insertion: the cutter passes down through the bone's height in the burr
    hole's edge zone, then drifts out of it below the top. The wall pushes back along the feed
    (200 N/mm, the stall spring's stiffness), nothing pushes up; before, the top pushed up with
    200 N/mm · (5.5 − 1.2) mm = 860 N and the F/T read overrange."""
    rig = make_rig(start_s_mm=0.3, start_height_mm=6.5)
    rig.run(1.0, lambda t: rig.move(0.3, 1.2))
    assert rig.world.truth().vertical_force_n == 0.0
    rig.run(1.0, lambda t: rig.move(0.505, 1.2))
    truth = rig.world.truth()
    assert not truth.sheath_engaged
    assert truth.vertical_force_n == 0.0
    assert truth.feed_force_n == pytest.approx(-200.0 * (truth.path_position_mm - 0.5), abs=1e-6)
    assert truth.feed_force_n == pytest.approx(-1.0, abs=0.1)


def test_no_collision_over_the_burr_hole() -> None:
    rig = make_rig(start_s_mm=-2.0, start_height_mm=6.5)
    rig.run(1.0, lambda t: rig.move(-2.0, 2.0))
    assert rig.world.truth().vertical_force_n == 0.0
    rig.run(1.0, lambda t: rig.move(-2.0, -1.0))
    # Below the surface height, the dura under the hole: 2 N/mm · −1 mm.
    assert rig.world.truth().vertical_force_n == pytest.approx(-2.0, abs=0.01)
    assert not rig.world.truth().sheath_engaged


@pytest.mark.parametrize("dt_s", [0.0, -0.005, math.nan, math.inf])
def test_a_world_step_must_be_positive_and_finite(dt_s: float) -> None:
    rig = make_rig()
    with pytest.raises(ValueError, match="a world step must be positive and finite"):
        rig.world.step(dt_s)
    assert rig.world.t_s == 0.0
