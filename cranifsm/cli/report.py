"""``cranifsm report``: the summaries of recordings recomputed, a table of several, their plots."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from cranifsm import extras
from cranifsm.cli.output import check_output, format_summary, summary_json, write_atomically
from cranifsm.errors import InputError
from cranifsm.exits import EXIT_DONE

if TYPE_CHECKING:
    from cranifsm.reports.report import RunReport

NAME = "report"


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    rep = sub.add_parser(NAME, help="recompute the summaries of recordings; a table of several; their plots")
    rep.add_argument("recordings", nargs="+", type=Path, metavar="RECORDING", help="recording (.mcap)")
    rep.add_argument(
        "--json",
        metavar="PATH",
        help="write the JSON summary (a list for several recordings) to PATH, or - for stdout",
    )
    rep.add_argument(
        "--plot", metavar="DIR", type=Path, help="draw each run's forces (and box plots) into DIR"
    )


def run(args: argparse.Namespace) -> int:
    from cranifsm.reports.report import markdown_table, plot_all, report_all

    json_path = check_output(args.json)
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
        write_atomically(Path(json_path), document)
    print(markdown_table(reports) if len(reports) > 1 else format_summary(summaries[0]))
    return EXIT_DONE
