"""How long a real force-sensor driver's ``read()`` takes, against its emulator over the real transport.

    python -m drivers.read_bench [--family ati_netft|bota_serial|all] [--duration-s 60] [--rate-hz 200]

For each family it starts the emulator in a child process (UDP on 127.0.0.1, or a pty pair), opens the
driver through its family's options, reads once per loop period for ``duration_s`` (paced like the
control loop) and prints one JSON line: the read time's p50/p99/max in µs (the public ``read()``,
contract checks included) and the driver's counters at the end. A measurement, not a test: nothing is
asserted.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import statistics
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict
from multiprocessing.connection import Connection

from drivers.ati_netft.emulator import NetFTEmulator
from drivers.ati_netft.family import open_netft
from drivers.bota.emulator import BotaEmulator
from drivers.bota.family import open_bota
from drivers.errors import DriverError
from drivers.interfaces import ForceSensor

WRENCH = (1.5, -2.25, 3.0, 0.125, -0.25, 0.5)
NETFT_RATE_HZ = 1000.0
"""The emulated box's RDT rate: the family's default (a box may be set to 7000)."""
CHILD_START_S = 10.0


def _serve(conn: Connection, family: str) -> None:
    """The child process: run ``family``'s emulator, send its address, stop when told."""
    emulator: NetFTEmulator | BotaEmulator
    if family == "ati_netft":
        emulator = NetFTEmulator(lambda: WRENCH, rate_hz=NETFT_RATE_HZ).start()
        conn.send({"host": emulator.address[0], "port": emulator.address[1], "rate_hz": NETFT_RATE_HZ})
    else:
        emulator = BotaEmulator(lambda: WRENCH).start()
        conn.send({"port": emulator.port})
    conn.recv()
    emulator.close()


@contextmanager
def _opened(family: str) -> Iterator[ForceSensor]:
    """The family's driver against its emulator in another process (an emulator thread in this one
    would compete for the GIL and show up in the read times: up to the 5 ms switch interval)."""
    context = multiprocessing.get_context("fork")
    conn, child = context.Pipe()
    process = context.Process(target=_serve, args=(child, family), daemon=True)
    process.start()
    try:
        if not conn.poll(CHILD_START_S):
            raise RuntimeError(f"the {family} emulator did not start")
        options = conn.recv()
        sensor = open_netft(options) if family == "ati_netft" else open_bota(options)
        try:
            yield sensor
        finally:
            sensor.close()
    finally:
        conn.send(None)
        process.join(CHILD_START_S)


FAMILIES = ("ati_netft", "bota_serial")


def measure(family: str, duration_s: float, rate_hz: float) -> dict[str, object]:
    """Read ``family``'s driver at ``rate_hz`` for ``duration_s``; the timing and the counters."""
    period_s = 1.0 / rate_hz
    times_s: list[float] = []
    errors = 0
    with _opened(family) as sensor:
        deadline = time.perf_counter()
        end = deadline + duration_s
        while deadline < end:
            started = time.perf_counter()
            try:
                sensor.read()
            except DriverError:
                errors += 1
            times_s.append(time.perf_counter() - started)
            deadline += period_s
            remaining = deadline - time.perf_counter()
            if remaining > 0:
                time.sleep(remaining)
        counters = asdict(sensor.counters.snapshot())
    quantiles = statistics.quantiles(times_s, n=100)
    return {
        "family": family,
        "reads": len(times_s),
        "read_errors": errors,
        "read_p50_us": round(statistics.median(times_s) * 1e6, 1),
        "read_p99_us": round(quantiles[98] * 1e6, 1),
        "read_max_us": round(max(times_s) * 1e6, 1),
        "counters": {k: v for k, v in counters.items() if not k.endswith("_s")},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--family", choices=[*FAMILIES, "all"], default="all")
    parser.add_argument("--duration-s", type=float, default=60.0)
    parser.add_argument("--rate-hz", type=float, default=200.0)
    args = parser.parse_args(argv)
    names = list(FAMILIES) if args.family == "all" else [args.family]
    for name in names:
        print(json.dumps(measure(name, args.duration_s, args.rate_hz)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
