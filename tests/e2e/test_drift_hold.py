"""The force held is the true one although the F/T sensor drifts (issue 15; ``cranifsm.control.drift``).

A sensor drifting at the rated 0.2 N/min on the default dog world at 0.1 mm/s: by the end of milling
it has drifted ~0.3 N since the tare, 15 % of the 2 N vertical set-point, and a loop that holds the
reading holds the true force that far off. With the arm's own force estimate the observer takes the
drift off the reading and the true contact stays within ``TRUE_MEAN_LIMIT_N`` of 2 N; without the
estimate (``arm.wrench_estimate = false``) the observer is off, says so once, and the drift shows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cranifsm.control.drift import DRIFT_OFF_EVENT
from cranifsm.results.table import STATE_INDEX
from cranifsm.runtime.execute import RunResult, execute
from cranifsm.runtime.request import RunRequest, prepare
from cranifsm.vocabulary import State
from drivers.world import Scenario

pytestmark = pytest.mark.timeout(600)

PROFILES = Path(__file__).resolve().parents[2] / "profiles"
DRIFT_N_PER_MIN = 0.2
SEED = 1003

TRUE_MEAN_LIMIT_N = 0.09
"""The true contact's mean over milling, against 2 N: the observer's own error at the rated drift
(0.028 N root-sum-square, ``DriftSettings.expected_error_n``; its constant part, the reference's
noise and the lag, is 0.023 N), the contact estimate's k̂ error (≤ 0.005 per N of the 5 N feed:
0.025 N, ``tests/control/test_contact.py``), and the drift while the correction is held through k̂'s
window and the low-pass's settling (``procedure.phases.milling``), which the observer's new reference
leaves to k̂: at most ρ·(4 s + 3τ) = 0.0033 N/s · 11.3 s = 0.038 N."""


def run(wrench_estimate: bool) -> RunResult:
    scenario = Scenario()
    scenario = scenario.model_copy(
        update={
            "sensor": scenario.sensor.model_copy(update={"drift_n_per_min": DRIFT_N_PER_MIN}),
            "arm": scenario.arm.model_copy(update={"wrench_estimate": wrench_estimate}),
        }
    )
    request = RunRequest(PROFILES / "dog.toml", 0.1, controller="hybrid", seed=SEED, scenario=scenario)
    return execute(prepare(request))


def milling(result: RunResult) -> dict[str, np.ndarray]:
    a = result.record.arrays()
    rows = a["state"] == STATE_INDEX[State.MILLING]
    # After the first 3 s (the start's build-up is the start's business, test_milling_start.py).
    rows &= a["t_s"] >= a["t_s"][rows][0] + 3.0
    return {k: v[rows] for k, v in a.items()}


def test_a_sensor_drifting_0_2_n_per_min_holds_the_true_contact_within_its_bound() -> None:
    result = run(wrench_estimate=True)
    s = result.summary
    assert s["final_state"] == "done", s["faults"]
    m = milling(result)
    # The sensor really drifted: the observer's correction at the end is most of a ρ·t ramp.
    drift_v = float(m["drift_vertical_n"][-1])
    since_tare_s = float(m["t_s"][-1])  # the tare is in the first seconds
    assert 0.5 * DRIFT_N_PER_MIN / 60.0 * since_tare_s < abs(drift_v) <= DRIFT_N_PER_MIN / 60.0 * since_tare_s
    assert abs(float(np.mean(m["true_vertical_n"])) - 2.0) < TRUE_MEAN_LIMIT_N
    # Toward the end, where the drift is largest, too.
    last = m["t_s"] >= m["t_s"][-1] - 10.0
    assert abs(float(np.mean(m["true_vertical_n"][last])) - 2.0) < TRUE_MEAN_LIMIT_N
    assert not any(e.event == DRIFT_OFF_EVENT for e in result.record.events)
    # The safety layer saw the reading, not the correction: the table keeps both.
    assert float(np.max(np.abs(m["vertical_n"] - m["true_vertical_n"]))) > abs(drift_v) / 2.0


def test_without_the_arm_estimate_the_observer_is_off_and_the_drift_shows() -> None:
    result = run(wrench_estimate=False)
    s = result.summary
    assert s["final_state"] == "done", s["faults"]
    notes = [e for e in result.record.events if e.event == DRIFT_OFF_EVENT]
    assert len(notes) == 1 and "no force estimate" in notes[0].values["reason"]
    m = milling(result)
    assert np.all(m["drift_vertical_n"] == 0.0) and np.all(m["drift_feed_n"] == 0.0)
    # The loop holds the drifted reading: toward the end the true contact is off by the drift.
    last = m["t_s"] >= m["t_s"][-1] - 10.0
    assert abs(float(np.mean(m["true_vertical_n"][last])) - 2.0) > 2.0 * TRUE_MEAN_LIMIT_N
