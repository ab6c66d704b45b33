"""Per-part compute time of the control tick's pipeline, for the benchmark (``cranifsm bench``).

The tick is one fixed pipeline of six parts (read, monitor, step, gate, write, record; DESIGN.md
section 2). "Stage" is the procedure's word (insertion, engagement, milling, ...); the timer speaks of
the pipeline's *parts*, although the benchmark's JSON keeps its ``stages_us`` key for reports already
written.

The loop marks the end of each part with :meth:`PipelineTimer.mark`; with no timer attached it does not
mark at all, so a normal run pays nothing. Times are ``time.perf_counter_ns`` differences, kept as
plain lists of integers (ns) so that a mark costs one call and one append.
"""

from __future__ import annotations

import time

PIPELINE_PARTS = ("read", "monitor", "step", "gate", "write", "record")
"""The pipeline's parts in tick order (DESIGN.md section 2). ``step`` is the procedure with its
controllers and the resolved-rate solve."""


class PipelineTimer:
    """Collects, per tick, the time each pipeline part took and the whole tick's compute time (ns)."""

    def __init__(self) -> None:
        self.part_ns: dict[str, list[int]] = {part: [] for part in PIPELINE_PARTS}
        self.tick_ns: list[int] = []
        self.world_ns: list[int] = []
        """Per tick, the simulated world's step after it (not part of the tick's compute)."""
        self.states: list[str] = []
        self._lists = [self.part_ns[part] for part in PIPELINE_PARTS]
        self._marks: list[int] = []
        self._world_start = 0
        self._now = time.perf_counter_ns

    def start(self) -> None:
        """Call at the start of a tick's compute."""
        self._marks = [self._now()]

    def mark(self) -> None:
        """Call at the end of each part, in ``PIPELINE_PARTS`` order."""
        self._marks.append(self._now())

    def finish(self, state: str) -> None:
        """Call after the last part; ``state`` is the procedure state the tick ran in."""
        marks = self._marks
        for i, durations in enumerate(self._lists):
            durations.append(marks[i + 1] - marks[i])
        self.tick_ns.append(marks[-1] - marks[0])
        self.states.append(state)

    def begin_world(self) -> None:
        """Call before the simulated world steps after a tick."""
        self._world_start = self._now()

    def end_world(self) -> None:
        self.world_ns.append(self._now() - self._world_start)
