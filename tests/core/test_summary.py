"""The summary's figures against values worked by hand on a synthetic tick table."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from cranifsm.control.base import ForceSetpoints
from cranifsm.results.summary import (
    METRIC_SKIP_S,
    axis_metrics,
    initial_settle_time,
    settle_time,
    spindle_stopped_s,
    summarize,
)
from cranifsm.results.table import COLUMNS, STATE_INDEX, RunRecord


def test_rmse_skips_the_first_seconds_of_milling() -> None:
    t = np.arange(0.0, 10.0, 0.005)
    measured = np.where(t < METRIC_SKIP_S, 5.0, 2.0)  # a large error only in the first 3 s
    measured[t >= 5.0] = 2.1  # +0.1 N over the last 5 s of the 7 s window
    true = np.full_like(t, 2.0)
    m = axis_metrics(t, measured, true, 2.0, 0.0)
    expected = math.sqrt(0.1**2 * (5.0 / 7.0))
    assert m["rmse_n"] == pytest.approx(expected, rel=1e-3)
    assert m["rmse_pct"] == pytest.approx(expected / 2.0 * 100.0, rel=1e-3)
    assert m["true_rmse_n"] == 0.0
    assert m["min_n"] == 2.0 and m["max_n"] == pytest.approx(2.1)


def test_negative_setpoint_uses_magnitude_for_percent() -> None:
    t = np.arange(0.0, 6.0, 0.005)
    measured = np.full_like(t, -5.5)
    m = axis_metrics(t, measured, measured, -5.0, 0.0)
    assert m["rmse_n"] == pytest.approx(0.5) and m["rmse_pct"] == pytest.approx(10.0)


def test_settle_time_is_after_the_last_excursion() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    measured = np.full_like(t, 2.0)
    measured[t == 1.0] = 2.5
    measured[t == 4.0] = 1.8  # 10 % off: the last excursion
    measured[t == 6.0] = 2.09  # inside 5 %
    assert settle_time(t, measured, 2.0, 0.0) == pytest.approx(4.5)


def test_settle_time_none_when_it_never_settles() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    measured = np.full_like(t, 2.0)
    measured[-1] = 3.0
    assert settle_time(t, measured, 2.0, 0.0) is None


def test_no_milling_gives_empty_metrics() -> None:
    m = axis_metrics(np.array([]), np.array([]), np.array([]), 2.0, None)
    assert m["desired_n"] == 2.0 and m["rmse_n"] is None and m["settle_s"] is None


def test_initial_settle_time_is_the_first_entry_that_holds() -> None:
    t = np.arange(0.0, 10.0, 0.5)
    measured = np.full_like(t, 2.0)
    measured[t <= 1.0] = 1.0  # the start-up transient
    measured[t == 2.5] = 2.5  # in band for 1.5..2.0 only (0.5 s < the hold)
    measured[t == 7.0] = 2.5  # a late excursion after a long stay in the band
    assert initial_settle_time(t, measured, 2.0, 0.0) == pytest.approx(3.0)
    assert settle_time(t, measured, 2.0, 0.0) == pytest.approx(7.5)


def test_initial_settle_time_none_without_a_long_enough_stay() -> None:
    t = np.arange(0.0, 3.0, 0.5)
    measured = np.where(np.arange(t.size) % 2 == 0, 2.0, 3.0)
    assert initial_settle_time(t, measured, 2.0, 0.0) is None


def test_in_band_share_counts_window_samples() -> None:
    t = np.arange(0.0, 13.0, 1.0)  # window t >= 3: 10 samples
    measured = np.full_like(t, 2.0)
    measured[[5, 9]] = 2.5
    m = axis_metrics(t, measured, measured, 2.0, 0.0)
    assert m["in_band_pct"] == pytest.approx(80.0)


def test_milling_that_started_with_no_rows_gives_empty_metrics() -> None:
    """A fault in milling's first tick: a start time but no rows. No figure, not a settle time of 0."""
    m = axis_metrics(np.array([]), np.array([]), np.array([]), 2.0, 5.0)
    assert m["rmse_n"] is None and m["settle_s"] is None and m["settle_initial_s"] is None


def test_milling_shorter_than_the_skip_has_settling_but_no_rmse() -> None:
    t = np.arange(0.0, METRIC_SKIP_S - 1.0, 0.005)
    measured = np.where(t < 0.5, 1.0, 2.0)
    m = axis_metrics(t, measured, measured, 2.0, 0.0)
    assert m["rmse_n"] is None and m["in_band_pct"] is None and m["min_n"] is None
    assert m["settle_s"] == pytest.approx(0.5) and m["settle_initial_s"] == pytest.approx(0.5)


def test_settle_time_is_zero_when_always_in_band() -> None:
    t = np.arange(0.0, 2.0, 0.5)
    assert settle_time(t, np.full_like(t, 2.05), 2.0, 0.0) == 0.0


@dataclass
class _Fault:
    code: str
    state: str
    t_s: float
    detail: str


@dataclass
class _Outcome:
    state: str = "done"
    states_visited: tuple[str, ...] = ("idle", "positioning", "milling", "retraction", "done")
    faults: tuple[_Fault, ...] = ()
    milling_started_s: float | None = 1.0


SETPOINTS = ForceSetpoints(vertical_n=2.0, feed_magnitude_n=5.0, vref_mm_s=0.1)


def _record(rows: list[tuple[str, float, float, float, float, float]]) -> RunRecord:
    """Rows of (state, t_s, vertical_n, feed_n, true_vertical_n, true_feed_n); the rest NaN or 0."""
    record = RunRecord()
    for state, t_s, vertical_n, feed_n, true_vertical_n, true_feed_n in rows:
        values = dict.fromkeys(COLUMNS, math.nan) | {
            "t_s": t_s,
            "state": float(STATE_INDEX[state]),
            "vertical_n": vertical_n,
            "feed_n": feed_n,
            "true_vertical_n": true_vertical_n,
            "true_feed_n": true_feed_n,
        }
        record.add_row(tuple(values[c] for c in COLUMNS))
    return record


def test_the_force_figures_come_from_the_milling_rows_only() -> None:
    """Before milling the forces are far off (no contact); the figures must not see those rows."""
    rows = [("positioning", 0.005 * i, 0.0, 0.0, 0.0, 0.0) for i in range(200)]
    rows += [("milling", 1.0 + 0.005 * i, 2.0, -5.0, 2.0, -5.0) for i in range(1400)]
    summary = summarize(_record(rows), _Outcome(), SETPOINTS)
    assert summary["ticks"] == 1600 and summary["duration_s"] == pytest.approx(7.995)
    assert summary["vertical"]["rmse_n"] == 0.0 and summary["feed"]["rmse_n"] == 0.0
    assert summary["vertical"]["settle_s"] == 0.0 and summary["feed"]["desired_n"] == -5.0
    assert summary["milled_mm"] is None  # no world truth of the milled length in these rows
    assert not summary["dura_breach"] and not summary["feed_breach"]


@pytest.mark.parametrize(
    ("true_vertical_n", "true_feed_n", "dura", "feed"),
    [(-6.5, -5.0, True, False), (2.0, -31.0, False, True), (math.nan, math.nan, False, False)],
    ids=["dura", "feed", "no_truth"],
)
def test_breaches_are_judged_on_the_true_forces(
    true_vertical_n: float, true_feed_n: float, dura: bool, feed: bool
) -> None:
    """The true force (the world's, not the sensor's) beyond the dura's damage force or the feed limit
    (DURA_DAMAGE_FORCE_N, −6.24 N; FEED_FORCE_LIMIT_N, 30 N) marks a breach; a run without a world (real
    hardware) has none to judge."""
    rows = [("milling", 0.005 * i, 2.0, -5.0, 2.0, -5.0) for i in range(10)]
    rows.append(("milling", 0.05, 2.0, -5.0, true_vertical_n, true_feed_n))
    summary = summarize(_record(rows), _Outcome(milling_started_s=0.0), SETPOINTS)
    assert (summary["dura_breach"], summary["feed_breach"]) == (dura, feed)


DESIGN_KEYS = [
    "final_state",
    "states_visited",
    "faults",
    "duration_s",
    "ticks",
    "milled_mm",
    "vertical",
    "feed",
    "true_min_vertical_n",
    "true_max_abs_feed_n",
    "dura_breach",
    "feed_breach",
    "spindle_stopped_s",
    "bone_contact_s",
    "cranifsm_version",
    "contract_version",
]
AXIS_KEYS = [
    "desired_n",
    "rmse_n",
    "rmse_pct",
    "true_rmse_n",
    "true_rmse_pct",
    "settle_s",
    "min_n",
    "max_n",
    "settle_initial_s",
    "in_band_pct",
    "peak_initial_n",
]


def test_the_typed_summary_gives_the_contracts_json_in_its_order() -> None:
    from cranifsm.results.summary import run_summary

    rows = [("milling", 1.0 + 0.005 * i, 2.0, -5.0, 2.0, -5.0) for i in range(1400)]
    outcome = _Outcome(state="fault", faults=(_Fault("estop", "milling", 3.1234567, "pressed"),))
    typed = run_summary(_record(rows), outcome, SETPOINTS)
    assert typed.faults[0].t_s == 3.123457 and typed.vertical.desired_n == 2.0
    as_json = typed.to_json_dict()
    assert list(as_json) == DESIGN_KEYS
    assert list(as_json["vertical"]) == AXIS_KEYS and list(as_json["feed"]) == AXIS_KEYS
    assert as_json["faults"] == [{"code": "estop", "state": "milling", "t_s": 3.123457, "detail": "pressed"}]
    assert as_json["states_visited"] == list(outcome.states_visited)
    assert as_json == summarize(_record(rows), outcome, SETPOINTS)


def test_spindle_stopped_s_counts_from_the_first_fault_to_below_100_rpm() -> None:
    t = np.arange(0.0, 3.0, 0.005)
    rpm = np.where(t < 1.0, 60_000.0, np.maximum(0.0, 60_000.0 - 200_000.0 * (t - 1.0)))
    # From 1.0 s the speed falls 200,000 rpm/s: below 100 rpm once 59,900 rpm are gone, at 1.2995 s.
    stopped = spindle_stopped_s(t, rpm, [_Fault("estop", "milling", 1.0, ""), _Fault("x", "fault", 2.0, "")])
    assert stopped == pytest.approx(0.3, abs=0.005)
    assert spindle_stopped_s(t, rpm, []) is None
    assert spindle_stopped_s(t, np.full_like(t, 50_000.0), [_Fault("estop", "milling", 1.0, "")]) is None
    assert spindle_stopped_s(t, np.zeros_like(t), [_Fault("estop", "idle", 0.5, "")]) == 0.0


def test_the_initial_peak_is_the_largest_true_magnitude_of_the_first_3_s_only() -> None:
    t = np.arange(0.0, 10.0, 0.005)
    true = np.full_like(t, -15.0)
    true[(t > 0.4) & (t < 0.5)] = -19.5  # the start's overshoot, inside the first 3 s
    true[t > 6.0] = -25.0  # a hard spot later: the RMSE window's business, not the start's
    measured = true + 0.1
    m = axis_metrics(t + 1.0, measured, true, -15.0, 1.0)
    assert m["peak_initial_n"] == pytest.approx(19.5)
    assert m["max_n"] == pytest.approx(-14.9)  # the window-only figure never saw the start


def test_the_initial_peak_needs_ground_truth() -> None:
    t = np.arange(0.0, 5.0, 0.005)
    m = axis_metrics(t, np.full_like(t, 2.0), np.full_like(t, np.nan), 2.0, 0.0)
    assert m["peak_initial_n"] is None and m["rmse_n"] is not None


def test_the_start_window_counts_from_the_bone_contact() -> None:
    # 4 s of approach (no force), contact at 4 s, an overshoot to 7 N at 6 s (2 s into the cut), then the
    # set-point. Counted from the milling start the window would open at 3 s and the peak miss 6 s.
    t = np.arange(0.0, 12.0, 0.005)
    true = np.where(t < 4.0, 0.0, 5.0)
    true[(t >= 6.0) & (t < 6.1)] = 7.0
    measured = true.copy()
    from_start = axis_metrics(t, -measured, -true, -5.0, 0.0)
    from_contact = axis_metrics(t, -measured, -true, -5.0, 0.0, 4.0)
    assert from_start["peak_initial_n"] == 0.0  # only the approach's air: the overshoot hides later
    assert from_contact["peak_initial_n"] == 7.0
    assert from_contact["rmse_n"] == 0.0  # the window opens at 7 s: after the start's transient
    assert from_start["rmse_n"] > 0.5  # the approach's second of air counted as force error
    # The settle times keep DESIGN's reference, the milling start.
    assert from_contact["settle_s"] == pytest.approx(6.1)
    # A contact "before" the milling start counts from the milling start.
    assert axis_metrics(t, -measured, -true, -5.0, 4.0, 1.0)["peak_initial_n"] == 7.0
