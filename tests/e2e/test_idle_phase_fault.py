"""A scenario fault in phase ``idle`` is timed from the run's start (the world enters idle at t = 0)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cranifsm.loop.loop import LoopOptions
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from drivers.world import FaultSpec, Scenario

AT_S = 0.5


def test_a_fault_timed_from_idle_fires_that_long_after_the_start(dog_profile: Path) -> None:
    scenario = Scenario(faults=[FaultSpec(kind="sensor_nan", phase="idle", at_s=AT_S, duration_s=0.1)])
    result = execute(
        prepare(RunRequest(dog_profile, 0.1, scenario=scenario)), options=LoopOptions(end_at_s=2.0)
    )
    fault = result.procedure.faults[0]
    assert fault.code == "sensor_invalid" and fault.state == "positioning"
    assert fault.t_s == pytest.approx(AT_S, abs=0.0051)  # within one 5 ms period of the onset
