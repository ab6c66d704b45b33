"""Fault-injection rig: write a scenario, run a whole simulated procedure, and read the run back as the
safety layer's reaction to the fault (PX4 failsafe-test style: set a fault, run, expect an action).

Every run goes through the public API (``cranifsm.runtime.request.prepare`` / ``execute``) with a
scenario file of the DESIGN.md section 4 contract written to the test's ``tmp_path``. Runs are
deterministic (seeded), so a run is cached by its inputs (profile, V_ref, scenario text, seed): two
tests that inject the same
fault share one run. To keep the suite within its time budget on a 2-core machine, each test module
starts its selected tests' runs ahead in two spawned worker processes (``prefetch_selected``); a test
then picks its run up by the same key, or computes it itself if nothing was started for it.

Times in the record are loop times (tick × period). A fault's onset is the first entry into its phase
(the ``state_entered`` event, the moment the world arms the phase's faults) plus ``at_s``; the onset
tick is the first tick at or after it. The latch tick is the first tick whose recorded state is
``fault``: the procedure enters ``fault`` in the very tick the monitor (or the procedure's own check)
latches the code, and the row records the state after that tick's procedure step. (The record's own
``fault_latched`` column is not used for it: see test_faultinj_findings.py.)
"""

from __future__ import annotations

import hashlib
import json
import logging
import multiprocessing
import os
import subprocess
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import structlog

from cranifsm.logs import configure
from cranifsm.procedure.states import STATES
from cranifsm.results.table import Event
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from safety.limits import (
    CUT_VERTICAL_FRACTION_MAX,
    DURA_DAMAGE_FORCE_N,
    FEED_FORCE_LIMIT_N,
    SPINDLE_TURNING_RPM,
    VERTICAL_FORCE_LIMIT_N,
)

REPO = Path(__file__).resolve().parents[3]
PROFILES = REPO / "profiles"
DOG = PROFILES / "dog.toml"
GOAT = PROFILES / "goat.toml"

PERIOD_S = 0.005
"""The loop period of the default hardware (profiles/hardware/sim.toml: ``loop.rate_hz`` 200)."""
SENSOR_PERIOD_S = 0.005
"""The simulated sensor's default period (``sensor.rate_hz`` 200)."""
EDGE_S = 1e-6
"""Tick times are sums of 5 ms steps: compare them with fault edges to a microsecond."""

FEED_BREACH_MARGIN = 1.10
"""The true |feed force| may overshoot the 30 N limit by at most 10 %: the sample that shows the breach
is a sensor latency old, and the arm and the cut need a moment to stop."""
TRUE_FEED_BOUND_N = FEED_FORCE_LIMIT_N * FEED_BREACH_MARGIN

FAULT_STATE = float(STATES.index("fault"))
MILLING_STATE = float(STATES.index("milling"))
INSERTION_STATE = float(STATES.index("insertion"))
ENGAGEMENT_STATE = float(STATES.index("engagement"))
FULL_SEQUENCE = ["idle", "positioning", "insertion", "engagement", "milling", "retraction", "done"]


@contextmanager
def quiet_logs() -> Iterator[None]:
    """Warnings only while the block runs: a run logs every state entry and stage, which costs time and
    fills the captured output. The default structlog configuration is restored afterwards."""
    configure(level=logging.WARNING)
    try:
        yield
    finally:
        structlog.reset_defaults()


# --------------------------------------------------------------------------------------------------
# Scenario files


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, Sequence):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML for {value!r}")


@dataclass(frozen=True)
class Fault:
    """One ``[[faults]]`` entry of the scenario contract (None: the key is left out)."""

    kind: str
    phase: str = "milling"
    at_s: float = 0.0
    duration_s: float | None = None
    magnitude: float | None = None
    axis: str | None = None

    def toml(self) -> str:
        lines = [
            "[[faults]]",
            f"kind = {_toml_value(self.kind)}",
            f"phase = {_toml_value(self.phase)}",
            f"at_s = {_toml_value(float(self.at_s))}",
        ]
        if self.duration_s is not None:
            lines.append(f"duration_s = {_toml_value(float(self.duration_s))}")
        if self.magnitude is not None:
            lines.append(f"magnitude = {_toml_value(float(self.magnitude))}")
        if self.axis is not None:
            lines.append(f"axis = {_toml_value(self.axis)}")
        return "\n".join(lines)


def scenario_text(faults: Sequence[Fault] = (), tables: Mapping[str, Mapping[str, Any]] | None = None) -> str:
    """TOML of a scenario: ``tables`` are world overrides, e.g. ``{"skull": {"path_mm": 1.0}}``."""
    parts = []
    for name, values in (tables or {}).items():
        body = "\n".join(f"{key} = {_toml_value(v)}" for key, v in values.items())
        parts.append(f"[{name}]\n{body}")
    parts.extend(f.toml() for f in faults)
    return "\n\n".join(parts) + "\n"


def write_scenario(
    directory: Path,
    faults: Sequence[Fault] = (),
    tables: Mapping[str, Mapping[str, Any]] | None = None,
    name: str = "scenario.toml",
) -> Path:
    path = directory / name
    path.write_text(scenario_text(faults, tables))
    return path


# --------------------------------------------------------------------------------------------------
# Runs


@dataclass(frozen=True)
class RunData:
    """What a test reads from one run: the JSON summary, the record's per-tick columns and its events
    (the parts of ``cranifsm.runtime.execute.RunResult`` that cross a process boundary)."""

    summary: dict[str, Any]
    arrays: dict[str, np.ndarray]
    events: list[Event]


RunSpec = tuple[Path, float, str, int, str | None]
"""(profile, V_ref, scenario text, seed, controller or None for the default) of one run."""

RunKey = tuple[str, float, str, int, str]
"""The same with the profile as a string and "" for the default controller: a run is a pure function
of these."""


def _key(profile: Path, vref_mm_s: float, text: str, seed: int, controller: str | None) -> RunKey:
    return (str(profile), float(vref_mm_s), text, seed, controller or "")


def _execute(
    profile: str, vref_mm_s: float, scenario: str | None, seed: int, controller: str | None
) -> RunData:
    """One whole simulated procedure through the public API (also the pool workers' job)."""
    request = RunRequest(
        Path(profile), vref_mm_s, scenario_path=None if scenario is None else Path(scenario), seed=seed
    )
    if controller is not None:
        request = replace(request, controller=controller)
    with quiet_logs():
        result = execute(prepare(request))
    return RunData(result.summary, result.record.arrays(), list(result.record.events))


_RUNS: dict[RunKey, RunData] = {}
_PENDING: dict[RunKey, Future[RunData]] = {}
_POOL: list[ProcessPoolExecutor] = []
WORKERS = max(1, min(2, os.cpu_count() or 1))
"""Runs computed ahead in worker processes (this is a 2-core machine: one run per core)."""


def prefetch(directory: Path, runs: Sequence[RunSpec]) -> None:
    """Start computing ``runs`` (profile, V_ref, scenario text, seed) in worker processes; ``run`` then
    picks the result up. The scenario files are written to ``directory`` (a pytest temp directory)."""
    if not _POOL:
        _POOL.append(ProcessPoolExecutor(WORKERS, mp_context=multiprocessing.get_context("spawn")))
    pool = _POOL[0]
    for profile, vref, text, seed, controller in runs:
        key = _key(profile, vref, text, seed, controller)
        if key in _RUNS or key in _PENDING:
            continue
        path = None
        if text:
            # One file per scenario text, written once and whole: a worker may be reading it already.
            path = directory / f"prefetch_{hashlib.sha1(text.encode()).hexdigest()[:16]}.toml"
            if not path.exists():
                partial = path.with_suffix(".partial")
                partial.write_text(text)
                partial.replace(path)
        scenario = None if path is None else str(path)
        _PENDING[key] = pool.submit(_execute, str(profile), vref, scenario, seed, controller)


def prefetch_selected(
    request: pytest.FixtureRequest, directory: Path, runs_of: Callable[[pytest.Item], Sequence[RunSpec]]
) -> None:
    """``prefetch`` the runs of the tests of ``request``'s module that were selected (``-k`` and the
    like leave the others out); ``runs_of`` names the runs one test item needs."""
    items = [item for item in request.session.items if getattr(item, "module", None) is request.module]
    runs: list[RunSpec] = []
    for item in items:
        runs.extend(runs_of(item))
    prefetch(directory, runs)


def cancel_pending() -> None:
    """Drop the runs computed ahead that no test picked up (a run stopped early, ``-x``, ``-k``)."""
    for future in _PENDING.values():
        future.cancel()
    _PENDING.clear()


def run(
    profile: Path,
    vref_mm_s: float,
    scenario: Path | None = None,
    seed: int = 0,
    controller: str | None = None,
) -> RunData:
    """One whole simulated procedure (``controller`` None: the default one, as ``simulate`` runs it):
    from the cache, from a worker that computed it ahead, or now."""
    text = scenario.read_text() if scenario is not None else ""
    key = _key(profile, vref_mm_s, text, seed, controller)
    if key not in _RUNS:
        pending = _PENDING.pop(key, None)
        if pending is not None:
            _RUNS[key] = pending.result()
        else:
            path = None if scenario is None else str(scenario)
            _RUNS[key] = _execute(str(profile), vref_mm_s, path, seed, controller)
    return _RUNS[key]


def cli_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "cranifsm", "--quiet", *args]


def start_cli(*args: str) -> subprocess.Popen[str]:
    """``python -m cranifsm --quiet ARGS`` from the repository's root, started (not awaited)."""
    return subprocess.Popen(
        cli_command(*args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


# --------------------------------------------------------------------------------------------------
# Reading a run back


def phase_entry_s(result: RunData, phase: str) -> float:
    """Loop time of the first entry into ``phase`` (when the world armed the phase's faults)."""
    for event in result.events:
        if event.event == "state_entered" and event.values.get("state") == phase:
            return event.t_s
    raise AssertionError(f"the procedure never entered {phase!r}")


def stage_at(result: RunData, t_s: float) -> str:
    """The procedure's stage (``state/stage``) as the tick at loop time ``t_s`` began."""
    current = ""
    for event in result.events:
        if event.t_s > t_s - EDGE_S:
            break
        if event.event == "stage":
            current = f"{event.values['state']}/{event.values['stage']}"
        elif event.event == "state_entered":
            current = event.values["state"]
    return current


def first_row(mask: np.ndarray, start: int = 0) -> int | None:
    rows = np.flatnonzero(mask[start:])
    return int(rows[0]) + start if rows.size else None


@dataclass
class Reaction:
    """How the safety layer reacted to one run's fault.

    ``onset_row``: the first tick at or after the fault's onset. ``latch_row``: the first tick in
    ``fault``. ``reaction_ticks``: loop periods from the onset tick to the latch tick (a loop overrun
    skips periods, so it may differ from ``reaction_rows``).
    """

    result: RunData
    a: dict[str, np.ndarray]
    onset_s: float
    onset_row: int
    latch_row: int | None
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def summary(self) -> dict[str, Any]:
        return self.result.summary

    @property
    def first_fault(self) -> dict[str, Any]:
        faults = self.summary["faults"]
        assert faults, f"no fault at all; final state {self.summary['final_state']}"
        first: dict[str, Any] = faults[0]
        return first

    @property
    def latch_s(self) -> float:
        assert self.latch_row is not None, "the run never entered fault"
        return float(self.a["t_s"][self.latch_row])

    @property
    def reaction_ticks(self) -> int:
        return round((self.latch_s - float(self.a["t_s"][self.onset_row])) / PERIOD_S)

    @property
    def reaction_rows(self) -> int:
        assert self.latch_row is not None, "the run never entered fault"
        return self.latch_row - self.onset_row

    def after_latch(self, column: str) -> np.ndarray:
        assert self.latch_row is not None, "the run never entered fault"
        return self.a[column][self.latch_row :]


def reaction(result: RunData, phase: str, at_s: float) -> Reaction:
    a = result.arrays
    onset_s = phase_entry_s(result, phase) + at_s
    onset_row = first_row(a["t_s"] >= onset_s - EDGE_S)
    assert onset_row is not None, f"the run ended before the fault's onset at {onset_s:.3f} s"
    latch_row = first_row(a["state"] == FAULT_STATE)
    return Reaction(result, a, onset_s, onset_row, latch_row)


def force_breach_row(a: Mapping[str, np.ndarray], start: int) -> int | None:
    """The first tick from ``start`` on whose measured (tared) sample is beyond a hard force limit. The
    vertical limit holds for the sheath's contact floor (``safety.limits.contact_floor_n``: the reading
    less the most the cut's component may push up, while the burr turns)."""
    turning = ~(a["spindle_rpm"] <= SPINDLE_TURNING_RPM)
    cut_n = np.where(turning, np.minimum(np.abs(a["feed_n"]), FEED_FORCE_LIMIT_N), 0.0)
    floor_n = a["vertical_n"] - CUT_VERTICAL_FRACTION_MAX * cut_n
    beyond = (np.abs(a["feed_n"]) > FEED_FORCE_LIMIT_N) | (floor_n < VERTICAL_FORCE_LIMIT_N)
    return first_row(beyond, start)


def true_force_violations(a: Mapping[str, np.ndarray], summary: Mapping[str, Any]) -> list[str]:
    """What went wrong with the true forces over the whole run (empty: nothing)."""
    problems = []
    true_min_vertical = float(np.nanmin(a["true_vertical_n"]))
    true_max_feed = float(np.nanmax(np.abs(a["true_feed_n"])))
    if summary["dura_breach"] is not False:
        problems.append(f"dura breach reported (true vertical min {summary['true_min_vertical_n']} N)")
    if not true_min_vertical >= DURA_DAMAGE_FORCE_N:
        problems.append(f"true vertical force {true_min_vertical:.2f} N < {DURA_DAMAGE_FORCE_N} N")
    if not true_max_feed <= TRUE_FEED_BOUND_N:
        problems.append(f"true |feed force| {true_max_feed:.2f} N > {TRUE_FEED_BOUND_N:.1f} N")
    return problems


def spindle_decays(speeds: np.ndarray) -> bool:
    """The measured spindle speed never rises and, if it was turning, ends lower than it started."""
    if speeds.size == 0 or not np.isfinite(speeds).all():
        return False
    rises = np.diff(speeds) > 1e-6
    return not rises.any() and (speeds[0] <= 0.0 or speeds[-1] < speeds[0])


# --------------------------------------------------------------------------------------------------
# The measured matrix, for the report

MEASURED: list[dict[str, Any]] = []


def report_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    lines = [
        "| fault kind | phase (stage at onset) | magnitude | first code | state | reaction ticks "
        "(onset → latch) | bound | true min vertical N | true max abs(feed) N |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        cells = [
            r["kind"],
            f"{r['phase']} ({r['stage']})",
            r["magnitude"],
            r["code"],
            r["state"],
            r["reaction_ticks"],
            r["bound"],
            r["true_min_vertical_n"],
            r["true_max_abs_feed_n"],
        ]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"
