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

    def __post_init__(self) -> None:
        self._lists = [self.columns[c] for c in COLUMNS]
        (
            self._t_s,
            self._state,
            self._feed_n,
            self._vertical_n,
            self._true_feed_n,
            self._true_vertical_n,
            self._s_mm,
            self._height_mm,
            self._true_s_mm,
            self._milled_mm,
            self._feed_velocity_mm_s,
            self._vertical_velocity_mm_s,
            self._spindle_rpm,
            self._drift_feed_n,
            self._drift_vertical_n,
            self._fault_latched,
            self._motion_held,
            self._spindle_enabled,
        ) = (column.append for column in self._lists)
        """Each column's bound ``append``, taken once: a tick's row is 18 calls and no tuple."""

    def tick(self, outcome: TickOutcome) -> None:
        """Append the row of one tick's outcome (the same values, in ``COLUMNS`` order, as
        ``add_row`` takes; one ``append`` per column, the cheapest form in the tick)."""
        _, i, command, _, result, _, state, _, latched, truth = outcome  # unpacked: cheaper per tick
        path = i.path
        self._t_s(i.t_s)
        self._state(STATE_INDEX[state])
        self._feed_n(i.feed_force_n)
        self._vertical_n(i.vertical_force_n)
        if truth is not None:
            self._true_feed_n(truth.feed_force_n)
            self._true_vertical_n(truth.vertical_force_n)
        else:
            self._true_feed_n(NAN)
            self._true_vertical_n(NAN)
        if path is not None:
            self._s_mm(path.s_mm)
            self._height_mm(path.height_mm)
        else:
            self._s_mm(NAN)
            self._height_mm(NAN)
        if truth is not None:
            self._true_s_mm(truth.path_position_mm)
            self._milled_mm(truth.milled_mm)
        else:
            self._true_s_mm(NAN)
            self._milled_mm(NAN)
        self._feed_velocity_mm_s(command.feed_velocity_mm_s)
        self._vertical_velocity_mm_s(command.vertical_velocity_mm_s)
        cutter = i.cutter
        self._spindle_rpm(cutter.spindle_speed_rpm if cutter is not None else NAN)
        self._drift_feed_n(i.drift_feed_n)
        self._drift_vertical_n(i.drift_vertical_n)
        self._fault_latched(0.0 if latched is None else 1.0)
        self._motion_held(1.0 if result.joint_velocities_rad_s is None else 0.0)
        self._spindle_enabled(1.0 if result.spindle_on else 0.0)

    def add_row(self, row: tuple[float, ...]) -> None:
        """Append one tick; ``row`` holds a value per column of ``COLUMNS``, in that order."""
        for column, value in zip(self._lists, row, strict=True):
            column.append(value)

    def add_event(self, event: str, t_s: float, values: dict[str, Any]) -> None:
        self.events.append(Event(t_s, event, values))

    def arrays(self) -> dict[str, np.ndarray]:
        return {c: np.asarray(v, dtype=float) for c, v in self.columns.items()}
