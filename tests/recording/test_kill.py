"""A ``simulate --realtime --record`` process killed with SIGKILL loses at most the last second.

How far the process had got is taken from the process itself: with ``--log-json`` its first tick's
``state_entered positioning`` line (loop time 0) carries the wall time it was logged at, and under
``--realtime`` loop time keeps pace with wall time (the wall clock skips missed periods rather than
drifting), so when the kill is sent at wall time K the process has reached at most loop time
K − T0 + one period. The recording's last tick must be within 1 s of that; the file must read both
through our recovering reader and through ``mcap``'s own streaming reader, which yields the same
messages before it stops at the cut.
"""

from __future__ import annotations

import datetime
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import NonSeekingReader
from recrig import DOG, PERIOD_S, REPO

from cranifsm.recording import schemas
from cranifsm.recording.reader import load

pytestmark = pytest.mark.timeout(90)

KILL_AFTER_S = 3.3
"""Wall seconds after the first tick; not a multiple of the 0.5 s chunk period on purpose."""
MAX_LOSS_S = 1.0
ATTEMPTS = 3


def _first_tick_wall_s(proc: subprocess.Popen[str]) -> float:
    """Read the process's log lines until its first tick's state entry; its wall time (Unix s)."""
    assert proc.stderr is not None
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            raise AssertionError(f"the process ended before its first tick (exit {proc.wait()})")
        try:
            entry = json.loads(line)
        except json.JSONDecodeError:
            continue
        if entry.get("event") == "state_entered" and entry.get("state") == "positioning":
            assert entry["t_s"] == 0.0
            return datetime.datetime.fromisoformat(entry["timestamp"].replace("Z", "+00:00")).timestamp()
    raise AssertionError("no first tick within 60 s")


class EndedEarlyError(AssertionError):
    """The run ended on its own before the kill (its stderr's last lines attached)."""


def _run_and_kill(path: Path) -> tuple[float, float]:
    """Start the run, kill it KILL_AFTER_S after its first tick; (first tick's, kill's wall time)."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cranifsm",
            "--log-json",
            "simulate",
            "--profile",
            str(DOG),
            "--vref",
            "0.1",
            "--realtime",
            "--record",
            str(path),
        ],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        t0_wall_s = _first_tick_wall_s(proc)
        time.sleep(max(0.0, t0_wall_s + KILL_AFTER_S - time.time()))
        if proc.poll() is not None:
            assert proc.stderr is not None
            lines = proc.stderr.read().splitlines()
            faults = [line for line in lines if "fault_latched" in line] or lines[-3:]
            raise EndedEarlyError(f"exit {proc.returncode}: " + " | ".join(faults))
        kill_wall_s = time.time()
        os.kill(proc.pid, signal.SIGKILL)
        assert proc.wait(timeout=10) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return t0_wall_s, kill_wall_s


def test_kill_9_loses_at_most_one_second(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    for attempt in range(1, ATTEMPTS + 1):
        try:
            t0_wall_s, kill_wall_s = _run_and_kill(path)
            break
        except EndedEarlyError as exc:
            # A machine too busy to hold 200 Hz trips loop_overrun and the run ends by itself: then
            # there is nothing to kill. Only that is tried again.
            if "loop_overrun" not in str(exc) or attempt == ATTEMPTS:
                raise
    reached_at_most_s = kill_wall_s - t0_wall_s + PERIOD_S

    recording = load(path)
    ticks = recording.record.columns["t_s"]
    assert recording.truncated and recording.extent.truncated  # no end message, no footer
    assert ticks, "nothing was recorded"
    last_s = ticks[-1]
    loss_s = reached_at_most_s - last_s
    print(
        f"\nkill -9 after {reached_at_most_s:.3f} s of loop time: last tick read {last_s:.3f} s, "
        f"lost ≤ {loss_s:.3f} s"
    )
    assert 0.0 <= loss_s <= MAX_LOSS_S
    assert last_s >= KILL_AFTER_S - MAX_LOSS_S
    # Every tick up to the last one is there, in order (the wall clock may skip a late period).
    steps = [round((b - a) / PERIOD_S) for a, b in itertools.pairwise(ticks)]
    assert min(steps) >= 1 and sum(s > 1 for s in steps) <= len(steps) // 100

    # mcap's own streaming reader, in file order, yields the same messages, then stops at the cut.
    tick_times = []
    with open(path, "rb") as f:
        try:
            for _, channel, message in NonSeekingReader(f, validate_crcs=True).iter_messages(
                log_time_order=False
            ):
                if channel.topic == schemas.TOPIC_TICK:
                    tick_times.append(message.log_time)
        except Exception as exc:  # EndOfFile, or a zstd or struct error in the half-written chunk
            print(f"mcap's NonSeekingReader stopped at the cut: {type(exc).__name__}")
    assert tick_times == [round(t * 1e9) for t in ticks]
