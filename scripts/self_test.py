#!/usr/bin/env python3
"""Exercise every driver without cutting: arm (state, a small slow jog of one joint and back, hold),
force sensor (rate, finite, not overrange), cutter box (status; the spindle briefly at low speed if the
supervisor holds the pedal, else status only), console (e-stop released). See
``cranifsm.operator.self_test`` for every check and threshold.

    scripts/self_test.py [--hardware PATH] [--jog-joint N] [--no-spindle] [--no-realtime] ...

Keep the arm's surroundings clear: the jog turns one joint (the last by default) by 0.05 rad.
One PASS/FAIL/SKIP line per check. Exit status: 0 only if no check failed (a SKIP is no failure),
3 a check failed, 2 bad input (one line on stderr, nothing opened), 1 any other error.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from cranifsm.api import (
    DeviceClock,
    InputError,
    OneLineParser,
    SelfTestSettings,
    add_device_options,
    close_safely,
    device_request,
    exit_status,
    load_devices,
    open_for,
    run_main,
    run_self_test,
    verdict_line,
)

PROG = "self_test"


def _parser() -> OneLineParser:
    parser = OneLineParser(prog=PROG, description="Exercise every driver without cutting.")
    add_device_options(parser)
    parser.add_argument(
        "--jog-joint", type=int, default=None, help="joint to jog, 1-based (default: the last)"
    )
    parser.add_argument(
        "--spindle",
        action="store_true",
        default=True,
        help="run the spindle briefly at low speed if the pedal is held (default)",
    )
    parser.add_argument("--no-spindle", dest="spindle", action="store_false", help="cutter status only")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)

    def body() -> int:
        request = device_request(args)
        hw_profile, skull, scenario = load_devices(request)
        dof = len(hw_profile.arm.dh)
        if args.jog_joint is not None and not 1 <= args.jog_joint <= dof:
            raise InputError("--jog-joint", str(args.jog_joint), f"must be a joint 1..{dof}")
        print(f"Self-test on {hw_profile.name or request.hardware_path}: nothing cuts.", flush=True)
        hardware = open_for(hw_profile, skull, scenario, request.seed)
        try:
            with DeviceClock(hardware, hw_profile.loop.rate_hz, request.realtime) as clock:
                checks = run_self_test(
                    clock,
                    SelfTestSettings(
                        jog_joint=args.jog_joint,
                        spindle=args.spindle,
                        sensor_latency_s=hw_profile.channels.ft_latency_s,
                    ),
                    notify=lambda text: print(text, flush=True),
                )
        finally:
            close_safely(hardware)
        for check in checks:
            print(check.line())
        print(verdict_line("Self-test", checks))
        return exit_status(checks)

    return run_main(PROG, body)


if __name__ == "__main__":
    sys.exit(main())
