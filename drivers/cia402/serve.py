"""Run the cutter drive emulator in its own process: ``python -m drivers.cia402.serve``.

``--interface`` and ``--channel`` name the python-can bus (e.g. ``remote`` and
``ws://127.0.0.1:PORT/`` through a ``python -m can_remote -i virtual`` server, or ``socketcan vcan0``).
It prints one JSON line on stdout once the node has booted (``{"ready": true, "node_id": N}``), steps
the drive at ``--rate-hz`` on the wall clock, and stops on SIGINT or SIGTERM (exit 0). Bad arguments
or a bus that cannot be opened: one line on stderr, exit 2.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from collections.abc import Sequence

import can

from drivers.cia402.emulator import CutterDriveEmulator
from drivers.cia402.objects import NODE_ID_MAX, NODE_ID_MIN

EXIT_BAD_INPUT = 2


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m drivers.cia402.serve", description=__doc__)
    parser.add_argument("--interface", required=True)
    parser.add_argument("--channel", required=True)
    parser.add_argument("--node-id", type=int, default=1)
    parser.add_argument("--rate-hz", type=float, default=200.0)
    parser.add_argument("--pedal-held", action="store_true", help="the supervisor holds the pedal throughout")
    args = parser.parse_args(argv)
    if not NODE_ID_MIN <= args.node_id <= NODE_ID_MAX:
        print(f"--node-id: {args.node_id} is outside [{NODE_ID_MIN}, {NODE_ID_MAX}]", file=sys.stderr)
        return EXIT_BAD_INPUT
    if not 1.0 <= args.rate_hz <= 2000.0:
        print(f"--rate-hz: {args.rate_hz} is outside [1, 2000]", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        bus = can.Bus(interface=args.interface, channel=args.channel)
    except Exception as exc:  # python-can backends raise anything from OSError to ImportError
        print(f"cannot open CAN {args.interface} channel {args.channel!r}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    emulator = CutterDriveEmulator(bus, args.node_id)
    emulator.set_pedal(args.pedal_held)
    done = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: done.set())
    emulator.start(args.rate_hz)
    print(json.dumps({"ready": True, "node_id": args.node_id}), flush=True)
    while not done.wait(0.2):
        pass
    emulator.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
