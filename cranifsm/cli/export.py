"""``cranifsm export``: a recording's ticks as CSV, one row per tick."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cranifsm.cli.output import check_output
from cranifsm.exits import EXIT_DONE

NAME = "export"


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    export = sub.add_parser(NAME, help="write a recording's ticks as CSV, one row per tick")
    export.add_argument("recording", type=Path, metavar="RECORDING", help="recording (.mcap)")
    export.add_argument("--csv", required=True, metavar="PATH", help="CSV file to write, or - for stdout")


def run(args: argparse.Namespace) -> int:
    from cranifsm.recording.csv_export import export_csv

    csv_path = check_output(args.csv, "--csv")
    rows = export_csv(args.recording, csv_path or "-")
    if csv_path != "-":
        print(f"{csv_path}: {rows} rows", file=sys.stderr)
    return EXIT_DONE
