"""The command line (DESIGN.md section 5 contract).

Exit status: 0 the procedure reached ``done``; 3 it ended in ``fault`` (or ``aborted`` after one);
2 bad input (one line on stderr naming where, what and why; nothing started); 1 any other error.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cranifsm import __version__, extras, profiles_cli
from cranifsm.errors import InputError
from cranifsm.exits import EXIT_BAD_INPUT, EXIT_DONE, EXIT_ERROR, EXIT_FAULT, OneLineParser
from cranifsm.logs import configure
from cranifsm.recording.errors import RecordingError

if TYPE_CHECKING:
    from cranifsm.recording.report import RunReport
    from cranifsm.run import PreparedRun, RunResult

EVALUATION_FIRST_SEED = 1000
"""Campaign seeds from here on are evaluation seeds; tuning uses seeds below it."""

_Parser = OneLineParser


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cranifsm", description="Controller for automatic robotic cranium milling.")
    parser.add_argument("--version", action="version", version=f"cranifsm {__version__}")
    parser.add_argument("--log-json", action="store_true", help="log JSON lines to stderr instead of text")
    parser.add_argument("--quiet", action="store_true", help="log warnings and errors only")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="run a whole procedure on the simulated hardware")
    sim.add_argument(
        "--profile",
        required=True,
        type=Path,
        help="animal profile: a shipped one's name (dog) or a TOML file",
    )
    sim.add_argument(
        "--vref", required=True, type=float, metavar="MM_S", help="reference feed velocity, mm/s"
    )
    sim.add_argument("--controller", default=None, help="hybrid or pid (default: hybrid)")
    sim.add_argument("--scenario", type=Path, help="scenario file (TOML) overriding the world")
    sim.add_argument("--seed", type=int, default=0, help="random seed of the world (default 0)")
    sim.add_argument("--json", metavar="PATH", help="write the JSON summary to PATH, or - for stdout")
    sim.add_argument(
        "--record", metavar="PATH", type=Path, help="write the run's recording (MCAP) of every tick to PATH"
    )
    sim.add_argument("--plot", metavar="PATH", type=Path, help="draw the run's force plot (PNG) to PATH")
    sim.add_argument("--realtime", action="store_true", help="pace the loop with the wall clock")
    sim.add_argument(
        "--hardware", type=Path, help="hardware profile: a shipped one's name or a TOML file (default: sim)"
    )

    camp = sub.add_parser("campaign", help="run the paper's experiment matrix and print Tables III and IV")
    camp.add_argument(
        "--procedures", type=int, default=42, help="procedures in all (default 42, the paper's)"
    )
    camp.add_argument(
        "--first-seed",
        type=int,
        default=EVALUATION_FIRST_SEED,
        help=f"first seed (default {EVALUATION_FIRST_SEED}: evaluation seeds, never used in tuning)",
    )
    camp.add_argument(
        "--world",
        choices=("random", "default"),
        default="random",
        help="random skulls within each profile's ranges (default) or each profile's default skull",
    )
    camp.add_argument("--species", default="dog,goat", help="comma-separated (default dog,goat)")
    camp.add_argument("--vrefs", default="0.1,0.2", help="comma-separated V_ref in mm/s (default 0.1,0.2)")
    camp.add_argument("--controllers", default="hybrid,pid", help="comma-separated (default hybrid,pid)")
    camp.add_argument("--jobs", type=int, default=None, help="worker processes (default: one per core)")
    camp.add_argument("--json", metavar="PATH", help="write every run and the tables as JSON (- for stdout)")
    camp.add_argument("--plot", metavar="DIR", type=Path, help="draw Fig. 4 and Fig. 5 as PNG into DIR")

    tune = sub.add_parser(
        "tune", help="tune a controller's gains by a seeded random search on tuning seeds (< 1000)"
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
    tune.add_argument("--species", default="dog,goat", help="comma-separated (default dog,goat)")
    tune.add_argument("--vrefs", default="0.1,0.2", help="comma-separated V_ref in mm/s (default 0.1,0.2)")
    tune.add_argument("--jobs", type=int, default=None, help="worker processes (default: one per core)")
    tune.add_argument(
        "--method",
        choices=("random", "coordinate"),
        default="random",
        help="random: seeded random points; coordinate: each parameter ×/÷ 2 in turn from the current values",
    )
    tune.add_argument("--search-seed", type=int, default=0, help="seed of the search (default 0)")
    tune.add_argument("--json", metavar="PATH", help="write every trial as JSON (- for stdout)")

    rep = sub.add_parser(
        "report", help="recompute the summaries of recordings; a table of several; their plots"
    )
    rep.add_argument("recordings", nargs="+", type=Path, metavar="RECORDING", help="recording (.mcap)")
    rep.add_argument(
        "--json",
        metavar="PATH",
        help="write the JSON summary (a list for several recordings) to PATH, or - for stdout",
    )
    rep.add_argument(
        "--plot", metavar="DIR", type=Path, help="draw each run's forces (and box plots) into DIR"
    )

    export = sub.add_parser("export", help="write a recording's ticks as CSV, one row per tick")
    export.add_argument("recording", type=Path, metavar="RECORDING", help="recording (.mcap)")
    export.add_argument("--csv", required=True, metavar="PATH", help="CSV file to write, or - for stdout")

    bench = sub.add_parser(
        "bench", help="measure the tick's cost, real-time pacing, simulation speed and safety reaction"
    )
    bench.add_argument("--json", metavar="PATH", help="write the figures as JSON (- for stdout)")
    bench.add_argument(
        "--compare",
        metavar="PATH",
        type=Path,
        help="an earlier --json report: print each figure against it (now/before, with the noise band)",
    )
    bench.add_argument(
        "--ab",
        metavar="DIR",
        type=Path,
        help="compare this tree with the cranifsm source tree DIR in interleaved pairs of procedures "
        "(now/before, with a 90%% interval for each median ratio)",
    )
    bench.add_argument(
        "--pairs",
        metavar="N",
        type=int,
        help="--ab: how many pairs of procedures (default 24, 5 with --quick; at least 5)",
    )
    bench.add_argument(
        "--procedure",
        metavar="SEED",
        type=int,
        help="time one short default procedure (20 s of loop time) with this seed and print its "
        "figures as JSON on stdout (what each run of --ab is)",
    )
    bench.add_argument(
        "--quick", action="store_true", help="a short smoke run (few ticks; not the benchmark's figures)"
    )
    profiles_cli.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    configure(json_lines=args.log_json, level=logging.WARNING if args.quiet else logging.INFO)
    try:
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "campaign":
            return _campaign(args)
        if args.command == "tune":
            return _tune(args)
        if args.command == "bench":
            return _bench(args)
        if args.command == "report":
            return _report(args)
        if args.command == "export":
            return _export(args)
        if args.command == profiles_cli.COMMAND:
            return profiles_cli.run(args)
    except (InputError, RecordingError) as exc:
        print(f"cranifsm: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:
        print(f"cranifsm: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR
    return EXIT_ERROR  # pragma: no cover


def _simulate(args: argparse.Namespace) -> int:
    from cranifsm.control.registry import DEFAULT_CONTROLLER
    from cranifsm.run import DEFAULT_HARDWARE, RunRequest, execute, prepare
    from cranifsm.shipped import resolve_profile
    from cranifsm.summary import with_timing

    if args.plot is not None:
        extras.require(extras.PLOTS, "--plot")
    request = RunRequest(
        profile_path=resolve_profile(args.profile, "animal"),
        vref_mm_s=args.vref,
        controller=args.controller or DEFAULT_CONTROLLER,
        scenario_path=args.scenario,
        seed=args.seed,
        hardware_path=resolve_profile(args.hardware, "hardware") if args.hardware else DEFAULT_HARDWARE,
        realtime=args.realtime,
    )
    json_path = _check_output(args.json)
    record_path = _check_output(args.record, "--record", stdout=False)
    plot_path = _check_output(args.plot, "--plot", stdout=False)
    prepared = prepare(request)
    result = execute(prepared, record_path=Path(record_path) if record_path is not None else None)
    summary = with_timing(result.summary, result.wall_s)
    if plot_path is not None:
        _simulate_plot(prepared, result, Path(plot_path))
    if json_path == "-":
        sys.stdout.write(summary_json(summary))
    else:
        if json_path is not None:
            Path(json_path).write_text(summary_json(summary))
        print(format_summary(summary))
    return EXIT_DONE if summary["final_state"] == "done" else EXIT_FAULT


def summary_json(summary: Any) -> str:
    """The JSON text of a summary (or a list of them) as ``simulate`` and ``report`` print it."""
    return json.dumps(summary, indent=2) + "\n"


def _simulate_plot(prepared: PreparedRun, result: RunResult, path: Path) -> None:
    """``simulate --plot``: the run's forces (Fig. 4-style) from its in-memory tick table."""
    from cranifsm.campaign.plots import force_figure
    from cranifsm.recording.traces import force_trace
    from safety.limits import DURA_DAMAGE_FORCE_N

    req, sp, limits = prepared.request, prepared.config.setpoints, prepared.profile.limits
    title = (
        f"{prepared.profile.species}, {req.vref_mm_s:g} mm/s, {req.controller}, seed {req.seed} — "
        f"{result.procedure.state}"
    )
    trace = force_trace(
        result.record,
        result.procedure.milling_started_s,
        title,
        vertical_desired_n=sp.vertical_n,
        feed_desired_n=-sp.feed_magnitude_n,
        vertical_limit_n=limits.vertical_force_limit_n,
        dura_damage_n=DURA_DAMAGE_FORCE_N,
        feed_limit_n=limits.feed_force_limit_n,
    )
    force_figure(trace, path)


def _report(args: argparse.Namespace) -> int:
    from cranifsm.recording.report import markdown_table, plot_all, report_all

    json_path = _check_output(args.json)
    if args.plot is not None:
        extras.require(extras.PLOTS, "--plot")
    if args.plot is not None and args.plot.exists() and not args.plot.is_dir():
        raise InputError("--plot", str(args.plot), "is not a directory")
    paths: list[Path] = args.recordings
    started = time.perf_counter()

    def progress(done: int, total: int, r: RunReport) -> None:
        s = r.summary
        cut = ", cut short" if s.get("recording_truncated") else ""
        print(
            f"[{done:>3}/{total}] {r.path}: {s['ticks']} ticks, {s['final_state']}{cut}  "
            f"{time.perf_counter() - started:6.1f} s",
            file=sys.stderr,
            flush=True,
        )

    reports = report_all(paths, progress if len(paths) > 1 else None)
    for r in reports:
        if r.summary.get("recording_truncated"):
            print(f"cranifsm: warning: {r.path}: the recording was cut short", file=sys.stderr)
    summaries = [r.summary for r in reports]
    document = summary_json(summaries if len(paths) > 1 else summaries[0])
    if args.plot is not None:
        for path in plot_all(reports, args.plot):
            print(f"plot: {path}", file=sys.stderr)
    if json_path == "-":
        sys.stdout.write(document)
        return EXIT_DONE
    if json_path is not None:
        _write_atomically(Path(json_path), document)
    print(markdown_table(reports) if len(reports) > 1 else format_summary(summaries[0]))
    return EXIT_DONE


def _export(args: argparse.Namespace) -> int:
    from cranifsm.recording.csv_export import export_csv

    csv_path = _check_output(args.csv, "--csv")
    rows = export_csv(args.recording, csv_path or "-")
    if csv_path != "-":
        print(f"{csv_path}: {rows} rows", file=sys.stderr)
    return EXIT_DONE


def _write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` under a temporary name first: a failure leaves no half-written file."""
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text)
    temporary.replace(path)


def _campaign(args: argparse.Namespace) -> int:
    from cranifsm.campaign.runner import aggregate, matrix, run_jobs
    from cranifsm.campaign.tables import table
    from cranifsm.control.registry import CONTROLLERS
    from cranifsm.profiles import load_animal_profile
    from cranifsm.shipped import shipped_path

    if args.plot is not None:
        extras.require(extras.PLOTS, "--plot")
    species = _csv(args.species, "--species")
    profiles = {}
    for name in species:
        path = shipped_path(name, "animal", "--species")
        load_animal_profile(path)  # validate before anything starts
        profiles[name] = path
    try:
        vrefs = [float(v) for v in _csv(args.vrefs, "--vrefs")]
    except ValueError:
        raise InputError("--vrefs", args.vrefs, "must be comma-separated numbers in mm/s") from None
    controllers = _csv(args.controllers, "--controllers")
    for c in controllers:
        if c not in CONTROLLERS:
            raise InputError("--controllers", c, f"unknown controller; choose from {', '.join(CONTROLLERS)}")
    if args.procedures < 1:
        raise InputError("--procedures", str(args.procedures), "must be at least 1")
    if args.jobs is not None and args.jobs < 1:
        raise InputError("--jobs", str(args.jobs), "must be at least 1")
    json_path = _check_output(args.json)
    if args.plot is not None:
        args.plot.mkdir(parents=True, exist_ok=True)
    jobs = matrix(profiles, vrefs, controllers, args.procedures, args.first_seed, args.world)
    started = time.perf_counter()

    def progress(done: int, total: int, r: dict[str, Any]) -> None:
        c = r["job"]["condition"]
        what = f"{c['species']} {c['vref_mm_s']} mm/s {c['controller']:<6} seed {r['job']['seed']}"
        if "error" in r:
            outcome = f"ERROR {r['error']}"
        else:
            s = r["summary"]
            outcome = (
                f"{s['final_state']:<5} vertical {_fmt(s['vertical']['true_rmse_pct'], ' %', 2)} "
                f"feed {_fmt(s['feed']['true_rmse_pct'], ' %', 2)} (true RMSE)"
            )
        elapsed = time.perf_counter() - started
        print(f"[{done:>3}/{total}] {what}: {outcome}  {elapsed:6.1f} s", file=sys.stderr, flush=True)

    results = run_jobs(jobs, args.jobs, progress)
    rows = aggregate(results)
    wall_s = time.perf_counter() - started
    text = "\n\n".join((table(rows, "vertical"), table(rows, "feed")))
    report = {
        "procedures": len(jobs),
        "world": args.world,
        "first_seed": args.first_seed,
        "wall_s": round(wall_s, 2),
        "conditions": rows,
        "runs": results,
    }
    plots = []
    if args.plot is not None:
        from cranifsm.campaign.plots import figure4, figure5

        plots = [str(p) for p in (*figure4(results, args.plot), *figure5(results, args.plot))]
        report["plots"] = plots
    if json_path == "-":
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    else:
        if json_path is not None:
            Path(json_path).write_text(json.dumps(report) + "\n")
        print(text)
        print(
            f"\n{len(jobs)} procedures in {wall_s:.1f} s" + (f"; plots: {', '.join(plots)}" if plots else "")
        )
    return EXIT_ERROR if any("error" in r for r in results) else EXIT_DONE


def _tune(args: argparse.Namespace) -> int:
    from cranifsm.campaign import tune

    tune.search_space(args.controller)  # unknown controller → InputError
    if args.trials < 1:
        raise InputError("--trials", str(args.trials), "must be at least 1")
    tune.check_tuning_seeds(args.first_seed, args.seeds)
    if args.search_seed < 0:
        raise InputError("--search-seed", str(args.search_seed), "must be at least 0")
    if args.jobs is not None and args.jobs < 1:
        raise InputError("--jobs", str(args.jobs), "must be at least 1")
    species = _csv(args.species, "--species")
    profiles = tune.tuning_profiles(species)
    try:
        vrefs = [float(v) for v in _csv(args.vrefs, "--vrefs")]
    except ValueError:
        raise InputError("--vrefs", args.vrefs, "must be comma-separated numbers in mm/s") from None
    json_path = _check_output(args.json)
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

    def progress(trial: tune.Trial, best: tune.Trial, total: int, elapsed_s: float) -> None:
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


def _bench(args: argparse.Namespace) -> int:
    from cranifsm import bench, bench_compare

    _check_bench_modes(args)
    if args.procedure is not None:
        return _bench_procedure(args)
    if args.ab is not None:
        return _bench_ab(args)
    json_path = _check_output(args.json)
    # Read before the run: a bad baseline is refused in one line, not after a minute of measuring.
    baseline = None if args.compare is None else bench_compare.load_report(args.compare)
    # The procedures' own event logs would bury the progress lines: warnings and errors only.
    configure(json_lines=args.log_json, level=logging.WARNING)
    report = bench.run_bench(quick=args.quick, progress=bench.DEFAULT_PROGRESS)
    text = [bench.format_report(report)]
    if baseline is not None:
        band, figures = bench_compare.compare(baseline, report)
        report["comparison"] = bench_compare.comparison_json(args.compare, band, figures)
        text.append(bench_compare.format_comparison(args.compare, baseline, report, band, figures))
    return _bench_output(json_path, report, "\n".join(text))


def _bench_output(json_path: str | None, report: dict[str, Any], text: str) -> int:
    """``--json -``: the report as JSON on stdout; else ``text`` on stdout, and the JSON to the file."""
    if json_path == "-":
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return EXIT_DONE
    if json_path is not None:
        Path(json_path).write_text(json.dumps(report, indent=2) + "\n")
    print(text)
    return EXIT_DONE


def _check_bench_modes(args: argparse.Namespace) -> None:
    """One line, before anything runs, for options that do not go together."""
    if args.procedure is not None:
        if args.procedure < 0:
            raise InputError("--procedure", str(args.procedure), "a seed must be 0 or more")
        others = (("--ab", args.ab), ("--compare", args.compare), ("--json", args.json))
        for option, value in (*others, ("--quick", args.quick or None)):
            if value is not None:
                raise InputError("--procedure", str(args.procedure), f"cannot be combined with {option}")
    if args.ab is not None and args.compare is not None:
        raise InputError("--ab", str(args.ab), "cannot be combined with --compare")
    if args.pairs is not None and args.ab is None:
        raise InputError("--pairs", str(args.pairs), "only with --ab")


def _bench_procedure(args: argparse.Namespace) -> int:
    import tempfile

    from cranifsm import bench

    configure(json_lines=args.log_json, level=logging.WARNING)
    with tempfile.TemporaryDirectory(prefix="cranifsm-bench-") as tmp:
        run = bench.measure_procedure(args.procedure, Path(tmp))
    sys.stdout.write(json.dumps(run) + "\n")
    return EXIT_DONE


def _bench_ab(args: argparse.Namespace) -> int:
    from cranifsm import bench, bench_ab
    from cranifsm.run import REPO_ROOT

    pairs = args.pairs
    if pairs is None:
        pairs = bench_ab.QUICK_PAIRS if args.quick else bench_ab.DEFAULT_PAIRS
    if pairs < bench_ab.MIN_PAIRS:
        raise InputError(
            "--pairs",
            str(pairs),
            f"must be at least {bench_ab.MIN_PAIRS} (fewer give no {bench_ab.CONFIDENCE:.0%} interval)",
        )
    json_path = _check_output(args.json)
    before = bench_ab.check_tree(args.ab)
    now = bench_ab.check_tree(REPO_ROOT, "this tree")
    bench_ab.check_measurable(before)  # this tree has --procedure: it is the code running now
    runs = bench_ab.run_pairs(before, now, pairs, progress=bench.DEFAULT_PROGRESS)
    figures = bench_ab.paired_figures(runs[bench_ab.BEFORE], runs[bench_ab.NOW])
    report = {
        "quick": args.quick,
        "ab": bench_ab.ab_json(before, now, runs, figures),
        "machine": bench.machine_info(),
    }
    return _bench_output(json_path, report, bench_ab.format_ab(before, now, pairs, figures))


def _csv(value: str, option: str) -> list[str]:
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise InputError(option, value, "must name at least one item")
    return items


def _check_output(path: str | Path | None, option: str = "--json", stdout: bool = True) -> str | None:
    """Refuse an output path that cannot be written before anything starts (``-``: standard output,
    where ``stdout`` allows it)."""
    if path is None:
        return None
    text = str(path)
    if text == "-" and stdout:
        return text
    parent = Path(text).resolve().parent
    if not parent.is_dir():
        raise InputError(option, text, f"directory {parent} does not exist")
    if Path(text).is_dir():
        raise InputError(option, text, "is a directory, not a file")
    return text


def _fmt(value: Any, unit: str = "", digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}f}{unit}"


def format_summary(s: dict[str, Any]) -> str:
    """The summary as a few human-readable lines."""
    lines = [
        f"final state      {s['final_state']}   ({' → '.join(s['states_visited'])})",
        f"duration         {_fmt(s['duration_s'], ' s', 2)} simulated, {s['ticks']} ticks, "
        f"{_fmt(s.get('wall_s'), ' s', 2)} wall ({_fmt(s.get('speedup'), '×', 0)} real time)",
        f"milled           {_fmt(s['milled_mm'], ' mm', 2)}",
    ]
    for axis in ("vertical", "feed"):
        a = s[axis]
        lines.append(
            f"{axis:<8} force   desired {_fmt(a['desired_n'], ' N', 2)}  RMSE {_fmt(a['rmse_n'], ' N')} "
            f"({_fmt(a['rmse_pct'], ' %', 2)})  true RMSE {_fmt(a['true_rmse_n'], ' N')} "
            f"({_fmt(a['true_rmse_pct'], ' %', 2)})  settled after {_fmt(a['settle_s'], ' s', 2)}  "
            f"range [{_fmt(a['min_n'], '', 2)}, {_fmt(a['max_n'], '', 2)}] N"
        )
    lines.append(
        f"true extremes    min vertical {_fmt(s['true_min_vertical_n'], ' N', 2)} (dura breach: "
        f"{'YES' if s['dura_breach'] else 'no'}), max |feed| {_fmt(s['true_max_abs_feed_n'], ' N', 2)} "
        f"(feed breach: {'YES' if s['feed_breach'] else 'no'})"
    )
    for f in s["faults"]:
        lines.append(f"FAULT            {f['code']} in {f['state']} at {f['t_s']:.3f} s: {f['detail']}")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
