"""scripts/tare_check.py and scripts/self_test.py as an operator runs them: exit status and output, on
the simulated hardware (fast clock), healthy and with injected device faults."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from ptyproc import tree_env

REPO = Path(__file__).resolve().parents[2]
TARE = REPO / "scripts" / "tare_check.py"
SELF_TEST = REPO / "scripts" / "self_test.py"

pytestmark = pytest.mark.timeout(60)


def run(script: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(script), "--no-realtime", *args],
        env=tree_env(),
        capture_output=True,
        text=True,
        timeout=50,
        check=False,
    )


def verdicts(stdout: str) -> dict[str, str]:
    """``{check name: PASS|FAIL|SKIP}`` from the per-check lines."""
    return {m[2]: m[1] for m in re.finditer(r"^(PASS|FAIL|SKIP)  (\S+)", stdout, re.MULTILINE)}


def scenario(tmp_path: Path, text: str) -> str:
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return str(path)


# ---------------------------------------------------------------- tare check

TARE_CHECKS = ["at_rest", "valid", "residual_offset", "noise", "sample_rate", "staleness"]


def test_tare_check_passes_on_a_healthy_sensor() -> None:
    result = run(TARE)
    assert result.returncode == 0, result.stdout + result.stderr
    assert verdicts(result.stdout) == dict.fromkeys(TARE_CHECKS, "PASS")
    assert re.search(r"Tare \(mean of 200 samples at rest\): Fx [+-]\d\.\d{3} N", result.stdout)
    assert "Tare check: PASS (6 passed)" in result.stdout


def test_tare_check_fails_a_noisy_sensor(tmp_path: Path) -> None:
    result = run(TARE, "--scenario", scenario(tmp_path, "[sensor]\nnoise_n = 0.5\n"))
    assert result.returncode == 3
    found = verdicts(result.stdout)
    assert found["noise"] == "FAIL" and found["sample_rate"] == "PASS" and found["staleness"] == "PASS"
    assert "Tare check: FAIL" in result.stdout


def test_tare_check_fails_a_sensor_that_drops_out(tmp_path: Path) -> None:
    # 50 ms without samples 1.5 s after power-on: inside the check window (after the 1 s tare).
    text = '[[faults]]\nkind = "sensor_dropout"\nphase = "idle"\nat_s = 1.5\nduration_s = 0.05\n'
    result = run(TARE, "--scenario", scenario(tmp_path, text))
    assert result.returncode == 3
    found = verdicts(result.stdout)
    assert found["staleness"] == "FAIL" and found["noise"] == "PASS"
    assert re.search(r"longest gap 5\d\.\d ms", result.stdout)


def test_tare_check_fails_a_drifting_sensor(tmp_path: Path) -> None:
    text = '[[faults]]\nkind = "sensor_drift"\nphase = "idle"\nat_s = 1.0\nmagnitude = 0.5\n'
    result = run(TARE, "--scenario", scenario(tmp_path, text))
    assert result.returncode == 3
    assert verdicts(result.stdout)["residual_offset"] == "FAIL"


def test_tare_check_bad_input_is_one_line() -> None:
    result = run(TARE, "--tare-samples", "1")
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.splitlines() == ["tare_check: error: --tare-samples: 1: must be at least 2 samples"]


# ---------------------------------------------------------------- self-test

SELF_CHECKS = [
    "arm.read",
    "arm.jog",
    "arm.hold",
    "force_sensor",
    "cutter.status",
    "cutter.spindle",
    "console",
]


def test_self_test_passes_on_healthy_hardware() -> None:
    result = run(SELF_TEST)
    assert result.returncode == 0, result.stdout + result.stderr
    assert verdicts(result.stdout) == dict.fromkeys(SELF_CHECKS, "PASS")
    assert re.search(r"joint 7 out \+0\.04\d\d rad \(target \+0\.0500\)", result.stdout)
    assert re.search(r"5000 rpm reached in \d\.\d\d s", result.stdout)
    assert "Self-test: PASS (7 passed)" in result.stdout


def test_self_test_without_the_spindle_skips_it() -> None:
    result = run(SELF_TEST, "--no-spindle", "--jog-joint", "6")
    assert result.returncode == 0
    found = verdicts(result.stdout)
    assert found["cutter.spindle"] == "SKIP" and found["arm.jog"] == "PASS"
    assert "joint 6 out" in result.stdout
    assert "Self-test: PASS (6 passed, 1 skipped)" in result.stdout


@pytest.mark.parametrize(
    ("kind", "failing"),
    [("estop", "console"), ("sensor_nan", "force_sensor"), ("spindle_no_start", "cutter.spindle")],
)
def test_self_test_fails_a_faulty_device(tmp_path: Path, kind: str, failing: str) -> None:
    text = f'[[faults]]\nkind = "{kind}"\nphase = "idle"\nat_s = 0.0\n'
    result = run(SELF_TEST, "--scenario", scenario(tmp_path, text))
    assert result.returncode == 3
    found = verdicts(result.stdout)
    assert found[failing] == "FAIL"
    assert found["cutter.status"] == "PASS"
    assert "Self-test: FAIL" in result.stdout


def test_self_test_bad_joint_is_one_line() -> None:
    result = run(SELF_TEST, "--jog-joint", "9")
    assert result.returncode == 2
    assert result.stderr.splitlines() == ["self_test: error: --jog-joint: 9: must be a joint 1..7"]
