"""Injected faults through the command line's contract (DESIGN.md section 5):

    python -m cranifsm --quiet simulate --profile profiles/dog.toml --vref 0.2 --scenario FILE --json -

exits 3 with ``final_state`` "fault" and the fault's code first in ``faults``. One representative per
family: sensor, arm, spindle, e-stop, a force limit, loop overrun, controller error. The processes are
started together (each is a whole interpreter and run) and awaited one per test.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Iterator

import pytest
from faultinj_rig import Fault, start_cli, write_scenario

pytestmark = pytest.mark.timeout(180)

EXIT_FAULT = 3
AT_S = 1.0

CASES = {
    "sensor_nan": (Fault("sensor_nan", "milling", AT_S), "sensor_invalid"),
    "arm_fault": (Fault("arm_fault", "milling", AT_S), "arm_fault"),
    "spindle_stall": (Fault("spindle_stall", "milling", AT_S), "spindle_fault"),
    "estop": (Fault("estop", "milling", AT_S), "estop"),
    "sensor_spike": (Fault("sensor_spike", "milling", AT_S), "feed_force_limit"),
    "loop_overrun": (Fault("loop_overrun", "milling", AT_S), "loop_overrun"),
    "controller_error": (Fault("controller_error", "milling", AT_S), "controller_error"),
}


@pytest.fixture(scope="module")
def processes(
    request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[dict[str, subprocess.Popen[str]]]:
    """Start the selected cases' command lines at once (two cores, seven interpreters)."""
    directory = tmp_path_factory.mktemp("faultinj_cli")
    selected = [
        item.callspec.params["name"]
        for item in request.session.items
        if getattr(item, "module", None) is request.module and hasattr(item, "callspec")
    ]
    started = {}
    for name in selected:
        fault, _ = CASES[name]
        scenario = write_scenario(directory, [fault], name=f"{name}.toml")
        started[name] = start_cli(
            "simulate",
            "--profile",
            "profiles/dog.toml",
            "--vref",
            "0.2",
            "--scenario",
            str(scenario),
            "--json",
            "-",
        )
    yield started
    for proc in started.values():
        if proc.poll() is None:
            proc.kill()
            proc.wait()


@pytest.mark.parametrize("name", list(CASES))
def test_cli_exits_3_with_the_fault_code(name: str, processes: dict[str, subprocess.Popen[str]]) -> None:
    fault, code = CASES[name]
    stdout, stderr = processes[name].communicate(timeout=150)
    assert processes[name].returncode == EXIT_FAULT, stderr
    summary = json.loads(stdout)
    assert summary["final_state"] == "fault"
    assert summary["faults"][0]["code"] == code, summary["faults"]
    assert summary["faults"][0]["state"] == fault.phase
    assert summary["dura_breach"] is False
