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

pytestmark = pytest.mark.timeout(600)

REPO = Path(__file__).resolve().parents[2]
PEAK_LIMIT = 1.10
CONDITIONS = [(species, vref) for species in ("dog", "goat") for vref in (0.1, 0.2)]
ENVELOPE_CASES = [("dog", 0.1, 1009), ("goat", 0.1, 1009), ("goat", 0.1, 1005), ("goat", 0.2, 1009)]
"""The four worst starts of the 40-run envelope campaign (seeds 1000-1009) before the approach."""


def run(species: str, vref_mm_s: float, world: str = "default", seed: int = 0) -> dict[str, Any]:
    profile = REPO / "profiles" / f"{species}.toml"
    scenario = world_scenario(world, profile, seed)  # type: ignore[arg-type]
    summary: dict[str, Any] = execute(
        prepare(RunRequest(profile, vref_mm_s, seed=seed, scenario=scenario))
    ).summary
    return summary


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
