"""The staleness bound in a run (``safety.stale``): it follows the profile's gap limit, tightened by
``[limits] loop_gap_limit_ms``, and a force sensor too slow for it is bad input (exit 2).

Runs on the simulated clock, where a ``sensor_dropout`` of n samples leaves the newest sample exactly
n periods old at the tick before the samples resume, so the verdicts are exact.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from cranifsm.errors import InputError
from cranifsm.runtime.execute import execute
from cranifsm.runtime.pipeline import safety_monitor
from cranifsm.runtime.request import RunRequest, prepare
from drivers.world import FaultSpec, Scenario

REPO = Path(__file__).resolve().parents[2]
DOG = REPO / "profiles" / "dog.toml"
SIM = REPO / "profiles" / "hardware" / "sim.toml"
DROPOUT_S = 0.020
"""Four 200 Hz samples: within the dog's 30 ms bound, beyond the 10 ms of a 20 ms gap limit."""


def _tight(tmp_path: Path, gap_limit_ms: float) -> Path:
    path = tmp_path / "tight.toml"
    text = DOG.read_text().replace("[forces]", f"[limits]\nloop_gap_limit_ms = {gap_limit_ms}\n\n[forces]", 1)
    path.write_text(text)
    return path


def _dropout() -> Scenario:
    return Scenario(
        faults=[FaultSpec(kind="sensor_dropout", phase="milling", at_s=2.0, duration_s=DROPOUT_S)]
    )


def test_the_runs_bound_follows_the_profiles_gap_limit(tmp_path: Path) -> None:
    assert safety_monitor(prepare(RunRequest(DOG, 0.2)), 200.0).stale_limit_s == 0.030
    assert safety_monitor(prepare(RunRequest(_tight(tmp_path, 20.0), 0.2)), 200.0).stale_limit_s == 0.010
    # The sensor's rate sets only the floor; the loop's period is in the bound (sim-1khz: 34 ms).
    hardware = REPO / "profiles" / "hardware" / "sim-1khz.toml"
    assert (
        safety_monitor(prepare(RunRequest(DOG, 0.2, hardware_path=hardware)), 1000.0).stale_limit_s == 0.034
    )


def test_a_dropout_the_dog_rides_through_is_stale_under_a_tightened_gap_limit(tmp_path: Path) -> None:
    summary = execute(prepare(RunRequest(DOG, 0.2, scenario=_dropout()))).summary
    assert summary["faults"] == [] and summary["final_state"] == "done"
    summary = execute(prepare(RunRequest(_tight(tmp_path, 20.0), 0.2, scenario=_dropout()))).summary
    first = summary["faults"][0]
    assert first["code"] == "sensor_stale" and first["state"] == "milling", summary["faults"]
    assert "limit 10.0 ms" in first["detail"]


def test_a_sensor_too_slow_for_the_gap_limit_is_bad_input(tmp_path: Path) -> None:
    """A 50 Hz loop and sensor under the dog's 40 ms gap limit: 40 − 5 − 20 = 15 ms, shorter than the
    sensor's 20 ms period. Refused with one line naming the hardware profile and the key."""
    slow = tmp_path / "slow.toml"
    text = SIM.read_text().replace("[loop]\nrate_hz = 200.0", "[loop]\nrate_hz = 50.0")
    slow.write_text(text + "\n[force_sensor]\nrate_hz = 50.0\n")
    args = [sys.executable, "-m", "cranifsm", "--quiet", "simulate", "--profile", str(DOG), "--vref", "0.1"]
    proc = subprocess.run(
        [*args, "--hardware", str(slow)], capture_output=True, text=True, cwd=REPO, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert str(slow) in lines[0] and "force_sensor" in lines[0] and "too slow for the gap limit" in lines[0]


@pytest.mark.parametrize("rate_hz", [50.0, 100.0])
def test_a_50_hz_loop_under_a_200_hz_sensor_is_accepted(tmp_path: Path, rate_hz: float) -> None:
    """The loop's period is in the bound, the sensor's only in its floor: 40 − 5 − 20 = 15 ms ≥ 5 ms."""
    hardware = tmp_path / "slow_loop.toml"
    hardware.write_text(SIM.read_text().replace("[loop]\nrate_hz = 200.0", f"[loop]\nrate_hz = {rate_hz}"))
    monitor = safety_monitor(prepare(RunRequest(DOG, 0.2, hardware_path=hardware)), 200.0)
    assert monitor.stale_limit_s == pytest.approx(0.035 - 1.0 / rate_hz)


@pytest.mark.parametrize("latency_s", [0.035, 0.1])
def test_a_latency_that_leaves_no_bound_is_refused_before_anything_opens(
    tmp_path: Path, latency_s: float
) -> None:
    """The dog's 40 ms gap limit less a 35 (or 100) ms latency and the 5 ms period leaves no room at
    any sensor rate: ``prepare`` refuses it, naming the hardware profile's ``channels.ft_latency_s``."""
    late = tmp_path / "late.toml"
    late.write_text(SIM.read_text().replace("ft_latency_s = 0.005", f"ft_latency_s = {latency_s}"))
    with pytest.raises(InputError) as caught:
        prepare(RunRequest(DOG, 0.2, hardware_path=late))
    assert caught.value.source == str(late) and caught.value.key == "channels.ft_latency_s"
    assert "\n" not in str(caught.value)
    # One sample period's room is left to the opened sensor's check (safety.stale).
    ok = tmp_path / "ok.toml"
    ok.write_text(SIM.read_text().replace("ft_latency_s = 0.005", "ft_latency_s = 0.030"))
    assert safety_monitor(prepare(RunRequest(DOG, 0.2, hardware_path=ok)), 200.0).stale_limit_s == 0.005
