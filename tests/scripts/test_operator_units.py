"""The pure parts of the operator package: key decoding, the status line, the measured feed velocity,
the stop check after a fault, and which step text applies."""

from __future__ import annotations

import math
from typing import Any

import pytest

from cranifsm.operator.guide import step_key
from cranifsm.operator.status import (
    FEED_STOPPED_MM_S,
    SAFE_STOP_TIMEOUT_S,
    FeedVelocity,
    Limits,
    SafeStopCheck,
    Snapshot,
    format_status,
)
from cranifsm.operator.terminal import decode_keys

LIMITS = Limits(
    vertical_setpoint_n=2.0, feed_setpoint_n=-10.0, vertical_limit_n=-6.0, feed_limit_n=30.0, path_mm=6.0
)


def snapshot(**kw: Any) -> Snapshot:
    base: dict[str, Any] = {
        "t_s": 32.4,
        "state": "milling",
        "stage": "",
        "awaiting": None,
        "vertical_n": 2.013,
        "feed_n": -10.03,
        "feed_velocity_mm_s": 0.1987,
        "milled_mm": 3.416,
        "pedal_held": True,
        "spindle_enabled": True,
        "spindle_rpm": 80000.0,
    }
    base.update(kw)
    return Snapshot(**base)


def test_decode_keys() -> None:
    assert decode_keys("a \r\nQ\x03") == ["a", "space", "enter", "enter", "q", "ctrl-c"]
    assert decode_keys("\x1b[A\x1b[1;5Cx\x1bO") == ["x"]  # arrows and an ESC pair dropped
    assert decode_keys("\x07\t") == []


def test_status_line_shows_forces_against_setpoints_and_limits() -> None:
    line = format_status(snapshot(), LIMITS, 200)
    assert line == (
        "milling     Fv   +2.01/+2.00 N (min -6.0) | Ff  -10.03/-10.00 N (max |30.0|) | v  0.199 mm/s | "
        " 3.42/6.00 mm | t   32.40 s"
    )


def test_status_line_before_the_tare_and_in_fault() -> None:
    line = format_status(snapshot(vertical_n=math.nan, feed_n=math.nan, fault_code="estop"), LIMITS, 200)
    assert line.startswith("FAULT estop Fv    --  /+2.00 N")
    assert "Ff    --  /-10.00 N" in line


def test_status_line_compact_on_a_narrow_terminal_and_never_wraps() -> None:
    line = format_status(snapshot(), LIMITS, 80)
    assert line == "milling    Fv +2.01/+2.00 Ff -10.03/-10.00 N v 0.199 mm/s 3.42/6.00 mm t 32.4 s"
    assert len(line) < 80
    assert len(format_status(snapshot(), LIMITS, 40)) == 39


def test_feed_velocity_over_its_window() -> None:
    v = FeedVelocity(window_s=0.1)
    speeds = [v.update(i * 0.005, 0.2 * i * 0.005) for i in range(100)]
    assert speeds[-1] == pytest.approx(0.2)
    # Stopped: within a window and a tick the velocity reads zero.
    for i in range(100, 122):
        last = v.update(i * 0.005, 0.2 * 99 * 0.005)
    assert last == pytest.approx(0.0)
    assert math.isnan(v.update(1.0, None))


def test_safe_stop_reports_once_all_conditions_are_seen() -> None:
    check = SafeStopCheck("operator_abort", 10.0, spindle_stopped_rpm=100.0)
    assert check.update(10.005, 0.2, True, 80000.0) is None
    assert check.update(10.010, 0.05, False, 79000.0) is None
    assert check.update(10.100, FEED_STOPPED_MM_S / 2, False, 40000.0) is None
    report = check.update(11.0, 0.0, False, 50.0)
    assert report is not None and report.confirmed
    assert report.spindle_disabled_after_s == pytest.approx(0.010)
    assert report.feed_stopped_after_s == pytest.approx(0.100)
    assert report.spindle_stopped_after_s == pytest.approx(1.0)
    assert check.update(11.005, 0.0, False, 0.0) is None  # reported once


def test_safe_stop_unconfirmed_when_the_spindle_keeps_running() -> None:
    check = SafeStopCheck("operator_abort", 10.0, spindle_stopped_rpm=100.0)
    t = 10.0
    report = None
    while report is None:
        t += 0.005
        report = check.update(t, 0.0, True, 80000.0)
    assert t == pytest.approx(10.0 + SAFE_STOP_TIMEOUT_S, abs=0.006)
    assert not report.confirmed
    assert report.values()["spindle_disabled"] is False
    assert "NOT CONFIRMED" in report.text()


def test_step_keys() -> None:
    assert step_key("insertion", "confirm_alignment") == "insertion:confirm"
    assert step_key("engagement", "hold_pedal") == "engagement:pedal"
    assert step_key("engagement", None) == "engagement"
    assert step_key("retraction", None, after_fault=True) == "retraction:safe"
    assert step_key("retraction", None) == "retraction"
