"""The vertical force held is the sheath's contact, not the sensor's total (issues 15 and 17).

The envelope's worst vertical run before the contact was held: seed 1005 at 0.2 mm/s, a burr whose cut
pushes the cutter up by 0.1685 N per N of feed. Holding the reading at 2 N left the sheath on the dura
(goat: true vertical RMSE 134 %, true minimum −0.88 N; dog PID 62 %). Holding the contact, both
controllers keep the sheath on the bone, within the paper's vertical figures. The same seed's sensor
drifts by 0.13 N/min, which no force loop can see (it moves the reading and the contact estimate
alike); the runs here take the drift out so that the figure is the contact hold's alone.

And the honest default worlds never trip the vertical limit on its contact floor
(``safety.limits.contact_floor_n``): the floor stays well above −6 N with both controllers.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cranifsm.campaign.worlds import world_scenario
from cranifsm.control.contact import CUT_VERTICAL_FRACTION_EVENT
from cranifsm.results.summary import METRIC_SKIP_S, measured_contact_n, without_breakthrough
from cranifsm.results.table import STATE_INDEX
from cranifsm.runtime.execute import RunResult, execute
from cranifsm.runtime.request import RunRequest, prepare
from cranifsm.vocabulary import State
from drivers.world import Scenario
from safety.limits import CUT_VERTICAL_FRACTION_MAX, VERTICAL_FORCE_LIMIT_N, contact_floor_n

pytestmark = pytest.mark.timeout(600)

PROFILES = Path(__file__).resolve().parents[2] / "profiles"


def run(species: str, controller: str, scenario: Scenario, vref_mm_s: float = 0.2) -> RunResult:
    request = RunRequest(
        PROFILES / f"{species}.toml", vref_mm_s, controller=controller, seed=1005, scenario=scenario
    )
    return execute(prepare(request))


def without_drift(species: str, seed: int) -> Scenario:
    scenario = world_scenario("envelope", PROFILES / f"{species}.toml", seed)
    return scenario.model_copy(update={"sensor": scenario.sensor.model_copy(update={"drift_n_per_min": 0.0})})


def milling_rows(result: RunResult, feed_magnitude_n: float) -> tuple[dict[str, Any], np.ndarray]:
    """The run's columns and its milling rows up to the breakthrough into the end's burr hole (where
    the sheath leaves the bone by design: ``results.summary.without_breakthrough``)."""
    a = result.record.arrays()
    milling = a["state"] == STATE_INDEX[State.MILLING]
    return a, without_breakthrough(milling, a["feed_n"], a["true_feed_n"], feed_magnitude_n)


TRUE_RMSE_LIMIT_PCT = {"hybrid": 3.0, "pid": 5.0}
"""The hybrid within the paper's figures (< 3 %; measured 2.7 % goat, 0.5 % dog), the PID within 5 %
(3.6 % and 4.0 %: its own vertical loop is the weaker, 2.5 % and 3.2 % measured), against 134 % (goat
hybrid) and 62 % (dog PID) when the reading was held."""


TRUE_MEAN_LIMIT_N_PER_N = 0.005
"""k̂'s error over the window (≤ 0.005 per N, ``tests/control/test_contact.py``), times the species'
feed set-point: 0.05 N on the dog's 10 N, 0.075 N on the goat's 15 N."""


@pytest.mark.parametrize(
    ("controller", "species"),
    [
        ("hybrid", "goat"),
        ("hybrid", "dog"),
        ("pid", "goat"),
        ("pid", "dog"),
    ],
)
def test_envelope_seed_1005_holds_the_contact_on_the_bone(species: str, controller: str) -> None:
    scenario = without_drift(species, 1005)
    assert scenario.cutting.vertical_fraction == pytest.approx(0.1685)  # the burr that lifted the sheath
    result = run(species, controller, scenario)
    s = result.summary
    assert s["final_state"] == "done", s["faults"]
    a, milling = milling_rows(result, -s["feed"]["desired_n"])
    # The sheath never leaves the bone in milling (the old loop held it at 2 − 0.1685·|F_feed| < 0).
    assert float(np.min(a["true_vertical_n"][milling])) > 1.0
    assert not s["dura_breach"]
    assert s["vertical"]["true_rmse_pct"] < TRUE_RMSE_LIMIT_PCT[controller]
    # k̂ (logged once, when identified) is the reading's own slope over the contact per N of feed (the
    # cut's 0.1685 and the sensor's residual tilt), within 0.01.
    fractions = [e.values["fraction"] for e in result.record.events if e.event == CUT_VERTICAL_FRACTION_EVENT]
    assert len(fractions) == 1
    excess = a["vertical_n"][milling] - a["true_vertical_n"][milling]
    slope = np.polyfit(np.abs(a["feed_n"][milling]), excess, 1)[0]
    assert fractions[0] == pytest.approx(slope, abs=0.01)
    # What the controller saw (the summary's measured figure) is that contact, not the raw reading.
    # Counted as the summary counts: from the bone contact (the cut's start), past the held window.
    cut_start_s = result.procedure.bone_contact_s
    assert cut_start_s is not None
    late = milling & (a["t_s"] >= cut_start_s + METRIC_SKIP_S)
    contact = measured_contact_n(result.record)[late]
    assert abs(float(np.mean(contact)) - 2.0) < 0.05 and s["vertical"]["rmse_pct"] < 4.0
    assert float(np.mean(a["vertical_n"][late])) > 3.0  # the raw reading: 2 N + the cut's part
    # And the true contact is held there too: the estimate takes the reading's offset at no cut (the
    # sheath's drag, 0.42 N here, and what else the reading holds) off before the cut's part. Without the
    # drag the true contact sat k·D ≈ 0.07 N high (measured 2.077–2.084 N for three of the four); with
    # the approach's measured drag alone the dog's hybrid sat 0.062 N high (the reading held 0.034 N
    # more than F_contact + k̂·(|F_feed| − D̂): control.contact, *Which drag*); the window's intercept
    # takes it. What is left is k̂'s error, ≤ 0.005 per N of the feed.
    feed_limit_n = TRUE_MEAN_LIMIT_N_PER_N * -s["feed"]["desired_n"]
    assert abs(float(np.mean(a["true_vertical_n"][late])) - 2.0) < feed_limit_n


@pytest.mark.parametrize("controller", ["hybrid", "pid"])
@pytest.mark.parametrize(("species", "vref_mm_s"), [("dog", 0.1), ("dog", 0.2), ("goat", 0.1), ("goat", 0.2)])
def test_the_default_worlds_keep_the_contact_floor_far_from_the_vertical_limit(
    species: str, vref_mm_s: float, controller: str
) -> None:
    """The default world (its cut pushes up by 0.1 per N) at each of the paper's conditions: no fault,
    and the floor the vertical limit checks stays at least 2 N above −6 N over the whole run."""
    result = run(species, controller, Scenario(), vref_mm_s)
    assert result.summary["final_state"] == "done", result.summary["faults"]
    a = result.record.arrays()
    tared = np.isfinite(a["vertical_n"]) & (a["state"] >= STATE_INDEX[State.INSERTION])
    floor = np.array(
        [
            contact_floor_n(v, f, CUT_VERTICAL_FRACTION_MAX)
            for v, f in zip(a["vertical_n"][tared], a["feed_n"][tared], strict=True)
        ]
    )
    assert float(floor.min()) > VERTICAL_FORCE_LIMIT_N + 2.0
