"""Issue 15, point 4: the start of milling within 110 % of the feed set-point, on whole runs.

Milling approaches the bone at a bounded speed and starts its feed ramp at the bone contact
(``procedure.phases.milling``, ``control.feed_physics``). The summary's ``peak_initial_n`` is the
largest true |force| from the milling start to 3 s after the contact (``bone_contact_s``): the approach
and the ramp's end both inside it. Worlds: the less kind default world (its registration offset puts
the cutter 0.1 mm before the face), and lab-envelope worlds whose start overshot before the approach
(measured on main@19c7f6a, feed ``peak_initial_n``: dog 0.1 seed 1009 226 %, goat 0.1 seed 1009 198 %,
goat 0.1 seed 1005 161 %, goat 0.2 seed 1009 153 %).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from cranifsm.campaign.worlds import world_scenario
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from drivers.world import Scenario

pytestmark = pytest.mark.timeout(600)

REPO = Path(__file__).resolve().parents[2]
PEAK_LIMIT = 1.10
CONDITIONS = [(species, vref) for species in ("dog", "goat") for vref in (0.1, 0.2)]
ENVELOPE_CASES = [("dog", 0.1, 1009), ("goat", 0.1, 1009), ("goat", 0.1, 1005), ("goat", 0.2, 1009)]
"""The four worst starts of the 40-run envelope campaign (seeds 1000-1009) before the approach."""
FALSE_CONTACT_CASES = [("goat", 0.1, 1092), ("goat", 0.2, 1092), ("goat", 0.1, 1038), ("dog", 0.1, 1021)]
"""Envelope worlds whose approach read its own sensor as bone (main@074a1ad, feed ``peak_initial_n``):
a quiet sensor (σ 0.011–0.016 N) whose 1/16 N quantised drag read one step up now and then (1092: 204 %
and 144 %; 1021: 163 %), and one drifting 0.19 N/min over an 11 s approach (1038: 184 %). The ramp then
ran in air and the wound-up feed met the face at up to the 0.5 mm/s cap."""
AS_REGISTERED_AT_HOME_MM = {
    1092: (0.2489, -0.2229, 0.0987),
    1038: (0.2749, 0.0732, -0.0467),
    1021: (0.2008, 0.1256, 0.0435),
}
"""Where each seed's burr hole stood against the plan (x feed, y, z up, mm) when these cases were found:
the world's arm was then registered at its home pose, 0.1 m from the hole, so the hole carried the arm's
calibration error there besides the seed's registration offset (computed as
``test_insertion_envelope.AS_REGISTERED_AT_HOME_MM``). The world is now registered at the burr hole;
these offsets keep each case's gap of air before the face (0.20–0.27 mm along the feed), the long
approach over which the quiet or drifting sensor was mistaken for bone."""


def run(
    species: str,
    vref_mm_s: float,
    world: str = "default",
    seed: int = 0,
    entry_offset_mm: tuple[float, float, float] | None = None,
) -> dict[str, Any]:
    profile = REPO / "profiles" / f"{species}.toml"
    scenario = world_scenario(world, profile, seed)  # type: ignore[arg-type]
    if entry_offset_mm is not None:
        registration = scenario.registration.model_copy(update={"entry_offset_mm": entry_offset_mm})
        scenario = scenario.model_copy(update={"registration": registration})
    summary: dict[str, Any] = execute(
        prepare(RunRequest(profile, vref_mm_s, seed=seed, scenario=scenario))
    ).summary
    return summary


LATE_QUIET_HARD_START = Scenario.model_validate(
    {
        "sensor": {"noise_n": 0.01, "drift_n_per_min": 0.2, "latency_ticks": 3},
        "registration": {"entry_offset_mm": [0.3, 0.0, 0.0]},
        "sheath": {"friction": 0.1},
        "skull": {"hard_spots": [[0.0, 1.0, 2.0]]},
    }
)
"""The lab envelope's latest sensor (3 samples), its quietest and most drifting (0.01 N, 0.2 N/min, the
1/16 N steps), the registration's largest gap before the face (0.3 mm: a 17 s approach at 0.1 mm/s),
a low-friction sheath (the relative contact test) and bone twice as hard from the face on."""


def expect_a_clean_start(summary: dict[str, Any]) -> None:
    """The approach met bone and the feed's start peaked within 110 % of its set-point."""
    assert summary["bone_contact_s"] is not None, summary["faults"]
    feed = summary["feed"]
    assert feed["peak_initial_n"] is not None
    assert feed["peak_initial_n"] <= PEAK_LIMIT * abs(feed["desired_n"]), feed


@pytest.mark.parametrize(("species", "vref_mm_s"), CONDITIONS)
def test_the_default_world_starts_within_110_percent(species: str, vref_mm_s: float) -> None:
    summary = run(species, vref_mm_s)
    assert summary["final_state"] == "done", summary["faults"]
    assert summary["bone_contact_s"] > 0.0  # 0.1 mm of air before the face: the approach crossed it
    expect_a_clean_start(summary)


@pytest.mark.parametrize(("species", "vref_mm_s", "seed"), ENVELOPE_CASES)
def test_envelope_worlds_that_overshot_start_within_110_percent(
    species: str, vref_mm_s: float, seed: int
) -> None:
    expect_a_clean_start(run(species, vref_mm_s, "envelope", seed))


@pytest.mark.parametrize(("species", "vref_mm_s", "seed"), FALSE_CONTACT_CASES)
def test_a_quiet_or_drifting_sensor_is_not_taken_for_bone_and_the_start_stays_within_110_percent(
    species: str, vref_mm_s: float, seed: int
) -> None:
    summary = run(species, vref_mm_s, "envelope", seed, AS_REGISTERED_AT_HOME_MM[seed])
    expect_a_clean_start(summary)
    # The contact was the face, not the drag: the approach crossed the registration's gap (≥ 0.2 mm
    # of air in each of these worlds) before it, at the approach speed.
    assert summary["bone_contact_s"] * 0.18 * vref_mm_s >= 0.2


@pytest.mark.parametrize(("species", "vref_mm_s"), CONDITIONS)
def test_a_late_quiet_drifting_sensor_before_a_gap_and_hard_bone_starts_within_110_percent(
    species: str, vref_mm_s: float
) -> None:
    profile = REPO / "profiles" / f"{species}.toml"
    request = RunRequest(profile, vref_mm_s, seed=0, scenario=LATE_QUIET_HARD_START)
    summary: dict[str, Any] = execute(prepare(request)).summary
    assert summary["final_state"] == "done", summary["faults"]
    expect_a_clean_start(summary)
    assert summary["bone_contact_s"] * 0.18 * vref_mm_s >= 0.2  # the face, after the gap of air
    vertical = summary["vertical"]
    assert vertical["peak_initial_n"] <= PEAK_LIMIT * vertical["desired_n"], vertical
