"""What the loop asks of a tick timer: the benchmark's ``cranifsm.bench.timer.PipelineTimer`` is one.

The loop types its optional timer by this protocol, so that the loop (a lower layer) never imports the
benchmark (a higher one) and the import graph keeps no cycle.
"""

from __future__ import annotations

from typing import Protocol


class TickTimer(Protocol):
    """Marks of one tick: ``start``, a ``mark`` at the end of each of the six pipeline parts, ``finish``
    with the state the tick ran in, and ``begin_world``/``end_world`` around the simulated world's step."""

    def start(self) -> None: ...

    def mark(self) -> None: ...

    def finish(self, state: str) -> None: ...

    def begin_world(self) -> None: ...

    def end_world(self) -> None: ...
