"""The benchmark's pipeline timer, attached to a real loop: one entry per tick, parts that add up."""

from __future__ import annotations

from pathlib import Path

from cranifsm.bench.timer import PIPELINE_PARTS, PipelineTimer
from cranifsm.loop.loop import LoopOptions
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare

END_S = 2.0
"""Loop time: the positioning move's first 400 ticks at 200 Hz."""


def test_each_tick_is_timed_once_and_its_parts_add_up_to_it(dog_profile: Path, tmp_path: Path) -> None:
    timer = PipelineTimer()
    result = execute(
        prepare(RunRequest(dog_profile, 0.1)),
        options=LoopOptions(end_at_s=END_S),
        stage_timer=timer,
        record_path=tmp_path / "run.mcap",
    )
    ticks = len(result.record.columns["t_s"])
    assert ticks == round(END_S * 200)
    assert len(timer.tick_ns) == len(timer.states) == len(timer.world_ns) == ticks
    for stage in PIPELINE_PARTS:
        assert len(timer.part_ns[stage]) == ticks
    for i, tick_ns in enumerate(timer.tick_ns):
        parts_ns = [timer.part_ns[stage][i] for stage in PIPELINE_PARTS]
        assert all(ns > 0 for ns in parts_ns)
        assert sum(parts_ns) == tick_ns  # consecutive marks of one tick: no gap, no overlap
    # Each world step timed from its own start: a missing start would leave the time since boot (hours).
    assert all(0 < ns < 60 * 10**9 for ns in timer.world_ns)
    assert set(timer.states) == {"positioning"}
