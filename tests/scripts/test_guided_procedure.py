"""scripts/guided_procedure.py driven through a real pseudo-terminal, as the supervisor would drive it:
keys typed on the terminal, Ctrl-C through the terminal's line discipline, the screen read back.

Every run uses the fast simulated clock (``--no-realtime``) and logs JSON lines to a file, from which
the tests read what the procedure and the operator did.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import signal
import subprocess
import sys
import termios
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from ptyproc import PtyProcess

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "guided_procedure.py"
DOG = REPO / "profiles" / "dog.toml"
PATH_MM = 6.0
PERIOD_S = 0.005
STEP_S = 30.0
"""Generous per-step timeout (wall s): a loaded CI machine runs the fast clock slower."""

pytestmark = pytest.mark.timeout(120)


class Run:
    """One guided run on a pty, with its JSON log."""

    def __init__(self, tmp_path: Path, *extra: str) -> None:
        self.log_path = tmp_path / "guided.jsonl"
        self.record_path = tmp_path / "guided.mcap"
        argv = [sys.executable, str(SCRIPT), "--profile", str(DOG), "--vref", "0.2", "--no-realtime"]
        argv += ["--log-json", "--log-file", str(self.log_path), "--record", str(self.record_path), *extra]
        self.proc = PtyProcess(argv)

    def events(self) -> list[dict[str, Any]]:
        if not self.log_path.exists():
            return []
        lines = self.log_path.read_text().splitlines()
        out = []
        for line in lines:
            with contextlib.suppress(json.JSONDecodeError):  # a line being written
                out.append(json.loads(line))
        return out

    def named(self, event: str, **match: Any) -> list[dict[str, Any]]:
        return [
            e for e in self.events() if e["event"] == event and all(e.get(k) == v for k, v in match.items())
        ]

    def one(self, event: str, **match: Any) -> dict[str, Any]:
        found = self.named(event, **match)
        assert len(found) == 1, f"{event} {match}: {found}"
        return found[0]

    def wait_event(self, event: str, **match: Any) -> dict[str, Any]:
        self.proc.wait_until(lambda: bool(self.named(event, **match)), STEP_S, f"{event} {match}")
        return self.named(event, **match)[0]

    def start_and_confirm(self) -> None:
        p = self.proc
        p.expect(r"PASS\s+console\.buttons", STEP_S)
        p.expect(r"Press Enter to start", STEP_S)
        assert not self.named("state_entered"), "nothing may move before the operator starts"
        p.send(b"\r")
        p.expect(r"Press\s+Enter\s+to\s+confirm", STEP_S)
        self.wait_event("stage", stage="awaiting_confirm")
        assert not self.named("state_entered", state="engagement"), "engagement waits for the confirm"
        p.send(b"\r")

    def mill_a_while(self) -> None:
        self.wait_event("state_entered", state="milling")
        p = self.proc
        # A status line showing milling under way (milled length above 0.3 mm).
        p.wait_until(lambda: any(_milling_frame(f, 0.3) for f in p.frames), STEP_S, "milling under way")


def _milling_frame(frame: str, min_milled_mm: float) -> bool:
    m = STATUS.match(frame)
    return m is not None and m["state"] == "milling" and float(m["milled"]) >= min_milled_mm


STATUS = re.compile(
    r"(?P<state>\w+)\s+Fv\s+(?P<fv>[+-]\d+\.\d\d)/\+2\.00 N \(min -6\.0\) \| "
    r"Ff\s+(?P<ff>[+-]\d+\.\d\d)/-10\.00 N \(max \|30\.0\|\) \| v\s+(?P<v>-?\d+\.\d{3}) mm/s \| "
    r"\s*(?P<milled>\d+\.\d\d)/6\.00 mm \| t\s+(?P<t>\d+\.\d\d) s"
)


@pytest.fixture
def run_factory(tmp_path: Path) -> Iterator[Any]:
    runs: list[Run] = []

    def make(*extra: str) -> Run:
        run = Run(tmp_path, *extra)
        runs.append(run)
        return run

    yield make
    for run in runs:
        run.proc.close()


BREAKTHROUGH_FROM_MM = 5.9
"""Status lines from this milled length on may show the breakthrough at the path's end (6.00 mm)."""


def _terminal_restored(proc: PtyProcess) -> bool:
    lflag = termios.tcgetattr(proc.fd)[3]
    return bool(lflag & termios.ECHO) and bool(lflag & termios.ICANON)


def test_completed_run_reaches_done(run_factory: Any) -> None:
    run = run_factory()
    run.start_and_confirm()
    p = run.proc
    p.expect(r"HOLD THE PEDAL", STEP_S)
    assert p.wait(STEP_S * 2) == 0
    screen = p.text
    assert "Procedure ended: done. Milled 6.00 mm" in screen
    assert "Exit status 0." in screen

    start = run.one("operator_start")
    confirm = run.one("operator_confirm", confirms="alignment")
    engaged = run.one("state_entered", state="engagement")
    # The press is made in the tick the action is logged in and read by the console in the next one.
    assert engaged["t_s"] == pytest.approx(confirm["t_s"] + PERIOD_S)
    assert run.one("operator_pedal_held")["t_s"] > engaged["t_s"]
    assert start["state"] == "not started"
    states = [e["state"] for e in run.named("state_entered")]
    assert states == ["positioning", "insertion", "engagement", "milling", "retraction", "done"]
    finished = run.one("procedure_finished")
    assert (finished["final_state"], finished["exit_status"], finished["faults"]) == ("done", 0, [])

    # The live status line showed the milling forces near their set-points and the feed at V_ref.
    milling = [m for m in map(STATUS.match, p.frames) if m is not None and m["state"] == "milling"]
    # Up to the path's end: there the burr breaks through into the end's burr hole and the sheath leaves
    # the bone by design (both forces fall to 0 N in the last milling ticks, ``results.summary``'s
    # breakthrough), which a status line drawn at that moment shows (milled 6.00 mm, Fv +0.00).
    late = [m for m in milling if 2.0 <= float(m["milled"]) < BREAKTHROUGH_FROM_MM]
    assert late, "no status line late in milling"
    assert all(abs(float(m["fv"]) - 2.0) < 0.5 for m in late)
    assert all(abs(float(m["ff"]) + 10.0) < 3.0 for m in late)
    assert any(abs(float(m["v"]) - 0.2) < 0.05 for m in late)
    assert _terminal_restored(p)

    # The run was recorded, and the recording tells the same story.
    assert f"Recording: {run.record_path}" in screen
    report = subprocess.run(
        [sys.executable, "-m", "cranifsm", "report", str(run.record_path), "--json", "-"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert report.returncode == 0, report.stderr
    summary = json.loads(report.stdout)
    assert summary["final_state"] == "done" and summary["states_visited"][-1] == "done"


def _check_safe_stop(run: Run, source: str, key: str) -> dict[str, Any]:
    abort = run.one("operator_abort", source=source, key=key)
    assert abort["state"] == "milling" and 0.3 <= abort["milled_mm"] < PATH_MM
    latched = run.one("fault_latched", code="operator_abort")
    assert latched["state"] == "milling"
    assert latched["t_s"] == pytest.approx(abort["t_s"] + PERIOD_S), "the abort trips in the next tick"
    stop = run.one("safe_stop", code="operator_abort")
    assert stop["confirmed"] and stop["feed_stopped"] and stop["spindle_disabled"] and stop["spindle_stopped"]
    assert stop["spindle_disabled_after_s"] <= PERIOD_S + 1e-9, "the spindle is disabled in the next read"
    assert stop["feed_stopped_after_s"] <= 0.2
    return latched


def test_abort_key_mid_milling_stops_safely_then_acknowledge_aborts(run_factory: Any) -> None:
    run = run_factory()
    run.start_and_confirm()
    run.mill_a_while()
    p = run.proc
    p.send(b"a")
    p.expect(r"FAULT operator_abort in milling", STEP_S)
    p.expect(r"Stopped: feed stopped after \d+\.\d\d s, spindle disabled after", STEP_S)
    p.expect(r"Press Enter to acknowledge", STEP_S)
    latched = _check_safe_stop(run, "key", "a")
    p.send(b"\r")
    p.expect(r"Safe\s+retraction", STEP_S)
    assert p.wait(STEP_S) == 3
    assert "Procedure ended: aborted." in p.text

    ack = run.one("operator_acknowledge", code="operator_abort")
    assert ack["t_s"] > latched["t_s"]
    assert run.one("fault_cleared")["code"] == "operator_abort"
    states = [e["state"] for e in run.named("state_entered")]
    assert states[-3:] == ["fault", "retraction", "aborted"]
    finished = run.one("procedure_finished")
    assert (finished["final_state"], finished["faults"], finished["exit_status"]) == (
        "aborted",
        ["operator_abort"],
        3,
    )
    assert finished["milled_mm"] < PATH_MM
    assert _terminal_restored(p)


def test_ctrl_c_mid_milling_stops_safely_then_quit_ends_in_fault(run_factory: Any) -> None:
    run = run_factory()
    run.start_and_confirm()
    run.mill_a_while()
    p = run.proc
    p.send(b"\x03")  # the terminal turns it into SIGINT for the foreground process group
    p.expect(r"FAULT operator_abort in milling", STEP_S)
    p.expect(r"Press Enter to acknowledge", STEP_S)
    _check_safe_stop(run, "sigint", "sigint")
    p.send(b"\x03")  # the second Ctrl-C, in fault, quits
    assert p.wait(STEP_S) == 3
    assert "Quit: the run ends in fault" in p.text
    assert "Procedure ended: fault." in p.text

    assert run.one("operator_quit", source="sigint")["code"] == "operator_abort"
    assert not run.named("operator_acknowledge") and not run.named("fault_cleared")
    assert [e["state"] for e in run.named("state_entered")][-1] == "fault"
    assert run.one("procedure_finished")["final_state"] == "fault"
    assert _terminal_restored(p)


def test_sigterm_mid_milling_stops_safely_and_quits_by_itself(run_factory: Any) -> None:
    run = run_factory()
    run.start_and_confirm()
    run.mill_a_while()
    os.kill(run.proc.pid, signal.SIGTERM)  # no operator any more (killed, hung up)
    assert run.proc.wait(STEP_S) == 3
    _check_safe_stop(run, "sigterm", "sigterm")
    quit_ = run.one("operator_quit", source="sigterm")
    assert quit_["t_s"] >= run.one("safe_stop")["t_s"], "it quits only once the stop is confirmed"
    assert run.one("procedure_finished")["final_state"] == "fault"
    assert _terminal_restored(run.proc)


def test_quit_before_start_moves_nothing(run_factory: Any) -> None:
    run = run_factory()
    run.proc.expect(r"Press Enter to start", STEP_S)
    run.proc.send(b"q")
    assert run.proc.wait(STEP_S) == 3
    assert run.one("operator_quit", key="q")["state"] == "not started"
    assert not run.named("state_entered")
    assert _terminal_restored(run.proc)


def test_a_recording_that_cannot_take_its_start_is_refused_with_exit_2(run_factory: Any) -> None:
    """``/dev/full`` opens but takes no byte: the run is refused before its devices open, in one line
    naming the file, with the exit status of bad input, and nothing moved."""
    run = run_factory("--record", "/dev/full")
    run.proc.expect(r"Press Enter to start", STEP_S)
    run.proc.send(b"\r")
    assert run.proc.wait(STEP_S) == 2
    assert "guided_procedure: error: /dev/full: cannot write its start" in run.proc.text
    assert not run.named("state_entered")
    assert run.one("procedure_refused")["error"].startswith("/dev/full: cannot write its start")
    assert _terminal_restored(run.proc)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--vref", "-1"], "--vref: -1.0: must be a positive feed velocity"),
        (["--controller", "fuzzy"], "--controller: fuzzy: unknown controller"),
        (["--bogus"], "unrecognized arguments: --bogus"),
    ],
    ids=["negative_vref", "unknown_controller", "unknown_option"],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, args: list[str], needle: str) -> None:
    argv = [sys.executable, str(SCRIPT), "--profile", str(DOG), "--no-realtime", "--vref", "0.2", *args]
    proc = PtyProcess(argv)
    try:
        assert proc.wait(STEP_S) == 2
    finally:
        proc.close()
    lines = [line for line in proc.text.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert lines[0].startswith("guided_procedure: error: ") and needle in lines[0]


def test_fast_clock_refused_for_real_hardware(tmp_path: Path) -> None:
    sim = (REPO / "profiles" / "hardware" / "sim.toml").read_text()
    real = tmp_path / "real.toml"
    real.write_text(sim.replace('world = "sim"\n', ""))  # no world: real devices
    argv = [sys.executable, str(SCRIPT), "--profile", str(DOG), "--vref", "0.2", "--no-realtime"]
    proc = PtyProcess([*argv, "--hardware", str(real)])
    try:
        assert proc.wait(STEP_S) == 2
    finally:
        proc.close()
    lines = [line for line in proc.text.splitlines() if line.strip()]
    assert len(lines) == 1 and "--no-realtime" in lines[0] and "simulated hardware" in lines[0], lines
