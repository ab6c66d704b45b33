"""The operator's status view off the loop's interpreter (``--realtime``): the loop hands a snapshot to
the recording process through its bounded pipe at the view's rate, the child draws it, and a full pipe
drops and counts snapshots instead of blocking the tick."""

from __future__ import annotations

import io
import math
import os
import signal
import time

import pytest

from cranifsm.operator.status import (
    STATUS_VIEW,
    STATUS_VIEW_PERIOD_S,
    Limits,
    Snapshot,
    StatusFeed,
    StatusView,
    decode_view,
    encode_view,
    format_status,
)
from cranifsm.recording.process import RecorderProcess

pytestmark = pytest.mark.timeout(120)

LIMITS = Limits(
    vertical_setpoint_n=2.0, feed_setpoint_n=-10.0, vertical_limit_n=-6.0, feed_limit_n=30.0, path_mm=6.0
)


def snapshot(t_s: float, fault: str | None = None) -> Snapshot:
    return Snapshot(
        t_s=t_s,
        state="milling",
        stage="cutting",
        awaiting=None,
        vertical_n=2.01,
        feed_n=math.nan,
        feed_velocity_mm_s=0.199,
        milled_mm=3.42,
        pedal_held=True,
        spindle_enabled=True,
        spindle_rpm=60000.0,
        fault_code=fault,
        fault_detail="x" if fault else "",
    )


def test_a_frame_carries_the_snapshot_and_limits_whole() -> None:
    s = snapshot(1.5, "sensor_stale")
    back, limits = decode_view(encode_view(s, LIMITS))
    assert limits == LIMITS
    assert format_status(back, limits, 200) == format_status(s, LIMITS, 200)  # NaN survives
    with pytest.raises(ValueError, match="not a status view frame"):
        decode_view(b"garbage")


def test_the_feed_sends_at_the_views_rate_and_a_new_fault_at_once() -> None:
    sent: list[bytes] = []
    feed = StatusFeed(LIMITS, lambda p: sent.append(p) is None)
    period_s = 0.005
    for tick in range(200):  # 1 s of 200 Hz ticks
        feed.offer(snapshot(tick * period_s))
    assert feed.sent == len(sent) == round(1.0 / STATUS_VIEW_PERIOD_S)
    feed.offer(snapshot(200 * period_s, "estop"))  # within the period, but a new fault
    assert decode_view(sent[-1])[0].fault_code == "estop" and feed.dropped == 0


def test_a_full_queue_drops_and_counts() -> None:
    feed = StatusFeed(LIMITS, lambda p: False)
    for tick in range(10):
        feed.offer(snapshot(tick * 1.0))
    assert feed.sent == 0 and feed.dropped == 10


def test_the_view_redraws_on_a_terminal_and_writes_plain_lines_elsewhere() -> None:
    out = io.StringIO()
    clock = [0.0]
    view = StatusView(out, lambda: clock[0])
    for t in (0.0, 0.1, 0.2):
        clock[0] = t
        view.show(encode_view(snapshot(t), LIMITS))
    assert out.getvalue().count("\n") == 1  # not a terminal: one line per PLAIN_PERIOD_S
    view.show(encode_view(snapshot(0.3, "estop"), LIMITS))
    assert "FAULT estop" in out.getvalue().splitlines()[-1]
    view.show(b"not json")
    assert view.bad_frames == 1


def test_the_recording_process_draws_the_view_and_a_full_pipe_never_blocks(
    capfd: pytest.CaptureFixture[str],
) -> None:
    recorder = RecorderProcess(None, 0.005, STATUS_VIEW)
    recorder.wait_ready()
    feed = StatusFeed(LIMITS, recorder.status)
    feed.offer(snapshot(0.0))
    feed.offer(snapshot(1.0, "sensor_stale"))
    assert feed.sent == 2
    os.kill(recorder._child.pid, signal.SIGSTOP)  # the child reads nothing: the pipe fills up
    try:
        t_s = 2.0
        while feed.dropped == 0:  # a blocking write would hang here: the loop ending is the test
            feed.offer(snapshot(t_s))
            t_s += STATUS_VIEW_PERIOD_S
            assert feed.sent < 1_000_000, "the pipe never filled"
    finally:
        os.kill(recorder._child.pid, signal.SIGCONT)
    assert recorder.dropped_status == feed.dropped
    recorder.finish({})
    assert recorder.failed is None
    time.sleep(0.1)
    err = capfd.readouterr().err
    assert "FAULT sensor_stale" in err and "milling" in err
