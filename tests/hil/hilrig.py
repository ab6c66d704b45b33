"""Test rig for hardware-in-the-loop runs: a HIL hardware profile on free ports, ``cranifsm emulate``
in its own process, and ``cranifsm simulate --realtime`` through the real drivers in another.

The profile is ``profiles/hardware/hil-netft-cia402.toml`` (or ``hil-bota-cia402.toml``,
``hil-ur.toml``) with free ports, at its shipped 200 Hz loop and sensor, and, for this shared test host,
the device links' receive timeouts of the cia402 tests (300-500 ms). The shipped rates are also the
most tolerant of a stall: the overrun policy's gap limit and the staleness bound are times
(``safety.overrun``, ``safety.stale``), and a longer period leaves less of them (dog at 200 Hz: a
35 ms stall and a 30 ms silent sensor; at 50 Hz the staleness bound would be shorter than a sample
period, refused). Both processes run under SCHED_FIFO when the host permits it (``chrt``), as a
real-time host would run them. Waits are bounded; nothing here asserts how fast anything is.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from drivers.bota.codec import period_s

REPO = Path(__file__).resolve().parents[2]
HARDWARE = REPO / "profiles" / "hardware"
PYTHON = sys.executable
READY_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 15.0
RUN_TIMEOUT_S = 400.0
TIMING_CODES = frozenset({"loop_overrun", "sensor_stale", "arm_tracking", "arm_comm_lost", "estop"})
"""Codes a run on a host that cannot keep the wall clock ends in without any injected fault (a stall of
the whole machine: the links fall silent, the loop is late). A run without injected faults that ends
in one of these, with the host's stall in its detail, says nothing about the drivers: it is retried,
and skipped when every attempt stalled."""


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _realtime_prefix() -> list[str]:
    chrt = shutil.which("chrt")
    if chrt is None or os.geteuid() != 0:
        return []
    return [chrt, "-f", "45"]


UR_PORTS = (29999, 30003, 30004)
SOURCES = {"netft": "hil-netft-cia402.toml", "bota": "hil-bota-cia402.toml", "ur": "hil-ur.toml"}


def free_ur_host() -> str | None:
    """A 127.x.y.z address whose three UR ports are free (ur-rtde cannot use other ports), or None."""
    for last in range(2, 250):
        host = f"127.0.{last}.17"
        try:
            for port in UR_PORTS:
                with socket.socket() as s:
                    s.bind((host, port))
        except OSError:
            continue
        return host
    return None


def hil_profile(tmp_path: Path, sensor: str = "netft", *, shared_host: bool = True) -> Path:
    """A copy of the shipped HIL profile (``SOURCES``: ``netft``, ``bota``, or ``ur``, hil-ur.toml's UR
    arm with the ATI sensor) on free ports (and, ``shared_host``, the shared host's device-link
    timeouts); the UR arm on a loopback address of its own (``free_ur_host``; ``pytest.skip`` when none
    is free)."""
    source = HARDWARE / SOURCES[sensor]
    text = source.read_text()
    text = re.sub(r"^port = \d+", lambda _m: f"port = {free_port()}", text, flags=re.MULTILINE)
    text = re.sub(r"ws://127\.0\.0\.1:\d+/", lambda _m: f"ws://127.0.0.1:{free_port()}/", text)
    if sensor == "ur":
        host = free_ur_host()
        if host is None:
            pytest.skip("no loopback address with the UR ports 29999, 30003 and 30004 free")
        text = text.replace('[arm.options]\nhost = "127.0.0.1"', f'[arm.options]\nhost = "{host}"')
    text = text.replace('"/tmp/cranifsm-hil-bota"', f'"{tmp_path / "bota-tty"}"')
    if shared_host:  # the device links' receive timeouts of a shared host
        text = text.replace(
            "node_id = 1\n",
            "node_id = 1\nheartbeat_timeout_ms = 500.0\npdo_timeout_ms = 300.0\nrpdo_deadline_ms = 500\n"
            "setup_timeout_s = 10.0\n",
        )
        text = text.replace("timeout_ms = 100.0", "timeout_ms = 300.0")
    path = tmp_path / source.name
    path.write_text(text)
    return path


@dataclass
class Emulator:
    process: subprocess.Popen[str]
    ready: dict[str, Any]
    stopped: dict[str, Any] | None = None


@contextlib.contextmanager
def emulate(hardware: Path, animal: str, seed: int, scenario: Path | None = None) -> Iterator[Emulator]:
    """``cranifsm emulate`` in its own process, ready when it printed its JSON line; stopped with
    SIGTERM at the end (its stop line in ``Emulator.stopped``)."""
    args = [*_realtime_prefix(), PYTHON, "-m", "cranifsm", "emulate", "--hardware", str(hardware)]
    args += ["--profile", animal, "--seed", str(seed)]
    if scenario is not None:
        args += ["--scenario", str(scenario)]
    process = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    emulator = None
    try:
        assert process.stdout is not None
        line = process.stdout.readline()  # bounded: the test's timeout
        if not line:
            raise AssertionError(f"emulate did not start: {process.communicate(timeout=STOP_TIMEOUT_S)}")
        emulator = Emulator(process, json.loads(line))
        assert emulator.ready["ready"] is True
        profile = tomllib.loads(hardware.read_text())
        served = {e["role"] for e in emulator.ready["endpoints"]}
        assert served == set(profile["drivers"]), emulator.ready  # every role, one endpoint each
        assert all(set(e) == {"role", "protocol", "address"} for e in emulator.ready["endpoints"])
        yield emulator
    finally:
        if process.poll() is None:
            process.send_signal(signal.SIGTERM)
            try:
                out, _ = process.communicate(timeout=STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()
                out, _ = process.communicate()
            last = [line for line in out.splitlines() if line.startswith("{")]
            if emulator is not None and last:
                emulator.stopped = json.loads(last[-1])


def simulate(
    hardware: Path, animal: str, vref: float, seed: int, scenario: Path | None = None
) -> tuple[int, dict[str, Any] | None, str]:
    """``cranifsm simulate --realtime`` through the real drivers: (exit status, summary, stderr)."""
    args = [*_realtime_prefix(), PYTHON, "-m", "cranifsm", "--quiet", "simulate", "--realtime"]
    args += ["--hardware", str(hardware), "--profile", animal, "--vref", str(vref), "--seed", str(seed)]
    if scenario is not None:
        args += ["--scenario", str(scenario)]
    args += ["--json", "-"]
    proc = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    summary = json.loads(proc.stdout) if proc.stdout.strip().startswith("{") else None
    return proc.returncode, summary, proc.stderr


def in_process(hardware: Path, animal: str, vref: float, seed: int) -> dict[str, Any]:
    """The same procedure in-process on the simulated hardware at the HIL profile's loop and sensor
    rates (the fast clock), for the comparison of the two."""
    profile = tomllib.loads(hardware.read_text())
    sensor = profile["force_sensor"]
    sensor_rate_hz = sensor["rate_hz"] if "rate_hz" in sensor else 1.0 / period_s(sensor["sinc_length"])
    text = (HARDWARE / "sim.toml").read_text()
    if profile["drivers"]["arm"] == "ur_rtde":  # the same arm and set-up on the simulated drivers
        hil_text = hardware.read_text()
        for name in ("arm", "setup"):
            text = text.replace(_section(text, name), _section(hil_text, name))
    text = text.replace("[loop]\nrate_hz = 200.0", f"[loop]\nrate_hz = {profile['loop']['rate_hz']}")
    text += f"\n[force_sensor]\nrate_hz = {sensor_rate_hz}\n"
    path = hardware.with_name("in-process.toml")
    path.write_text(text)
    args = [PYTHON, "-m", "cranifsm", "--quiet", "simulate", "--hardware", str(path), "--profile", animal]
    args += ["--vref", str(vref), "--seed", str(seed), "--json", "-"]
    proc = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    assert proc.returncode in (0, 3), proc.stderr
    summary: dict[str, Any] = json.loads(proc.stdout)
    return summary


def _section(text: str, name: str) -> str:
    """A TOML table's text, from its header to the next table's."""
    found = re.search(r"^\[" + re.escape(name) + r"\]\n.*?(?=^\[)", text, re.S | re.M)
    assert found is not None, name
    return found.group(0)
