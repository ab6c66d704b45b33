"""Retraction on an envelope world with a drifting sensor and a slow arm (issue 15).

Envelope seed 1236 (dog): at the path's end the foot came free, but the reading was +0.26 N, all of it
the sensor's drift since the tare; the unload, testing the raw reading against 0.2 N, lowered the
cutter 0.67 mm into the burr hole to its floor, and the slow arm (τ 0.048 s) coasted past the margin
sized for the nominal 0.02 s: the dura floor tripped ``force_implausible`` in retraction. The unload
now holds the reading less the observed drift and stops above the floor by the slowest arm's coast.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cranifsm.campaign.envelope import envelope_scenario
from cranifsm.procedure.states import STATES
from cranifsm.profiles import load_animal_profile
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare

pytestmark = pytest.mark.timeout(300)

REPO = Path(__file__).resolve().parents[2]


def test_a_drifted_reading_on_a_free_sheath_does_not_lower_the_cutter_to_the_floor() -> None:
    profile_path = REPO / "profiles" / "dog.toml"
    profile = load_animal_profile(profile_path)
    scenario = envelope_scenario(profile.skull, "dog", 1236)
    result = execute(
        prepare(RunRequest(profile_path, 0.2, scenario=scenario, seed=1236, controller="hybrid"))
    )
    summary = result.summary
    assert summary["final_state"] == "done", summary["faults"]
    assert not summary["dura_breach"]
    columns = result.record.columns
    state = np.asarray(columns["state"])
    height = np.asarray(columns["height_mm"])
    retracting = state == STATES.index("retraction")
    start_mm = float(height[retracting][0])
    lowest_mm = float(np.min(height[retracting]))
    # The unload ends at once: the cutter goes no lower than the arm's coast below where it was.
    assert start_mm - lowest_mm < 0.1, (start_mm, lowest_mm)
