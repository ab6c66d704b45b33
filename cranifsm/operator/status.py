"""The guided procedure's live status: a snapshot per tick, its one-line rendering, the measured feed
velocity, and the check that a stop after a fault really stopped the feed and the spindle.

All pure: times are arguments, nothing reads a clock or a device.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

FEED_VELOCITY_WINDOW_S = 0.1
"""The feed velocity shown is the path position's change over this window (measured, from the arm's
joints through the kinematics; a window smooths encoder steps)."""

FEED_STOPPED_MM_S = 0.01
"""|feed velocity| at or below this counts as stopped (10 % of the paper's slowest V_ref, 0.1 mm/s)."""

SAFE_STOP_TIMEOUT_S = 3.0
"""A stop not confirmed within this (device time) is reported unconfirmed: the spindle spins down in
about 1 s, the arm holds within tens of ms."""


@dataclass(frozen=True, slots=True)
class Limits:
    """What the status line shows the forces against (N): set-points and the safety limits."""

    vertical_setpoint_n: float
    feed_setpoint_n: float
    """Signed like the sensor: negative (−|F_feed,d|)."""
    vertical_limit_n: float
    """The lowest vertical force allowed (negative)."""
    feed_limit_n: float
    """The largest |feed force| allowed."""
    path_mm: float


@dataclass(frozen=True, slots=True)
class Snapshot:
    """One tick as the operator sees it (forces tared, NaN before the tare or without a sample)."""

    t_s: float
    state: str
    stage: str
    awaiting: str | None
    vertical_n: float
    feed_n: float
    feed_velocity_mm_s: float
    milled_mm: float
    pedal_held: bool
    spindle_enabled: bool
    spindle_rpm: float
    fault_code: str | None = None
    fault_detail: str = ""
    fault_state: str = ""
    fault_t_s: float = math.nan


def _force(value_n: float) -> str:
    return "   --  " if not math.isfinite(value_n) else f"{value_n:+7.2f}"


def format_status(s: Snapshot, limits: Limits, width: int) -> str:
    """``milling     Fv   +2.01/+2.00 N (min -6.0) | Ff  -10.03/-10.00 N (max |30.0|) | v  0.199 mm/s |
    3.42/6.00 mm | t   32.40 s`` (measured/set-point and limit), or, narrower than that, the compact
    ``milling    Fv +2.01/+2.00 Ff -10.03/-10.00 N v 0.199 mm/s 3.42/6.00 mm t 32.4 s`` (no limits);
    cut to ``width`` − 1 characters either way (a line that wraps cannot be redrawn in place)."""
    state = s.state if s.fault_code is None else f"FAULT {s.fault_code}"
    full = (
        f"{state:<11} Fv {_force(s.vertical_n)}/{limits.vertical_setpoint_n:+.2f} N "
        f"(min {limits.vertical_limit_n:+.1f}) | "
        f"Ff {_force(s.feed_n)}/{limits.feed_setpoint_n:+.2f} N (max |{limits.feed_limit_n:.1f}|) | "
        f"v {s.feed_velocity_mm_s:6.3f} mm/s | {s.milled_mm:5.2f}/{limits.path_mm:.2f} mm | t {s.t_s:7.2f} s"
    )
    if len(full) < width:
        return full
    compact = (
        f"{state:<10} Fv {_force(s.vertical_n).strip()}/{limits.vertical_setpoint_n:+.2f} "
        f"Ff {_force(s.feed_n).strip()}/{limits.feed_setpoint_n:+.2f} N v {s.feed_velocity_mm_s:.3f} mm/s "
        f"{s.milled_mm:.2f}/{limits.path_mm:.2f} mm t {s.t_s:.1f} s"
    )
    return compact[: max(0, width - 1)]


class FeedVelocity:
    """The measured feed velocity (mm/s): path position change over ``FEED_VELOCITY_WINDOW_S``."""

    def __init__(self, window_s: float = FEED_VELOCITY_WINDOW_S) -> None:
        self.window_s = window_s
        self._points: deque[tuple[float, float]] = deque()

    def update(self, t_s: float, s_mm: float | None) -> float:
        """Add the path position at ``t_s`` (None: unknown, the history is dropped); the velocity."""
        if s_mm is None or not math.isfinite(s_mm):
            self._points.clear()
            return math.nan
        points = self._points
        points.append((t_s, s_mm))
        while len(points) > 2 and t_s - points[1][0] >= self.window_s:
            points.popleft()
        t0, s0 = points[0]
        return (s_mm - s0) / (t_s - t0) if t_s > t0 else 0.0


@dataclass(frozen=True, slots=True)
class SafeStopReport:
    """How a stop after a fault went, in device time from the fault (s; None: not seen in time)."""

    fault_code: str
    fault_t_s: float
    """When the fault latched (device time): tells one fault's report from the next one's."""
    feed_stopped_after_s: float | None
    spindle_disabled_after_s: float | None
    spindle_stopped_after_s: float | None

    @property
    def confirmed(self) -> bool:
        return None not in (
            self.feed_stopped_after_s,
            self.spindle_disabled_after_s,
            self.spindle_stopped_after_s,
        )

    def values(self) -> dict[str, object]:
        """The log event's values."""
        return {
            "code": self.fault_code,
            "confirmed": self.confirmed,
            "feed_stopped": self.feed_stopped_after_s is not None,
            "spindle_disabled": self.spindle_disabled_after_s is not None,
            "spindle_stopped": self.spindle_stopped_after_s is not None,
            "feed_stopped_after_s": self.feed_stopped_after_s,
            "spindle_disabled_after_s": self.spindle_disabled_after_s,
            "spindle_stopped_after_s": self.spindle_stopped_after_s,
        }

    def text(self) -> str:
        def after(value: float | None) -> str:
            return "NOT CONFIRMED" if value is None else f"after {value:.2f} s"

        return (
            f"feed stopped {after(self.feed_stopped_after_s)}, spindle disabled "
            f"{after(self.spindle_disabled_after_s)}, spindle stopped {after(self.spindle_stopped_after_s)}"
        )


class SafeStopCheck:
    """Watches the measured feed velocity and the cutter box's status after a fault at ``fault_t_s``;
    ``update`` returns the report once every condition was seen, or at ``SAFE_STOP_TIMEOUT_S``."""

    def __init__(self, fault_code: str, fault_t_s: float, spindle_stopped_rpm: float) -> None:
        self.fault_code = fault_code
        self.fault_t_s = fault_t_s
        self.spindle_stopped_rpm = spindle_stopped_rpm
        self._feed: float | None = None
        self._disabled: float | None = None
        self._stopped: float | None = None
        self.report: SafeStopReport | None = None

    def update(
        self, t_s: float, feed_velocity_mm_s: float, spindle_enabled: bool | None, spindle_rpm: float
    ) -> SafeStopReport | None:
        """``spindle_enabled`` None: no cutter status this tick. Returns the report the first time it is
        complete (every later call returns None)."""
        if self.report is not None:
            return None
        after = t_s - self.fault_t_s
        if self._feed is None and abs(feed_velocity_mm_s) <= FEED_STOPPED_MM_S:
            self._feed = after
        if self._disabled is None and spindle_enabled is False:
            self._disabled = after
        if self._stopped is None and spindle_enabled is not None and spindle_rpm < self.spindle_stopped_rpm:
            self._stopped = after
        done = None not in (self._feed, self._disabled, self._stopped)
        if done or after >= SAFE_STOP_TIMEOUT_S:
            self.report = SafeStopReport(
                self.fault_code, self.fault_t_s, self._feed, self._disabled, self._stopped
            )
            return self.report
        return None
