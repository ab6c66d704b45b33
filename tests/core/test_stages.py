"""The benchmark's stage timer, attached to a real loop: one entry per tick, stages that add up."""

from __future__ import annotations

from pathlib import Path

from cranifsm.loop.loop import LoopOptions
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from cranifsm.stages import STAGES, StageTimer

END_S = 2.0
"""Loop time: the positioning move's first 400 ticks at 200 Hz."""


def test_each_tick_is_timed_once_and_its_stages_add_up_to_it(dog_profile: Path, tmp_path: Path) -> None:
    timer = StageTimer()
    result = execute(
        prepare(RunRequest(dog_profile, 0.1)),
        options=LoopOptions(end_at_s=END_S),
        stage_timer=timer,
        record_path=tmp_path / "run.mcap",
    )
    ticks = len(result.record.columns["t_s"])
    assert ticks == round(END_S * 200)
    assert len(timer.tick_ns) == len(timer.states) == len(timer.world_ns) == ticks
    for stage in STAGES:
        assert len(timer.stage_ns[stage]) == ticks
    for i, tick_ns in enumerate(timer.tick_ns):
        stages_ns = [timer.stage_ns[stage][i] for stage in STAGES]
        assert all(ns > 0 for ns in stages_ns)
        assert sum(stages_ns) == tick_ns  # consecutive marks of one tick: no gap, no overlap
    # Each world step timed from its own start: a missing start would leave the time since boot (hours).
    assert all(0 < ns < 60 * 10**9 for ns in timer.world_ns)
    assert set(timer.states) == {"positioning"}
