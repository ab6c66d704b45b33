"""A process that runs procedure after procedure keeps none of their garbage (``ControlLoop.run``).

The loop freezes the heap for its run (``gc.freeze``) and collects only the young generations before it,
so a run's cyclic garbage (the pipeline's objects refer to one another) is collected only by the full
collection at the run's end. Without it a campaign's worker grew by about 6 MB per procedure.
"""

from __future__ import annotations

import gc
import itertools
from pathlib import Path

from cranifsm.loop.loop import LoopOptions
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare

RUNS = 4
SHORT_RUN_S = 2.0
GROWTH_OBJECTS_MAX = 300
"""What a run may leave behind it (objects the collector tracks): caches that fill once, not a run's
pipeline (thousands of objects)."""


def test_runs_in_one_process_leave_no_garbage_behind(dog_profile: Path) -> None:
    counts = []
    for seed in range(RUNS):
        prepared = prepare(RunRequest(dog_profile, 0.1, seed=seed))
        execute(prepared, options=LoopOptions(end_at_s=SHORT_RUN_S))
        del prepared
        counts.append(len(gc.get_objects()))
    # From the second run on: the first fills what is filled once (imports, caches).
    growth = [later - earlier for earlier, later in itertools.pairwise(counts[1:])]
    assert max(growth) < GROWTH_OBJECTS_MAX, counts
