"""Run a matrix of simulated procedures on an engine (this process, local worker processes or a Dask
cluster: :mod:`cranifsm.campaign.engine`), with progress.

Every procedure is ``prepare`` + ``execute`` of one ``RunRequest``: the same code path as
``cranifsm simulate``. A worker returns a ``JobResult``: the summary plus a thinned force trace (for
Fig. 4) and thinned force samples after the first 3 s of milling (for Fig. 5), or the error that
stopped the run.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from cranifsm.campaign.engine import Engine, open_engine
from cranifsm.campaign.worlds import World, world_scenario
from cranifsm.results.summary import METRIC_SKIP_S
from cranifsm.results.table import STATE_INDEX
from cranifsm.vocabulary import State
from drivers.world import Scenario

WorldSource = Callable[[int, str], Scenario]
"""A source of worlds: (seed, species) → the scenario that seed's procedure runs in. Deterministic in
its arguments; called in the process that builds the jobs, so it need not be picklable (a job carries
the scenario it drew, ``Job.scenario``)."""

TRACE_EVERY_TICKS = 4
"""Fig. 4 traces keep one tick in four (50 Hz at 200 Hz)."""
SAMPLE_EVERY_TICKS = 10
"""Fig. 5 box plots keep one milling sample in ten."""


@dataclass(frozen=True)
class Condition:
    species: str
    profile_path: str
    vref_mm_s: float
    controller: str

    @property
    def key(self) -> tuple[str, float, str]:
        return (self.species, self.vref_mm_s, self.controller)


@dataclass(frozen=True)
class Job:
    index: int
    condition: Condition
    seed: int
    world: str
    """A world's name (``World``, resolved by ``world_scenario``) or, with ``scenario``, its source's."""
    overrides: tuple[tuple[str, Any], ...] = ()
    """Controller-section overrides (tuning): (key, value) pairs merged into ``[controller.<name>]``."""
    hardware_path: str | None = None
    """The hardware profile (``campaign --hardware``); None: the default simulated world."""
    scenario: Scenario | None = None
    """The world drawn for this job by a ``WorldSource`` (``world`` then names the source); None: the
    worker resolves ``world`` by name (``world_scenario``)."""


def matrix(
    profiles: dict[str, Path],
    vrefs: Sequence[float],
    controllers: Sequence[str],
    procedures: int,
    first_seed: int,
    world: World,
    hardware_path: Path | None = None,
) -> list[Job]:
    """``procedures`` jobs spread round-robin over species × V_ref × controller; job i runs seed
    ``first_seed + i // conditions`` so the same seed (the same skull and noise) is run by every
    condition before the next seed starts. ``hardware_path``: every job's hardware profile (None: the
    default simulated world)."""
    conditions = [
        Condition(species, str(path), vref, controller)
        for species, path in profiles.items()
        for vref in vrefs
        for controller in controllers
    ]
    return [
        Job(
            i,
            conditions[i % len(conditions)],
            first_seed + i // len(conditions),
            world,
            hardware_path=None if hardware_path is None else str(hardware_path),
        )
        for i in range(procedures)
    ]


@dataclass(frozen=True)
class JobResult:
    """One procedure's outcome in a campaign or a tuning trial: its summary, or the error that stopped
    it (exactly one of the two), with the thinned forces the figures draw and the run's wall time."""

    job: Job
    wall_s: float
    summary: dict[str, Any] | None = None
    """The run's summary (DESIGN.md section 5); None when the run raised."""
    error: str | None = None
    """``"<ExceptionName>: <message>"`` of the exception that stopped the run; None when it ran."""
    trace: dict[str, list[float]] = field(default_factory=dict)
    """Fig. 4: milling time (``t_s``), ``vertical_n`` and ``feed_n``, one tick in ``TRACE_EVERY_TICKS``."""
    samples: dict[str, list[float]] = field(default_factory=dict)
    """Fig. 5: ``vertical_n`` and ``feed_n`` after the first ``METRIC_SKIP_S`` of milling, thinned."""
    cpu_s: float | None = None
    """CPU time the run took in its worker process (``time.process_time``): unlike ``wall_s`` it does
    not grow with the machine's load, so it is what a cluster's throughput is estimated from."""

    def __post_init__(self) -> None:
        if (self.summary is None) == (self.error is None):
            raise ValueError("a job result holds either a summary or an error")

    def to_json(self, *, forces: bool = True) -> dict[str, Any]:
        """The run as the campaign's JSON writes it (``runs``); ``forces`` False leaves out the trace
        and the samples (a tuning trial's runs)."""
        document: dict[str, Any] = {"job": _job_dict(self.job)}
        if self.error is not None:
            document["error"] = self.error
        else:
            document["summary"] = self.summary
            if forces:
                document |= {"trace": self.trace, "samples": self.samples}
        document["wall_s"] = self.wall_s
        if self.cpu_s is not None:
            document["cpu_s"] = self.cpu_s
        return document


def run_job(job: Job) -> JobResult:
    """Run one procedure (in a worker process) and return its result."""
    from cranifsm.logs import configure
    from cranifsm.runtime.execute import execute
    from cranifsm.runtime.request import RunRequest, prepare

    configure(level=logging.WARNING)
    started = time.perf_counter()
    cpu_started = time.process_time()
    c = job.condition
    scenario = (
        job.scenario
        if job.scenario is not None
        else world_scenario(cast(World, job.world), Path(c.profile_path), job.seed)
    )
    request = RunRequest(
        Path(c.profile_path), c.vref_mm_s, controller=c.controller, seed=job.seed, scenario=scenario
    )
    if job.hardware_path is not None:
        request = replace(request, hardware_path=Path(job.hardware_path))
    try:
        prepared = prepare(request)
        if job.overrides:
            prepared = _with_overrides(prepared, dict(job.overrides))
        result = execute(prepared)
    except Exception as exc:
        return JobResult(
            job,
            time.perf_counter() - started,
            error=f"{type(exc).__name__}: {exc}",
            cpu_s=time.process_time() - cpu_started,
        )
    a = result.record.arrays()
    milling = a["state"] == STATE_INDEX[State.MILLING]
    start = result.procedure.milling_started_s
    trace: dict[str, list[float]] = {}
    samples: dict[str, list[float]] = {}
    if start is not None and milling.any():
        t = a["t_s"][milling] - start
        keep = slice(None, None, TRACE_EVERY_TICKS)
        trace = {
            "t_s": t[keep].round(4).tolist(),
            "vertical_n": a["vertical_n"][milling][keep].round(4).tolist(),
            "feed_n": a["feed_n"][milling][keep].round(4).tolist(),
        }
        contact_s = (
            result.summary.get("bone_contact_s") or 0.0
        )  # the metrics' window opens after the cut's start
        late = t >= contact_s + METRIC_SKIP_S
        thin = slice(None, None, SAMPLE_EVERY_TICKS)
        samples = {
            "vertical_n": a["vertical_n"][milling][late][thin].round(4).tolist(),
            "feed_n": a["feed_n"][milling][late][thin].round(4).tolist(),
        }
    return JobResult(
        job,
        time.perf_counter() - started,
        result.summary,
        trace=trace,
        samples=samples,
        cpu_s=time.process_time() - cpu_started,
    )


def _with_overrides(prepared: Any, overrides: dict[str, Any]) -> Any:
    from cranifsm.control import registry

    name = prepared.request.controller
    section = {**getattr(prepared.profile.controller, name), **overrides}
    return replace(prepared, controller_settings=registry.validate_settings(name, section))


def _job_dict(job: Job) -> dict[str, Any]:
    d = asdict(replace(job, scenario=None))
    d["overrides"] = dict(job.overrides)
    del d["scenario"]
    if job.scenario is not None:  # only a source's world: a named one is its name and the seed
        d["scenario"] = job.scenario.model_dump(mode="json", exclude_defaults=True)
    return d


Progress = Callable[[int, int, JobResult], None]
"""Called as each job finishes, in the order they finish: (jobs done, jobs in all, its result)."""


def run_jobs(
    jobs: Sequence[Job],
    workers: int | None = None,
    progress: Progress | None = None,
    *,
    engine: Engine | None = None,
    scheduler: str | None = None,
) -> list[JobResult]:
    """Run every job; results come back in job order, ``progress`` is called as each finishes.
    ``engine``: run on it (left open, the caller's); else an engine opened for this call by
    :func:`open_engine` from ``workers`` (None: every local core, 1: this process) and ``scheduler``
    (a Dask scheduler's address, or ``"local"``), closed when the jobs are done."""
    if engine is None:
        with open_engine(workers, scheduler) as mine:
            return run_jobs(jobs, progress=progress, engine=mine)
    results: dict[int, JobResult] = {}
    for done, result in enumerate(engine.map_unordered(run_job, jobs), start=1):
        results[result.job.index] = result
        if progress:
            progress(done, len(jobs), result)
    return [results[job.index] for job in jobs]


def aggregate(results: Iterable[JobResult]) -> list[dict[str, Any]]:
    """Per condition: mean and worst of each figure over its procedures, breach and fault counts."""
    groups: dict[tuple[str, float, str], list[JobResult]] = {}
    for r in results:
        groups.setdefault(r.job.condition.key, []).append(r)
    rows = []
    for (species, vref, controller), runs in groups.items():
        ok = [r.summary for r in runs if r.summary is not None]
        row: dict[str, Any] = {
            "species": species,
            "vref_mm_s": vref,
            "controller": controller,
            "procedures": len(runs),
            "errors": sum(1 for r in runs if r.error is not None),
            "done": sum(1 for s in ok if s["final_state"] == State.DONE),
            "faults": sum(len(s["faults"]) for s in ok),
            "dura_breaches": sum(1 for s in ok if s["dura_breach"]),
            "feed_breaches": sum(1 for s in ok if s["feed_breach"]),
        }
        for axis in ("vertical", "feed"):
            row[f"{axis}_desired_n"] = ok[0][axis].get("desired_n") if ok else None
            for key in (
                "rmse_n",
                "rmse_pct",
                "true_rmse_n",
                "true_rmse_pct",
                "settle_s",
                "settle_initial_s",
                "peak_initial_n",
            ):
                values = [s[axis].get(key) for s in ok]
                finite = [v for v in values if v is not None]
                missing = len(values) - len(finite)
                row[f"{axis}_{key}_mean"] = float(np.mean(finite)) if finite else None
                # A run that never settled (None) counts as the worst.
                row[f"{axis}_{key}_max"] = (
                    math.inf if missing else (float(np.max(finite)) if finite else None)
                )
        rows.append(row)
    return rows
