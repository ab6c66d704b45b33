"""One fault scenario of the ur_rtde driver against an emulator, in a process of its own.

    python tests/ur/ur_fault_child.py SCENARIO HOST [RUNS]

It starts the emulator (``python -m drivers.ur.serve``) on HOST, opens the driver with the test rig's
relaxed timing, injects the scenario's fault over the wire, prints one JSON line of what it saw, then
closes the driver and the emulator (``kill_loop``: the kill scenario RUNS times in this one process,
with a fresh emulator each time, then one line of all runs). Why a process per scenario: before the
control interface had a process of its own (``drivers.ur.control_process``), constructing further
interfaces in the process of a lost link crashed it (SIGSEGV) in our runs; ``kill_loop`` now shows
that the driver's own process survives them.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from urrig import RELAXED, EmulatorProcess

from drivers.types import ArmCommand
from drivers.ur.driver import URArm
from drivers.ur.family import open_ur, ur_settings
from drivers.ur.model import ur5e_model

PERIOD_S = 0.005
WAIT_S = 5.0


def read_until_error(arm: URArm) -> Exception | None:
    end = time.monotonic() + WAIT_S
    while time.monotonic() < end:
        try:
            arm.hold()
            arm.read_state()
        except Exception as exc:
            return exc
        time.sleep(PERIOD_S)
    return None


def read_until_fault(arm: URArm) -> tuple[bool, int]:
    end = time.monotonic() + WAIT_S
    state = arm.read_state()
    while not state.fault and time.monotonic() < end:
        arm.hold()
        time.sleep(PERIOD_S)
        state = arm.read_state()
    return state.fault, state.fault_code


def recovers(arm: URArm) -> bool:
    end = time.monotonic() + WAIT_S
    while time.monotonic() < end:
        try:
            arm.read_state()
            return True
        except Exception:
            time.sleep(PERIOD_S)
    return False


def scenario(name: str, arm: URArm, emulator: EmulatorProcess) -> dict[str, Any]:
    arm.read_state()
    out: dict[str, Any] = {}
    if name in ("freeze", "silent", "kill"):
        if name == "kill":
            emulator.fault("refuse on")  # ur-rtde's control interface would reconnect at once
        emulator.fault({"freeze": "freeze on", "silent": "silent on", "kill": "kill"}[name])
        error = read_until_error(arm)
        out["error_type"] = type(error).__name__ if error is not None else None
        out["error"] = str(error)
        out["timeouts"] = arm.counters.timeouts
        out["stale_reads"] = arm.counters.stale_reads
        try:
            arm.read_state()
            out["still_lost"] = False
        except Exception:
            out["still_lost"] = True
        out["timeouts_after_second_read"] = arm.counters.timeouts
        for _ in range(5):
            arm.hold()
        out["safe_stop_failures"] = arm.counters.safe_stop_failures
        if name == "freeze":
            emulator.fault("freeze off")
            out["recovered"] = recovers(arm)
    elif name == "protective_stop":
        emulator.fault("protective_stop")
        out["fault"], out["fault_code"] = read_until_fault(arm)
    elif name == "abort_control":
        # What ur-rtde's own abort does to its process, made certain: SIGABRT to the control process.
        os.kill(arm._link._process.pid, signal.SIGABRT)
        error = read_until_error(arm)
        out["error_type"] = type(error).__name__ if error is not None else None
        out["error"] = str(error)
        try:
            arm.command_velocity(ArmCommand(np.zeros(6)))
            out["command_raised"] = None
        except Exception as exc:
            out["command_raised"] = type(exc).__name__
        for _ in range(5):
            arm.hold()
        out["timeouts"] = arm.counters.timeouts
        out["safe_stop_failures"] = arm.counters.safe_stop_failures
    elif name == "script_stopped":
        arm.stop_script()
        out["fault"], out["fault_code"] = read_until_fault(arm)
    else:
        raise SystemExit(f"unknown scenario {name!r}")
    return out


def run_one(name: str, host: str) -> dict[str, Any]:
    emulator = EmulatorProcess(host)
    try:
        settings, checked, connect_s = ur_settings({"host": host, **RELAXED})
        arm = open_ur(checked, ur5e_model(), settings, connect_s)
        try:
            out = scenario(name, arm, emulator)
            out["control_process"] = arm._link.ended()
            return out
        finally:
            started = time.monotonic()
            arm.close()
            out["close_s"] = round(time.monotonic() - started, 3)
    finally:
        emulator.close()


def main() -> int:
    name, host = sys.argv[1], sys.argv[2]
    if name == "kill_loop":
        # The killed connection again and again in this one process: ur-rtde's abort (about 1 run in
        # 6) must end the control process only; this process prints every run and the summary.
        runs = [run_one("kill", host) for _ in range(int(sys.argv[3]))]
        print(json.dumps({"runs": runs}), flush=True)
        return 0
    print(json.dumps(run_one(name, host)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
