"""The recording process (``recording.process``): a real-time run's recording written by a child, and a
full pipe that drops ticks and counts them instead of blocking the tick."""

from __future__ import annotations

import dataclasses
import functools
import os
import resource
import signal
import subprocess
from pathlib import Path

import orjson
import pytest
from recrig import DOG

from cranifsm.logs import configure
from cranifsm.loop.loop import LoopOptions
from cranifsm.loop.tick import TickOutcome
from cranifsm.recording.errors import RecordingWriteError
from cranifsm.recording.process import RecorderProcess
from cranifsm.recording.reader import iter_messages, load
from cranifsm.recording.schemas import TOPIC_EVENT
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare

pytestmark = pytest.mark.timeout(120)

PERIOD_S = 0.005


@pytest.fixture(autouse=True)
def _log_to_this_tests_stderr() -> None:
    """Log lines go to this test's stderr: an earlier test that ran the command line in-process left
    structlog writing to its own captured stream, closed since."""
    configure()


class _Keep:
    """A recorder hook that keeps every tick's outcome."""

    def __init__(self) -> None:
        self.outcomes: list[TickOutcome] = []

    def tick(self, outcome: TickOutcome) -> None:
        self.outcomes.append(outcome)

    def event(self, *args: object) -> None:
        pass


def _outcomes(seconds: float) -> list[TickOutcome]:
    from cranifsm.runtime.devices import close_devices, open_devices
    from cranifsm.runtime.pipeline import PipelineHooks, build_pipeline

    prepared = prepare(RunRequest(DOG, 0.1))
    hardware = open_devices(prepared.hardware, prepared.skull, prepared.scenario, 0)
    keep = _Keep()
    try:
        loop = build_pipeline(prepared, hardware, PipelineHooks(recorder=keep), LoopOptions(end_at_s=seconds))
        loop.run()
    finally:
        close_devices(hardware)
    return keep.outcomes


def test_a_realtime_run_is_recorded_by_the_child_whole(tmp_path: Path) -> None:
    path = tmp_path / "rt.mcap"
    prepared = prepare(RunRequest(DOG, 0.1))
    prepared = dataclasses.replace(prepared, request=dataclasses.replace(prepared.request, realtime=True))
    result = execute(prepared, options=LoopOptions(end_at_s=1.0), record_path=path)
    recording = load(path)
    assert not recording.truncated and not recording.extent.truncated
    assert recording.record.columns["t_s"] == result.record.columns["t_s"]
    assert recording.record.columns["feed_n"] == pytest.approx(result.record.columns["feed_n"], nan_ok=True)
    assert recording.end is not None and recording.end["dropped_ticks"] == result.summary["recording_dropped"]
    events = [orjson.loads(m.data)["event"] for topic, m in iter_messages(path) if topic == TOPIC_EVENT]
    assert events == [e.event for e in result.record.events]


def test_a_full_pipe_drops_and_counts_ticks_and_never_blocks(tmp_path: Path) -> None:
    outcomes = _outcomes(2.0)
    path = tmp_path / "full.mcap"
    recorder = RecorderProcess(path, PERIOD_S)
    recorder.start({"t_s": 0.0}, {})
    os.kill(recorder._child.pid, signal.SIGSTOP)  # the child reads nothing: the pipe fills up
    try:
        # A blocking write would hang here for good (the child is stopped): the loop ending is the test.
        sent = 0
        while recorder.dropped_ticks == 0 or sent < 3 * len(outcomes):
            recorder.tick(outcomes[sent % len(outcomes)])
            sent += 1
            assert sent < 200_000, "the pipe never filled"
    finally:
        os.kill(recorder._child.pid, signal.SIGCONT)
    assert recorder.dropped_ticks > 0 and recorder.ticks + recorder.dropped_ticks == sent
    recorder.finish({"t_s": 0.0, "final_state": "done"})
    assert recorder.failed is None
    recording = load(path)
    assert recording.end is not None and recording.end["dropped_ticks"] == recorder.dropped_ticks
    assert len(recording.record.columns["t_s"]) == recorder.ticks


@pytest.mark.parametrize("realtime", [False, True])
def test_a_recording_that_cannot_take_its_start_refuses_the_run_before_the_devices_open(
    realtime: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``/dev/full`` opens but takes no byte (ENOSPC): a run asked to be recorded is refused in one
    error naming the file and the reason, in the recording process (``--realtime``) as in this one,
    and its devices are never opened."""
    import cranifsm.runtime.execute as execute_module

    def no_devices(*_args: object, **_kwargs: object) -> None:
        raise AssertionError("the devices were opened for a run that cannot be recorded")

    monkeypatch.setattr(execute_module, "open_devices", no_devices)
    prepared = prepare(RunRequest(DOG, 0.1))
    prepared = dataclasses.replace(prepared, request=dataclasses.replace(prepared.request, realtime=realtime))
    with pytest.raises(RecordingWriteError, match=r"^/dev/full: cannot write its start: OSError: .*No space"):
        execute(prepared, options=LoopOptions(end_at_s=1.0), record_path=Path("/dev/full"))


FILE_SIZE_LIMIT_BYTES = 64 * 1024
"""The recording process's file-size limit below: above its start (a few kB) and below 2 s of ticks."""


def _limit_file_size() -> None:  # in the child, between fork and exec
    resource.setrlimit(resource.RLIMIT_FSIZE, (FILE_SIZE_LIMIT_BYTES, FILE_SIZE_LIMIT_BYTES))
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past it fails with EFBIG instead


def test_the_recording_processs_own_log_lines_go_to_stderr_in_the_runs_format(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capfd: pytest.CaptureFixture[str]
) -> None:
    """A write that fails mid-run is logged by the recording process itself: on its standard error as a
    JSON line when the run logs JSON (its standard output is the ready pipe, where a line would be lost)."""
    outcomes = _outcomes(2.0)
    configure(json_lines=True)
    monkeypatch.setattr(subprocess, "Popen", functools.partial(subprocess.Popen, preexec_fn=_limit_file_size))
    recorder = RecorderProcess(tmp_path / "limited.mcap", PERIOD_S)
    monkeypatch.undo()
    recorder.start({"t_s": 0.0}, {})
    for outcome in outcomes * 4:
        recorder.tick(outcome)
    recorder.finish({"t_s": 0.0, "final_state": "done"})
    assert recorder.failed == "the recording process exited with status 1"
    lines = [orjson.loads(line) for line in capfd.readouterr().err.splitlines()]
    child = [line for line in lines if "File too large" in line.get("error", "")]
    assert child and child[0]["event"] == "recording_failed" and child[0]["level"] == "error"
