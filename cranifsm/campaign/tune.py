"""Reproducible controller tuning: a seeded random search over a controller's few gains that matter.

Each trial is one set of values for the search space's parameters, merged as overrides into every
profile's ``[controller.<name>]`` section (and validated by the controller's settings model), and run
through the campaign's matrix (species × V_ref, this controller) on K *tuning* seeds. Seeds from
``EVALUATION_FIRST_SEED`` (1000) on are the campaign's evaluation seeds and are refused here, so that a
tuned controller is never scored on the seeds it was tuned on.

Score of a trial (lower is better): the mean, over conditions and seeds, of

    max(vertical true_rmse_pct / 1.85, feed true_rmse_pct / 1.94)

(the paper's worst RMSE figures of the proposed method, Tables III and IV, so 1.0 means "as good as the
paper's worst condition"), plus ``PENALTY`` for every run that does not reach ``done``, breaches the
dura or the feed force limit, latches a fault, or raises. The mean, not the worst: the worst run's true
RMSE is often set by what no gain can change (the sensor's drift since the tare makes the true force
differ from the measured one the controller holds), which flattened the search's landscape; the worst
ratio is still reported beside it.

Two methods. ``random`` draws the candidates below. ``coordinate`` is a deterministic coordinate
search: from the current values, each parameter in turn is tried at ×2 and ÷2 (clipped to its bounds),
and the search moves to a neighbour that scores better; passes repeat until one moves nothing or the
trials run out. Random points move every gain at once and rarely beat a hand-set start in nine
dimensions; the coordinate search changes one gain at a time, so each trial says what that gain does.

Trial 0 is always the current values (the profiles' sections over the settings model's defaults), so
the best trial is never worse than what ships. The candidates are drawn with
``numpy.random.default_rng(search_seed)``, uniform or log-uniform within each parameter's bounds, and
rounded to ``SIGNIFICANT_DIGITS`` so that the printed block is exactly what was run: the same command
gives the same result whatever ``--jobs``.
"""

from __future__ import annotations

import math
import shlex
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cranifsm.campaign.paper import WORST_FEED_PCT, WORST_VERTICAL_PCT
from cranifsm.campaign.runner import Condition, Job, World, aggregate, run_jobs
from cranifsm.cli import EVALUATION_FIRST_SEED
from cranifsm.control import registry
from cranifsm.errors import InputError
from cranifsm.profiles import load_animal_profile
from cranifsm.run import RunRequest, prepare
from cranifsm.shipped import shipped_path

Bound = tuple[float, float, bool]
"""(low, high, log-scale?) of one parameter, inclusive, in the settings model's units."""

SEARCH_SPACES: dict[str, dict[str, Bound]] = {
    # Each range brackets the shipped default at (or near) its geometric middle, a factor 2–4 either
    # way: wide enough to find a better gain, narrow enough that 20–30 random trials sample it usefully.
    "hybrid": {
        # Feed axis. K_f sets the proportional feed loop gain (0.8–1.6 at the paper's conditions with the
        # default 0.02; the loop rings from ~0.3 on, so the range stops below it).
        "admittance_kf_mm_s_per_n": (0.01, 0.2, True),
        # The MFAC's integral gain on the feed force goes as 1/λ.
        "mfac_lambda_n2_per_mm2": (1.0e7, 1.6e8, True),
        # How hard the integral may push during the start of milling and in hard spots.
        "mfac_error_limit_fraction": (0.05, 0.45, True),
        # Vertical axis: the fuzzy PID's initial gains (15) ...
        "kp_initial": (1.0, 9.0, True),
        "ki_initial_per_s": (0.75, 12.0, True),
        "kd_initial_s": (0.05, 0.8, True),
        # ... and how far Table I's rules may move them (kept > 0: the fuzzy part is the paper's method).
        "delta_kp_per_unit": (0.0625, 1.0, True),
        "delta_ki_per_s_per_unit": (0.0625, 1.0, True),
        "delta_kd_s_per_unit": (0.0125, 0.2, True),
    },
    "pid": {
        # Table II's gains, shared by both loops, and each loop's output scale.
        "kp": (0.2, 3.2, True),
        "ki": (0.075, 1.2, True),
        "kd": (0.05, 0.8, True),
        "vertical_output_scale_mm_s": (0.25, 4.0, True),
        "feed_output_scale_vref": (0.25, 4.0, True),
    },
}

TUNING_SPECIES = ("dog", "goat")
TUNING_VREFS_MM_S = (0.1, 0.2)
PENALTY = 100.0
"""Added to a trial's score per run that is not clean (not ``done``, a breach, a fault, an error)."""
SIGNIFICANT_DIGITS = 4

Parameters = dict[str, float]
TrialProgress = Callable[["Trial", "Trial", int, float], None]
"""Called after each trial, in trial order: (trial, best so far, trials in all, elapsed s)."""


# ---------------------------------------------------------------------------------------------- checks
def check_tuning_seeds(first_seed: int, seeds: int) -> None:
    """Tuning seeds are ``first_seed`` … ``first_seed + seeds − 1``, all ≥ 0 and below the evaluation
    seeds. Raises ``InputError`` naming the option."""
    if seeds < 1:
        raise InputError("--seeds", str(seeds), "must be at least 1")
    if first_seed < 0:
        raise InputError("--first-seed", str(first_seed), "must be at least 0")
    last = first_seed + seeds - 1
    if last >= EVALUATION_FIRST_SEED:
        option, value = ("--first-seed", str(first_seed))
        if first_seed < EVALUATION_FIRST_SEED:
            option, value = ("--seeds", str(seeds))
        raise InputError(
            option,
            value,
            f"tuning seeds {first_seed}..{last} reach the evaluation seeds (from {EVALUATION_FIRST_SEED});"
            f" tuning must use seeds below {EVALUATION_FIRST_SEED} (lower --first-seed or --seeds)",
        )


def search_space(controller: str) -> dict[str, Bound]:
    if controller not in SEARCH_SPACES:
        known = ", ".join(SEARCH_SPACES)
        raise InputError("--controller", controller, f"unknown controller; choose from {known}")
    return SEARCH_SPACES[controller]


def check_space(controller: str) -> None:
    """The space is well formed and both corners validate with the controller's settings model."""
    space = search_space(controller)
    for name, (low, high, log) in space.items():
        if not (math.isfinite(low) and math.isfinite(high) and low < high):
            raise ValueError(f"{controller}.{name}: bounds ({low}, {high}) must be finite with low < high")
        if log and low <= 0.0:
            raise ValueError(f"{controller}.{name}: a log-scale range needs low > 0, got {low}")
    registry.validate_settings(controller, {k: b[0] for k, b in space.items()})
    registry.validate_settings(controller, {k: b[1] for k, b in space.items()})


def tuning_profiles(species: Sequence[str]) -> dict[str, Path]:
    """The shipped animal profile of each species (``cranifsm.shipped``), validated."""
    profiles = {}
    for name in species:
        path = shipped_path(name, "animal", "--species")
        load_animal_profile(path)
        profiles[name] = path
    return profiles


# ------------------------------------------------------------------------------------------ candidates
def _section(controller: str, path: Path) -> dict[str, Any]:
    return dict(getattr(load_animal_profile(path).controller, controller))


def current_values(controller: str, profiles: Mapping[str, Path]) -> Parameters:
    """The values that ship for the space's parameters: each profile's ``[controller.<name>]`` over the
    settings model's defaults. They must agree between the profiles (one block is tuned for all)."""
    space = search_space(controller)
    values: Parameters | None = None
    first = ""
    for species, path in profiles.items():
        try:
            settings = registry.validate_settings(controller, _section(controller, path))
        except registry.ControllerConfigError as exc:
            raise InputError(str(path), f"controller.{controller}.{exc.key}", exc.reason) from None
        mine = {name: float(getattr(settings, name)) for name in space}
        if values is None:
            values, first = mine, species
            continue
        for name in space:
            if mine[name] != values[name]:
                raise InputError(
                    str(path),
                    f"controller.{controller}.{name}",
                    f"{mine[name]} differs from {first}'s {values[name]}; tuning searches one value "
                    "for every species",
                )
    if values is None:
        raise InputError("--species", "", "must name at least one species")
    return values


def _round(value: float) -> float:
    return float(f"{value:.{SIGNIFICANT_DIGITS}g}")


def sample(space: Mapping[str, Bound], rng: np.random.Generator) -> Parameters:
    """One point: each parameter uniform (or log-uniform) in its bounds, in the space's order, rounded
    to ``SIGNIFICANT_DIGITS`` and kept within the bounds."""
    point = {}
    for name, (low, high, log) in space.items():
        value = math.exp(rng.uniform(math.log(low), math.log(high))) if log else rng.uniform(low, high)
        point[name] = min(max(_round(value), low), high)
    return point


def candidates(controller: str, trials: int, search_seed: int, current: Parameters) -> list[Parameters]:
    """``trials`` points: trial 0 the current values, then random points from ``search_seed``."""
    if trials < 1:
        raise InputError("--trials", str(trials), "must be at least 1")
    space = search_space(controller)
    rng = np.random.default_rng(search_seed)
    return [dict(current)] + [sample(space, rng) for _ in range(trials - 1)]


COORDINATE_FACTOR = 2.0
"""The coordinate search's step: each parameter is tried at its value × and ÷ this factor (clipped to its
bounds; a plain step of the bounds' width / 4 for a linear-scale parameter)."""

METHODS = ("random", "coordinate")


def coordinate_neighbours(space: Mapping[str, Bound], centre: Parameters, name: str) -> list[Parameters]:
    """The two points one coordinate step from ``centre`` along ``name`` (fewer at a bound), rounded."""
    low, high, log = space[name]
    value = centre[name]
    if log:
        steps = (value / COORDINATE_FACTOR, value * COORDINATE_FACTOR)
    else:
        width = (high - low) / 4.0
        steps = (value - width, value + width)
    points = []
    for step in steps:
        moved = min(max(_round(step), low), high)
        if moved != value:
            points.append(dict(centre) | {name: moved})
    return points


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


# --------------------------------------------------------------------------------------------- scoring
def run_ratio(result: Mapping[str, Any]) -> float | None:
    """max(vertical true_rmse_pct / 1.85, feed true_rmse_pct / 1.94), None when a figure is missing."""
    s = result.get("summary")
    if s is None:
        return None
    v, f = s["vertical"]["true_rmse_pct"], s["feed"]["true_rmse_pct"]
    if v is None or f is None or not (math.isfinite(v) and math.isfinite(f)):
        return None
    return max(v / WORST_VERTICAL_PCT, f / WORST_FEED_PCT)


def run_problems(result: Mapping[str, Any]) -> list[str]:
    """Why a run is not clean (empty when it is): error, not done, faults, breaches, missing figures."""
    if "error" in result:
        return [f"error {result['error']}"]
    s = result["summary"]
    problems = []
    if s["final_state"] != "done":
        problems.append(f"ended in {s['final_state']}")
    problems += [f"fault {f['code']}" for f in s["faults"]]
    if s["dura_breach"]:
        problems.append("dura breach")
    if s["feed_breach"]:
        problems.append("feed breach")
    if run_ratio(result) is None:
        problems.append("no RMSE")
    return problems


def score_runs(results: Sequence[Mapping[str, Any]]) -> tuple[float, float | None, int]:
    """(score, worst ratio, runs that were not clean) of one trial's runs: the mean ratio plus penalties."""
    ratios = [r for r in (run_ratio(x) for x in results) if r is not None]
    worst = max(ratios) if ratios else None
    mean = sum(ratios) / len(ratios) if ratios else 0.0
    bad = sum(1 for x in results if run_problems(x))
    return mean + PENALTY * bad, worst, bad


def condition_rows(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The campaign's per-condition aggregate plus the worst ratio of each condition."""
    rows = aggregate(results)
    for row in rows:
        mine = [
            r
            for r in results
            if (r["job"]["condition"]["species"], r["job"]["condition"]["vref_mm_s"])
            == (row["species"], row["vref_mm_s"])
        ]
        ratios = [x for x in (run_ratio(r) for r in mine) if x is not None]
        row["worst_ratio"] = max(ratios) if ratios else None
        row["unclean_runs"] = sum(1 for r in mine if run_problems(r))
    return rows


# ---------------------------------------------------------------------------------------------- search
@dataclass(frozen=True)
class Trial:
    index: int
    parameters: Parameters
    score: float
    worst_ratio: float | None
    unclean_runs: int
    conditions: list[dict[str, Any]]
    runs: list[dict[str, Any]] = field(repr=False)
    """Each run's job, summary and wall time (no traces)."""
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
                "runs": self.runs,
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
        return sum(1 for t in self.trials for r in t.runs if "error" in r)


def _trial(index: int, point: Parameters, results: Sequence[dict[str, Any]]) -> Trial:
    score, worst, bad = score_runs(results)
    runs = [{k: v for k, v in r.items() if k not in ("trace", "samples")} for r in results]
    problems = []
    for r in results:
        p = run_problems(r)
        if p:
            c = r["job"]["condition"]
            problems.append(f"{c['species']} {c['vref_mm_s']} seed {r['job']['seed']}: {', '.join(p)}")
    return Trial(index, dict(point), score, worst, bad, condition_rows(results), runs, problems)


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
        pending: dict[int, dict[str, Any]] = {}
        batch: list[Trial] = []

        def collect(_done: int, _total: int, result: dict[str, Any]) -> None:
            pending[result["job"]["index"]] = result
            while True:
                t = len(batch)
                indices = range(t * per_trial, (t + 1) * per_trial)
                if t >= len(points) or any(i not in pending for i in indices):
                    return
                trial = _trial(first + t, points[t], [pending.pop(i) for i in indices])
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


# ---------------------------------------------------------------------------------------------- output
def command_line(
    controller: str,
    trials: int,
    seeds: int,
    first_seed: int,
    world: str,
    species: Sequence[str],
    vrefs: Sequence[float],
    search_seed: int,
    method: str = "random",
) -> str:
    """The command that reproduces a result, every option that affects it spelled out (``--jobs`` and
    ``--json`` do not)."""
    args = [
        "cranifsm",
        "tune",
        "--controller",
        controller,
        "--trials",
        str(trials),
        "--seeds",
        str(seeds),
        "--first-seed",
        str(first_seed),
        "--world",
        world,
        "--species",
        ",".join(species),
        "--vrefs",
        ",".join(str(v) for v in vrefs),
        "--method",
        method,
        "--search-seed",
        str(search_seed),
    ]
    return shlex.join(args)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write {value!r} to a profile")
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"no TOML form for {type(value).__name__}")


def toml_block(
    controller: str,
    parameters: Mapping[str, float],
    command: str,
    profiles: Mapping[str, Path] | None = None,
    comments: Sequence[str] = (),
) -> str:
    """``[controller.<name>]`` with ``parameters``, preceded by ``# <command>`` (and ``comments``).
    Keys the profiles' sections already hold outside the search space are carried over when the
    profiles agree on them, so the block can replace the section as it stands."""
    extra: dict[str, Any] = {}
    if profiles:
        sections = [_section(controller, p) for p in profiles.values()]
        for key, value in sections[0].items():
            if key not in parameters and all(s.get(key) == value for s in sections):
                extra[key] = value
    lines = [f"# {command}", *(f"# {c}" for c in comments), f"[controller.{controller}]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in {**extra, **parameters}.items()]
    return "\n".join(lines) + "\n"


def format_parameters(parameters: Mapping[str, float]) -> str:
    return " ".join(f"{k}={v:.4g}" for k, v in parameters.items())


def format_conditions(trial: Trial) -> str:
    """The per-condition figures of one trial, one line each."""
    lines = [
        f"trial {trial.index}: score {trial.score:.4f}"
        + (f" (worst ratio {trial.worst_ratio:.4f})" if trial.worst_ratio is not None else "")
        + f", {trial.unclean_runs} unclean runs"
    ]
    for row in trial.conditions:
        lines.append(
            f"  {row['species']:<4} {row['vref_mm_s']:g} mm/s: vertical true RMSE "
            f"{_pct(row['vertical_true_rmse_pct_mean'])} mean / {_pct(row['vertical_true_rmse_pct_max'])} "
            f"max, feed true RMSE {_pct(row['feed_true_rmse_pct_mean'])} mean / "
            f"{_pct(row['feed_true_rmse_pct_max'])} max, worst ratio {_num(row['worst_ratio'])}, "
            f"done {row['done']}/{row['procedures']}, faults {row['faults']}, "
            f"breaches {row['dura_breaches'] + row['feed_breaches']}"
        )
    lines += [f"  ! {p}" for p in trial.problems]
    return "\n".join(lines)


def _pct(value: float | None) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:.3f} %"


def _num(value: float | None) -> str:
    return "—" if value is None or not math.isfinite(value) else f"{value:.4f}"


def _finite(value: Any) -> Any:
    """JSON-safe: non-finite floats become None (strict JSON has no Infinity)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value
