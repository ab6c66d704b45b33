"""A force spike while the sensor is tared refuses the tare: fault ``sensor_invalid`` before insertion."""

from __future__ import annotations

import numpy as np
import pytest

from cranifsm.results.table import STATE_INDEX
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import REPO_ROOT, RunRequest, prepare
from drivers.world import FaultSpec, Scenario

DOG = REPO_ROOT / "profiles" / "dog.toml"
TARING_AT_S = 5.6
"""Positioning at 0.2 mm/s on the dog profile: moving until 5.5 s, taring 5.515–5.715 s."""


@pytest.mark.timeout(120)
def test_spike_during_the_tare_faults_sensor_invalid_and_nothing_moves_on() -> None:
    spike = FaultSpec(kind="sensor_spike", phase="positioning", at_s=TARING_AT_S, magnitude=-5.0)
    result = execute(prepare(RunRequest(DOG, 0.2, scenario=Scenario(faults=[spike]))))
    s = result.summary
    assert s["final_state"] == "fault"
    assert s["faults"][0]["code"] == "sensor_invalid" and s["faults"][0]["state"] == "positioning"
    assert "not at rest" in s["faults"][0]["detail"]
    assert "insertion" not in s["states_visited"]
    a = result.record.arrays()
    latched = np.flatnonzero(a["state"] == STATE_INDEX["fault"])
    assert latched.size and (a["motion_held"][latched] == 1.0).all()
    assert (a["spindle_enabled"] == 0.0).all()


@pytest.mark.timeout(120)
def test_the_same_spike_before_the_tare_changes_nothing() -> None:
    spike = FaultSpec(kind="sensor_spike", phase="positioning", at_s=1.0, magnitude=-5.0)
    s = execute(prepare(RunRequest(DOG, 0.2, scenario=Scenario(faults=[spike])))).summary
    assert s["final_state"] == "done" and s["faults"] == []
