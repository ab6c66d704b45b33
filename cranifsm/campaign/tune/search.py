"""The search: every trial's jobs, run through the campaign's runner, scored in trial order; the random
and the coordinate method (see :mod:`cranifsm.campaign.tune`)."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from cranifsm.campaign.runner import Condition, Job, JobResult, World, run_jobs
from cranifsm.campaign.tune.inputs import TUNING_VREFS_MM_S, check_tuning_seeds, current_values
from cranifsm.campaign.tune.space import (
    Bound,
    Parameters,
    candidates,
    check_space,
    coordinate_neighbours,
    search_space,
)
from cranifsm.campaign.tune.trial import Trial, TrialProgress, TuneResult, score_trial
from cranifsm.errors import InputError
from cranifsm.runtime.request import RunRequest, prepare

METHODS = ("random", "coordinate")


def tuning_jobs(
    profiles: Mapping[str, Path],
    vrefs: Sequence[float],
    controller: str,
    first_seed: int,
    seeds: int,
    world: World,
    points: Sequence[Parameters],
) -> list[Job]:
    """Every trial's jobs, in trial order: point t runs species × V_ref on each tuning seed. Job indices
    are unique over all trials (``t * jobs_per_trial + j``)."""
    check_tuning_seeds(first_seed, seeds)
    conditions = [
        Condition(species, str(path), vref, controller)
        for species, path in profiles.items()
        for vref in vrefs
    ]
    per_trial = len(conditions) * seeds
    jobs = []
    for t, point in enumerate(points):
        overrides = tuple(sorted(point.items()))
        for s in range(seeds):
            for c, condition in enumerate(conditions):
                index = t * per_trial + s * len(conditions) + c
                jobs.append(Job(index, condition, first_seed + s, world, overrides))
    return jobs


def tune(
    controller: str,
    profiles: Mapping[str, Path],
    vrefs: Sequence[float] = TUNING_VREFS_MM_S,
    trials: int = 24,
    seeds: int = 2,
    first_seed: int = 0,
    world: World = "random",
    search_seed: int = 0,
    workers: int | None = None,
    progress: TrialProgress | None = None,
    method: str = "random",
) -> TuneResult:
    """Run the search (``method`` "random" or "coordinate", see the module docstring) and return every
    trial in order. Each batch's jobs go to one pool (no idle workers between its trials); each trial is
    scored and reported, in trial order, as soon as all its runs are back."""
    check_space(controller)
    check_tuning_seeds(first_seed, seeds)
    if method not in METHODS:
        raise InputError("--method", method, f"unknown search method; choose from {', '.join(METHODS)}")
    if trials < 1:
        raise InputError("--trials", str(trials), "must be at least 1")
    if not vrefs:
        raise InputError("--vrefs", "", "must name at least one V_ref")
    for path in profiles.values():
        for vref in vrefs:  # every input checked before anything starts (InputError, one line)
            prepare(RunRequest(path, vref, controller=controller, seed=first_seed))
    current = current_values(controller, profiles)
    started = time.perf_counter()
    finished: list[Trial] = []

    def evaluate(points: Sequence[Parameters]) -> list[Trial]:
        first = len(finished)
        jobs = tuning_jobs(profiles, vrefs, controller, first_seed, seeds, world, points)
        per_trial = len(jobs) // len(points)
        pending: dict[int, JobResult] = {}
        batch: list[Trial] = []

        def collect(_done: int, _total: int, result: JobResult) -> None:
            pending[result.job.index] = result
            while True:
                t = len(batch)
                indices = range(t * per_trial, (t + 1) * per_trial)
                if t >= len(points) or any(i not in pending for i in indices):
                    return
                trial = score_trial(first + t, points[t], [pending.pop(i) for i in indices])
                batch.append(trial)
                finished.append(trial)
                if progress:
                    best = min(finished, key=lambda x: (x.score, x.index))
                    progress(trial, best, trials, time.perf_counter() - started)

        run_jobs(jobs, workers, collect)
        return batch

    if method == "random":
        evaluate(candidates(controller, trials, search_seed, current))
    else:
        coordinate_search(search_space(controller), current, trials, evaluate)
    return TuneResult(controller, finished, time.perf_counter() - started)


def coordinate_search(
    space: Mapping[str, Bound],
    current: Parameters,
    trials: int,
    evaluate: Callable[[Sequence[Parameters]], list[Trial]],
) -> Trial:
    """Trial 0 at ``current``; then, parameter by parameter in the space's order and pass after pass, the
    two neighbours of the best point so far along that parameter (:func:`coordinate_neighbours`, run
    together), moving to the better one when it beats the best score. Stops after ``trials`` trials or a
    whole pass without a move. Deterministic: no random numbers. Returns the best trial."""
    best = evaluate([dict(current)])[0]
    used = 1
    while used < trials:
        moved = False
        for name in space:
            points = coordinate_neighbours(space, best.parameters, name)[: trials - used]
            if not points:
                continue
            batch = evaluate(points)
            used += len(batch)
            challenger = min(batch, key=lambda t: (t.score, t.index))
            if challenger.score < best.score:
                best, moved = challenger, True
            if used >= trials:
                break
        if not moved:
            break
    return best
