"""When the writer closes an MCAP chunk: the crash-safety bound of a recording.

A chunk is written to the file (and the file flushed to the operating system) only when it is
closed, so what a crash can lose is the open chunk: at most ``max_loop_s`` of loop time and at most
``max_wall_s`` of wall time of messages, whichever is less. What was written stays readable (the
reader recovers a file without its summary and footer).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Final

MAX_CHUNK_LOOP_S: Final = 1.0
"""A chunk holds at most this much loop time of ticks (200 ticks at 200 Hz)."""
MAX_CHUNK_WALL_S: Final = 0.5
"""A chunk stays open at most this long in wall time (it binds under ``--realtime``)."""
LOOP_TIME_TOLERANCE_S: Final = 1e-9
"""Loop times are tick × period in floating point: 199 × 0.005 + 0.005 may round just below 1.0."""


class ChunkPolicy:
    """Decides, after each tick, whether the open chunk must be closed now.

    ``opened(t_s)`` starts a chunk at the loop time of its first tick; ``due(t_s, period_s)`` is true
    once the chunk holds ``max_loop_s`` of loop time (its first tick to the end of this one) or has
    been open ``max_wall_s`` of wall time (``wall_clock``, s, monotonic).
    """

    def __init__(
        self,
        max_loop_s: float = MAX_CHUNK_LOOP_S,
        max_wall_s: float = MAX_CHUNK_WALL_S,
        wall_clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (max_loop_s > 0.0 and max_wall_s > 0.0):
            raise ValueError("chunk limits must be positive")
        self.max_loop_s = max_loop_s
        self.max_wall_s = max_wall_s
        self._wall = wall_clock
        self._first_t_s: float | None = None
        self._opened_wall_s = 0.0

    def due(self, t_s: float, period_s: float) -> bool:
        """Called after the tick at ``t_s`` was added; True: close the chunk now."""
        if self._first_t_s is None:
            self._first_t_s = t_s
            self._opened_wall_s = self._wall()
        if t_s + period_s - self._first_t_s >= self.max_loop_s - LOOP_TIME_TOLERANCE_S:
            return True
        return self._wall() - self._opened_wall_s >= self.max_wall_s

    def closed(self) -> None:
        """The chunk was closed; the next tick opens a new one."""
        self._first_t_s = None
