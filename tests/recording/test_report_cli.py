"""``cranifsm report`` and ``cranifsm export`` through the command line: the summary exactly as
``simulate --json`` printed it, several recordings as a JSON list and a markdown table, plots, CSV
read back with pandas, and one-line errors (exit 2) that leave no output behind."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.writer import CompressionType, Writer
from recrig import CliRun, cli

from cranifsm.recording.reader import load
from cranifsm.recording.schemas import TICK_FIELD_NAMES
from cranifsm.results.table import STATE_INDEX
from cranifsm.runtime.execute import RunResult

pytestmark = pytest.mark.timeout(180)

EXIT_OK = 0
EXIT_BAD_INPUT = 2
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_simulate_with_record_and_plot_ran(cli_runs: dict[str, CliRun]) -> None:
    for run in cli_runs.values():
        assert run.returncode == EXIT_OK, run.stderr
        assert json.loads(run.json_path.read_text())["final_state"] == "done"
        assert run.plot.read_bytes().startswith(PNG_MAGIC)
        assert run.recording.stat().st_size > 100_000


def test_report_prints_exactly_the_json_simulate_printed(cli_runs: dict[str, CliRun], tmp_path: Path) -> None:
    run = cli_runs["dog_hybrid"]
    expected = run.json_path.read_bytes()
    out = tmp_path / "report.json"
    proc = cli("report", str(run.recording), "--json", str(out))
    assert proc.returncode == EXIT_OK, proc.stderr
    assert out.read_bytes() == expected
    assert "final state      done" in proc.stdout  # the human summary, as simulate prints it
    stdout = cli("report", str(run.recording), "--json", "-")
    assert stdout.returncode == EXIT_OK, stdout.stderr
    assert stdout.stdout.encode() == expected
    assert json.loads(stdout.stdout) == json.loads(expected)
    summary = json.loads(expected)
    assert summary["ticks"] > 17000 and summary["wall_s"] > 0 and summary["overruns"] == 0


def test_several_recordings_give_a_list_a_table_and_progress(cli_runs: dict[str, CliRun]) -> None:
    hybrid, pid = cli_runs["dog_hybrid"], cli_runs["dog_pid"]
    proc = cli("report", str(hybrid.recording), str(pid.recording), "--json", "-")
    assert proc.returncode == EXIT_OK, proc.stderr
    assert json.loads(proc.stdout) == [
        json.loads(hybrid.json_path.read_text()),
        json.loads(pid.json_path.read_text()),
    ]
    progress = [line for line in proc.stderr.splitlines() if line.startswith("[")]
    assert len(progress) == 2 and progress[0].startswith("[  1/2]") and "dog_hybrid.mcap" in progress[0]

    table = cli("report", str(hybrid.recording), str(pid.recording))
    assert table.returncode == EXIT_OK, table.stderr
    lines = table.stdout.strip().splitlines()
    assert lines[0].startswith("| recording | condition |") and "RMSE" in lines[0] and "breaches" in lines[0]
    assert set(lines[1]) <= set("|-")
    assert len(lines) == 4
    assert "| dog_hybrid.mcap | dog, 0.1 mm/s |" in lines[2] and "| hybrid |" in lines[2]
    assert "| dog_pid.mcap | dog, 0.2 mm/s |" in lines[3] and "| pid |" in lines[3]
    s = json.loads(pid.json_path.read_text())
    assert f"{s['vertical']['rmse_pct']:.2f} ({s['vertical']['true_rmse_pct']:.2f})" in lines[3]


def test_report_plots_each_run_and_box_plots_by_vref(cli_runs: dict[str, CliRun], tmp_path: Path) -> None:
    hybrid, pid = cli_runs["dog_hybrid"], cli_runs["dog_pid"]
    plots = tmp_path / "plots"
    proc = cli("report", str(hybrid.recording), str(pid.recording), "--plot", str(plots))
    assert proc.returncode == EXIT_OK, proc.stderr
    names = sorted(p.name for p in plots.iterdir())
    assert names == ["dog_hybrid.png", "dog_pid.png", "fig5_vref_0.1.png", "fig5_vref_0.2.png"]
    for p in plots.iterdir():
        assert p.read_bytes().startswith(PNG_MAGIC) and p.stat().st_size > 10_000


def test_export_writes_one_csv_row_per_tick(cli_runs: dict[str, CliRun], tmp_path: Path) -> None:
    run = cli_runs["dog_hybrid"]
    out = tmp_path / "ticks.csv"
    proc = cli("export", str(run.recording), "--csv", str(out))
    assert proc.returncode == EXIT_OK, proc.stderr
    frame = pd.read_csv(out, low_memory=False)
    recording = load(run.recording)
    table = recording.record.arrays()
    assert len(frame) == table["t_s"].size == json.loads(run.json_path.read_text())["ticks"]
    joints = recording.start["joints"]
    assert [f"q_rad[{j}]" for j in range(joints)] == [c for c in frame.columns if c.startswith("q_rad[")]
    assert frame.columns[0] == "t_s" and "feed_n" in frame.columns and "true_vertical_n" in frame.columns
    assert len(frame.columns) == len(TICK_FIELD_NAMES) + 4 * (joints - 1)
    for column in ("t_s", "feed_n", "vertical_n", "true_feed_n", "milled_mm"):
        assert frame[column].dtype == np.float64
        assert np.array_equal(frame[column].to_numpy(), table[column], equal_nan=True), column
    assert np.array_equal(frame["state"].map(STATE_INDEX).to_numpy(), table["state"])
    assert set(frame["spindle_on"].unique()) == {0, 1}
    assert frame["tick"].is_monotonic_increasing
    # An empty cell is null: here the joint velocities written while the gate held the arm.
    assert np.array_equal(frame["gate_qd_rad_s[0]"].isna().to_numpy(), table["motion_held"] == 1.0)
    assert frame["latched"].isna().all()  # no fault in this run


def test_export_to_stdout(short_run: tuple[RunResult, Path]) -> None:
    result, path = short_run
    proc = cli("export", str(path), "--csv", "-")
    assert proc.returncode == EXIT_OK, proc.stderr
    assert proc.stdout.splitlines()[0].startswith("t_s,tick,state,stage,")
    assert len(proc.stdout.splitlines()) == len(result.record.columns["t_s"]) + 1


def _other_mcap(path: Path) -> Path:
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.NONE)
        w.start(profile="ros1", library="test")
        w.finish()
    return path


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda d: d / "missing.mcap", "no such file"),
        (lambda d: (d / "notes.mcap", (d / "notes.mcap").write_text("not mcap\n"))[0], "not an MCAP file"),
        (lambda d: _other_mcap(d / "other.mcap"), "not a cranifsm recording"),
    ],
    ids=["missing", "not_mcap", "other_mcap"],
)
def test_bad_input_is_one_line_and_exit_2_with_nothing_written(
    make: object, reason: str, short_run: tuple[RunResult, Path], tmp_path: Path
) -> None:
    bad = make(tmp_path)  # type: ignore[operator]
    _, good = short_run
    out = tmp_path / "out.json"
    plots = tmp_path / "plots"
    proc = cli("report", str(good), str(bad), "--json", str(out), "--plot", str(plots))
    assert proc.returncode == EXIT_BAD_INPUT
    errors = [line for line in proc.stderr.splitlines() if not line.startswith("[")]  # progress lines
    assert len(errors) == 1
    assert errors[0].startswith(f"cranifsm: error: {bad}: ") and reason in errors[0]
    assert proc.stdout == ""
    assert not out.exists() and not plots.exists()
    csv = tmp_path / "out.csv"
    export = cli("export", str(bad), "--csv", str(csv))
    assert export.returncode == EXIT_BAD_INPUT and reason in export.stderr
    assert not csv.exists() and list(tmp_path.glob(".out.csv*")) == []


def test_bad_output_paths_are_refused_before_anything_runs(tmp_path: Path) -> None:
    proc = cli(
        "simulate",
        "--profile",
        "profiles/dog.toml",
        "--vref",
        "0.1",
        "--record",
        str(tmp_path / "no" / "r.mcap"),
    )
    assert proc.returncode == EXIT_BAD_INPUT
    assert proc.stderr.strip().splitlines() == [
        f"cranifsm: error: --record: {tmp_path / 'no' / 'r.mcap'}: directory {tmp_path / 'no'} does not exist"
    ]
    proc = cli("simulate", "--profile", "profiles/dog.toml", "--vref", "0.1", "--plot", str(tmp_path))
    assert proc.returncode == EXIT_BAD_INPUT and "is a directory" in proc.stderr


@pytest.mark.parametrize("realtime", [[], ["--realtime"]])
def test_a_recording_that_cannot_be_written_refuses_the_run_in_one_line(realtime: list[str]) -> None:
    """A full disk (``/dev/full``): one line naming the file and the reason, exit 2, no summary."""
    proc = cli(
        "simulate", "--profile", "profiles/dog.toml", "--vref", "0.1", "--record", "/dev/full", *realtime
    )
    assert proc.returncode == EXIT_BAD_INPUT and proc.stdout == ""
    assert proc.stderr.strip().splitlines() == [
        "cranifsm: error: /dev/full: cannot write its start: OSError: [Errno 28] No space left on device"
    ]
