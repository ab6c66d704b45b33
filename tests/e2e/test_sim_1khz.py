"""The simulated 1 kHz hardware (profiles/hardware/sim-1khz.toml): it loads as written, and a default
dog procedure on it reaches ``done`` within the paper's worst RMSE (Tables III/IV: 1.85 % vertical,
1.94 % feed)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cranifsm.profiles import load_hardware_profile
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare

REPO = Path(__file__).resolve().parents[2]
PROFILE_1KHZ = REPO / "profiles" / "hardware" / "sim-1khz.toml"
PAPER_WORST_VERTICAL_PCT = 1.85
PAPER_WORST_FEED_PCT = 1.94


def test_the_1_khz_profile_loads_with_loop_and_sensor_at_1_khz() -> None:
    hardware = load_hardware_profile(PROFILE_1KHZ)
    assert hardware.simulated
    assert hardware.loop.rate_hz == 1000.0
    assert hardware.loop.realtime == "try"
    assert dict(hardware.force_sensor) == {"rate_hz": 1000.0, "latency_s": 0.005}
    # Everything else is the default simulated hardware's.
    default = load_hardware_profile(REPO / "profiles" / "hardware" / "sim.toml")
    assert (hardware.arm, hardware.setup, hardware.cutter) == (default.arm, default.setup, default.cutter)


@pytest.mark.timeout(600)  # 30 s of milling at 1 kHz: ~40,000 ticks, slow on a busy machine
def test_a_default_dog_procedure_at_1_khz_is_done_within_the_papers_worst_rmse() -> None:
    prepared = prepare(RunRequest(REPO / "profiles" / "dog.toml", 0.2, hardware_path=PROFILE_1KHZ, seed=3))
    result = execute(prepared)
    s = result.summary
    assert s["final_state"] == "done", s["faults"]
    assert s["faults"] == [] and not s["dura_breach"] and not s["feed_breach"]
    # 1 kHz ticks: the record holds one row per millisecond.
    t_s = result.record.columns["t_s"]
    assert t_s[1] - t_s[0] == pytest.approx(0.001)
    # The paper's figure of merit is the measured RMSE (what the controller sees); the feed's truth too.
    assert s["vertical"]["rmse_pct"] <= PAPER_WORST_VERTICAL_PCT
    assert s["feed"]["rmse_pct"] <= PAPER_WORST_FEED_PCT
    assert s["feed"]["true_rmse_pct"] <= PAPER_WORST_FEED_PCT


@pytest.mark.timeout(600)
def test_the_true_contact_at_1_khz_is_within_the_papers_worst_rmse() -> None:
    """Seed 3 meets bone 56 ms into the approach, too soon to measure the sheath's drag, so the contact is
    held about k·D = 0.04 N toward the bone; with the sensor's drift observed against the arm's estimate
    (``cranifsm.control.drift``) the true vertical RMSE is 1.52 % (1.93 % without the observer)."""
    prepared = prepare(RunRequest(REPO / "profiles" / "dog.toml", 0.2, hardware_path=PROFILE_1KHZ, seed=3))
    s = execute(prepared).summary
    assert s["vertical"]["true_rmse_pct"] <= PAPER_WORST_VERTICAL_PCT
