"""The insertion's descent reads the F/T drift in free air (``Procedure.in_free_air``,
``cranifsm.control.drift``), on the simulated world.

What a user relies on: the samples the drift observer takes as free air are taken while nothing touches
the sensor (the world's true forces are 0 and the foot is above where the dura can be), there are
seconds of them, and they make the correction follow a drifting sensor from before milling starts,
where the arm's channel alone is still shrunk toward 0.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from cranifsm.procedure import Procedure
from cranifsm.procedure.insertion_dura import DURA_ZONE_TOP_MM
from cranifsm.procedure.io import TickInputs
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from cranifsm.vocabulary import State
from drivers.registry import Hardware
from drivers.world import Scenario

pytestmark = pytest.mark.timeout(600)

PROFILES = Path(__file__).resolve().parents[2] / "profiles"
SEED = 1003
DRIFT_N_PER_MIN = 0.2
MIN_FREE_AIR_S = 3.0
"""The default dog world's descent in the burr hole, above the dura's zone: about 6 s (a 200 Hz sample
each tick); at least half of it must be read as free air."""
CORRECTION_ERROR_LIMIT_N = 0.012
"""The correction against the drift since the tare when milling starts: the free-air fit's error over
the descent (about 0.004 N for the stated 0.02 N sensor, ``tests/control/test_drift_free_air.py``) and
the sensor's quantiser (the world's 0.02 N on a 1/16 N step: b_q 0.0026 N), with the arm's pairs in
between. The arm's channel alone is at 0.017–0.019 N then (``DriftSettings.fit_error_n``), and its
posterior mean shrinks a rated drift 0.02–0.04 N toward 0."""


def run(*, free_air: bool, monkeypatch: pytest.MonkeyPatch) -> tuple[list[dict[str, Any]], Any]:
    if not free_air:
        monkeypatch.setattr(Procedure, "in_free_air", lambda self: False)
    scenario = Scenario()
    scenario = scenario.model_copy(
        update={"sensor": scenario.sensor.model_copy(update={"drift_n_per_min": DRIFT_N_PER_MIN})}
    )
    rows: list[dict[str, Any]] = []

    def on_tick(inputs: TickInputs, proc: Procedure, hardware: Hardware) -> None:
        # The flag the sensing read this tick's sample with was set after the last step: it is this.
        world = hardware.world
        assert world is not None
        truth = world.truth()
        rows.append(
            {
                "t_s": inputs.t_s,
                "state": proc.state,
                "free_air": proc.in_free_air(),
                "height_mm": inputs.path.height_mm if inputs.path is not None else None,
                "true_vertical_n": truth.vertical_force_n,
                "true_feed_n": truth.feed_force_n,
                "drift_vertical_n": inputs.drift_vertical_n,
                "sensor": world.sensor,
            }
        )

    request = RunRequest(PROFILES / "dog.toml", 0.1, controller="hybrid", seed=SEED, scenario=scenario)
    result = execute(prepare(request), on_tick=on_tick)
    assert result.summary["final_state"] == "done"
    return rows, result


def test_free_air_samples_are_taken_only_while_nothing_touches_the_sensor(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    rows, _ = run(free_air=True, monkeypatch=monkeypatch)
    taken = [r for r in rows if r["free_air"]]
    assert len(taken) * 0.005 >= MIN_FREE_AIR_S
    assert all(r["state"] == State.INSERTION for r in taken)
    assert all(r["height_mm"] > DURA_ZONE_TOP_MM for r in taken)
    assert all(r["true_vertical_n"] == 0.0 and r["true_feed_n"] == 0.0 for r in taken)


def drift_error_at_milling_n(rows: list[dict[str, Any]], tare_s: float) -> float:
    """The vertical correction against the world's sensor drift since the tare (the middle of its
    window), on the first milling tick. The world's drift per sensor axis is linear; turned into the
    path's vertical (the base's z, ``PathFrame``) by the sensor's orientation in the world."""
    first = next(r for r in rows if r["state"] == State.MILLING)
    sensor = first["sensor"]
    rate_n_s = sum(r * d for r, d in zip(sensor._rotation[2], sensor._drift_n_s, strict=True))
    drift_n = rate_n_s * (first["t_s"] - tare_s)
    return float(first["drift_vertical_n"] - drift_n)


def test_the_correction_follows_the_drift_from_the_start_of_milling(monkeypatch: pytest.MonkeyPatch) -> None:
    rows, result = run(free_air=True, monkeypatch=monkeypatch)
    stages = [(e.t_s, e.values["stage"]) for e in result.record.events if e.event == "stage"]
    taring = next(i for i, (_, stage) in enumerate(stages) if stage == "taring")
    tare_s = 0.5 * (stages[taring][0] + stages[taring + 1][0])
    with_air = drift_error_at_milling_n(rows, tare_s)
    monkeypatch.undo()
    rows_off, _ = run(free_air=False, monkeypatch=monkeypatch)
    without = drift_error_at_milling_n(rows_off, tare_s)
    assert abs(with_air) < CORRECTION_ERROR_LIMIT_N
    # The same world without the free-air rows: the arm's channel alone, its slope shrunk to a third
    # 12.5 s after the tare (eq. 2 of control.drift_fit: r·T³/(12σ_d²) against 1/σ_ρ0²), 0.03 N short.
    assert abs(without) > 2.0 * abs(with_air)
