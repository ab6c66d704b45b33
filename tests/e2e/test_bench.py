"""``cranifsm bench``: the JSON's keys and the figures that are not timings.

Timings are never asserted here (the machine is shared and noisy); the benchmark itself reports them.
What is asserted is the contract of its JSON and what the benchmark measures that does not depend on
the machine: how many ticks the safety layer takes to stop the feed after a force breach.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from cranifsm.bench.ab import ab_specs
from cranifsm.bench.measure import SAFETY_CASES, percentiles_us
from cranifsm.bench.timer import PIPELINE_PARTS, PipelineTimer

REPO = Path(__file__).resolve().parents[2]
BASELINE = REPO / "docs" / "bench" / "bench_2026-12-14.json"


def bench_cli(*args: str, timeout_s: float) -> subprocess.CompletedProcess[str]:
    """``cranifsm bench --quick`` with ``args``, from the repository's root."""
    return subprocess.run(
        [sys.executable, "-m", "cranifsm", "bench", "--quick", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=timeout_s,
        check=False,
    )


@pytest.fixture(scope="module")
def quick_report() -> dict[str, Any]:
    done = bench_cli("--json", "-", "--compare", str(BASELINE), timeout_s=300)
    assert done.returncode == 0, done.stderr
    assert "bench: tick cost" in done.stderr  # progress is shown on stderr
    report: dict[str, Any] = json.loads(done.stdout)
    return report


@pytest.mark.timeout(300)
def test_json_carries_every_figure(quick_report: dict[str, Any]) -> None:
    r = quick_report
    assert set(r["tick_us"]) == {"p50", "p99", "p999", "max"}
    assert set(r["stages_us"]) == set(PIPELINE_PARTS)
    for stage in PIPELINE_PARTS:
        assert set(r["stages_us"][stage]) == {"p50", "p99"}
    assert r["tick_us"]["p50"] <= r["tick_us"]["p99"] <= r["tick_us"]["p999"] <= r["tick_us"]["max"]
    runs = r["tick_us_runs"]
    assert [run["seed"] for run in runs] == list(range(len(runs)))
    assert sum(run["milling_ticks"] for run in runs) == r["milling_ticks"]
    assert all(run["p50"] <= run["p99"] for run in runs)
    assert r["speedup"] > 0.0
    assert set(r["realtime"]) == {"200", "1000"}
    for rate in ("200", "1000"):
        rt = r["realtime"][rate]
        assert {"jitter_us_p50", "jitter_us_p99", "jitter_us_max", "missed_pct"} <= rt.keys()
        assert 0.0 <= rt["missed_pct"] <= 100.0
    assert {"cpu", "cores", "python"} <= r["machine"].keys()
    assert r["quick"] is True


@pytest.mark.timeout(300)
def test_the_run_is_compared_with_the_baseline_given(quick_report: dict[str, Any]) -> None:
    c = quick_report["comparison"]
    assert c["baseline"] == str(BASELINE)
    baseline = json.loads(BASELINE.read_text())
    tick = next(f for f in c["figures"] if f["name"] == "tick p50 µs")
    assert tick["before"] == baseline["tick_us"]["p50"]
    assert tick["now"] == quick_report["tick_us"]["p50"]
    assert tick["ratio"] == pytest.approx(tick["now"] / tick["before"], abs=1e-3)
    safety = next(f for f in c["figures"] if f["name"] == "safety reaction ticks")
    assert safety["verdict"] == "same"


def test_a_bad_baseline_is_refused_before_anything_runs(tmp_path: Path) -> None:
    bad = tmp_path / "old.json"
    bad.write_text('{"speedup": 20}')
    done = bench_cli("--compare", str(bad), timeout_s=60)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and str(bad) in done.stderr and "tick_us" in done.stderr
    assert "bench:" not in done.stderr  # no measurement started
    assert done.stdout == ""


@pytest.mark.timeout(300)
def test_force_breaches_stop_the_feed_in_the_same_tick(quick_report: dict[str, Any]) -> None:
    cases = quick_report["safety_reaction"]
    assert set(cases) == set(SAFETY_CASES)
    assert cases["sensor_spike"]["code"] == "feed_force_limit"
    assert cases["hard_bone"]["code"] == "feed_force_limit"
    assert cases["surface_step"]["code"] == "vertical_force_limit"
    assert all(c["ticks"] == 0 for c in cases.values())
    assert quick_report["safety_reaction_ticks"] == 0


def test_percentiles_are_in_microseconds() -> None:
    p = percentiles_us([1000 * k for k in range(1, 1001)])  # 1..1000 µs
    assert p["p50"] == pytest.approx(500.5) and p["max"] == 1000.0
    assert math.isclose(p["p99"], 990.01, abs_tol=0.1) and math.isclose(p["p999"], 999.0, abs_tol=0.1)


def test_pipeline_timer_splits_a_tick_into_its_parts() -> None:
    timer = PipelineTimer()
    timer.start()
    for _ in PIPELINE_PARTS:
        timer.mark()
    timer.finish("milling")
    assert timer.states == ["milling"]
    assert sum(timer.part_ns[s][0] for s in PIPELINE_PARTS) == timer.tick_ns[0]


@pytest.mark.timeout(300)
def test_ab_compares_a_tree_with_itself_in_interleaved_pairs() -> None:
    done = bench_cli("--ab", str(REPO), "--json", "-", timeout_s=300)  # --quick: 5 pairs
    assert done.returncode == 0, done.stderr
    assert "bench: A/B pair 5/5 (seed 4)" in done.stderr
    ab = json.loads(done.stdout)["ab"]
    assert ab["before"] == ab["now"] == str(REPO)
    assert ab["pairs"] == 5
    for side in ("before", "now"):
        runs = ab["runs"][side]
        assert [run["seed"] for run in runs] == [0, 1, 2, 3, 4]
        assert all(run["source"] == str(REPO) and run["milling_ticks"] > 0 for run in runs)
    assert {f["name"] for f in ab["figures"]} == {spec.name for spec in ab_specs()}
    for f in ab["figures"]:
        assert f["low"] <= f["ratio"] <= f["high"]  # 5 pairs: the interval is [smallest, largest]
        assert f["coverage"] == pytest.approx(0.9375)
        assert f["verdict"] in ("~", "better", "worse")


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (("--procedure", "0", "--json", "-"), "--procedure: 0: cannot be combined with --json"),
        (("--procedure", "0"), "--procedure: 0: cannot be combined with --quick"),  # the helper's
        (("--procedure", "-1"), "--procedure: -1: a seed must be 0 or more"),
        (("--ab", str(REPO), "--compare", str(BASELINE)), "cannot be combined with --compare"),
        (("--pairs", "6"), "--pairs: 6: only with --ab"),
        (("--ab", str(REPO), "--pairs", "4"), "--pairs: 4: must be at least 5"),
        (("--ab", "/nonexistent/tree"), "--ab: /nonexistent/tree: not a directory"),
    ],
)
def test_bad_ab_and_procedure_options_are_refused_in_one_line(args: tuple[str, ...], says: str) -> None:
    done = bench_cli(*args, timeout_s=60)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and says in done.stderr, done.stderr
    assert done.stdout == ""
