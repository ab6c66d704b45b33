"""Retraction after a completed path, end to end: unload, move on into the hole, lift out.

(The retraction after a fault, which goes back along the kerf instead, is in ``test_acknowledge``.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cranifsm.results.table import STATE_INDEX
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare

REPO = Path(__file__).resolve().parents[2]


def test_a_completed_path_moves_on_into_its_hole_before_the_cutter_lifts() -> None:
    result = execute(prepare(RunRequest(REPO / "profiles" / "dog.toml", 0.2)))
    assert result.summary["final_state"] == "done"
    proc = result.procedure
    r = proc.profile.retraction
    stages = [(e.t_s, e.values["stage"]) for e in result.record.events if e.event == "stage"]
    retraction = [(t, stage) for t, stage in stages if t >= stages[-3][0]]
    assert [stage for _, stage in retraction] == ["unload", "exit", "lift"]

    a = result.record.arrays()
    lift_row = int(np.searchsorted(a["t_s"], retraction[2][0]))
    # The path ends in a hole (a closed craniotomy ends at its burr hole): the cutter goes on past the
    # bone's end before it lifts, so the sheath never rises under bone.
    beyond_mm = a["s_mm"][lift_row] - proc.config.path_mm
    assert beyond_mm >= r.exit_beyond_path_mm - r.arrival_tolerance_mm
    lifting = a["state"][lift_row:] == STATE_INDEX["retraction"]
    assert np.all(np.abs(a["feed_velocity_mm_s"][lift_row:][lifting]) == 0.0)  # straight up, no feed
    assert a["height_mm"][-1] > a["height_mm"][lift_row] + 10.0
