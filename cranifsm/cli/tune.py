"""``cranifsm tune``: a controller's gains tuned by a seeded search on tuning seeds (below 1000)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from cranifsm.campaign.seeds import EVALUATION_FIRST_SEED
from cranifsm.cli.output import add_matrix_options, check_output, split_items
from cranifsm.errors import InputError
from cranifsm.exits import EXIT_DONE, EXIT_ERROR

if TYPE_CHECKING:
    from cranifsm.campaign.tune import Trial

NAME = "tune"


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    tune = sub.add_parser(
        NAME, help="tune a controller's gains by a seeded random search on tuning seeds (< 1000)"
    )
    tune.add_argument("--controller", required=True, help="hybrid or pid")
    tune.add_argument("--trials", type=int, default=24, help="trials in all, trial 0 the current values")
    tune.add_argument("--seeds", type=int, default=2, help="tuning seeds per condition (default 2)")
    tune.add_argument(
        "--first-seed",
        type=int,
        default=0,
        help=f"first tuning seed (default 0); every seed must stay below {EVALUATION_FIRST_SEED}",
    )
    tune.add_argument(
        "--world",
        choices=("random", "default"),
        default="random",
        help="random skulls within each profile's ranges (default) or each profile's default skull",
    )
    add_matrix_options(tune)
    tune.add_argument("--jobs", type=int, default=None, help="worker processes (default: one per core)")
    tune.add_argument(
        "--method",
        choices=("random", "coordinate"),
        default="random",
        help="random: seeded random points; coordinate: each parameter ×/÷ 2 in turn from the current values",
    )
    tune.add_argument("--search-seed", type=int, default=0, help="seed of the search (default 0)")
    tune.add_argument("--json", metavar="PATH", help="write every trial as JSON (- for stdout)")


def run(args: argparse.Namespace) -> int:
    from cranifsm.campaign import tune

    tune.search_space(args.controller)  # unknown controller → InputError
    if args.trials < 1:
        raise InputError("--trials", str(args.trials), "must be at least 1")
    tune.check_tuning_seeds(args.first_seed, args.seeds)
    if args.search_seed < 0:
        raise InputError("--search-seed", str(args.search_seed), "must be at least 0")
    if args.jobs is not None and args.jobs < 1:
        raise InputError("--jobs", str(args.jobs), "must be at least 1")
    species = split_items(args.species, "--species")
    profiles = tune.tuning_profiles(species)
    try:
        vrefs = [float(v) for v in split_items(args.vrefs, "--vrefs")]
    except ValueError:
        raise InputError("--vrefs", args.vrefs, "must be comma-separated numbers in mm/s") from None
    json_path = check_output(args.json)
    command = tune.command_line(
        args.controller,
        args.trials,
        args.seeds,
        args.first_seed,
        args.world,
        species,
        vrefs,
        args.search_seed,
        args.method,
    )
    print(f"# {command}", file=sys.stderr, flush=True)

    def progress(trial: Trial, best: Trial, total: int, elapsed_s: float) -> None:
        unclean = f", {trial.unclean_runs} unclean" if trial.unclean_runs else ""
        print(
            f"[trial {trial.index:>3}/{total}] score {trial.score:.4f}{unclean} "
            f"(best {best.score:.4f} trial {best.index})  {elapsed_s:7.1f} s  "
            f"{tune.format_parameters(trial.parameters)}",
            file=sys.stderr,
            flush=True,
        )

    result = tune.tune(
        args.controller,
        profiles,
        vrefs,
        trials=args.trials,
        seeds=args.seeds,
        first_seed=args.first_seed,
        world=args.world,
        search_seed=args.search_seed,
        workers=args.jobs,
        progress=progress,
        method=args.method,
    )
    best, first = result.best, result.trials[0]
    verdict = "the current values win"
    if best.index != 0:
        verdict = f"trial {best.index} of {len(result.trials)}; trial 0 (current values) {first.score:.4f}"
    block = tune.toml_block(
        args.controller, best.parameters, command, profiles, [f"score {best.score:.4f}: {verdict}"]
    )
    print(tune.format_conditions(first), file=sys.stderr)
    if best.index != 0:
        print(tune.format_conditions(best), file=sys.stderr)
    print(f"{len(result.trials)} trials in {result.wall_s:.1f} s", file=sys.stderr)
    report = {
        "command": command,
        "controller": args.controller,
        "space": {k: list(v) for k, v in tune.search_space(args.controller).items()},
        "wall_s": round(result.wall_s, 2),
        "best_trial": best.index,
        "toml": block,
        "trials": [t.to_json() for t in result.trials],
    }
    if json_path == "-":
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    else:
        if json_path is not None:
            Path(json_path).write_text(json.dumps(report) + "\n")
        sys.stdout.write(block)
    return EXIT_ERROR if result.errors else EXIT_DONE
