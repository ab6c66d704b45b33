"""An honest sensor is never called a liar (issue 17): envelope seed 1060, where the force on the cutter
steps by 819 N within one tick in insertion (the cutter's true position, 0.47 mm off the plan by
calibration and registration, crosses the burr hole's edge zone inside the bone's height, and the
simulated bone pushes back), and the F/T, 2 samples late, sees it after the arm's own estimate does.

The cross-check's timing term follows the arm's own range (``safety.plausibility``, check 1), so the
step is not a disagreement: whatever the run ends in, it is not ``force_implausible``. (It ends in the
F/T's own overrange, ``sensor_invalid``, one sample later: the simulated collision is real in the world.)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from cranifsm.campaign.worlds import world_scenario
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare

pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[2]
SEED = 1060


def run(species: str, vref_mm_s: float) -> dict[str, Any]:
    profile = REPO / "profiles" / f"{species}.toml"
    scenario = world_scenario("envelope", profile, SEED)
    request = RunRequest(profile, vref_mm_s, seed=SEED, scenario=scenario)
    summary: dict[str, Any] = execute(prepare(request)).summary
    return summary


@pytest.mark.parametrize("species", ["dog", "goat"])
def test_an_honest_collision_is_not_force_implausible(species: str) -> None:
    summary = run(species, 0.1)
    codes = [f["code"] for f in summary["faults"]]
    assert "force_implausible" not in codes, summary["faults"]
    assert not summary["dura_breach"] and not summary["feed_breach"]
