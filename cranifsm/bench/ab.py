"""``cranifsm bench --ab DIR``: this source tree against another one, in interleaved pairs.

A report compared with one measured minutes earlier (``--compare``) carries the machine's drift between
those minutes: on this shared VM the same code's milling tick p50 went from 202 to 357 µs within ten
minutes. An A/B comparison takes the drift out. Each pair runs one timed short default procedure on each
side (``cranifsm bench --procedure SEED``, one subprocess per side), seconds apart and with the same seed, and
takes each figure's ratio now/before; which side runs first alternates from pair to pair, so neither
always runs on a warmer machine. A figure's verdict comes from its pairs' ratios: their median and a
distribution-free interval for that median (the sign test's, from order statistics, at ``CONFIDENCE``).
It is ``better`` or ``worse`` only when the whole interval lies on one side of 1, else ``~``.

A tree is a checkout of cranifsm (``git worktree add /tmp/before main``): a directory that holds the
``cranifsm``, ``drivers`` and ``safety`` packages. Each side's subprocess runs in its tree, with the tree
first on ``PYTHONPATH``, so it imports that tree's code and reads that tree's profiles. The child reports
the directory it imported ``cranifsm`` from, and a run that imported it from anywhere else is refused.
Both sides run under this interpreter and its installed packages.
"""

from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Final

from cranifsm.bench.compare import (
    BETTER,
    TIMING,
    UNKNOWN_NOISE,
    WITHIN_NOISE,
    WORSE,
    FigureSpec,
    figure_specs,
)
from cranifsm.errors import CranifsmError, InputError

CONFIDENCE: Final = 0.9
"""The least coverage of each figure's interval for its median ratio."""
DEFAULT_PAIRS: Final = 24
"""About 100 s here. On identical code the p50 figures' intervals were within ±10 % of 1, the tick
p99's [0.79, 1.04]."""
QUICK_PAIRS: Final = 5
"""``--quick``: a smoke test of the comparison, too few pairs to judge much."""
MIN_PAIRS: Final = 5
"""The fewest pairs whose widest interval (smallest to largest ratio) still covers ``CONFIDENCE``:
1 − 2 / 2⁵ = 0.94 (four pairs give 0.875)."""
CHILD_TIMEOUT_S: Final = 300.0
"""One side's run; a short procedure takes 3–5 s here, start-up included."""
PACKAGES: Final = ("cranifsm", "drivers", "safety")
"""What a directory must hold to be a source tree."""

BEFORE: Final = "before"
NOW: Final = "now"


class AbRunError(CranifsmError):
    """One side's procedure failed, or it measured code from outside its tree."""


@dataclass(frozen=True, slots=True)
class AbFigure:
    """One figure over all pairs: each side's median, the median ratio now/before and its interval
    (``low``, ``high``, ``coverage``; None with too few pairs)."""

    name: str
    before: float
    now: float
    ratio: float
    low: float | None
    high: float | None
    coverage: float | None
    verdict: str


def median_interval(
    values: Sequence[float], confidence: float = CONFIDENCE
) -> tuple[float, float, float] | None:
    """A distribution-free interval for the median of ``values``: (low, high, coverage).

    With the n values sorted, [x₍ₖ₎, x₍ₙ₊₁₋ₖ₎] (1-based) holds the true median with probability
    1 − 2 P(B ≤ k − 1), B ~ Binomial(n, ½), whatever the (continuous) distribution; k is the largest
    whose coverage is at least ``confidence``. None when even the smallest and largest value fall short
    (fewer than ``MIN_PAIRS`` values at the default confidence).
    """
    ordered = sorted(values)
    n = len(ordered)
    best: tuple[float, float, float] | None = None
    for k in range(1, n // 2 + 1):
        below = sum(math.comb(n, j) for j in range(k)) / 2**n
        coverage = 1.0 - 2.0 * below
        if coverage < confidence:
            break
        best = (ordered[k - 1], ordered[n - k], coverage)
    return best


def ab_specs() -> list[FigureSpec]:
    """The figures a single procedure measures: the tick's p50 and p99, each stage's and the world's
    p50, and the speed-up (the timings ``--compare`` judges against a noise band)."""
    return [spec for spec in figure_specs() if spec.kind == TIMING and spec.band is not None]


def _verdict(lower_is_better: bool, interval: tuple[float, float, float] | None) -> str:
    if interval is None:
        return UNKNOWN_NOISE
    low, high, _ = interval
    if low <= 1.0 <= high:
        return WITHIN_NOISE
    improved = high < 1.0 if lower_is_better else low > 1.0
    return BETTER if improved else WORSE


def paired_figures(
    before: Sequence[dict[str, Any]], now: Sequence[dict[str, Any]], confidence: float = CONFIDENCE
) -> list[AbFigure]:
    """Every figure of ``ab_specs`` over the pairs (``before[i]`` with ``now[i]``)."""
    figures = []
    for spec in ab_specs():
        olds = [float(spec.value(run)) for run in before]
        news = [float(spec.value(run)) for run in now]
        ratios = [new / old for old, new in zip(olds, news, strict=True) if old > 0.0]
        # A zero timing has no ratio, and judging the other pairs alone would hide it.
        complete = len(ratios) == len(olds)
        interval = median_interval(ratios, confidence) if complete else None
        low, high, coverage = interval if interval is not None else (None, None, None)
        figures.append(
            AbFigure(
                spec.name,
                statistics.median(olds),
                statistics.median(news),
                statistics.median(ratios) if ratios else math.nan,
                low,
                high,
                coverage,
                _verdict(spec.lower_is_better, interval),
            )
        )
    return figures


# ---------------------------------------------------------------------------------------------- trees
def check_tree(path: Path, option: str = "--ab") -> Path:
    """``path`` resolved, if it is a cranifsm source tree; ``InputError`` (one line) if not."""
    tree = path.resolve()
    if not tree.is_dir():
        raise InputError(option, str(path), "not a directory")
    for package in PACKAGES:
        if not (tree / package / "__init__.py").is_file():
            raise InputError(option, str(path), f"not a cranifsm source tree (no {package}/__init__.py)")
    return tree


def _env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, (str(tree), env.get("PYTHONPATH"))))
    return env


def _cranifsm(tree: Path, *args: str, timeout_s: float) -> subprocess.CompletedProcess[str]:
    # cwd is the tree too: ``python -m`` puts the working directory first on sys.path.
    return subprocess.run(
        [sys.executable, "-m", "cranifsm", *args],
        cwd=tree,
        env=_env(tree),
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def _last_line(text: str) -> str:
    lines = text.strip().splitlines()
    return lines[-1] if lines else "no output"


def check_measurable(tree: Path, option: str = "--ab") -> None:
    """``InputError`` unless the tree's ``cranifsm bench`` starts and has ``--procedure``."""
    done = _cranifsm(tree, "bench", "--help", timeout_s=CHILD_TIMEOUT_S)
    if done.returncode != 0:
        raise InputError(option, str(tree), f"its cranifsm does not start: {_last_line(done.stderr)}")
    if "--procedure" not in done.stdout:
        raise InputError(
            option,
            str(tree),
            "its cranifsm bench has no --procedure (a version older than A/B comparison); "
            "compare with a saved report instead (--compare)",
        )


def run_procedure(tree: Path, seed: int) -> dict[str, Any]:
    """One timed short default procedure in ``tree`` (its ``cranifsm bench --procedure SEED``)."""
    done = _cranifsm(tree, "bench", "--procedure", str(seed), timeout_s=CHILD_TIMEOUT_S)
    if done.returncode != 0:
        raise AbRunError(
            f"{tree}: procedure seed {seed} failed (exit {done.returncode}): {_last_line(done.stderr)}"
        )
    try:
        run: dict[str, Any] = json.loads(done.stdout)
        source = run["source"]
    except (json.JSONDecodeError, TypeError, KeyError):
        raise AbRunError(
            f"{tree}: procedure seed {seed} printed no figures: {_last_line(done.stdout)!r}"
        ) from None
    if Path(source) != tree:
        raise AbRunError(f"{tree}: procedure seed {seed} imported cranifsm from {source}, not from this tree")
    return run


Runner = Callable[[Path, int], dict[str, Any]]
Progress = Callable[[str], None]


def run_pairs(
    before_tree: Path,
    now_tree: Path,
    pairs: int,
    *,
    progress: Progress | None = None,
    runner: Runner = run_procedure,
) -> dict[str, list[dict[str, Any]]]:
    """``pairs`` pairs of procedures, seed i in pair i; even pairs run before first, odd ones now first."""
    say = progress or (lambda message: None)
    trees = {BEFORE: before_tree, NOW: now_tree}
    runs: dict[str, list[dict[str, Any]]] = {BEFORE: [], NOW: []}
    for i in range(pairs):
        for side in (BEFORE, NOW) if i % 2 == 0 else (NOW, BEFORE):
            runs[side].append(runner(trees[side], i))
        old, new = runs[BEFORE][-1]["tick_us"]["p50"], runs[NOW][-1]["tick_us"]["p50"]
        say(f"A/B pair {i + 1}/{pairs} (seed {i}): tick p50 before {old} µs, now {new} µs")
    return runs


def ab_json(
    before_tree: Path, now_tree: Path, runs: dict[str, list[dict[str, Any]]], figures: list[AbFigure]
) -> dict[str, Any]:
    """The ``ab`` key of the JSON: both trees, every run, every figure."""
    return {
        BEFORE: str(before_tree),
        NOW: str(now_tree),
        "pairs": len(runs[BEFORE]),
        "confidence": CONFIDENCE,
        "runs": runs,
        "figures": [asdict(figure) for figure in figures],
    }


def _number(value: float | None, digits: int = 2) -> str:
    return "—" if value is None or math.isnan(value) else f"{value:.{digits}f}"


def format_ab(before_tree: Path, now_tree: Path, pairs: int, figures: list[AbFigure]) -> str:
    """A table: each side's median, the median ratio now/before, its interval and the verdict."""
    lines = [
        f"A/B over {pairs} interleaved pairs: before {before_tree}, now {now_tree}",
        f"  {'figure':<24}{'before':>10}{'now':>10}{'now/before':>12}  {CONFIDENCE:.0%} interval",
    ]
    for f in figures:
        interval = "—" if f.low is None else f"[{_number(f.low, 3)}, {_number(f.high, 3)}]"
        lines.append(
            f"  {f.name:<24}{f.before:>10.1f}{f.now:>10.1f}{_number(f.ratio, 3):>12}  {interval:<16}  "
            f"{f.verdict}"
        )
    return "\n".join(lines)
