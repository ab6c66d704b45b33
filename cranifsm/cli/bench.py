"""``cranifsm bench``: the tick's cost, real-time pacing, simulation speed and safety reaction; against an
earlier report (``--compare``) or another source tree (``--ab``); one timed procedure (``--procedure``)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

from cranifsm.cli.output import check_output
from cranifsm.errors import InputError
from cranifsm.exits import EXIT_DONE
from cranifsm.logs import configure

NAME = "bench"


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    bench = sub.add_parser(
        NAME, help="measure the tick's cost, real-time pacing, simulation speed and safety reaction"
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
        "--procedures",
        metavar="N",
        type=int,
        help="run N whole default procedures on the wall clock at 200 Hz and N at 1 kHz, recorded, and "
        "print how many reached done, the late ticks and the longest gap (JSON key procedures)",
    )
    bench.add_argument(
        "--quick", action="store_true", help="a short smoke run (few ticks; not the benchmark's figures)"
    )


def run(args: argparse.Namespace) -> int:
    from cranifsm.bench import compare, measure

    _check_modes(args)
    if args.procedure is not None:
        return _procedure(args)
    if args.ab is not None:
        return _ab(args)
    if args.procedures is not None:
        return _procedures(args)
    json_path = check_output(args.json)
    # Read before the run: a bad baseline is refused in one line, not after a minute of measuring.
    baseline = None if args.compare is None else compare.load_report(args.compare)
    # The procedures' own event logs would bury the progress lines: warnings and errors only.
    configure(json_lines=args.log_json, level=logging.WARNING)
    report = measure.run_bench(quick=args.quick, progress=measure.DEFAULT_PROGRESS)
    text = [measure.format_report(report)]
    if baseline is not None:
        band, figures = compare.compare(baseline, report)
        report["comparison"] = compare.comparison_json(args.compare, band, figures)
        text.append(compare.format_comparison(args.compare, baseline, report, band, figures))
    return _output(json_path, report, "\n".join(text))


def _output(json_path: str | None, report: dict[str, Any], text: str) -> int:
    """``--json -``: the report as JSON on stdout; else ``text`` on stdout, and the JSON to the file."""
    if json_path == "-":
        json.dump(report, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return EXIT_DONE
    if json_path is not None:
        Path(json_path).write_text(json.dumps(report, indent=2) + "\n")
    print(text)
    return EXIT_DONE


def _check_modes(args: argparse.Namespace) -> None:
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
    if args.procedures is not None:
        if args.procedures < 1:
            raise InputError("--procedures", str(args.procedures), "must be at least 1")
        for option, value in (
            ("--ab", args.ab),
            ("--compare", args.compare),
            ("--quick", args.quick or None),
        ):
            if value is not None:
                raise InputError("--procedures", str(args.procedures), f"cannot be combined with {option}")


def _procedures(args: argparse.Namespace) -> int:
    """``--procedures N``: whole real-time procedures at 200 Hz and 1 kHz (``bench.procedures``)."""
    import os
    import tempfile

    from cranifsm.bench import host, measure, procedures

    json_path = check_output(args.json)
    configure(json_lines=args.log_json, level=logging.WARNING)
    machine = measure.machine_info()
    # The host's own stalls before and after (bench.host), so that late ticks can be told from them.
    measure.DEFAULT_PROGRESS(f"host probe: {host.PROBE_S:g} s")
    before = host.probe_stalls()
    with tempfile.TemporaryDirectory(prefix="cranifsm-bench-") as tmp:
        figures = procedures.measure_procedures(args.procedures, Path(tmp), measure.DEFAULT_PROGRESS)
    measure.DEFAULT_PROGRESS(f"host probe: {host.PROBE_S:g} s")
    after = host.probe_stalls()
    machine["load_average_1min_at_end"] = round(os.getloadavg()[0], 2)
    report = {
        "procedures": figures,
        "host": {"before": before.as_dict(), "after": after.as_dict()},
        "machine": machine,
    }
    load = (
        f"load {machine['load_average_1min_at_start']} at start, {machine['load_average_1min_at_end']} at end"
    )
    text = "\n".join(
        (
            procedures.format_procedures(figures),
            host.format_host("before", before),
            host.format_host("after", after),
            f"  ({load})",
        )
    )
    return _output(json_path, report, text)


def _procedure(args: argparse.Namespace) -> int:
    """``--procedure SEED``: one timed short default procedure's figures as one JSON line on stdout
    (the line each run of another tree's ``--ab`` reads: keep its keys)."""
    import tempfile

    from cranifsm.bench import measure

    configure(json_lines=args.log_json, level=logging.WARNING)
    with tempfile.TemporaryDirectory(prefix="cranifsm-bench-") as tmp:
        run = measure.measure_procedure(args.procedure, Path(tmp))
    sys.stdout.write(json.dumps(run) + "\n")
    return EXIT_DONE


def _ab(args: argparse.Namespace) -> int:
    from cranifsm.bench import ab, measure
    from cranifsm.runtime.request import REPO_ROOT

    pairs = args.pairs
    if pairs is None:
        pairs = ab.QUICK_PAIRS if args.quick else ab.DEFAULT_PAIRS
    if pairs < ab.MIN_PAIRS:
        raise InputError(
            "--pairs",
            str(pairs),
            f"must be at least {ab.MIN_PAIRS} (fewer give no {ab.CONFIDENCE:.0%} interval)",
        )
    json_path = check_output(args.json)
    before = ab.check_tree(args.ab)
    now = ab.check_tree(REPO_ROOT, "this tree")
    ab.check_measurable(before)  # this tree has --procedure: it is the code running now
    runs = ab.run_pairs(before, now, pairs, progress=measure.DEFAULT_PROGRESS)
    figures = ab.paired_figures(runs[ab.BEFORE], runs[ab.NOW])
    report = {
        "quick": args.quick,
        "ab": ab.ab_json(before, now, runs, figures),
        "machine": measure.machine_info(),
    }
    return _output(json_path, report, ab.format_ab(before, now, pairs, figures))
