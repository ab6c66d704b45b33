"""The run's tick table and event log, kept in memory (columns of floats) for the summary."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cranifsm.procedure.states import STATES

STATE_INDEX = {name: i for i, name in enumerate(STATES)}

COLUMNS = (
    "t_s",
    "state",
    "feed_n",
    "vertical_n",
    "true_feed_n",
    "true_vertical_n",
    "s_mm",
    "height_mm",
    "true_s_mm",
    "milled_mm",
    "feed_velocity_mm_s",
    "vertical_velocity_mm_s",
    "spindle_rpm",
    "fault_latched",
    "motion_held",
    "spindle_enabled",
)
"""One row per tick. ``feed_velocity_mm_s`` and ``vertical_velocity_mm_s`` are the procedure's intent
before the gate; ``motion_held`` (1: the gate sent a hold) and ``spindle_enabled`` (1: the spindle was
commanded on) are what was written to the drivers."""


@dataclass
class Event:
    t_s: float
    event: str
    values: dict[str, Any]


@dataclass
class RunRecord:
    columns: dict[str, list[float]] = field(default_factory=lambda: {c: [] for c in COLUMNS})
    events: list[Event] = field(default_factory=list)

    def add_row(self, row: tuple[float, ...]) -> None:
        """Append one tick; ``row`` holds a value per column of ``COLUMNS``, in that order."""
        for column, value in zip(self._lists, row, strict=True):
            column.append(value)

    def __post_init__(self) -> None:
        self._lists = [self.columns[c] for c in COLUMNS]

    def add_event(self, event: str, t_s: float, values: dict[str, Any]) -> None:
        self.events.append(Event(t_s, event, values))

    def arrays(self) -> dict[str, np.ndarray]:
        return {c: np.asarray(v, dtype=float) for c, v in self.columns.items()}
