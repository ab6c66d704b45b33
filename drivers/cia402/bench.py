"""What the cia402 driver adds to a tick: ``python -m drivers.cia402.bench [--duration-s 60]``.

The emulator runs on python-can's virtual bus in this process (its own thread, at the loop rate);
the "loop" here is paced at ``--rate-hz`` on the wall clock and does per tick what the control loop
does with the cutter: ``read_status()`` then ``command()``. Each tick's time of those two calls is
recorded; the spindle runs 7 s and rests 3 s of every 10 s, with the pedal held. Prints one JSON
object: p50/p99/max of the tick time (µs), the read errors (lost-link reports) seen by kind, the
driver's and the emulator's counters at the end, and the machine's load average (the emulator shares
this process and its GIL: on a loaded machine its thread is late, which the driver rightly reports).
Default supervision (100 ms heartbeat, 50 ms PDO timeouts).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import logging
import os
import socket
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from typing import Any

import can

from drivers.cia402.driver import CiA402CutterBox
from drivers.cia402.emulator import CutterDriveEmulator
from drivers.cia402.options import parse_options
from drivers.errors import CutterCommunicationError
from drivers.types import CutterCommand

NODE_ID = 1
CYCLE_S = 10.0
RUN_S = 7.0
SPEED_RPM = 80_000.0


def _percentile(sorted_us: list[float], fraction: float) -> float:
    return sorted_us[min(len(sorted_us) - 1, int(fraction * len(sorted_us)))]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m drivers.cia402.bench", description=__doc__)
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--rate-hz", type=float, default=200.0)
    parser.add_argument(
        "--remote",
        action="store_true",
        help="the emulator in its own process behind a python -m can_remote server on 127.0.0.1",
    )
    args = parser.parse_args(argv)
    logging.getLogger("drivers.cia402").setLevel(logging.ERROR)  # lost links are counted in the report
    with contextlib.ExitStack() as stack:
        if args.remote:
            interface, channel = "remote", stack.enter_context(_remote_emulator(args.rate_hz))
            emulator = None
        else:
            interface, channel = "virtual", f"cia402-bench-{time.monotonic_ns()}"
            emulator = CutterDriveEmulator(can.Bus(interface="virtual", channel=channel), NODE_ID)
            emulator.set_pedal(True)
            emulator.start(args.rate_hz)
            stack.callback(emulator.close)
        options = parse_options({"interface": interface, "channel": channel, "node_id": NODE_ID})
        report = _measure(CiA402CutterBox(options), args.duration_s, args.rate_hz)
        report["transport"] = interface
        report["emulator_counters"] = emulator.counters if emulator is not None else None
    print(json.dumps(report))
    return 0


@contextlib.contextmanager
def _remote_emulator(rate_hz: float) -> Iterator[str]:
    """A can_remote server and ``python -m drivers.cia402.serve`` behind it; yields the address."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"ws://127.0.0.1:{port}/"
    server = subprocess.Popen(
        [sys.executable, "-m", "can_remote", "-i", "virtual", "-H", "127.0.0.1", "-p", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    serve = None
    try:
        for _ in range(200):
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.05)
        command = [
            sys.executable,
            "-m",
            "drivers.cia402.serve",
            "--interface",
            "remote",
            "--channel",
            address,
        ]
        serve = subprocess.Popen(
            [*command, "--node-id", str(NODE_ID), "--rate-hz", str(rate_hz), "--pedal-held"],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert serve.stdout is not None
        serve.stdout.readline()  # its ready line
        yield address
    finally:
        for process in (serve, server):
            if process is not None:
                process.terminate()
                process.wait(timeout=10)


def _measure(driver: CiA402CutterBox, duration_s: float, rate_hz: float) -> dict[str, Any]:
    period_s = 1.0 / rate_hz
    ticks = round(duration_s * rate_hz)
    tick_us: list[float] = []
    read_errors: list[str] = []
    load_start = os.getloadavg()[0]
    start = time.monotonic()
    deadline = start
    try:
        for _ in range(ticks):
            deadline += period_s
            delay = deadline - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            running = (time.monotonic() - start) % CYCLE_S < RUN_S
            t0 = time.perf_counter()
            try:
                driver.read_status()
                driver.command(CutterCommand(running, SPEED_RPM))
            except CutterCommunicationError as exc:
                read_errors.append(str(exc))
            tick_us.append((time.perf_counter() - t0) * 1e6)
        status = driver.read_status()
    finally:
        driver.close()
    ordered = sorted(tick_us)
    first = sorted(tick_us[:10_000])
    kinds: dict[str, int] = {}
    for text in read_errors:
        kind = "heartbeat" if "heartbeat" in text else "pdo" if "TPDO" in text else "other"
        kinds[kind] = kinds.get(kind, 0) + 1
    report = {
        "load_average_1min": {"start": load_start, "end": os.getloadavg()[0]},
        "ticks": len(tick_us),
        "wall_s": round(time.monotonic() - start, 2),
        "tick_us": {
            "p50": round(statistics.median(ordered), 1),
            "p99": round(_percentile(ordered, 0.99), 1),
            "max": round(ordered[-1], 1),
        },
        "first_10000_ticks_us": {
            "p50": round(statistics.median(first), 1),
            "p99": round(_percentile(first, 0.99), 1),
        },
        "read_errors": kinds,
        "final_status": {
            "speed_rpm": status.spindle_speed_rpm,
            "enabled": status.enabled,
            "fault": status.fault,
        },
        "driver_counters": {**dataclasses.asdict(driver.counters), **driver.drive_counters},
    }
    return report


if __name__ == "__main__":
    sys.exit(main())
