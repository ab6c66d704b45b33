"""``cranifsm bench --ab``: interleaved pairs, the interval for the median ratio, and its verdicts.

The statistics and the pairing are pure logic and are tested here with made-up runs; one test starts a
real child to check that a run which imported its code from outside its tree is refused.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cranifsm.bench.ab import (
    BEFORE,
    NOW,
    AbRunError,
    ab_specs,
    check_measurable,
    check_tree,
    median_interval,
    paired_figures,
    run_pairs,
    run_procedure,
)
from cranifsm.bench.compare import BETTER, UNKNOWN_NOISE, WITHIN_NOISE, WORSE
from cranifsm.bench.timer import PIPELINE_PARTS
from cranifsm.errors import InputError

REPO = Path(__file__).resolve().parents[2]


def run(tick_p50_us: float, speedup: float = 20.0, seed: int = 0) -> dict[str, Any]:
    """One made-up procedure: every timing scaled from ``tick_p50_us``."""
    return {
        "seed": seed,
        "source": "/nowhere",
        "tick_us": {"p50": tick_p50_us, "p99": 2.5 * tick_p50_us},
        "stages_us": {stage: {"p50": tick_p50_us / len(PIPELINE_PARTS)} for stage in PIPELINE_PARTS},
        "world_us": {"p50": tick_p50_us / 8},
        "speedup": speedup,
    }


def figure(figures: list[Any], name: str) -> Any:
    return next(f for f in figures if f.name == name)


# ------------------------------------------------------------------------------ the median's interval
def test_the_interval_is_the_order_statistics_the_sign_test_gives() -> None:
    # n = 8: P(B ≤ 1) = 9/256, so [x(2), x(7)] covers 1 − 18/256 = 0.93; [x(3), x(6)] only 0.71.
    low, high, coverage = median_interval([8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0]) or (0, 0, 0)
    assert (low, high) == (2.0, 7.0)
    assert coverage == pytest.approx(1.0 - 18.0 / 256.0)
    # n = 5: only [min, max] reaches 0.9 (0.9375); n = 4 cannot (0.875).
    assert median_interval([5.0, 4.0, 3.0, 2.0, 1.0]) == (1.0, 5.0, pytest.approx(0.9375))
    assert median_interval([1.0, 2.0, 3.0, 4.0]) is None
    assert median_interval([1.0, 2.0, 3.0, 4.0], confidence=0.85) == (1.0, 4.0, pytest.approx(0.875))


def test_the_interval_covers_the_true_median_as_often_as_it_says() -> None:
    # A skewed distribution (a tick's cost is): lognormal, true median exp(0) = 1.
    rng = np.random.default_rng(7)
    trials = 4000
    for n in (5, 8, 12):
        hits = 0
        coverage = 0.0
        for _ in range(trials):
            interval = median_interval(rng.lognormal(0.0, 0.5, n).tolist())
            assert interval is not None
            low, high, coverage = interval
            hits += low <= 1.0 <= high
        # Binomial standard error at 4000 trials is under 0.005: 0.02 is four of them.
        assert hits / trials == pytest.approx(coverage, abs=0.02)
        assert coverage >= 0.9


# ------------------------------------------------------------------------------------ the verdicts
def jitter(k: int) -> float:
    """A ±3 % run-to-run wobble that differs from pair to pair."""
    return 1.0 + 0.03 * math.sin(1.7 * k + 0.4)


def test_a_change_beyond_the_pairs_noise_is_better_or_worse() -> None:
    drift = [1.0, 1.6, 1.1, 1.75, 1.3, 1.0, 1.5, 1.2]  # the machine's speed, pair by pair
    before = [run(200.0 * d, speedup=20.0 / d) for d in drift]
    faster = [run(160.0 * d * jitter(k), speedup=25.0 / d * jitter(k)) for k, d in enumerate(drift)]
    figures = paired_figures(before, faster)
    tick = figure(figures, "tick p50 µs")
    assert tick.verdict == BETTER
    assert tick.ratio == pytest.approx(0.8, rel=0.04)
    assert tick.low is not None and tick.high is not None and tick.low <= tick.ratio <= tick.high < 1.0
    assert figure(figures, "speed-up ×").verdict == BETTER  # higher is better there
    slower = paired_figures(faster, before)
    assert figure(slower, "tick p50 µs").verdict == WORSE
    assert figure(slower, "speed-up ×").verdict == WORSE


def test_the_same_code_under_drift_is_within_noise() -> None:
    # The drift (×1.75) is far larger than the pairs' wobble: paired, it cancels.
    drift = [1.0, 1.6, 1.1, 1.75, 1.3, 1.0, 1.5, 1.2]
    before = [run(200.0 * d * jitter(k)) for k, d in enumerate(drift)]
    now = [run(200.0 * d * jitter(k + 3)) for k, d in enumerate(drift)]
    figures = paired_figures(before, now)
    assert {f.name for f in figures} == {spec.name for spec in ab_specs()}
    assert all(f.verdict == WITHIN_NOISE for f in figures)


def test_too_few_pairs_or_a_zero_timing_gives_no_verdict() -> None:
    few = paired_figures([run(200.0)] * 4, [run(100.0)] * 4)
    assert all(f.verdict == UNKNOWN_NOISE and f.low is None for f in few)
    before = [run(200.0) for _ in range(6)]
    before[2]["world_us"]["p50"] = 0.0
    now = [run(100.0) for _ in range(6)]
    world = figure(paired_figures(before, now), "world p50 µs")
    assert world.verdict == UNKNOWN_NOISE
    assert figure(paired_figures(before, now), "tick p50 µs").verdict == BETTER


# ------------------------------------------------------------------------------------- the pairing
def test_pairs_share_their_seed_and_alternate_which_side_runs_first() -> None:
    calls: list[tuple[str, int]] = []
    before_tree, now_tree = Path("/before"), Path("/now")

    def runner(tree: Path, seed: int) -> dict[str, Any]:
        calls.append((tree.name, seed))
        return run(100.0, seed=seed)

    lines: list[str] = []
    runs = run_pairs(before_tree, now_tree, 4, progress=lines.append, runner=runner)
    assert calls == [
        ("before", 0), ("now", 0),
        ("now", 1), ("before", 1),
        ("before", 2), ("now", 2),
        ("now", 3), ("before", 3),
    ]  # fmt: skip
    assert [r["seed"] for r in runs[BEFORE]] == [0, 1, 2, 3] == [r["seed"] for r in runs[NOW]]
    assert lines[-1].startswith("A/B pair 4/4 (seed 3)")


# ---------------------------------------------------------------------------------------- the trees
def test_a_directory_without_the_three_packages_is_not_a_tree(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not a directory"):
        check_tree(tmp_path / "missing")
    for package in ("cranifsm", "drivers"):
        (tmp_path / package).mkdir()
        (tmp_path / package / "__init__.py").write_text("")
    with pytest.raises(InputError, match=r"no safety/__init__\.py"):
        check_tree(tmp_path)
    (tmp_path / "safety").mkdir()
    (tmp_path / "safety" / "__init__.py").write_text("")
    assert check_tree(tmp_path) == tmp_path.resolve()


def fake_tree(root: Path, main_py: str) -> Path:
    """A tree whose ``python -m cranifsm`` runs ``main_py``."""
    for package in ("cranifsm", "drivers", "safety"):
        (root / package).mkdir(parents=True)
        (root / package / "__init__.py").write_text("")
    (root / "cranifsm" / "__main__.py").write_text(main_py)
    return root


def test_a_tree_whose_bench_has_no_procedure_option_is_refused(tmp_path: Path) -> None:
    old = fake_tree(tmp_path / "old", 'print("usage: cranifsm bench [-h] [--json PATH] [--quick]")\n')
    with pytest.raises(InputError, match="has no --procedure"):
        check_measurable(old)
    broken = fake_tree(tmp_path / "broken", 'raise SystemExit("cannot import numpy")\n')
    with pytest.raises(InputError, match="does not start: cannot import numpy"):
        check_measurable(broken)


@pytest.mark.timeout(120)
def test_a_run_that_imported_another_trees_code_is_refused(tmp_path: Path) -> None:
    # The packages are links into this repository: the child imports them from their real place, which
    # is not the tree the comparison asked for.
    linked = tmp_path / "linked"
    linked.mkdir()
    for name in ("cranifsm", "drivers", "safety", "profiles"):
        os.symlink(REPO / name, linked / name)
    with pytest.raises(AbRunError, match=f"imported cranifsm from {REPO}, not from this tree"):
        run_procedure(linked, 0)


def test_a_child_that_fails_or_prints_no_figures_is_an_error_naming_the_tree(tmp_path: Path) -> None:
    failing = fake_tree(tmp_path / "failing", 'raise SystemExit("procedure went to fault")\n')
    with pytest.raises(AbRunError, match=r"failing: procedure seed 3 failed \(exit 1\): procedure went"):
        run_procedure(failing, 3)
    silent = fake_tree(tmp_path / "silent", 'print("hello")\n')
    with pytest.raises(AbRunError, match="silent: procedure seed 0 printed no figures: 'hello'"):
        run_procedure(silent, 0)
