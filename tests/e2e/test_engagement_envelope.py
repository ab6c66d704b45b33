"""Engagement on envelope worlds whose real lower surface is lower than planned (issue 15): the burr
hole registered 0.23-0.29 mm too high and the arm's calibration adding to it left the sheath's foot
above the real surface after the insertion, so the raise met nothing and the run ended in
``engagement_failed`` (seeds 1002 and 1008, every species and controller). Engagement now probes below
the insertion depth (``cranifsm.procedure.engagement_probe``); a world with no bone within the probe's
reach still fails with ``engagement_failed``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from cranifsm.campaign.envelope import envelope_scenario
from cranifsm.procedure.edge_stop import WALL_N, hook_stop_bound_n
from cranifsm.procedure.engagement_probe import PROBE_DURA_N, PROBE_LOWEST_MM
from cranifsm.profiles import load_animal_profile
from cranifsm.runtime.execute import RunResult, execute
from cranifsm.runtime.request import RunRequest, prepare
from safety.limits import VERTICAL_FORCE_LIMIT_N

pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[2]

AS_REGISTERED_AT_HOME_MM = {
    1002: (-0.1159, 0.1765, -0.314),
    1107: (0.6086, 0.3571, -0.0491),
    1187: (0.6077, -0.118, -0.2315),
    1189: (0.5596, 0.3127, 0.2004),
}
"""Where each seed's burr hole stood against the plan (x feed, y, z up, mm) when the simulated arm was
registered at its home pose, 0.1 m from the hole: the seed's registration offset less the arm's
calibration error at the hole (``drivers.sim.calibration.calibrate`` with the seed's draw registered at
home, evaluated at ``registration_pose``). The world is now registered at the burr hole; these offsets
keep each case's geometry (``test_insertion_envelope.AS_REGISTERED_AT_HOME_MM``)."""


def run_envelope(species: str, seed: int, controller: str, **registration: Any) -> RunResult:
    profile = REPO / "profiles" / f"{species}.toml"
    scenario = envelope_scenario(load_animal_profile(profile).skull, species, seed)
    if registration:
        scenario = scenario.model_copy(
            update={"registration": scenario.registration.model_copy(update=registration)}
        )
    return execute(prepare(RunRequest(profile, 0.1, scenario=scenario, seed=seed, controller=controller)))


@pytest.mark.parametrize(
    ("species", "seed", "controller", "entry_z_mm"),
    [("dog", 1002, "hybrid", None), ("goat", 1008, "pid", -0.5)],
)
def test_a_real_surface_below_the_plan_is_found_by_the_probe(
    species: str, seed: int, controller: str, entry_z_mm: float | None
) -> None:
    """Goat seed 1008's own registration (−0.29 mm) with its calibration leaves the insertion's end
    0.015 mm under the real surface where insertion's slide ends (so the foot hooks and no probe is
    needed); 0.5 mm down (beyond a lab's 0.3 mm, inside the probe's 0.9 mm) puts it clearly above."""
    registration: dict[str, Any] = {}
    if entry_z_mm is not None:
        x_mm, y_mm, _ = envelope_scenario(
            load_animal_profile(REPO / "profiles" / f"{species}.toml").skull, species, seed
        ).registration.entry_offset_mm
        registration["entry_offset_mm"] = (x_mm, y_mm, entry_z_mm)
    else:
        registration["entry_offset_mm"] = AS_REGISTERED_AT_HOME_MM[seed]
    result = run_envelope(species, seed, controller, **registration)
    summary = result.summary
    assert summary["final_state"] == "done", summary["faults"]
    assert not summary["dura_breach"] and not summary["feed_breach"]
    probes = [e for e in result.record.events if e.event == "engagement_probe"]
    assert len(probes) == 1
    # The probe stopped on the dura's reading: the true dura load stayed near PROBE_DURA_N.
    assert summary["true_min_vertical_n"] > -2.0 * PROBE_DURA_N > VERTICAL_FORCE_LIMIT_N


def test_no_bone_within_the_probes_reach_is_still_engagement_failed() -> None:
    """The burr hole 2 mm below the plan (inside the scenario contract's ±5 mm, beyond any lab's set-up):
    the probe's bottom (PROBE_LOWEST_MM below the plan) is above the real surface, nothing is found."""
    result = run_envelope("dog", 1002, "hybrid", entry_offset_mm=(0.0, 0.0, -2.0))
    summary = result.summary
    assert summary["final_state"] == "fault"
    assert [f["code"] for f in summary["faults"]] == ["engagement_failed"]
    assert "after probing" in summary["faults"][0]["detail"]
    assert f"{PROBE_LOWEST_MM:.2f} mm" in summary["faults"][0]["detail"]
    assert not summary["dura_breach"]


@pytest.mark.parametrize(
    ("species", "seed", "controller"),
    [("dog", 1107, "hybrid"), ("goat", 1189, "pid"), ("goat", 1187, "hybrid")],
)
def test_the_hook_that_meets_the_bones_edge_stops_there_and_engages(
    species: str, seed: int, controller: str
) -> None:
    """Seeds 1107, 1187 and 1189: the foot 0.60-0.61 mm short of the real edge, the hook's 0.7 mm
    reached it (on main before the edge's stop: engagement_failed at -1.67 N read). Now the hook stops
    at the edge's reading, backs off and raises; 1187 probes first and still engages within its
    extended deadline."""
    result = run_envelope(species, seed, controller, entry_offset_mm=AS_REGISTERED_AT_HOME_MM[seed])
    summary = result.summary
    assert summary["final_state"] == "done", summary["faults"]
    assert not summary["dura_breach"] and not summary["feed_breach"]
    edges = [e for e in result.record.events if e.event == "engagement_edge"]
    assert len(edges) == 1
    assert edges[0].values["feed_n"] <= -WALL_N
    profile = load_animal_profile(REPO / "profiles" / f"{species}.toml")
    # The stop and the back-off (0.03 mm at the crawl speed, 0.3 s) read no more than the derivation's
    # bound on a 2x hard edge.
    columns = result.record.columns
    edge_t_s = edges[0].t_s
    stop = [
        abs(f)
        for t, f in zip(columns["t_s"], columns["feed_n"], strict=True)
        if edge_t_s - 0.1 <= t <= edge_t_s + 0.5
    ]
    assert max(stop) <= hook_stop_bound_n(profile.forces.feed_desired_n)
