"""``cranifsm bench --compare``: this run's figures against an earlier report's, as ratios.

Timings on a shared machine move by tens of percent between runs minutes apart, so a ratio alone says
little. Each report's ``tick_us_runs`` holds every procedure's own tick p50 and p99; the spread of
those values over both reports (largest / smallest) is the *noise band* of the median figures (tick,
stage and world p50, speed-up) and of the tick's p99. A timing ratio inside [1/band, band] is marked
``~`` (within the run-to-run noise), outside it ``better`` or ``worse``. The p99.9 and the maximum
have no per-run figures to judge them by (the tail moved by 2–4× between runs here), and neither has
any timing of a report from before per-run figures existed: those are marked ``?``.

Pure functions of the two reports: the command line loads them and prints the result.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from cranifsm.bench.timer import PIPELINE_PARTS
from cranifsm.errors import InputError

REQUIRED_KEYS = ("tick_us", "stages_us", "speedup", "realtime", "safety_reaction_ticks", "peak_rss_mb")
"""What a file needs to be read as a ``cranifsm bench --json`` report."""

WITHIN_NOISE = "~"
BETTER = "better"
WORSE = "worse"
UNKNOWN_NOISE = "?"
SAME = "same"
CHANGED = "changed"


@dataclass(frozen=True, slots=True)
class Figure:
    """One compared figure. ``ratio`` is now / before (None when before is 0 or either is missing)."""

    name: str
    before: float | None
    now: float | None
    ratio: float | None
    verdict: str


TIMING = "timing"
"""Judged against the noise band."""
AMOUNT = "amount"
"""Judged by its own change (deadlines missed, memory)."""
REQUIREMENT = "requirement"
"""Must hold as it is (the safety reaction's 0 ticks): any change is reported, never traded."""


@dataclass(frozen=True, slots=True)
class FigureSpec:
    """One figure of a report: its name, how to read it, which way is better and how it is judged."""

    name: str
    value: Callable[[dict[str, Any]], Any]
    lower_is_better: bool
    kind: str
    band: str | None = None
    """For a timing: the per-run percentile (``tick_us_runs``) whose spread is its noise band."""


def _tick_percentile(key: str) -> Callable[[dict[str, Any]], Any]:
    return lambda report: report["tick_us"][key]


def _stage_p50(stage: str) -> Callable[[dict[str, Any]], Any]:
    return lambda report: report["stages_us"][stage]["p50"]


def figure_specs() -> list[FigureSpec]:
    """Every compared figure, in the order the table prints them."""
    bands = {"p50": "p50", "p99": "p99", "p999": None, "max": None}
    specs = [
        FigureSpec(f"tick {key} µs", _tick_percentile(key), True, TIMING, band) for key, band in bands.items()
    ]
    specs += [
        FigureSpec(f"{stage} p50 µs", _stage_p50(stage), True, TIMING, "p50") for stage in PIPELINE_PARTS
    ]
    specs += [
        FigureSpec("world p50 µs", lambda r: (r.get("world_us") or {}).get("p50"), True, TIMING, "p50"),
        FigureSpec("speed-up ×", lambda r: r["speedup"], False, TIMING, "p50"),
        FigureSpec("200 Hz missed %", lambda r: r["realtime"]["200"]["missed_pct"], True, AMOUNT),
        FigureSpec("1 kHz missed %", lambda r: r["realtime"]["1000"]["missed_pct"], True, AMOUNT),
        FigureSpec("safety reaction ticks", lambda r: r["safety_reaction_ticks"], True, REQUIREMENT),
        FigureSpec("peak RSS MB", lambda r: r["peak_rss_mb"], True, AMOUNT),
    ]
    return specs


def load_report(path: Path) -> dict[str, Any]:
    """Read a ``cranifsm bench --json`` report; ``InputError`` (one line) if it is not one."""
    where = str(path)
    try:
        report = json.loads(Path(path).read_text())
    except OSError as exc:
        raise InputError("--compare", where, exc.strerror or str(exc)) from None
    except json.JSONDecodeError as exc:
        raise InputError(where, f"line {exc.lineno}", f"not JSON ({exc.msg})") from None
    if not isinstance(report, dict):
        raise InputError(where, "top level", "not a cranifsm bench report (expected a JSON object)")
    missing = [key for key in REQUIRED_KEYS if key not in report]
    if missing:
        raise InputError(where, missing[0], "missing: not a cranifsm bench --json report")
    return report


def noise_band(before: dict[str, Any], now: dict[str, Any], percentile: str = "p50") -> float | None:
    """Largest / smallest per-run tick ``percentile`` over both reports; None unless both have
    per-run figures."""
    if not (before.get("tick_us_runs") and now.get("tick_us_runs")):
        return None
    runs = [run[percentile] for r in (before, now) for run in r["tick_us_runs"]]
    if min(runs) <= 0.0:
        return None
    return max(runs) / min(runs)


def _verdict(spec: FigureSpec, before: float, now: float, ratio: float | None, band: float | None) -> str:
    if spec.kind != TIMING:
        if now == before:
            return SAME
        if spec.kind == REQUIREMENT:
            return CHANGED
        improved = now < before if spec.lower_is_better else now > before
        return BETTER if improved else WORSE
    if band is None or ratio is None:
        return UNKNOWN_NOISE
    if 1.0 / band <= ratio <= band:
        return WITHIN_NOISE
    improved = ratio < 1.0 if spec.lower_is_better else ratio > 1.0
    return BETTER if improved else WORSE


def compare(before: dict[str, Any], now: dict[str, Any]) -> tuple[float | None, list[Figure]]:
    """The p50 noise band and every figure of ``now`` against ``before``."""
    bands = {key: noise_band(before, now, key) for key in ("p50", "p99")}
    figures = []
    for spec in figure_specs():
        try:
            old, new = spec.value(before), spec.value(now)
        except (KeyError, TypeError):
            old = new = None
        if old is None or new is None:
            figures.append(Figure(spec.name, old, new, None, UNKNOWN_NOISE))
            continue
        ratio = new / old if old != 0 else None
        band = None if spec.band is None else bands[spec.band]
        figures.append(Figure(spec.name, old, new, ratio, _verdict(spec, old, new, ratio, band)))
    return bands["p50"], figures


def comparison_json(path: Path, band: float | None, figures: list[Figure]) -> dict[str, Any]:
    """The ``comparison`` key of the report."""
    return {
        "baseline": str(path),
        "noise_band": None if band is None else round(band, 3),
        "figures": [asdict(f) | {"ratio": None if f.ratio is None else round(f.ratio, 3)} for f in figures],
    }


def format_comparison(
    path: Path, before: dict[str, Any], now: dict[str, Any], band: float | None, figures: list[Figure]
) -> str:
    """A table of the figures, before, now and now/before, with each verdict."""
    band_text = "unknown (a report without per-run figures)" if band is None else f"×{band:.2f}"
    lines = [f"compared with {path}: noise band {band_text} (spread of the runs' tick p50)"]
    if before.get("quick") != now.get("quick"):
        lines.append("note: one of the two is a --quick run, whose figures are not the benchmark's")
    lines.append(f"  {'figure':<24}{'before':>10}{'now':>10}{'now/before':>12}")
    for f in figures:
        before_text = "—" if f.before is None else f"{f.before:g}"
        now_text = "—" if f.now is None else f"{f.now:g}"
        ratio_text = "—" if f.ratio is None else f"{f.ratio:.2f}"
        lines.append(f"  {f.name:<24}{before_text:>10}{now_text:>10}{ratio_text:>12}  {f.verdict}")
    return "\n".join(lines)
