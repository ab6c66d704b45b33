"""The run summary of DESIGN.md section 5 (JSON contract), computed from the tick table.

``rmse_*`` use the measured (tared) force the controller saw, as the paper reports; ``true_*`` the
simulated ground truth; both over the milling phase after its first ``METRIC_SKIP_S``. On the vertical
axis both are of the sheath's contact on the skull's lower surface (the paper's controlled quantity):
the measured one is the reading less the cut's vertical component the controller estimated
(``measured_contact_n``), the true one the world's contact force (on the bone or on the dura). ``settle_s`` is
the time from the start of milling after which the measured error stays within ``SETTLE_BAND`` of the
set-point (None if it never does).

Beyond the contract, two figures describe *how* a run settles, because ``settle_s`` is decided by the
last excursion of the whole run (a hard spot's edge near the end of the path sets it): ``settle_initial_s``
is the time from the start of milling to the first moment after which the error stays inside the band
for ``INITIAL_SETTLE_HOLD_S`` (the initial transient, which is what the paper's "below 5 % within 3 s"
describes), and ``in_band_pct`` the share of the metric window's samples inside the band.

``peak_initial_n`` (DESIGN.md section 5) is the largest *true* |force| over the first ``METRIC_SKIP_S``
of milling: the start's overshoot, which the RMSE window and the window-only ``min_n``/``max_n`` leave
out. It is a magnitude (N, ≥ 0) on both axes, to be read against |``desired_n``|.

**The cut's start.** Milling begins with an approach to the bone (``procedure.phases.milling``); its
first ``METRIC_SKIP_S`` are counted from the *bone contact* (``bone_contact_s``, an extension: seconds
from the milling start to the contact, None without one), which is the milling start itself when the
cutter already touches bone. So ``peak_initial_n`` covers the whole approach and the first
``METRIC_SKIP_S`` of the cut (the ramp's end and its overshoot included), and the RMSE window, ``min_n``,
``max_n`` and ``in_band_pct`` open ``METRIC_SKIP_S`` after the contact: an approach through air is not a
force error, and the cut's initial transient is left out as the paper leaves it out. ``settle_s`` and
``settle_initial_s`` keep DESIGN's reference, the milling start.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from cranifsm.control.base import ForceSetpoints
from cranifsm.control.contact import CUT_VERTICAL_FRACTION_EVENT
from cranifsm.procedure.machine import BREAKTHROUGH_AIR_FRACTION, SPINDLE_STOPPED_RPM
from cranifsm.release import version_keys
from cranifsm.results.table import STATE_INDEX, RunRecord
from cranifsm.vocabulary import State
from safety.limits import DURA_DAMAGE_FORCE_N, FEED_FORCE_LIMIT_N

METRIC_SKIP_S = 3.0
SETTLE_BAND = 0.05
INITIAL_SETTLE_HOLD_S = 1.0
"""``settle_initial_s`` needs the error to stay inside the band for this long."""


class Fault(Protocol):
    @property
    def code(self) -> str: ...
    @property
    def state(self) -> str: ...
    @property
    def t_s(self) -> float: ...
    @property
    def detail(self) -> str: ...


class Outcome(Protocol):
    """What the summary reads of a procedure: a live ``Procedure``, or one replayed from a recording."""

    @property
    def state(self) -> str: ...
    @property
    def states_visited(self) -> Sequence[str]: ...
    @property
    def faults(self) -> Sequence[Fault]: ...
    @property
    def milling_started_s(self) -> float | None: ...
    @property
    def bone_contact_s(self) -> float | None: ...


def _num(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), 6)


def axis_metrics(
    t_s: np.ndarray,
    measured: np.ndarray,
    true: np.ndarray,
    desired: float,
    milling_start_s: float | None,
    cut_start_s: float | None = None,
) -> dict[str, Any]:
    """Metrics of one force axis over the milling rows given (``t_s`` etc. restricted to milling); the
    first ``METRIC_SKIP_S`` are counted from ``cut_start_s`` (the bone contact; the milling start if
    None or earlier)."""
    out: dict[str, Any] = {"desired_n": desired}
    empty = {
        "rmse_n": None,
        "rmse_pct": None,
        "true_rmse_n": None,
        "true_rmse_pct": None,
        "settle_s": None,
        "min_n": None,
        "max_n": None,
        "settle_initial_s": None,
        "in_band_pct": None,
        "peak_initial_n": None,
    }
    if milling_start_s is None or t_s.size == 0:
        return out | empty
    cut_s = milling_start_s if cut_start_s is None else max(cut_start_s, milling_start_s)
    window = t_s >= cut_s + METRIC_SKIP_S
    settle = settle_time(t_s, measured, desired, milling_start_s)
    initial = initial_settle_time(t_s, measured, desired, milling_start_s)
    settling = {
        "settle_s": _num(settle) if settle is not None else None,
        "settle_initial_s": _num(initial) if initial is not None else None,
        "peak_initial_n": initial_peak(t_s, true, cut_s),
    }
    if not window.any():
        return out | empty | settling
    m, tr = measured[window], true[window]
    in_band = np.abs(m - desired) <= SETTLE_BAND * abs(desired)
    rmse = float(np.sqrt(np.mean((m - desired) ** 2)))
    true_rmse = float(np.sqrt(np.mean((tr - desired) ** 2))) if np.isfinite(tr).all() else math.nan
    scale = 100.0 / abs(desired)
    return out | {
        "rmse_n": _num(rmse),
        "rmse_pct": _num(rmse * scale),
        "true_rmse_n": _num(true_rmse),
        "true_rmse_pct": _num(true_rmse * scale),
        "settle_s": settling["settle_s"],
        "min_n": _num(float(np.min(m))),
        "max_n": _num(float(np.max(m))),
        "settle_initial_s": settling["settle_initial_s"],
        "in_band_pct": _num(100.0 * float(np.mean(in_band))),
        "peak_initial_n": settling["peak_initial_n"],
    }


def initial_peak(t_s: np.ndarray, true: np.ndarray, start_s: float) -> float | None:
    """max |true force| over the milling samples before ``start_s + METRIC_SKIP_S`` (N), ``start_s`` the
    cut's start: every sample from the milling start on, the approach's included; None without ground
    truth (a real run) or without such samples."""
    first = true[t_s < start_s + METRIC_SKIP_S]
    if first.size == 0 or not np.isfinite(first).all():
        return None
    return _num(float(np.max(np.abs(first))))


def settle_time(t_s: np.ndarray, measured: np.ndarray, desired: float, start_s: float) -> float | None:
    """Seconds from ``start_s`` after which |measured − desired| ≤ SETTLE_BAND·|desired| for good."""
    outside = np.flatnonzero(~(np.abs(measured - desired) <= SETTLE_BAND * abs(desired)))
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    if last + 1 >= t_s.size:
        return None
    return float(t_s[last + 1] - start_s)


def initial_settle_time(
    t_s: np.ndarray,
    measured: np.ndarray,
    desired: float,
    start_s: float,
    hold_s: float = INITIAL_SETTLE_HOLD_S,
) -> float | None:
    """Seconds from ``start_s`` to the first sample after which the error stays inside SETTLE_BAND for
    ``hold_s`` (None if it never does)."""
    inside = np.abs(measured - desired) <= SETTLE_BAND * abs(desired)
    run_start: int | None = None
    for i in range(t_s.size):
        if not inside[i]:
            run_start = None
            continue
        if run_start is None:
            run_start = i
        if t_s[i] - t_s[run_start] >= hold_s:
            return float(t_s[run_start] - start_s)
    return None


def with_timing(summary: dict[str, Any], wall_s: float) -> dict[str, Any]:
    """``summary`` with the command line's timing keys added: ``wall_s`` (the run's wall time, s, to the
    ms) and ``speedup`` (simulated seconds per wall second)."""
    summary["wall_s"] = round(wall_s, 3)
    summary["speedup"] = round(summary["duration_s"] / wall_s, 1) if wall_s > 0 else None
    return summary


@dataclass(frozen=True, slots=True)
class FaultSummary:
    """One entry of ``faults``: a fault as the safety monitor decided it."""

    code: str
    state: str
    t_s: float
    detail: str


@dataclass(frozen=True, slots=True)
class AxisSummary:
    """The metrics of one force axis over milling (``vertical`` and ``feed``); None where there is no
    milling window. Field order is the JSON's."""

    desired_n: float
    rmse_n: float | None
    rmse_pct: float | None
    true_rmse_n: float | None
    true_rmse_pct: float | None
    settle_s: float | None
    min_n: float | None
    max_n: float | None
    settle_initial_s: float | None
    in_band_pct: float | None
    peak_initial_n: float | None
    """Extension: the largest true |force| over the first ``METRIC_SKIP_S`` of milling (N)."""


@dataclass(frozen=True, slots=True)
class RunSummary:
    """The run summary of DESIGN.md section 5, typed. ``to_json_dict`` gives the contract's JSON object
    (key order included); the command line adds ``overruns``, ``wall_s`` and ``speedup`` to it."""

    final_state: str
    states_visited: tuple[str, ...]
    faults: tuple[FaultSummary, ...]
    duration_s: float | None
    ticks: int
    milled_mm: float | None
    vertical: AxisSummary
    feed: AxisSummary
    true_min_vertical_n: float | None
    true_max_abs_feed_n: float | None
    dura_breach: bool
    feed_breach: bool
    spindle_stopped_s: float | None = None
    """Extension: seconds from the first fault until the spindle was below ``SPINDLE_STOPPED_RPM``
    (None without a fault, or if it never stopped within the run)."""
    bone_contact_s: float | None = None
    """Extension: seconds from the milling start to the approach's bone contact, from which the
    metrics' first ``METRIC_SKIP_S`` are counted (0 when the cutter touched bone at once; None without
    milling or without contact)."""

    def to_json_dict(self) -> dict[str, Any]:
        """The JSON object of DESIGN.md section 5, keys in this class's field order."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["states_visited"] = list(self.states_visited)
        out["faults"] = [dataclasses.asdict(f) for f in self.faults]
        out["vertical"] = dataclasses.asdict(self.vertical)
        out["feed"] = dataclasses.asdict(self.feed)
        out.update(version_keys())  # extensions: the release's and the contract's version
        return out


def without_breakthrough(
    milling: np.ndarray, feed_n: np.ndarray, true_feed_n: np.ndarray, feed_magnitude_n: float
) -> np.ndarray:
    """``milling`` without its trailing rows in which the burr cuts air: where the path really ends
    before the plan's end (the burr hole's registration, the arm's calibration), the cutter breaks
    through into the end's burr hole and milling ends a tick or two later, when the procedure sees it
    (``procedure.machine.BREAKTHROUGH_AIR_FRACTION``). Those rows hold no force to control; counted, two
    of them would add 2 % to a 24 s window's RMSE. A row is kept while the measured and (where there is
    one) the true feed force both show cutting, so only the tail is cut, never a stretch inside."""
    rows = np.flatnonzero(milling)
    if rows.size == 0:
        return milling
    threshold_n = BREAKTHROUGH_AIR_FRACTION * feed_magnitude_n
    true_cutting = ~np.isfinite(true_feed_n[rows]) | (-true_feed_n[rows] >= threshold_n)
    cutting = (-feed_n[rows] >= threshold_n) & true_cutting
    last = np.flatnonzero(cutting)
    if last.size == 0:
        return milling  # it never cut: nothing is a breakthrough, and the metrics show it
    kept = milling.copy()
    kept[rows[last[-1] + 1 :]] = False
    return kept


BONE_CONTACT_EVENT = "bone_contact"
"""The approach's event; its ``drag_n`` is the drag the contact estimate takes off the feed."""


def _drift_n(arrays: dict[str, np.ndarray], column: str) -> np.ndarray | float:
    """The observer's drift correction per row (``cranifsm.control.drift``); 0 where the table has
    none (a table from before the observer, a row without a value)."""
    drift = arrays.get(column)
    return 0.0 if drift is None else np.where(np.isfinite(drift), drift, 0.0)


def held_feed_n(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """The feed force the controller held, per row: the reading less the F/T drift the observer took
    off it (``drift_feed_n``)."""
    return arrays["feed_n"] - _drift_n(arrays, "drift_feed_n")


def measured_contact_n(record: RunRecord, arrays: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """The vertical force the controller held, per row: the reading less the F/T drift the observer
    took off it (``drift_vertical_n``) and less the cut's vertical component it estimated,
    ``vertical − k̂(t)·(|feed| − D̂)`` of the held forces, D̂ the sheath's drag of the ``bone_contact``
    event (0 without one), with k̂(t) the last ``cut_vertical_fraction`` event at
    or before the row (0 before the first). The run's table keeps the raw reading and the drift."""
    a = record.arrays() if arrays is None else arrays
    t, vertical = a["t_s"], a["vertical_n"] - _drift_n(a, "drift_vertical_n")
    changes = [
        (e.t_s, float(e.values["fraction"])) for e in record.events if e.event == CUT_VERTICAL_FRACTION_EVENT
    ]
    if not changes:
        return vertical
    # The sheath's drag the approach measured (control.contact): no cut, so no vertical component.
    drags = [float(e.values.get("drag_n", 0.0)) for e in record.events if e.event == BONE_CONTACT_EVENT]
    # The estimate's own D̂ when it tells it (control.contact: measured, or from the window's intercept).
    drags += [
        float(e.values["drag_n"])
        for e in record.events
        if e.event == CUT_VERTICAL_FRACTION_EVENT and "drag_n" in e.values
    ]
    drag_n = drags[-1] if drags and math.isfinite(drags[-1]) else 0.0
    fraction = np.zeros_like(t)
    for t_s, k in changes:
        fraction[t >= t_s - 1e-9] = k
    return vertical - fraction * (np.abs(held_feed_n(a)) - drag_n)


def run_summary(record: RunRecord, procedure: Outcome, setpoints: ForceSetpoints) -> RunSummary:
    """The typed summary of one run's table and outcome. The force metrics are over the milling rows up
    to a breakthrough at the path's end (``without_breakthrough``)."""
    a = record.arrays()
    t = a["t_s"]
    milling = without_breakthrough(
        a["state"] == STATE_INDEX[State.MILLING], a["feed_n"], a["true_feed_n"], setpoints.feed_magnitude_n
    )
    start = procedure.milling_started_s
    contact = getattr(procedure, "bone_contact_s", None)  # an Outcome from before the approach has none
    true_v, true_f = a["true_vertical_n"], a["true_feed_n"]
    has_truth = bool(np.isfinite(true_v).any())
    true_min_v = float(np.nanmin(true_v)) if has_truth else math.nan
    true_max_f = float(np.nanmax(np.abs(true_f))) if has_truth else math.nan
    return RunSummary(
        final_state=procedure.state,
        states_visited=tuple(procedure.states_visited),
        faults=tuple(FaultSummary(f.code, f.state, round(f.t_s, 6), f.detail) for f in procedure.faults),
        duration_s=_num(float(t[-1] - t[0]) if t.size else 0.0),
        ticks=int(t.size),
        milled_mm=_num(float(np.nanmax(a["milled_mm"]))) if np.isfinite(a["milled_mm"]).any() else None,
        vertical=AxisSummary(
            **axis_metrics(
                t[milling],
                measured_contact_n(record, a)[milling],
                true_v[milling],
                setpoints.vertical_n,
                start,
                contact,
            )
        ),
        feed=AxisSummary(
            **axis_metrics(
                t[milling],
                held_feed_n(a)[milling],
                true_f[milling],
                -setpoints.feed_magnitude_n,
                start,
                contact,
            )
        ),
        true_min_vertical_n=_num(true_min_v),
        true_max_abs_feed_n=_num(true_max_f),
        dura_breach=bool(has_truth and true_min_v < DURA_DAMAGE_FORCE_N),
        feed_breach=bool(has_truth and true_max_f > FEED_FORCE_LIMIT_N),
        spindle_stopped_s=spindle_stopped_s(t, a["spindle_rpm"], procedure.faults),
        bone_contact_s=_num(contact - start) if contact is not None and start is not None else None,
    )


def summarize(record: RunRecord, procedure: Outcome, setpoints: ForceSetpoints) -> dict[str, Any]:
    """The summary as its JSON object (``run_summary(...).to_json_dict()``)."""
    return run_summary(record, procedure, setpoints).to_json_dict()


def spindle_stopped_s(t_s: np.ndarray, spindle_rpm: np.ndarray, faults: Sequence[Fault]) -> float | None:
    """Seconds from the run's first fault to the first tick whose measured spindle speed is below
    ``SPINDLE_STOPPED_RPM`` (0 if it was already stopped); None without a fault, or if it never
    stopped within the run."""
    if not faults:
        return None
    fault_s = faults[0].t_s
    stopped = np.flatnonzero((t_s >= fault_s - 1e-9) & (spindle_rpm < SPINDLE_STOPPED_RPM))
    return _num(float(t_s[stopped[0]] - fault_s)) if stopped.size else None
