"""After the force sensor is found lying (``force_implausible``) the operator can still acknowledge and
retract: the finding is reported once, and a cutter below the dura floor may leave it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cranifsm.loop.loop import LoopOptions
from cranifsm.procedure import Procedure
from cranifsm.procedure.io import TickInputs
from cranifsm.results.table import STATE_INDEX
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from drivers.registry import Hardware

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.timeout(300)

LIES = {
    # The cross-check finds a 15 N feed bias (the F/T lies for the rest of the run).
    "disagreement": (
        '[[faults]]\nkind = "sensor_bias"\nphase = "milling"\nat_s = 8.0\nmagnitude = 15.0\naxis = "feed"\n'
    ),
    # No arm estimate: a 2 N/s vertical drift walks the cutter to the dura floor.
    "floor": (
        "[arm]\nwrench_estimate = false\n[sheath]\ndura_stiffness_n_per_mm = 4.0\n"
        '[[faults]]\nkind = "sensor_drift"\nphase = "milling"\nat_s = 1.5\nmagnitude = 2.0\n'
        'axis = "vertical"\n'
    ),
}


@pytest.mark.parametrize("lie", list(LIES))
def test_a_lying_sensor_is_acknowledged_and_the_cutter_retracts(tmp_path: Path, lie: str) -> None:
    scenario = tmp_path / "lie.toml"
    scenario.write_text(LIES[lie])
    pressed: list[float] = []

    def operator(inputs: TickInputs, proc: Procedure, hw: Hardware) -> None:
        fault = proc.latched_fault
        if fault is not None and not pressed and inputs.t_s > fault.t_s + 1.0:
            pressed.append(inputs.t_s)
            hw.console.press_confirm()  # type: ignore[attr-defined]

    request = RunRequest(REPO / "profiles" / "dog.toml", 0.2, scenario_path=scenario)
    result = execute(prepare(request), options=LoopOptions(stop_after_fault_s=None), on_tick=operator)
    s = result.summary
    assert [f["code"] for f in s["faults"]][:1] == ["force_implausible"]
    assert s["final_state"] == "aborted", s["faults"]
    assert s["states_visited"][-3:] == ["fault", "retraction", "aborted"]
    assert not s["dura_breach"] and not s["feed_breach"]
    a = result.record.arrays()
    assert a["height_mm"][-1] >= 12.0 - 0.3  # lifted clear
    # The quick stop braked the spindle within its ramp (0.3 s from top speed) and a tick.
    assert s["spindle_stopped_s"] is not None and s["spindle_stopped_s"] <= 0.3 + 0.005
    retraction = a["state"] == STATE_INDEX["retraction"]
    start = int(np.flatnonzero(retraction)[0])
    lowest_mm = float(np.min(a["height_mm"][retraction]))
    if lie == "floor":
        # Below the floor already: the unload does not lower it at all, the cutter backs out and lifts.
        assert s["faults"][0]["detail"].startswith("cutter at") and "dura floor" in s["faults"][0]["detail"]
        assert lowest_mm >= a["height_mm"][start] - 0.05
    else:
        # The vertical reading is honest: the unload lowers the sheath off the bone, by at most 1 mm.
        assert a["height_mm"][start] - 1.05 <= lowest_mm < a["height_mm"][start] - 0.1
