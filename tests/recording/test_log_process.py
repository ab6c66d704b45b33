"""Log lines under ``--realtime`` (``RecorderProcess.ship_logs``): the loop's process hands each event
over unrendered, the recording process renders and writes it. The lines are the ones the loop's process
would have written, in the same order; a full pipe drops and counts them and never blocks; a ``kill -9``
of the run loses none that it had handed over."""

from __future__ import annotations

import dataclasses
import os
import re
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from recrig import DOG, REPO

from cranifsm.logs import configure, logger
from cranifsm.loop.loop import LoopOptions
from cranifsm.recording.process import RecorderProcess
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import RunRequest, prepare
from cranifsm.vocabulary import State

pytestmark = pytest.mark.timeout(120)

CONSOLE_STAMP = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d{6})?Z ", re.MULTILINE)
JSON_STAMP = re.compile(r'"timestamp": "\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d{6})?Z"')


def _masked(text: str) -> str:
    return JSON_STAMP.sub('"timestamp": T', CONSOLE_STAMP.sub("T ", text))


def _log_some(log: Any) -> None:
    """Events of every kind of value the loop logs (and some it does not): the child must render each
    as this process would (a str enum, floats, a tuple, a numpy scalar, text with spaces, None)."""
    log.info("state_entered", t_s=1.235, state=State.MILLING, values=(1, 2.5), x=np.float64(0.1))
    log.warning("loop_overrun", t_s=3.0, gap_ms=41.25, note="a b", none=None)
    log.error("fault", code="force_limit", n=3)


@pytest.mark.parametrize("json_lines", [False, True])
def test_shipped_lines_are_the_lines_rendered_here(
    json_lines: bool, capfd: pytest.CaptureFixture[str]
) -> None:
    configure(json_lines=json_lines)
    log = logger("cranifsm.procedure")
    _log_some(log)
    here = capfd.readouterr().err
    recorder = RecorderProcess(None, 0.005)
    recorder.wait_ready()
    with recorder.ship_logs():
        _log_some(log)
    recorder.finish({})
    shipped = capfd.readouterr().err
    assert recorder.dropped_log_lines == 0
    assert len(here.splitlines()) == 3
    assert _masked(shipped) == _masked(here)
    assert shipped != here  # each line carries its own time: they were logged later


def test_an_exception_is_rendered_here_and_still_written_by_the_child(
    capfd: pytest.CaptureFixture[str],
) -> None:
    """A traceback exists only in the process that caught it: that line is rendered before it goes."""
    configure()
    log = logger("cranifsm")
    recorder = RecorderProcess(None, 0.005)
    recorder.wait_ready()
    with recorder.ship_logs():
        try:
            raise ZeroDivisionError("the test's")
        except ZeroDivisionError:
            log.exception("internal_error")
        log.info("after")
    recorder.finish({})
    err = capfd.readouterr().err
    assert "internal_error" in err and "ZeroDivisionError" in err and "the test's" in err
    assert err.index("internal_error") < err.index("after")


def test_order_is_kept_among_thousands_of_lines(capfd: pytest.CaptureFixture[str]) -> None:
    configure()
    log = logger("cranifsm")
    recorder = RecorderProcess(None, 0.005)
    recorder.wait_ready()
    with recorder.ship_logs():
        for i in range(3000):
            log.info("line", i=i)
    recorder.finish({})
    numbers = [int(m) for m in re.findall(r"line\s+i=(\d+)", capfd.readouterr().err)]
    assert recorder.dropped_log_lines == 0
    assert numbers == list(range(3000))


def test_a_full_pipe_drops_and_counts_lines_and_never_blocks(capfd: pytest.CaptureFixture[str]) -> None:
    configure()
    log = logger("cranifsm")
    recorder = RecorderProcess(None, 0.005)
    recorder.wait_ready()
    os.kill(recorder._child.pid, signal.SIGSTOP)  # the child reads nothing: the pipe fills up
    sent = 0
    try:
        with recorder.ship_logs():
            # A blocking write would hang here for good (the child is stopped): the loop ending is the test.
            while recorder.dropped_log_lines < 100:
                log.info("line", i=sent, pad="x" * 200)
                sent += 1
                assert sent < 200_000, "the pipe never filled"
    finally:
        os.kill(recorder._child.pid, signal.SIGCONT)
    recorder.finish({})
    err = capfd.readouterr().err
    numbers = [int(m) for m in re.findall(r"line\s+i=(\d+)", err)]
    assert len(numbers) == sent - recorder.dropped_log_lines
    assert numbers == sorted(numbers) and numbers[0] == 0  # the first ones went; the late ones dropped
    last = err.strip().splitlines()[-1]
    assert "log_dropped" in last and f"lines={recorder.dropped_log_lines}" in last


KILLED_RUN = textwrap.dedent(
    """
    import os, signal, sys
    from cranifsm.logs import configure, logger
    from cranifsm.recording.process import RecorderProcess
    configure()
    recorder = RecorderProcess(None, 0.005)
    recorder.wait_ready()
    log = logger("cranifsm")
    with recorder.ship_logs():
        for i in range(int(sys.argv[1])):
            log.info("line", i=i, pad="x" * 100)
    print(recorder.dropped_log_lines, flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
    """
)


def test_kill_9_loses_no_line_handed_over(tmp_path: Path) -> None:
    """The run logs lines much faster than the child renders them and is killed at once: the pipe still
    holds most of them. The child writes every one before it ends."""
    lines = 4000  # about 0.6 MiB of frames: within the 1 MiB pipe
    script = tmp_path / "killed.py"
    script.write_text(KILLED_RUN)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(filter(None, (str(REPO), os.environ.get("PYTHONPATH")))),
    }
    proc = subprocess.run(
        [sys.executable, str(script), str(lines)], capture_output=True, text=True, env=env, timeout=100
    )
    assert proc.returncode == -signal.SIGKILL
    dropped = int(proc.stdout.strip())
    numbers = [int(m) for m in re.findall(r"line\s+i=(\d+)", proc.stderr)]
    assert dropped == 0, "the pipe filled: the test no longer measures what a kill loses"
    assert numbers == list(range(lines))


def test_a_realtime_run_logs_its_events_through_the_child(capfd: pytest.CaptureFixture[str]) -> None:
    configure()
    prepared = prepare(RunRequest(DOG, 0.1))
    prepared = dataclasses.replace(prepared, request=dataclasses.replace(prepared.request, realtime=True))
    result = execute(prepared, options=LoopOptions(end_at_s=1.0))
    err = capfd.readouterr().err
    assert result.summary["log_dropped"] == 0
    logged = [m.group(1) for m in re.finditer(r"^\S+ \[\w+\s*\] (\w+)", err, re.MULTILINE)]
    events = [e.event for e in result.record.events]
    assert events and [name for name in logged if name in set(events)] == events
