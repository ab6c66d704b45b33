"""End to end: whole simulated procedures, in-process and through the command line's contract."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare

REPO = Path(__file__).resolve().parents[2]
FULL_SEQUENCE = ["idle", "positioning", "insertion", "engagement", "milling", "retraction", "done"]
AXIS_KEYS = {"desired_n", "rmse_n", "rmse_pct", "true_rmse_n", "true_rmse_pct", "settle_s", "min_n", "max_n"}
TOP_KEYS = {
    "final_state",
    "states_visited",
    "faults",
    "duration_s",
    "ticks",
    "milled_mm",
    "vertical",
    "feed",
    "true_min_vertical_n",
    "true_max_abs_feed_n",
    "dura_breach",
    "feed_breach",
}


def cli(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cranifsm", "--quiet", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=timeout_s,
        check=False,
    )


@pytest.mark.parametrize(("species", "vref"), [("dog", 0.1), ("goat", 0.2)])
def test_procedure_reaches_done(species: str, vref: float) -> None:
    result = execute(prepare(RunRequest(REPO / "profiles" / f"{species}.toml", vref)))
    s = result.summary
    assert s["final_state"] == "done", s["faults"]
    assert s["states_visited"] == FULL_SEQUENCE
    assert s["faults"] == []
    assert s["milled_mm"] == pytest.approx(6.0, abs=0.01)
    assert not s["dura_breach"] and not s["feed_breach"]
    assert s["ticks"] == round(s["duration_s"] * 200) + 1
    # Both forces were actually held near their set-points: a loose bound that a broken loop fails.
    assert s["vertical"]["true_rmse_pct"] < 10.0
    assert s["feed"]["true_rmse_pct"] < 20.0
    assert s["feed"]["desired_n"] < 0.0


def test_json_summary_has_every_contract_key() -> None:
    done = cli("simulate", "--profile", "profiles/goat.toml", "--vref", "0.2", "--json", "-")
    assert done.returncode == 0, done.stderr
    s = json.loads(done.stdout)
    assert s.keys() >= TOP_KEYS
    assert s["vertical"].keys() >= AXIS_KEYS and s["feed"].keys() >= AXIS_KEYS
    assert s["states_visited"] == FULL_SEQUENCE
    assert s["vertical"]["desired_n"] == 2.0 and s["feed"]["desired_n"] == -15.0


def _one_line_error(proc: subprocess.CompletedProcess[str], *fragments: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    for fragment in fragments:
        assert fragment in lines[0]


def test_scenario_with_unknown_key_exits_2(tmp_path: Path) -> None:
    scenario = tmp_path / "bad.toml"
    scenario.write_text("[sensor]\nnoise_n = 0.02\nnoise_newtons = 0.1\n")
    proc = cli("simulate", "--profile", "profiles/dog.toml", "--vref", "0.1", "--scenario", str(scenario))
    _one_line_error(proc, str(scenario), "sensor.noise_newtons", "unknown key")


def test_profile_with_non_numeric_force_exits_2(tmp_path: Path) -> None:
    profile = tmp_path / "dog.toml"
    profile.write_text(
        (REPO / "profiles" / "dog.toml")
        .read_text()
        .replace("vertical_desired_n = 2.0", 'vertical_desired_n = "2 N"')
    )
    proc = cli("simulate", "--profile", str(profile), "--vref", "0.1")
    _one_line_error(proc, str(profile), "forces.vertical_desired_n", "must be a number in [0.1, 5] N")


def test_profile_loosening_feed_limit_exits_2(tmp_path: Path) -> None:
    profile = tmp_path / "dog.toml"
    text = (
        (REPO / "profiles" / "dog.toml")
        .read_text()
        .replace("[positioning]", "[limits]\nfeed_force_limit_n = 40.0\n\n[positioning]")
    )
    profile.write_text(text)
    proc = cli("simulate", "--profile", str(profile), "--vref", "0.1")
    _one_line_error(proc, str(profile), "limits.feed_force_limit_n", "loosens", "30.0 N")


@pytest.mark.parametrize(
    ("args", "fragments"),
    [
        (["--vref", "0.5"], ["forces.feed_desired_n", "outside"]),
        (["--vref", "-1"], ["--vref", "positive"]),
        (["--vref", "0.1", "--controller", "lqr"], ["--controller", "unknown"]),
        (["--vref", "0.1", "--scenario", "no/such.toml"], ["no/such.toml", "no such file"]),
        (["--vref", "0.1", "--json", "/no/such/dir/s.json"], ["--json", "does not exist"]),
    ],
)
def test_bad_options_exit_2(args: list[str], fragments: list[str]) -> None:
    _one_line_error(cli("simulate", "--profile", "profiles/dog.toml", *args), *fragments)


def test_fault_ends_with_exit_3(tmp_path: Path) -> None:
    scenario = tmp_path / "estop.toml"
    scenario.write_text('[[faults]]\nkind = "estop"\nphase = "milling"\nat_s = 2.0\n')
    proc = cli(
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
    assert proc.returncode == 3, proc.stderr
    s = json.loads(proc.stdout)
    assert s["final_state"] == "fault"
    assert s["faults"][0]["code"] == "estop" and s["faults"][0]["state"] == "milling"
    assert s["faults"][0]["t_s"] > 0.0


def test_realtime_run_is_paced_by_the_wall_clock(tmp_path: Path) -> None:
    """An e-stop 1 s into positioning ends the run 1 s later (fault hold): 2 s of loop time, which the
    wall clock must not compress. Only a lower bound on wall time is asserted (a busy machine can only
    make it longer)."""
    scenario = tmp_path / "estop.toml"
    scenario.write_text('[[faults]]\nkind = "estop"\nphase = "positioning"\nat_s = 1.0\n')
    # A 50 Hz loop (20 ms periods) so that a busy test machine does not overrun a deadline (which would
    # rightly end the run in loop_overrun instead).
    hardware = tmp_path / "sim50.toml"
    hardware.write_text(
        (REPO / "profiles" / "hardware" / "sim.toml").read_text().replace("rate_hz = 200.0", "rate_hz = 50.0")
    )
    import time

    start = time.perf_counter()
    proc = cli(
        "simulate",
        "--profile",
        "profiles/dog.toml",
        "--vref",
        "0.1",
        "--scenario",
        str(scenario),
        "--realtime",
        "--hardware",
        str(hardware),
        "--json",
        "-",
    )
    wall_s = time.perf_counter() - start
    assert proc.returncode == 3, proc.stderr
    s = json.loads(proc.stdout)
    assert s["faults"][0]["code"] == "estop" and s["faults"][0]["state"] == "positioning"
    assert s["duration_s"] >= 2.0
    assert wall_s >= s["duration_s"]
    assert s["overruns"] >= 0


def test_controller_section_is_validated_by_its_controller(tmp_path: Path) -> None:
    profile = tmp_path / "dog.toml"
    profile.write_text((REPO / "profiles" / "dog.toml").read_text().replace("kd = 0.2", "kd = 0.2\nkf = 1.0"))
    proc = cli("simulate", "--profile", str(profile), "--vref", "0.1", "--controller", "pid")
    _one_line_error(proc, str(profile), "controller.pid.kf", "unknown key")


def test_hybrid_threshold_above_a_tightened_feed_limit_exits_2(tmp_path: Path) -> None:
    profile = tmp_path / "dog.toml"
    text = (
        (REPO / "profiles" / "dog.toml")
        .read_text()
        .replace("[positioning]", "[limits]\nfeed_force_limit_n = 20.0\n\n[positioning]")
        .replace("[controller.hybrid]\n", "[controller.hybrid]\nfeed_force_threshold_n = 25.0\n")
    )
    assert "feed_force_threshold_n = 25.0" in text
    profile.write_text(text)
    proc = cli("simulate", "--profile", str(profile), "--vref", "0.1", "--controller", "hybrid")
    _one_line_error(proc, "controller.hybrid.feed_force_threshold_n", "above limits.feed_force_limit_n")
