#!/usr/bin/env python3
"""Tare the force/torque sensor at rest, then check the tare: residual offset, noise, sample rate,
staleness (see ``cranifsm.operator.tare_check`` for every check and threshold).

    scripts/tare_check.py [--hardware PATH] [--tare-samples N] [--check-samples M]
                          [--max-offset-n F] [--max-noise-n F] [--no-realtime] ...

Prints the tare and one PASS/FAIL line per check. Exit status: 0 every check passed, 3 one failed,
2 bad input (one line on stderr, nothing opened), 1 any other error.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from cranifsm.api import (
    CHECK_SAMPLES,
    MAX_NOISE_N,
    MAX_RESIDUAL_OFFSET_N,
    TARE_AXES,
    TARE_SAMPLES,
    DeviceClock,
    InputError,
    OneLineParser,
    TareSettings,
    add_device_options,
    close_safely,
    device_request,
    exit_status,
    load_devices,
    open_for,
    run_main,
    run_tare_check,
    verdict_line,
)

PROG = "tare_check"


def _parser() -> OneLineParser:
    parser = OneLineParser(prog=PROG, description="Tare the force sensor at rest and check the tare.")
    add_device_options(parser)
    parser.add_argument(
        "--tare-samples", type=int, default=TARE_SAMPLES, help="samples averaged for the tare"
    )
    parser.add_argument("--check-samples", type=int, default=CHECK_SAMPLES, help="samples checked after it")
    parser.add_argument(
        "--max-offset-n", type=float, default=MAX_RESIDUAL_OFFSET_N, help="residual offset limit"
    )
    parser.add_argument("--max-noise-n", type=float, default=MAX_NOISE_N, help="noise std limit")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)

    def body() -> int:
        for option, value in (("--tare-samples", args.tare_samples), ("--check-samples", args.check_samples)):
            if value < 2:
                raise InputError(option, str(value), "must be at least 2 samples")
        for option, value in (("--max-offset-n", args.max_offset_n), ("--max-noise-n", args.max_noise_n)):
            if not value > 0.0:
                raise InputError(option, str(value), "must be a positive force in N")
        request = device_request(args)
        hw_profile, skull, scenario = load_devices(request)
        settings = TareSettings(
            args.tare_samples,
            args.check_samples,
            args.max_offset_n,
            args.max_noise_n,
            hw_profile.channels.ft_latency_s,
        )
        print(f"Tare check on {hw_profile.name or request.hardware_path}: keep the arm and the cutter still.")
        hardware = open_for(hw_profile, skull, scenario, request.seed)
        try:
            with DeviceClock(hardware, hw_profile.loop.rate_hz, request.realtime) as clock:
                report = run_tare_check(clock, settings)
        finally:
            close_safely(hardware)
        tare = "  ".join(
            f"{axis} {value:+.3f} N" for axis, value in zip(TARE_AXES, report.offset_n, strict=True)
        )
        print(f"Tare (mean of {settings.tare_samples} samples at rest): {tare}")
        for check in report.checks:
            print(check.line())
        print(verdict_line("Tare check", report.checks))
        return exit_status(report.checks)

    return run_main(PROG, body)


if __name__ == "__main__":
    sys.exit(main())
