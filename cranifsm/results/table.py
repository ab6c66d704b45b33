"""The run's tick table and event log, kept in memory (columns of floats) for the summary."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cranifsm.loop.tick import TickOutcome
from cranifsm.vocabulary import State

STATE_INDEX: dict[str, int] = {state: i for i, state in enumerate(State)}
"""A state's number in the table's ``state`` column: its place in ``State``."""

NAN = math.nan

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
    "drift_feed_n",
    "drift_vertical_n",
    "fault_latched",
    "motion_held",
    "spindle_enabled",
)
"""One row per tick. ``feed_velocity_mm_s`` and ``vertical_velocity_mm_s`` are the procedure's intent
before the gate; ``motion_held`` (1: the gate sent a hold) and ``spindle_enabled`` (1: the spindle was
commanded on) are what was written to the drivers. ``feed_n``/``vertical_n`` are the sensor's tared
reading; ``drift_feed_n``/``drift_vertical_n`` the drift the observer took off it for the controllers
(``cranifsm.control.drift``)."""


@dataclass
class Event:
    t_s: float
    event: str
    values: dict[str, Any]


@dataclass
class RunRecord:
    columns: dict[str, list[float]] = field(default_factory=lambda: {c: [] for c in COLUMNS})
    events: list[Event] = field(default_factory=list)

    def tick(self, outcome: TickOutcome) -> None:
        """Append the row of one tick's outcome."""
        _, i, command, _, result, _, state, _, latched, truth = outcome  # unpacked: cheaper per tick
        path = i.path
        self.add_row(
            (
                i.t_s,
                STATE_INDEX[state],
                i.feed_force_n,
                i.vertical_force_n,
                truth.feed_force_n if truth else NAN,
                truth.vertical_force_n if truth else NAN,
                path.s_mm if path else NAN,
                path.height_mm if path else NAN,
                truth.path_position_mm if truth else NAN,
                truth.milled_mm if truth else NAN,
                command.feed_velocity_mm_s,
                command.vertical_velocity_mm_s,
                i.cutter.spindle_speed_rpm if i.cutter else NAN,
                i.drift_feed_n,
                i.drift_vertical_n,
                1.0 if latched is not None else 0.0,
                1.0 if result.joint_velocities_rad_s is None else 0.0,
                1.0 if result.spindle_on else 0.0,
            )
        )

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
