"""A trial (one point's runs and score) and a search's result, as the JSON ``cranifsm tune`` writes."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from cranifsm.campaign.runner import JobResult
from cranifsm.campaign.tune.score import condition_rows, run_problems, score_runs
from cranifsm.campaign.tune.space import Parameters

TrialProgress = Callable[["Trial", "Trial", int, float], None]
"""Called after each trial, in trial order: (trial, best so far, trials in all, elapsed s)."""


@dataclass(frozen=True)
class Trial:
    index: int
    parameters: Parameters
    score: float
    worst_ratio: float | None
    unclean_runs: int
    conditions: list[dict[str, Any]]
    runs: list[JobResult] = field(repr=False)
    """Each run's job, summary (or error) and wall time; their traces and samples are dropped."""
    problems: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return _finite(
            {
                "trial": self.index,
                "parameters": self.parameters,
                "score": self.score,
                "worst_ratio": self.worst_ratio,
                "unclean_runs": self.unclean_runs,
                "problems": self.problems,
                "conditions": self.conditions,
                "runs": [r.to_json(forces=False) for r in self.runs],
            }
        )


@dataclass(frozen=True)
class TuneResult:
    controller: str
    trials: list[Trial]
    wall_s: float

    @property
    def best(self) -> Trial:
        """The lowest score; the earliest trial on a tie (so the current values win ties)."""
        return min(self.trials, key=lambda t: (t.score, t.index))

    @property
    def errors(self) -> int:
        return sum(1 for t in self.trials for r in t.runs if r.error is not None)


def score_trial(index: int, point: Parameters, results: Sequence[JobResult]) -> Trial:
    score, worst, bad = score_runs(results)
    runs = [replace(r, trace={}, samples={}) for r in results]
    problems = []
    for r in results:
        p = run_problems(r)
        if p:
            c = r.job.condition
            problems.append(f"{c.species} {c.vref_mm_s} seed {r.job.seed}: {', '.join(p)}")
    return Trial(index, dict(point), score, worst, bad, condition_rows(results), runs, problems)


def _finite(value: Any) -> Any:
    """JSON-safe: non-finite floats become None (strict JSON has no Infinity)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value
