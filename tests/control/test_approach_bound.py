"""Why milling starts with an approach at v_a = 0.18·V_ref, and the ramp from the bone contact.

At the start of milling the cutter may stand in air before the cut face (the burr hole's registration
and the arm's calibration). A ramp timed from the phase's start then finishes in air while the MFAC
integrates the set-point, and the wound-up feed meets the face fast: the force overshoots. The approach
(``cranifsm.control.feed_physics``) feeds at v_a without running the feed loop until the measured force
shows contact (``cranifsm.procedure.bone_contact``), then starts the cut (``HybridController.start_cut``:
the ramp from the contact's force, the MFAC from v_a). v_a is the fastest approach whose force build-up
the loop can catch within the start's budget on the hardest bone it is made for:
F_c + F*_a·D/τ ≤ 1.05·|F_d| with F*_a = c_max·|F_d|·(v_a/V_ref)^a.

These tests run the shipped controller on the world's own feed laws (``feedplant``: the cutting law and
its lag, the arm's lag, the sensor's latency and resolution, the loop's command delay, the sheath's
drag), at the slowest arm of the lab envelope and, for the catch itself, its latest sensor (the D the
bound assumes), over each profile's thickness range, in plain bone and in bone twice as hard, with and
without a gap of air.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from feedplant import TICK_S, VERTICAL_N, FeedPlant

from cranifsm.control import feed_physics
from cranifsm.control.base import ForceSetpoints
from cranifsm.control.hybrid import HybridController, HybridSettings
from cranifsm.procedure.bone_contact import SHEATH_FRICTION_MAX, BoneContact
from cranifsm.profiles import load_animal_profile
from drivers.world import ArmParams, CuttingParams, SensorParams

REPO = Path(__file__).resolve().parents[2]
START_S = 3.0
PEAK_LIMIT = 1.10
THICKNESS_RANGE_MM = {"dog": (4.0, 7.0), "goat": (6.0, 20.0)}
HARDNESS = (1.0, 2.0)
CONDITIONS = [(species, vref) for species in ("dog", "goat") for vref in (0.1, 0.2)]
SLOW_ARM = ArmParams(time_constant_s=0.05)
LATE_SENSOR = SensorParams(latency_ticks=3)
NOMINAL_SENSOR = SensorParams()
GAP_MM = 0.3
"""The registration's largest offset (the lab envelope's ±0.3 mm)."""
DRAG_N = SHEATH_FRICTION_MAX * VERTICAL_N
CATCH_S = 4.0 * feed_physics.CUT_LAG_S
"""The contact's build-up is over after four of the cut's lags (98 % of a step)."""
TARE_NOISE_N = 0.027
"""The nominal sensor's noise at rest as the tare measures it (0.02 N and the 1/16 N quantisation)."""


def setup(species: str, vref_mm_s: float, **override: object) -> tuple[HybridSettings, ForceSetpoints]:
    profile = load_animal_profile(REPO / "profiles" / f"{species}.toml")
    assert tuple(profile.skull.thickness_range_mm) == THICKNESS_RANGE_MM[species]
    settings = HybridSettings.model_validate(profile.controller.hybrid).model_copy(update=override)
    desired = profile.forces.feed_desired_for(vref_mm_s)
    return settings, ForceSetpoints(profile.forces.vertical_desired_n, desired, vref_mm_s)


def plant(
    thickness_mm: float, hardness: float, gap_mm: float, sensor: SensorParams = LATE_SENSOR
) -> FeedPlant:
    return FeedPlant(
        ((0.0, thickness_mm), (6.0, thickness_mm)),
        ((0.0, 6.0, hardness),),
        face_mm=gap_mm,
        drag_n=DRAG_N,
        arm=SLOW_ARM,
        sensor=sensor,
    )


def approach_and_mill(
    p: FeedPlant, controller: HybridController, approach_mm_s: float, duration_s: float
) -> tuple[np.ndarray, float | None]:
    """The milling phase's start as ``procedure.phases.milling`` runs it: the approach at
    ``approach_mm_s`` until the contact test fires, then the cut. Returns the true |feed force| per tick
    and the contact's time (None if the approach never met bone)."""
    contact = BoneContact()
    contact.reset(0.0, TARE_NOISE_N)
    contact_s: float | None = None
    force: list[float] = []
    t = 0.0
    while t < duration_s:
        measured = p.measure()
        if contact_s is None and contact.update(t, -measured, VERTICAL_N):
            contact_s = t
            controller.start_cut(t, approach_mm_s, -measured)
        if contact_s is None:
            command = approach_mm_s
        else:
            command = controller.mill(t, measured, VERTICAL_N).feed_velocity_mm_s
        p.step(command)
        t += TICK_S
        force.append(-p.force_n)
        if contact_s is not None and t >= contact_s + START_S:
            break
    return np.array(force), contact_s


def worst_start_peak(
    species: str,
    vref_mm_s: float,
    gap_mm: float,
    approach_mm_s: float,
    sensor: SensorParams = NOMINAL_SENSOR,
    catch_only: bool = False,
    **override: object,
) -> float:
    """max over thickness ends × HARDNESS of the true |F_feed| from the milling start to 3 s after the
    contact (the summary's ``peak_initial_n``), or only to ``CATCH_S`` after it, over |F_d|."""
    settings, setpoints = setup(species, vref_mm_s, **override)
    worst = 0.0
    for thickness in THICKNESS_RANGE_MM[species]:
        for hardness in HARDNESS:
            p = plant(thickness, hardness, gap_mm, sensor)
            controller = HybridController(settings, setpoints, TICK_S)
            force, contact_s = approach_and_mill(p, controller, approach_mm_s, 60.0)
            assert contact_s is not None, (thickness, hardness)
            if catch_only:
                force = force[: round((contact_s + CATCH_S) / TICK_S)]
            worst = max(worst, float(np.max(force)) / setpoints.feed_magnitude_n)
    return worst


def test_the_approach_speed_is_the_catch_bound() -> None:
    # v_a = V_ref·[(1 + 0.05 − 0.25)·τ/(D·c_max)]^(1/a), τ = 0.15 s, D = 0.075 s, c_max = 10^0.8.
    c_max = 10.0**0.8
    expected = 0.2 * ((1.05 - 0.25) * 0.15 / (0.075 * c_max)) ** (1.0 / 0.8)
    assert feed_physics.approach_velocity_mm_s(0.2, 0.8) == pytest.approx(expected, rel=1e-12)
    assert feed_physics.approach_velocity_mm_s(0.2, 0.8) == pytest.approx(0.036, abs=5e-4)
    # Faster than the controller's own start V̂ = 0.1·V_ref, slower than V_ref.
    assert 0.1 * 0.2 < feed_physics.approach_velocity_mm_s(0.2, 0.8) < 0.2
    assert CuttingParams().time_constant_s == feed_physics.CUT_LAG_S
    # D: 3 samples of latency, 2 ticks of pipeline, the slowest arm's lag.
    dead_time_s = (LATE_SENSOR.latency_ticks + 2) * TICK_S + SLOW_ARM.time_constant_s
    assert dead_time_s == pytest.approx(feed_physics.APPROACH_DEAD_TIME_S)


@pytest.mark.parametrize("bad", [0.0, -0.1, float("nan")])
def test_the_approach_speed_needs_a_positive_vref(bad: float) -> None:
    with pytest.raises(ValueError):
        feed_physics.approach_velocity_mm_s(bad, 0.8)


@pytest.mark.parametrize(("species", "vref_mm_s"), CONDITIONS)
@pytest.mark.parametrize("gap_mm", [0.0, GAP_MM])
def test_the_approach_and_the_contact_ramp_stay_within_110_percent(
    species: str, vref_mm_s: float, gap_mm: float
) -> None:
    # The slowest arm, the nominal sensor (one sample of latency): over the whole start window.
    v_a = feed_physics.approach_velocity_mm_s(vref_mm_s, 0.8)
    assert worst_start_peak(species, vref_mm_s, gap_mm, v_a) <= PEAK_LIMIT


@pytest.mark.parametrize(("species", "vref_mm_s"), CONDITIONS)
def test_the_loop_catches_the_contact_within_the_budget_at_the_longest_dead_time(
    species: str, vref_mm_s: float
) -> None:
    # The slowest arm and the latest sensor, D of the bound: over the contact's build-up the force stays
    # within 1 + START_OVERSHOOT_FRACTION of |F_d|. (Later, a 3-sample latency makes the feed loop
    # itself ring on the hardest bone, ±12 % from about 1 s after contact on the 20 mm goat skull twice as
    # hard at 0.1 mm/s, and on after the start: the loop's phase margin against the latency, issue 15
    # point 5, not the start.)
    v_a = feed_physics.approach_velocity_mm_s(vref_mm_s, 0.8)
    peak = worst_start_peak(species, vref_mm_s, GAP_MM, v_a, LATE_SENSOR, catch_only=True)
    assert peak <= 1.0 + feed_physics.START_OVERSHOOT_FRACTION


def mill_from_the_first_tick(controller: HybridController, p: FeedPlant, duration_s: float) -> list[float]:
    """Mill ``p`` for ``duration_s`` with no approach before (the cut starts at the first milling tick):
    the true feed force magnitude (N) after each tick."""
    force = []
    t = 0.0
    while t < duration_s:
        p.step(controller.mill(t, p.measure(), VERTICAL_N).feed_velocity_mm_s)
        t += TICK_S
        force.append(-p.force_n)
    return force


@pytest.mark.parametrize("follows_force", [False, True])
def test_a_ramp_timed_from_the_phase_start_overshoots_across_a_gap(follows_force: bool) -> None:
    # The start before the approach: the ramp and the MFAC run from the first milling tick and finish
    # in the 0.3 mm of air; the wound-up feed meets the face fast. Unless the controller itself holds
    # the feed at the approach's speed while no force says bone (``start_follows_force``,
    # ``feed_physics.start_velocity_cap_mm_s``): then the ramp is timed from the face.
    settings, setpoints = setup("goat", 0.2)
    settings = settings.model_copy(update={"start_follows_force": follows_force})
    p = plant(10.0, 1.0, GAP_MM, SensorParams())
    force = mill_from_the_first_tick(HybridController(settings, setpoints, TICK_S), p, 8.0)
    peak = max(force) / setpoints.feed_magnitude_n
    assert (peak <= PEAK_LIMIT) if follows_force else (peak > PEAK_LIMIT)


def test_an_approach_four_times_faster_overshoots() -> None:
    # The bound is conservative but not by much: at 4·v_a goat at 0.2 mm/s overshoots (its hardest skull
    # here, 20 mm twice as hard, is c = 4 against the bound's c_max = 6.3, and the loop does more than
    # hold after D: it slows the feed as soon as the force passes the ramp). The bound is the plain
    # loop's; the feed predictor's loop (control.feed_predictor, the default) answers the contact before
    # the arm's lag and the sensor's latency show it, and holds even 4·v_a within the limit (1.04).
    v_a = feed_physics.approach_velocity_mm_s(0.2, 0.8)
    assert worst_start_peak("goat", 0.2, GAP_MM, 4.0 * v_a, feed_predictor=False) > PEAK_LIMIT
    assert worst_start_peak("goat", 0.2, GAP_MM, 4.0 * v_a) <= PEAK_LIMIT


def test_the_softest_skull_is_met_at_the_approach_speed() -> None:
    # A 4 mm dog skull at 0.1 mm/s, the sheath dragging at the most: the cut at v_a (≈ 0.9 N) still shows.
    settings, setpoints = setup("dog", 0.1)
    p = plant(4.0, 1.0, GAP_MM, SensorParams())
    v_a = feed_physics.approach_velocity_mm_s(0.1, 0.8)
    _, contact_s = approach_and_mill(p, HybridController(settings, setpoints, TICK_S), v_a, 60.0)
    assert contact_s is not None
    # Met within the gap's travel plus the cut's rise, not by noise before the face.
    assert GAP_MM / v_a < contact_s < GAP_MM / v_a + 1.0


def test_a_cut_started_at_contact_continues_the_approachs_feed() -> None:
    settings, setpoints = setup("goat", 0.2)
    controller = HybridController(settings, setpoints, TICK_S)
    controller.start_cut(4.0, 0.036, 2.5)
    out = controller.mill(4.0, -2.5, VERTICAL_N)  # on the ramp's start: no error, the feed unchanged
    assert out.feed_velocity_mm_s == pytest.approx(0.036, rel=1e-12)
    later = controller.mill(4.0 + 0.5, -2.5, VERTICAL_N)  # the ramp has risen: feed faster
    assert later.feed_velocity_mm_s > 0.036


@pytest.mark.parametrize("released_by_bone", [True, False])
def test_bone_that_resists_below_the_set_point_ends_the_start(
    released_by_bone: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    # The thinnest goat skull at 0.1 mm/s, its cut started at the first milling tick with no gap: the
    # force at the approach's speed is bone's (well above the sheath's drag), below the set-point. The
    # start is over then (``feed_physics.start_released``); with the set-point as the only way out the
    # start cap reset the MFAC to v_a tick after tick while the cut's lag held the force back, and the
    # feed stayed near half its set-point (envelope seed 1037: 2.5-5 N of 10 N for 28 s).
    if not released_by_bone:
        monkeypatch.setattr(feed_physics, "start_released", lambda m_n, d_n, _: m_n >= d_n)
    # The old rule's trap is the plain loop's (the feed predictor's loop, the default, climbs out of it).
    settings, setpoints = setup("goat", 0.1, feed_predictor=released_by_bone)
    p = plant(6.0, 1.0, 0.0, SensorParams())
    force = mill_from_the_first_tick(HybridController(settings, setpoints, TICK_S), p, 20.0)
    held = float(np.mean(force[-int(2.0 / TICK_S) :])) / setpoints.feed_magnitude_n
    if released_by_bone:
        assert abs(held - 1.0) < 0.05 and max(force) / setpoints.feed_magnitude_n <= PEAK_LIMIT
    else:
        assert held < 0.6
