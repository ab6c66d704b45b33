"""The less kind world (issue 15 point 1): each coupling and error on its own, against the exact world
with the same seed and the same tool motion, so the difference is the coupling alone."""

from __future__ import annotations

import math

import numpy as np
import pytest
from simrig import (
    ARM_MODEL,
    DOG_SKULL,
    IDEAL_SENSOR,
    QUIET_CUTTING,
    Rig,
    home_tip_m,
    make_rig,
    scenario,
)
from test_sim_world_physics import FEED_START_S, INSTANT_SPINDLE, feed_run

from drivers.dh import tool_pose
from drivers.sim.calibration import Calibration, calibrate, registration_pose
from drivers.sim.physics import SLIDING_VELOCITY_MM_S, sheath_drag_n
from drivers.world import Scenario

STEADY_S = FEED_START_S + 3.0
"""Engaged at +0.5 mm and fed at 0.1 mm/s for 3 s: 20 cutting time constants, steady."""


def _steady(**sections: object) -> Rig:
    base = {"cutting": dict(QUIET_CUTTING), "spindle": INSTANT_SPINDLE, "sensor": IDEAL_SENSOR}
    for name, keys in sections.items():
        base[name] = {**base.get(name, {}), **keys}  # type: ignore[dict-item]
    rig = make_rig(skull=DOG_SKULL, scenario=scenario(**base))
    feed_run(rig, 0.1, STEADY_S)
    return rig


def test_the_default_world_is_not_the_exact_one() -> None:
    s = Scenario()
    assert s.cutting.vertical_fraction > 0.0 and s.cutting.lateral_fraction != 0.0
    assert s.sheath.friction > 0.0
    assert s.arm.calibration_error_mm > 0.0 and s.arm.calibration_error_deg > 0.0
    assert any(s.registration.entry_offset_mm)


def test_the_cutting_force_pushes_on_the_vertical_axis_by_its_fraction() -> None:
    exact, coupled = _steady(), _steady(cutting={"vertical_fraction": 0.2})
    f, v0, v1 = (
        exact.world.truth().feed_force_n,
        exact.world.truth().vertical_force_n,
        coupled.world.truth().vertical_force_n,
    )
    assert f == pytest.approx(-5.012, abs=0.02)
    # The truth is the sheath's contact (the controlled quantity): the cut's component does not move it.
    assert v1 == pytest.approx(v0, abs=1e-12) and v0 == pytest.approx(1.5, abs=0.01)
    # The sensor reads it on top (ideal sensor: only its constant offsets differ, and they are the seed's).
    s0, s1 = exact.sensor.read(), coupled.sensor.read()
    assert s0 is not None and s1 is not None
    assert s1.fz_n - s0.fz_n == pytest.approx(0.2 * abs(f), abs=1e-6)


def test_the_cutting_force_pushes_sideways_by_its_fraction() -> None:
    exact, coupled = _steady(), _steady(cutting={"lateral_fraction": -0.1})
    f = exact.world.truth().feed_force_n
    s0, s1 = exact.sensor.read(), coupled.sensor.read()
    assert s0 is not None and s1 is not None
    assert s1.fy_n - s0.fy_n == pytest.approx(-0.1 * abs(f), abs=1e-6)
    assert s1.fx_n == s0.fx_n and s1.fz_n == s0.fz_n
    estimate0, estimate1 = exact.world.wrench_estimate, coupled.world.wrench_estimate
    assert estimate0 is not None and estimate1 is not None
    assert estimate1.force_n[1] - estimate0.force_n[1] == pytest.approx(-0.1 * abs(f), abs=1e-9)


def test_the_sheath_drags_against_the_feed_by_friction_times_its_contact_force() -> None:
    exact, rubbing = _steady(), _steady(sheath={"friction": 0.3})
    t0, t1 = exact.world.truth(), rubbing.world.truth()
    assert t0.vertical_force_n == pytest.approx(1.5, abs=0.01)  # the sheath at +0.5 mm
    assert t1.feed_force_n - t0.feed_force_n == pytest.approx(-0.3 * t0.vertical_force_n, rel=1e-6)


def test_the_drag_is_regularised_at_rest_and_follows_the_sliding_direction() -> None:
    assert sheath_drag_n(0.2, 2.0, 0.0) == 0.0
    assert sheath_drag_n(0.2, 2.0, SLIDING_VELOCITY_MM_S / 2) == pytest.approx(-0.2)
    assert sheath_drag_n(0.2, -3.0, 1.0) == pytest.approx(-0.6)  # on the dura: |contact|
    assert sheath_drag_n(0.2, 2.0, -1.0) == pytest.approx(0.4)  # sliding back: the drag pulls forward


def test_the_registration_offset_moves_the_whole_skull() -> None:
    offset = (0.2, -0.1, 0.15)
    exact = make_rig(start_s_mm=1.0, start_height_mm=2.0)
    moved = make_rig(
        start_s_mm=1.0, start_height_mm=2.0, scenario=scenario(registration={"entry_offset_mm": list(offset)})
    )
    t0, t1 = exact.world.truth(), moved.world.truth()
    assert t1.path_position_mm - t0.path_position_mm == pytest.approx(-offset[0], abs=1e-9)
    assert t1.lateral_offset_mm - t0.lateral_offset_mm == pytest.approx(-offset[1], abs=1e-9)
    assert t1.deformation_mm - t0.deformation_mm == pytest.approx(-offset[2], abs=1e-9)


def _calibration(error_mm: float, error_deg: float, seed: int = 5) -> Calibration:
    return calibrate(
        ARM_MODEL, error_mm, error_deg, np.random.default_rng(seed), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)
    )


def test_no_calibration_error_is_the_profile_exactly() -> None:
    c = _calibration(0.0, 0.0)
    assert c.exact and c.model is ARM_MODEL and c.sensor_rotation is None


def test_a_calibrated_world_agrees_at_home_and_differs_away_from_it() -> None:
    c = _calibration(0.3, 0.1)
    assert c == _calibration(0.3, 0.1)  # seeded
    assert c != _calibration(0.3, 0.1, seed=6)
    home = np.asarray(ARM_MODEL.home_rad)
    world_home = tool_pose(c.model, home)[:3, 3] + np.asarray(c.tip_offset_m)
    assert np.allclose(world_home, tool_pose(ARM_MODEL, home)[:3, 3], atol=1e-12)
    # Uncalibrated the tool would be ~1-2 mm off (a real arm's absolute accuracy); the offset takes it.
    assert 0.3e-3 < np.linalg.norm(c.tip_offset_m) < 10e-3
    # 0.2 rad of the second joint (~0.1 m of tool travel): off by tenths of a millimetre, not more.
    q = home.copy()
    q[1] += 0.2
    error_m = tool_pose(c.model, q)[:3, 3] + np.asarray(c.tip_offset_m) - tool_pose(ARM_MODEL, q)[:3, 3]
    assert 1e-6 < np.linalg.norm(error_m) < 2e-3


def test_the_tilted_sensor_reports_a_rotated_force() -> None:
    c = _calibration(0.0, 0.2)
    assert c.sensor_rotation is not None
    r = np.array(c.sensor_rotation)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-12) and np.linalg.det(r) == pytest.approx(1.0)
    angle_deg = math.degrees(math.acos(min(1.0, (np.trace(r) - 1.0) / 2.0)))
    assert 0.01 < angle_deg < 2.0  # seven joints and a tool of 0.2° each


def test_the_world_uses_its_calibration_for_the_tool_and_the_sensor() -> None:
    rig = make_rig(
        start_s_mm=1.0,
        start_height_mm=2.0,
        scenario=scenario(arm={"calibration_error_mm": 0.4, "calibration_error_deg": 0.1}),
    )
    world = rig.world
    assert not world.calibration.exact
    # Registered at the burr hole (the entry point, 1 mm along the feed and 2 mm below the tool at home):
    # at home, 2.2 mm from there, the tool is off by what the errors change over 2.2 mm, micrometres.
    assert world.truth().path_position_mm == pytest.approx(1.0, abs=0.01)
    assert np.allclose(world._tool_m, home_tip_m(), atol=1e-5)


def test_on_the_dura_the_truth_is_never_kinder_than_the_dura_load() -> None:
    # Pressed 1 mm onto the dura while a strong cutting component pulls the vertical force up.
    rig = make_rig(
        skull=DOG_SKULL,
        scenario=scenario(cutting={**QUIET_CUTTING, "vertical_fraction": 1.0}, spindle=INSTANT_SPINDLE),
    )
    rig.world.enter_phase("engagement", 0.0)

    def tick(t: float) -> None:
        rig.spin()
        if t < FEED_START_S:
            rig.move(0.2, -1.0)
        else:
            rig.move(0.2 + 0.1 * (t - FEED_START_S), -1.0, v_s_mm_s=0.1)

    rig.run(STEADY_S, tick)
    truth = rig.world.truth()
    assert truth.dura_contact and truth.dura_force_n == pytest.approx(-2.0, abs=0.02)
    assert truth.feed_force_n < -4.0  # cutting, so the component (+|F|) would lift the total above 0
    assert truth.vertical_force_n == truth.dura_force_n


ENTRY_POINT_M = (0.600, 0.0, 0.150)
"""sim.toml's burr hole, 0.107 m from the tool at home."""


def test_a_world_registered_at_the_burr_hole_agrees_there_whatever_its_errors() -> None:
    """Envelope seed 1183's arm (std 0.415 mm and 0.198°, its first two joints' zeros off by 0.82° and 0.68°,
    4.1 and 3.4 σ). Registered at home it put the cutter 1.06 mm along the feed from the plan at the burr
    hole, past the 0.9 mm the insertion is sized for (``insertion_contact`` in all four conditions). A lab
    registers the hole with the arm itself, where the error is the same for the plan and the cut:
    registered there, the world's tool is where the profile says at the registration pose, and 0.4 mm
    inside the hole at the insertion depth (the insertion point) it is off by what the errors change over
    that half millimetre: each of its nine angle errors (seven joints, the tool's two tilts), none above
    0.82°, turns that displacement by at most its angle (first order; the link errors move it by their
    size times the joints' 0.001 rad, a fraction of a micrometre)."""
    draw = lambda: np.random.default_rng(1183).spawn(5)[4]  # noqa: E731 (the world's calibration stream)
    axes = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    at_home = calibrate(ARM_MODEL, 0.415, 0.198, draw(), *axes)
    at_hole = calibrate(ARM_MODEL, 0.415, 0.198, draw(), *axes, registered_at_m=ENTRY_POINT_M)
    assert at_home.model == at_hole.model and at_home.sensor_rotation == at_hole.sensor_rotation
    q_hole = registration_pose(ARM_MODEL, ENTRY_POINT_M)
    nominal = tool_pose(ARM_MODEL, q_hole)
    assert np.allclose(nominal[:3, 3], ENTRY_POINT_M, atol=1e-9)
    home_rotation = tool_pose(ARM_MODEL, np.asarray(ARM_MODEL.home_rad))[:3, :3]
    assert np.allclose(nominal[:3, :3], home_rotation, atol=1e-9)

    def error_mm(c: Calibration, point_m: tuple[float, float, float]) -> np.ndarray:
        q = registration_pose(ARM_MODEL, point_m)
        return (tool_pose(c.model, q)[:3, 3] + np.asarray(c.tip_offset_m) - np.asarray(point_m)) * 1e3

    assert error_mm(at_home, ENTRY_POINT_M)[0] > 0.9  # the fault's premise
    assert np.allclose(error_mm(at_hole, ENTRY_POINT_M), 0.0, atol=1e-6)
    insertion_m = (ENTRY_POINT_M[0] - 0.4e-3, ENTRY_POINT_M[1], ENTRY_POINT_M[2] - 0.3e-3)
    displacement_mm = 1e3 * math.dist(insertion_m, ENTRY_POINT_M)
    assert np.linalg.norm(error_mm(at_hole, insertion_m)) < displacement_mm * 9 * math.radians(0.82)
