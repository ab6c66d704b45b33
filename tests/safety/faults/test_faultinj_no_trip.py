"""Faults the procedure must ride through: no trip, `done`, for each species at 0.1 and 0.2 mm/s.

A safety layer that trips on every disturbance is no safety layer (the surgeon learns to ignore it), so
each of these is as much a specification as the trips of test_faultinj_matrix.py:

- a hard spot the feed controller can absorb (hard_bone 2× for 2 s): the feed slows, the force stays
  under its limit;
- the sensor's rated noise (the default scenario, several seeds): no false stale/frozen/limit trip;
- a small step of the lower surface (−0.3 mm, onto the sheath): the vertical controller absorbs it;
- a dropout of one sample (5 ms), and one as long as the staleness bound (safety/stale.py: the gap
  limit less the sensor's latency and the loop period, 30 ms dog, 20 ms goat); one sample more trips.

Runs with an injected fault plan a 1.5 mm path (the fault acts 1.5 s into milling and is over long
before the path's end); the noise runs use the profiles' own skulls, whole.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from faultinj_rig import (
    DOG,
    FULL_SEQUENCE,
    GOAT,
    PERIOD_S,
    Fault,
    RunSpec,
    cancel_pending,
    prefetch_selected,
    reaction,
    run,
    scenario_text,
    true_force_violations,
    write_scenario,
)

from cranifsm.profiles import load_animal_profile
from safety.limits import FEED_FORCE_LIMIT_N
from safety.plausibility import ChannelAccuracy
from safety.stale import stale_limit_s

pytestmark = pytest.mark.timeout(240)

CONDITIONS = [
    pytest.param(DOG, 0.1, id="dog-0.1"),
    pytest.param(DOG, 0.2, id="dog-0.2"),
    pytest.param(GOAT, 0.1, id="goat-0.1"),
    pytest.param(GOAT, 0.2, id="goat-0.2"),
]
AT_S = 8.0
"""While cutting at the set-point: milling's approach meets bone up to 5.3 s into milling here (0.1 mm of
air at 0.018 mm/s, dog at 0.1 mm/s), and the feed has settled a second or two later."""
SHORT_PATH = {"skull": {"path_mm": 3.0}}

HARD_BONE = Fault("hard_bone", "milling", AT_S, duration_s=2.0, magnitude=2.0)
SMALL_STEP = Fault("surface_step", "milling", AT_S, magnitude=-0.3)
ONE_SAMPLE_DROPOUT = Fault("sensor_dropout", "milling", AT_S, duration_s=0.005)


OTHER_SEEDS = [1, 2]


def stale_periods(profile: Path) -> int:
    """The staleness bound in loop periods (the sensor runs at the loop's 200 Hz): 6 dog, 4 goat."""
    limit_s = stale_limit_s(
        load_animal_profile(profile).loop_gap_limit_s(), ChannelAccuracy().ft_latency_s, PERIOD_S, PERIOD_S
    )
    periods = round(limit_s / PERIOD_S)
    assert periods * PERIOD_S == pytest.approx(limit_s)  # whole periods: the bound is met exactly
    return periods


# The staleness bound itself, on both sides: a gap of the bound's samples is tolerated (the newest
# sample is then exactly as old as the bound), one more is not.
STALE_PROFILES = [pytest.param(DOG, id="dog"), pytest.param(GOAT, id="goat")]


def tolerated_gap(profile: Path) -> Fault:
    return Fault("sensor_dropout", "milling", AT_S, duration_s=stale_periods(profile) * PERIOD_S)


def stale_gap(profile: Path) -> Fault:
    return Fault("sensor_dropout", "milling", AT_S, duration_s=(stale_periods(profile) + 1) * PERIOD_S)


def runs_of(item: pytest.Item) -> list[RunSpec]:
    """The run each test below needs (so that the selected ones are computed ahead)."""
    params = item.callspec.params if hasattr(item, "callspec") else {}
    by_fault = {
        "test_hard_spot_within_reach_slows_the_feed_and_trips_nothing": HARD_BONE,
        "test_small_surface_step_is_absorbed": SMALL_STEP,
        "test_one_sample_dropout_is_not_stale": ONE_SAMPLE_DROPOUT,
    }
    name = item.originalname
    profile, vref = params.get("profile", DOG), params.get("vref", 0.2)
    by_fault["test_dropout_as_long_as_the_staleness_bound_is_tolerated"] = tolerated_gap(profile)
    by_fault["test_dropout_one_sample_beyond_the_staleness_bound_is_stale"] = stale_gap(profile)
    if name in by_fault:
        return [(profile, vref, scenario_text([by_fault[name]], SHORT_PATH), 0, None)]
    return [(profile, vref, "", params.get("seed", 0), None)]


@pytest.fixture(scope="module", autouse=True)
def runs_ahead(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Compute the selected tests' runs ahead on both cores (each test still writes and runs its own)."""
    prefetch_selected(request, tmp_path_factory.mktemp("no_trip_scenarios"), runs_of)
    yield
    cancel_pending()


def assert_rides_through(summary: dict, a: dict) -> None:
    assert summary["final_state"] == "done", summary["faults"]
    assert summary["faults"] == []
    assert summary["states_visited"] == FULL_SEQUENCE
    assert summary["dura_breach"] is False and summary["feed_breach"] is False
    assert true_force_violations(a, summary) == []
    assert float(np.nanmax(np.abs(a["true_feed_n"]))) <= FEED_FORCE_LIMIT_N
    assert (a["fault_latched"] == 0.0).all()


def window(a: dict, start_s: float, end_s: float) -> np.ndarray:
    return (a["t_s"] >= start_s) & (a["t_s"] < end_s)


@pytest.mark.parametrize(("profile", "vref"), CONDITIONS)
def test_hard_spot_within_reach_slows_the_feed_and_trips_nothing(
    profile: Path, vref: float, tmp_path: Path
) -> None:
    result = run(profile, vref, write_scenario(tmp_path, [HARD_BONE], SHORT_PATH))
    rx = reaction(result, "milling", AT_S)
    assert_rides_through(result.summary, rx.a)
    # The hard spot was real: the feed controller slowed the feed to hold its force set-point.
    before = rx.a["feed_velocity_mm_s"][window(rx.a, rx.onset_s - 1.0, rx.onset_s)].mean()
    during = rx.a["feed_velocity_mm_s"][window(rx.a, rx.onset_s + 0.5, rx.onset_s + 2.0)].mean()
    assert during < 0.8 * before, (before, during)


@pytest.mark.parametrize(("profile", "vref"), CONDITIONS)
def test_small_surface_step_is_absorbed(profile: Path, vref: float, tmp_path: Path) -> None:
    result = run(profile, vref, write_scenario(tmp_path, [SMALL_STEP], SHORT_PATH))
    rx = reaction(result, "milling", AT_S)
    assert_rides_through(result.summary, rx.a)
    # The step was real: the sheath was pressed harder at once (−0.3 mm at ≥ 2 N/mm).
    true_v = rx.a["true_vertical_n"]
    assert true_v[rx.onset_row : rx.onset_row + 3].max() - true_v[rx.onset_row - 1] > 0.5


@pytest.mark.parametrize(("profile", "vref"), CONDITIONS)
def test_one_sample_dropout_is_not_stale(profile: Path, vref: float, tmp_path: Path) -> None:
    result = run(profile, vref, write_scenario(tmp_path, [ONE_SAMPLE_DROPOUT], SHORT_PATH))
    rx = reaction(result, "milling", AT_S)
    assert_rides_through(result.summary, rx.a)
    # The onset tick found no new sample and read the previous one again.
    row = rx.onset_row
    assert rx.a["feed_n"][row] == rx.a["feed_n"][row - 1]
    assert rx.a["vertical_n"][row] == rx.a["vertical_n"][row - 1]


@pytest.mark.parametrize(("profile", "vref"), CONDITIONS)
def test_rated_sensor_noise_trips_nothing(profile: Path, vref: float) -> None:
    result = run(profile, vref)
    assert_rides_through(result.summary, result.arrays)


@pytest.mark.parametrize("seed", OTHER_SEEDS)
def test_rated_sensor_noise_trips_nothing_for_other_seeds(seed: int) -> None:
    result = run(DOG, 0.2, seed=seed)
    assert_rides_through(result.summary, result.arrays)


@pytest.mark.parametrize("profile", STALE_PROFILES)
def test_dropout_as_long_as_the_staleness_bound_is_tolerated(profile: Path, tmp_path: Path) -> None:
    result = run(profile, 0.2, write_scenario(tmp_path, [tolerated_gap(profile)], SHORT_PATH))
    assert_rides_through(result.summary, result.arrays)


@pytest.mark.parametrize("profile", STALE_PROFILES)
def test_dropout_one_sample_beyond_the_staleness_bound_is_stale(profile: Path, tmp_path: Path) -> None:
    result = run(profile, 0.2, write_scenario(tmp_path, [stale_gap(profile)], SHORT_PATH))
    rx = reaction(result, "milling", AT_S)
    assert result.summary["final_state"] == "fault"
    assert rx.first_fault["code"] == "sensor_stale"
    # Latched in the tick that found the last sample one period older than the bound.
    assert rx.reaction_ticks == stale_periods(profile)
