"""``cranifsm bench --procedures N``: whole default procedures on the wall clock, at 200 Hz and at 1 kHz.

Each run is the default procedure (the dog profile at 0.1 mm/s, hybrid controller, seed i) under
``--realtime`` from its start to its end, recorded as every real run is (through the recording
process), on the default hardware (200 Hz) and on ``profiles/hardware/sim-1khz.toml`` (1 kHz). What is
judged per rate: how many reached ``done``, the share of late ticks (``overruns`` over ticks, every
period that started late counted once), the longest time between two tick starts (``max_gap_ms``) and
the faults met. A fault ends a run as it would any real one. ``cpu_duty_max_pct`` (per run, and the
largest of a rate's runs) is the largest share of one CPU the loop's thread used over a whole second
(``WallClock.duty_max``): the time the kernel's real-time throttle counts, which stops the thread for
the rest of a second past 95 % (``loop.rt_throttle``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

import numpy as np

from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from cranifsm.shipped import shipped_path
from cranifsm.vocabulary import State

PROCEDURE_RATES: Final = {"200": "sim", "1000": "sim-1khz"}
"""The JSON key of each rate and its shipped hardware profile."""
PROFILE: Final = "dog"
VREF_MM_S: Final = 0.1
MS_PER_S: Final = 1000.0

Progress = Callable[[str], None]
RunOne = Callable[[str, int, Path], dict[str, Any]]


def run_procedure(rate_key: str, seed: int, directory: Path) -> dict[str, Any]:
    """One whole default procedure on the wall clock at the rate ``rate_key``: its figures."""
    request = RunRequest(
        shipped_path(PROFILE, "animal"),
        VREF_MM_S,
        seed=seed,
        hardware_path=shipped_path(PROCEDURE_RATES[rate_key], "hardware"),
    )
    prepared = prepare(request)
    prepared = dataclasses.replace(prepared, request=dataclasses.replace(request, realtime=True))
    starts: list[float] = []
    record_path = directory / f"procedure_{rate_key}_{seed}.mcap"
    result = execute(prepared, tick_starts_s=starts, record_path=record_path)
    summary = result.summary
    gaps_s = np.diff(np.asarray(starts)) if len(starts) > 1 else np.zeros(1)
    return {
        "seed": seed,
        "final_state": summary["final_state"],
        "ticks": summary["ticks"],
        "late": result.overruns,
        "max_gap_ms": round(float(gaps_s.max()) * MS_PER_S, 2),
        "faults": [fault["code"] for fault in summary["faults"]],
        "fault_details": [fault["detail"] for fault in summary["faults"]],
        "recording_dropped": summary.get("recording_dropped", 0),
        "cpu_duty_max_pct": _pct(result.extras.get("cpu_duty_max")),
        "wall_s": round(result.wall_s, 1),
    }


def _pct(fraction: float | None) -> float | None:
    """A CPU share (0–1) as a percentage with one decimal, None kept."""
    return None if fraction is None else round(100.0 * fraction, 1)


def aggregate(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``procedures`` figures of one rate from its runs."""
    ticks = sum(run["ticks"] for run in runs)
    late = sum(run["late"] for run in runs)
    return {
        "runs": len(runs),
        "done": sum(run["final_state"] == State.DONE for run in runs),
        "late_pct": round(100.0 * late / ticks, 4) if ticks else None,
        "max_gap_ms": max((run["max_gap_ms"] for run in runs), default=None),
        "loop_overruns": sum("loop_overrun" in run["faults"] for run in runs),
        "cpu_duty_max_pct": max(
            (run["cpu_duty_max_pct"] for run in runs if run.get("cpu_duty_max_pct") is not None), default=None
        ),
        "each": runs,
    }


def measure_procedures(
    n: int, directory: Path, progress: Progress, run_one: RunOne = run_procedure
) -> dict[str, Any]:
    """The ``procedures`` key: ``n`` runs at each rate, 200 Hz first."""
    report: dict[str, Any] = {}
    for rate_key in PROCEDURE_RATES:
        runs = []
        for seed in range(n):
            runs.append(run_one(rate_key, seed, directory))
            r = runs[-1]
            progress(
                f"procedures {rate_key} Hz: {seed + 1}/{n}: {r['final_state']}, {r['late']} late of "
                f"{r['ticks']}, longest gap {r['max_gap_ms']} ms"
                + (f", CPU {r['cpu_duty_max_pct']} %" if r.get("cpu_duty_max_pct") is not None else "")
                + (f", faults {', '.join(r['faults'])}" if r["faults"] else "")
            )
        report[rate_key] = aggregate(runs)
    return report


def format_procedures(report: dict[str, Any]) -> str:
    lines = ["whole procedures on the wall clock:"]
    for rate_key, r in report.items():
        lines.append(
            f"  {rate_key:>4} Hz: {r['done']}/{r['runs']} done, {r['late_pct']} % late ticks, longest gap "
            f"{r['max_gap_ms']} ms, {r['loop_overruns']} with loop_overrun"
            + (
                f", the loop's thread at most {r['cpu_duty_max_pct']} % of a CPU over a second"
                if r.get("cpu_duty_max_pct") is not None
                else ""
            )
        )
    return "\n".join(lines)
