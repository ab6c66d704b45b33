"""What the operator scripts share on their command line: a parser whose errors are one line, the
device options, and the exit statuses of ``cranifsm simulate`` (0 done / all checks passed, 3 fault,
aborted or a check failed, 2 bad input with one line on stderr and nothing started, 1 any other error).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from cranifsm.errors import InputError
from cranifsm.exits import EXIT_BAD_INPUT as EXIT_BAD_INPUT  # re-exported for the scripts
from cranifsm.exits import EXIT_DONE as EXIT_DONE
from cranifsm.exits import EXIT_ERROR as EXIT_ERROR
from cranifsm.exits import EXIT_FAULT as EXIT_FAULT
from cranifsm.exits import OneLineParser as OneLineParser
from cranifsm.operator.hardware import DEFAULT_PROFILE, DeviceRequest
from cranifsm.runtime.request import DEFAULT_HARDWARE
from drivers.errors import DriverError


def add_device_options(parser: argparse.ArgumentParser) -> None:
    """``--hardware``, ``--profile``, ``--scenario``, ``--seed``, ``--realtime/--no-realtime``."""
    parser.add_argument(
        "--hardware", type=Path, default=DEFAULT_HARDWARE, help="hardware profile (default: simulated world)"
    )
    parser.add_argument(
        "--profile",
        type=Path,
        default=DEFAULT_PROFILE,
        help="animal profile whose default skull a simulated world gets (default: dog)",
    )
    parser.add_argument("--scenario", type=Path, help="scenario file for the simulated world (TOML)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated world (default 0)")
    add_realtime_option(parser)


def add_realtime_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--realtime",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="pace with the wall clock like the real thing (default); --no-realtime: the fast "
        "simulated clock (simulated hardware only)",
    )


def device_request(args: argparse.Namespace) -> DeviceRequest:
    return DeviceRequest(
        hardware_path=args.hardware,
        profile_path=args.profile,
        scenario_path=args.scenario,
        seed=args.seed,
        realtime=args.realtime,
    )


def run_main(prog: str, body: Callable[[], int]) -> int:
    """Run ``body`` and turn errors into the exit statuses: ``InputError`` 2, anything else 1, each as
    one line on stderr."""
    try:
        return body()
    except InputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except DriverError as exc:
        print(f"{prog}: error: hardware: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except Exception as exc:
        print(f"{prog}: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return EXIT_ERROR
