"""Insertion and engagement on envelope worlds whose burr hole is not where the plan puts it (issue 15).

- A real lower surface *higher* than planned (the burr hole registered too low, the arm's calibrated
  height error adding to it) left the planned depth up to 0.74 mm under it: the foot pressed the dura
  past ``insertion.contact_limit_n`` and an honest run ended in ``insertion_contact`` (envelope seeds
  1025 and 1083, every species and V_ref). The descent now ends where the reading shows the dura
  (``cranifsm.procedure.insertion_dura``) and the run reaches milling with the dura barely loaded.
- A cutter placed short of the burr hole's edge by more than the sheath's foot reaches under it
  (registration and calibration along the feed) rose out of the hole and ended in
  ``engagement_failed`` (seed 1048). Engagement now hooks the foot forward under the edge
  (``cranifsm.procedure.engagement_hook``).

And the protection stays: a cutter landing on bone, or a burr hole with no bone within the hook's
reach, still faults with its code and no breach.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from cranifsm.campaign.envelope import envelope_scenario
from cranifsm.procedure.engagement_hook import HOOK_MM
from cranifsm.procedure.insertion_dura import DURA_OVERSHOOT_N, INSERTION_DURA_N
from cranifsm.procedure.insertion_point import INSERTION_POINT_MM, SLIDE_FEED_LIMIT_N
from cranifsm.profiles import load_animal_profile
from cranifsm.runtime.execute import RunResult, execute
from cranifsm.runtime.request import RunRequest, prepare

pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[2]

AS_REGISTERED_AT_HOME_MM = {
    1009: (0.498, -0.0898, -0.0509),
    1025: (0.2573, 0.1374, 0.5663),
    1048: (0.7754, -0.1932, 0.0001),
    1058: (-0.6745, -0.0352, 0.0011),
    1083: (-0.2955, 0.0638, 0.553),
    1233: (-0.6864, 0.3458, -0.0255),
}
"""Where each seed's burr hole stood against the plan (x feed, y, z up, mm) when the simulated arm was
registered at its home pose, 0.1 m from the hole: the seed's own registration offset less the arm's
calibration error at the hole (``drivers.sim.calibrate`` with the seed's draw registered at home,
evaluated at ``registration_pose``). The world is now registered at the burr hole, so those errors no longer
show there; these offsets (0.25-0.78 mm: beyond the envelope's 0.3 mm, inside the scenario contract's
±5 mm) keep each case's geometry, a burr hole that far off the plan."""


def run_envelope(
    species: str,
    seed: int,
    controller: str = "hybrid",
    *,
    dura_n_per_mm: float | None = None,
    **registration: Any,
) -> RunResult:
    profile_path = REPO / "profiles" / f"{species}.toml"
    profile = load_animal_profile(profile_path)
    scenario = envelope_scenario(profile.skull, species, seed)
    if registration:
        scenario = scenario.model_copy(
            update={"registration": scenario.registration.model_copy(update=registration)}
        )
    if dura_n_per_mm is not None:
        sheath = scenario.sheath.model_copy(update={"dura_stiffness_n_per_mm": dura_n_per_mm})
        scenario = scenario.model_copy(update={"sheath": sheath})
    request = RunRequest(profile_path, 0.1, scenario=scenario, seed=seed, controller=controller)
    return execute(prepare(request))


def events_named(result: RunResult, name: str) -> list[Any]:
    return [e for e in result.record.events if e.event == name]


def contact_limit_n(species: str) -> float:
    return load_animal_profile(REPO / "profiles" / f"{species}.toml").insertion.contact_limit_n


@pytest.mark.parametrize(
    ("species", "seed", "controller"),
    [("dog", 1025, "hybrid"), ("goat", 1083, "pid")],
)
def test_a_real_surface_above_the_plan_ends_the_insertion_on_the_dura(
    species: str, seed: int, controller: str
) -> None:
    """The burr hole 0.23 mm higher than registered and the arm's calibration 0.3 mm more: the descent
    stops on the dura above the planned depth, and the run mills to the end with the dura's true load
    inside the insertion's contact limit all along."""
    result = run_envelope(species, seed, controller, entry_offset_mm=AS_REGISTERED_AT_HOME_MM[seed])
    summary = result.summary
    assert summary["final_state"] == "done", summary["faults"]
    assert not summary["dura_breach"] and not summary["feed_breach"]
    stops = events_named(result, "insertion_dura")
    assert len(stops) == 1
    planned_depth_mm = -load_animal_profile(REPO / "profiles" / f"{species}.toml").insertion_below_surface_mm
    assert stops[0].values["height_mm"] > planned_depth_mm + 0.1
    assert summary["true_min_vertical_n"] > -contact_limit_n(species)
    assert result.procedure.milling_started_s is not None


def test_the_stop_on_the_stiffest_dura_under_the_highest_surface_stays_inside_the_limit() -> None:
    """The corner the bound is made for: a 4 N/mm dura, the burr hole registered 0.3 mm too low on top
    of seed 1025's calibration (the real surface 0.64 mm above the plan). Before: the planned depth
    would have pressed it with 3.8 N. Now the true load is the threshold plus at most the stop's
    overshoot (and the reading's noise at the threshold)."""
    # (0, 0, 0.3) less seed 1025's calibration error at the hole registered at home (−0.29, −0.01, −0.34).
    result = run_envelope("dog", 1025, dura_n_per_mm=4.0, entry_offset_mm=(0.2859, 0.0146, 0.6351))
    summary = result.summary
    assert summary["final_state"] == "done", summary["faults"]
    assert len(events_named(result, "insertion_dura")) == 1
    assert summary["true_min_vertical_n"] > -(INSERTION_DURA_N + DURA_OVERSHOOT_N + 0.25)


def test_a_cutter_past_the_real_edge_clears_the_rim_and_slides_to_the_wall() -> None:
    """Seed 1058: registration −0.20 mm and calibration +0.40 mm put the planned edge 0.60 mm past the
    real one; inserted there the cutter landed on the skull's top beside the hole (``insertion_contact``,
    10 N true). Inserted at the insertion point, 0.4 mm inside the hole, it passes down; its slide at
    depth meets the hole's wall short of the planned start, stops and backs off, and the run is done."""
    result = run_envelope("dog", 1058, entry_offset_mm=AS_REGISTERED_AT_HOME_MM[1058])
    summary = result.summary
    assert summary["final_state"] == "done", summary["faults"]
    assert not summary["dura_breach"] and not summary["feed_breach"]
    walls = events_named(result, "insertion_wall")
    assert len(walls) == 1
    assert INSERTION_POINT_MM < walls[0].values["s_mm"] < 0.0
    assert walls[0].values["feed_n"] > -SLIDE_FEED_LIMIT_N


def test_a_cutter_short_of_the_burr_holes_edge_hooks_under_it() -> None:
    """Seed 1048: 0.72-0.78 mm short of the real edge, the foot on the dura in the open hole. One hook
    forward, then the raise meets bone and the run is done."""
    result = run_envelope("dog", 1048, entry_offset_mm=AS_REGISTERED_AT_HOME_MM[1048])
    summary = result.summary
    assert summary["final_state"] == "done", summary["faults"]
    assert not summary["dura_breach"] and not summary["feed_breach"]
    assert len(events_named(result, "engagement_hook")) == 1
    assert not events_named(result, "engagement_probe")
    assert not events_named(result, "insertion_wall")  # the slide went to the planned start
    assert summary["true_min_vertical_n"] > -contact_limit_n("dog")


def test_no_bone_within_the_hooks_reach_is_still_engagement_failed() -> None:
    """The burr hole's edge 2 mm beyond the plan along the feed (inside the scenario contract, beyond a
    lab's set-up): the hook's HOOK_MM leaves the foot in the open hole; the second raise meets nothing."""
    result = run_envelope("dog", 1048, entry_offset_mm=(2.0, 0.0, 0.0))
    summary = result.summary
    assert summary["final_state"] == "fault"
    assert [f["code"] for f in summary["faults"]] == ["engagement_failed"]
    assert f"after a hook of {HOOK_MM:.2f} mm" in summary["faults"][0]["detail"]
    assert not summary["dura_breach"]


def test_a_cutter_landing_on_bone_beside_the_hole_is_still_insertion_contact() -> None:
    """The burr hole's edge 2 mm short of the plan: the cutter descends onto the skull's top. The dura's
    stop is no licence for that contact: ``insertion_contact``, no breach."""
    result = run_envelope("dog", 1025, entry_offset_mm=(-2.0, 0.0, 0.0))
    summary = result.summary
    assert summary["final_state"] == "fault"
    assert [f["code"] for f in summary["faults"]] == ["insertion_contact"]
    assert summary["faults"][0]["state"] == "insertion"
    assert not events_named(result, "insertion_dura")
    assert not summary["dura_breach"] and not summary["feed_breach"]


@pytest.mark.parametrize(("species", "seed", "controller"), [("dog", 1009, "pid"), ("goat", 1233, "hybrid")])
def test_the_slide_and_the_hook_together_end_done(species: str, seed: int, controller: str) -> None:
    """Seed 1009, the slide's revert reason: its end left the foot 0.01 mm short of where the direct
    descent hooks, and the hook then cut into the edge (engagement_failed, all 8 conditions). With the
    hook's edge stop it meets the edge, backs off and engages. Seed 1233 (insertion_contact on main,
    the cutter past the real edge): the slide stops at the hole's wall."""
    result = run_envelope(species, seed, controller, entry_offset_mm=AS_REGISTERED_AT_HOME_MM[seed])
    summary = result.summary
    assert summary["final_state"] == "done", summary["faults"]
    assert not summary["dura_breach"] and not summary["feed_breach"]
    if seed == 1009:
        assert len(events_named(result, "engagement_edge")) == 1
    else:
        assert len(events_named(result, "insertion_wall")) == 1


def test_seed_1183_registered_at_the_burr_hole_passes_down_and_is_done() -> None:
    """Seed 1183's arm (its base joint's zero 0.82° off) registered at home put the cutter 0.92 mm along
    the feed from the plan at the approach pose, 1.19 mm past the real edge with its registration (−0.27 mm):
    inserted at the insertion point it landed on the skull's top, ``insertion_contact`` in all four
    conditions. Registered at the burr hole, as a lab does, what is left there is the registration: the
    cutter passes down inside the hole and the run is done, the dura barely loaded."""
    result = run_envelope("dog", 1183)
    summary = result.summary
    assert summary["final_state"] == "done", summary["faults"]
    assert not summary["dura_breach"] and not summary["feed_breach"]
    assert summary["true_min_vertical_n"] > -contact_limit_n("dog")
    assert result.procedure.milling_started_s is not None
