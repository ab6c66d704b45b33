"""``cranifsm bench --compare``: figures against a baseline report, judged against the runs' noise."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

from cranifsm.bench.compare import (
    BETTER,
    CHANGED,
    SAME,
    UNKNOWN_NOISE,
    WITHIN_NOISE,
    WORSE,
    compare,
    comparison_json,
    format_comparison,
    load_report,
    noise_band,
)
from cranifsm.bench.timer import PIPELINE_PARTS
from cranifsm.errors import InputError

REPO = Path(__file__).resolve().parents[2]


def report(
    p50_us: float = 200.0, runs: tuple[tuple[float, float], ...] = ((190.0, 400.0), (210.0, 440.0))
) -> dict[str, Any]:
    """A minimal report: every figure the comparison reads, timings scaled from ``p50_us``."""
    return {
        "quick": False,
        "tick_us": {"p50": p50_us, "p99": 2 * p50_us, "p999": 4 * p50_us, "max": 8 * p50_us},
        "tick_us_runs": [
            {"seed": k, "milling_ticks": 1000, "p50": p50, "p99": p99} for k, (p50, p99) in enumerate(runs)
        ],
        "stages_us": {
            stage: {"p50": p50_us / len(PIPELINE_PARTS), "p99": p50_us} for stage in PIPELINE_PARTS
        },
        "world_us": {"p50": 20.0, "p99": 50.0},
        "speedup": 1000.0 / p50_us,
        "realtime": {"200": {"missed_pct": 0.0}, "1000": {"missed_pct": 0.5}},
        "safety_reaction_ticks": 0,
        "peak_rss_mb": 85.0,
    }


def verdicts(before: dict[str, Any], now: dict[str, Any]) -> dict[str, str]:
    return {f.name: f.verdict for f in compare(before, now)[1]}


def test_the_noise_band_is_the_spread_of_both_reports_runs() -> None:
    before = report(runs=((190.0, 400.0), (200.0, 420.0)))
    now = report(runs=((228.0, 500.0),))
    assert noise_band(before, now) == pytest.approx(228.0 / 190.0)
    assert noise_band(before, now, "p99") == pytest.approx(500.0 / 400.0)
    del before["tick_us_runs"]  # a report from before per-run figures existed
    assert noise_band(before, now) is None
    # A run that timed 0 µs (a broken report) gives no band rather than a division by zero.
    assert noise_band(report(runs=((0.0, 400.0),)), now) is None


def test_a_change_within_the_runs_spread_is_noise_and_beyond_it_is_named() -> None:
    base = report(200.0)  # runs 190 and 210: together with the same runs now, band 210/190 ≈ 1.105
    assert verdicts(base, report(215.0))["tick p50 µs"] == WITHIN_NOISE
    faster = verdicts(base, report(150.0))
    assert faster["tick p50 µs"] == BETTER and faster["speed-up ×"] == BETTER
    assert faster["step p50 µs"] == BETTER
    slower = verdicts(base, report(260.0))
    assert slower["tick p50 µs"] == WORSE and slower["speed-up ×"] == WORSE


def test_tails_without_per_run_figures_are_not_judged() -> None:
    v = verdicts(report(200.0), report(100.0))
    assert v["tick p999 µs"] == UNKNOWN_NOISE and v["tick max µs"] == UNKNOWN_NOISE
    assert v["tick p99 µs"] == BETTER  # per-run p99s exist: 400 → 200 is beyond their spread


def test_amounts_and_the_safety_requirement() -> None:
    base = report()
    now = copy.deepcopy(base)
    assert verdicts(base, now)["safety reaction ticks"] == SAME
    now["safety_reaction_ticks"] = 1
    now["realtime"]["200"]["missed_pct"] = 0.2
    now["peak_rss_mb"] = 80.0
    v = verdicts(base, now)
    assert v["safety reaction ticks"] == CHANGED  # never "worse but fine": it must stay 0
    assert v["200 Hz missed %"] == WORSE
    assert v["peak RSS MB"] == BETTER
    figures = {f.name: f for f in compare(base, now)[1]}
    assert figures["200 Hz missed %"].ratio is None  # 0 before: no ratio
    assert figures["peak RSS MB"].ratio == pytest.approx(80.0 / 85.0)


def test_a_missing_figure_is_shown_as_unknown() -> None:
    base = report()
    del base["world_us"]
    figure = next(f for f in compare(base, report())[1] if f.name == "world p50 µs")
    assert (figure.before, figure.ratio, figure.verdict) == (None, None, UNKNOWN_NOISE)


def test_a_missing_figure_and_a_missing_band_read_as_such_in_the_table_and_the_json() -> None:
    base, now = report(runs=()), report()
    del base["world_us"]
    band, figures = compare(base, now)
    assert band is None  # the baseline has no per-run figures
    row = next(
        line
        for line in format_comparison(Path("old.json"), base, now, band, figures).splitlines()
        if "world p50" in line
    )
    assert row.split()[-4:] == ["—", "20", "—", UNKNOWN_NOISE]
    assert "noise band unknown" in format_comparison(Path("old.json"), base, now, band, figures)
    out = comparison_json(Path("old.json"), band, figures)
    assert out["baseline"] == "old.json" and out["noise_band"] is None
    world = next(f for f in out["figures"] if f["name"] == "world p50 µs")
    assert (world["before"], world["now"], world["ratio"]) == (None, 20.0, None)


def test_the_json_rounds_the_band_and_the_ratios() -> None:
    base, now = report(), report(230.0)
    band, figures = compare(base, now)
    out = comparison_json(Path("old.json"), band, figures)
    assert out["noise_band"] == round(210.0 / 190.0, 3)  # the per-run p50s of both reports
    tick = next(f for f in out["figures"] if f["name"] == "tick p50 µs")
    assert tick["ratio"] == round(230.0 / 200.0, 3) and tick["verdict"] == WORSE


def test_the_table_names_the_baseline_the_band_and_a_quick_run() -> None:
    base, now = report(), report(150.0)
    now["quick"] = True
    band, figures = compare(base, now)
    text = format_comparison(Path("old.json"), base, now, band, figures)
    assert "compared with old.json: noise band ×1.11" in text
    assert "--quick" in text
    assert any(
        line.split()[:2] == ["tick", "p50"] and line.rstrip().endswith(BETTER) for line in text.splitlines()
    )


def test_the_committed_baseline_reads_as_a_report() -> None:
    baseline = load_report(REPO / "docs" / "bench" / "bench_2026-12-14.json")
    band, figures = compare(baseline, baseline)
    assert band is not None and band >= 1.0
    assert all(f.verdict in (WITHIN_NOISE, SAME, UNKNOWN_NOISE) for f in figures)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (None, "No such file"),
        ("[1, 2]", "not a cranifsm bench report"),
        ('{"tick_us": ', "not JSON"),
        ('{"tick_us": {}}', "stages_us: missing"),
    ],
)
def test_a_file_that_is_not_a_report_is_one_line_error(
    tmp_path: Path, text: str | None, message: str
) -> None:
    path = tmp_path / "baseline.json"
    if text is not None:
        path.write_text(text)
    with pytest.raises(InputError, match=message) as caught:
        load_report(path)
    assert "\n" not in str(caught.value)
    assert str(path) in str(caught.value)


def test_a_report_written_by_bench_round_trips(tmp_path: Path) -> None:
    path = tmp_path / "r.json"
    path.write_text(json.dumps(report()))
    assert load_report(path) == report()
