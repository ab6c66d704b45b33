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
from typing import Any, NoReturn

from cranifsm import __version__
from cranifsm.errors import InputError
from cranifsm.logs import configure

EXIT_DONE = 0
EXIT_ERROR = 1
EXIT_BAD_INPUT = 2
EXIT_FAULT = 3


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cranifsm", description="Controller for automatic robotic cranium milling.")
    parser.add_argument("--version", action="version", version=f"cranifsm {__version__}")
    parser.add_argument("--log-json", action="store_true", help="log JSON lines to stderr instead of text")
    parser.add_argument("--quiet", action="store_true", help="log warnings and errors only")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="run a whole procedure on the simulated hardware")
    sim.add_argument("--profile", required=True, type=Path, help="animal profile (TOML)")
    sim.add_argument(
        "--vref", required=True, type=float, metavar="MM_S", help="reference feed velocity, mm/s"
    )
    sim.add_argument("--controller", default=None, help="hybrid or pid (default: pid)")
    sim.add_argument("--scenario", type=Path, help="scenario file (TOML) overriding the world")
    sim.add_argument("--seed", type=int, default=0, help="random seed of the world (default 0)")
    sim.add_argument("--json", metavar="PATH", help="write the JSON summary to PATH, or - for stdout")
    sim.add_argument("--record", metavar="PATH", type=Path, help="write a recording of every tick")
    sim.add_argument("--plot", metavar="PATH", type=Path, help="draw the force plot as PNG")
    sim.add_argument("--realtime", action="store_true", help="pace the loop with the wall clock")
    sim.add_argument("--hardware", type=Path, help="hardware profile (default: the simulated world)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    configure(json_lines=args.log_json, level=logging.WARNING if args.quiet else logging.INFO)
    try:
        if args.command == "simulate":
            return _simulate(args)
    except InputError as exc:
        print(f"cranifsm: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as exc:
        print(f"cranifsm: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR
    return EXIT_ERROR  # pragma: no cover


def _simulate(args: argparse.Namespace) -> int:
    from cranifsm.control.registry import DEFAULT_CONTROLLER
    from cranifsm.run import DEFAULT_HARDWARE, RunRequest, execute, prepare

    for option in ("record", "plot"):
        if getattr(args, option) is not None:
            raise InputError(f"--{option}", str(getattr(args, option)), "not available yet in this version")
    request = RunRequest(
        profile_path=args.profile,
        vref_mm_s=args.vref,
        controller=args.controller or DEFAULT_CONTROLLER,
        scenario_path=args.scenario,
        seed=args.seed,
        hardware_path=args.hardware or DEFAULT_HARDWARE,
        realtime=args.realtime,
    )
    json_path = _check_output(args.json)
    prepared = prepare(request)
    started = time.perf_counter()
    result = execute(prepared)
    wall_s = time.perf_counter() - started
    summary = result.summary
    summary["wall_s"] = round(wall_s, 3)
    summary["speedup"] = round(summary["duration_s"] / wall_s, 1) if wall_s > 0 else None
    if json_path == "-":
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        if json_path is not None:
            Path(json_path).write_text(json.dumps(summary, indent=2) + "\n")
        print(format_summary(summary))
    return EXIT_DONE if summary["final_state"] == "done" else EXIT_FAULT


def _check_output(path: str | None) -> str | None:
    """Refuse an output path that cannot be written before anything starts."""
    if path is None or path == "-":
        return path
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise InputError("--json", path, f"directory {parent} does not exist")
    return path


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
