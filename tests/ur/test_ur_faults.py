"""Faults injected over the wire by the UR emulator, seen through the ur_rtde driver and ur-rtde.

Each scenario runs in a process of its own (``ur_fault_child.py``, which says why) and reports what
the driver saw as one JSON line: the error a read raised, the counters, whether ``hold()`` stayed
quiet, and whether the link came back.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from urrig import free_loopback_host

pytest.importorskip("rtde_control", reason="ur-rtde is not installed (extra [ur])")
pytestmark = pytest.mark.timeout(180)

CHILD = Path(__file__).resolve().parent / "ur_fault_child.py"
CHILD_TIMEOUT_S = 150.0


def run(scenario: str, *extra: str) -> dict[str, Any]:
    done = subprocess.run(
        [sys.executable, str(CHILD), scenario, free_loopback_host(), *extra],
        capture_output=True,
        text=True,
        timeout=CHILD_TIMEOUT_S,
        check=False,
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    assert lines, f"the scenario printed no result (exit {done.returncode}): {done.stderr[-2000:]}"
    # ur-rtde's control interface runs in the driver's control process: its abort after a lost link
    # (ur-rtde 1.6.5, about 1 run in 6) ends that process, never the driver's.
    assert done.returncode == 0, f"the scenario's process ended with {done.returncode}: {done.stderr[-2000:]}"
    result: dict[str, Any] = json.loads(lines[-1])
    return result


def test_a_frozen_timestamp_is_a_lost_link_counted_once_and_the_link_recovers() -> None:
    seen = run("freeze")
    assert seen["error_type"] == "URLinkLostError"
    assert "has not advanced" in seen["error"]
    assert seen["stale_reads"] >= 1  # the reads within the bound were stale, not errors
    assert seen["timeouts"] == 1 and seen["still_lost"] and seen["timeouts_after_second_read"] == 1
    assert seen["safe_stop_failures"] == 0
    assert seen["recovered"]


def test_a_silent_controller_is_a_lost_link() -> None:
    seen = run("silent")
    assert seen["error_type"] == "URLinkLostError"
    assert seen["timeouts"] == 1 and seen["safe_stop_failures"] == 0


def test_a_killed_connection_is_a_lost_link_and_hold_never_raises() -> None:
    seen = run("kill")
    assert seen["error_type"] == "URLinkLostError"
    assert seen["still_lost"] and seen["safe_stop_failures"] == 0


KILL_RUNS = 12
"""Runs of the killed connection in one process: at ur-rtde's one abort in six, the chance that none
of twelve aborts is (5/6)^12, 11 %; the test does not need one (``test_an_aborted_control_process``
makes it certain), it needs every run to end in the driver's process with its result."""


def test_a_killed_connection_again_and_again_ends_every_run_in_this_process_with_a_lost_link() -> None:
    seen = run("kill_loop", str(KILL_RUNS))
    runs = seen["runs"]
    assert len(runs) == KILL_RUNS
    for one in runs:
        assert one["error_type"] == "URLinkLostError", one
        assert one["still_lost"] and one["safe_stop_failures"] == 0, one
        assert one["close_s"] < 30.0, one  # bounded (the close's own bounds), not a timing assertion
    aborted = [one["control_process"] for one in runs if one["control_process"]]
    print(f"{len(aborted)} of {KILL_RUNS} control processes ended on their own: {aborted}")


def test_an_aborted_control_process_is_a_lost_link_and_hold_never_raises() -> None:
    seen = run("abort_control")
    assert seen["error_type"] == "URLinkLostError"
    assert "control process" in seen["error"] and "SIGABRT" in seen["error"]
    assert seen["command_raised"] == "URLinkLostError"
    assert seen["timeouts"] == 1 and seen["safe_stop_failures"] == 0


def test_a_protective_stop_is_a_fault_with_its_safety_mode() -> None:
    seen = run("protective_stop")
    assert seen["fault"] and seen["fault_code"] == 3


def test_a_stopped_control_script_is_a_fault() -> None:
    seen = run("script_stopped")
    assert seen["fault"] and seen["fault_code"] == 1000  # drivers.ur.driver.FAULT_PROGRAM_STOPPED
