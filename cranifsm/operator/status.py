"""The guided procedure's live status: a snapshot per tick, its one-line rendering, the measured feed
velocity, and the check that a stop after a fault really stopped the feed and the spindle.

All pure: times are arguments, nothing reads a clock or a device. ``StatusFeed`` and ``StatusView``
carry the status view to another process under ``--realtime`` (the end of this module).
"""

from __future__ import annotations

import json
import math
import shutil
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TextIO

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
    """The sheath's contact as the controller holds it (the reading less the cut's vertical component)."""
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


# --------------------------------------------------------------------------------------------------
# The status view off the loop's interpreter (``--realtime``): the loop hands a snapshot to the
# recording process (``recording.process``, the same bounded pipe as the ticks) at the view's rate;
# that process renders and draws it.

STATUS_VIEW = "cranifsm.operator.status:StatusView"
"""The view ``Run(status_view=...)`` names for the recording process."""

STATUS_VIEW_PERIOD_S = 0.1
"""How often the loop hands the status view a snapshot (loop time): 10 lines a second is what an
operator can read; a new fault goes at once."""

_SNAPSHOT_FIELDS = tuple(Snapshot.__dataclass_fields__)
_LIMIT_FIELDS = tuple(Limits.__dataclass_fields__)


def encode_view(s: Snapshot, limits: Limits) -> bytes:
    """A status view frame's payload: the snapshot and the limits it is shown against (JSON)."""
    values = [getattr(s, name) for name in _SNAPSHOT_FIELDS]
    bounds = [getattr(limits, name) for name in _LIMIT_FIELDS]
    return json.dumps([values, bounds], allow_nan=True).encode()


def decode_view(payload: bytes) -> tuple[Snapshot, Limits]:
    """The inverse of ``encode_view``. Raises ``ValueError`` for a payload it did not write."""
    try:
        values, bounds = json.loads(payload)
        return Snapshot(*values), Limits(*bounds)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"not a status view frame: {exc}") from None


class StatusFeed:
    """The loop's side: ``offer`` each tick's snapshot; one goes to ``send`` every
    ``STATUS_VIEW_PERIOD_S`` of loop time, and at once when the fault changes. ``send`` must never
    block: it returns False when its queue is full (the snapshot is dropped and counted)."""

    def __init__(self, limits: Limits, send: Callable[[bytes], bool], period_s: float = STATUS_VIEW_PERIOD_S):
        self.limits = limits
        self._send = send
        self.period_s = period_s
        self.sent = 0
        self.dropped = 0
        self._next_s = -math.inf
        self._fault: str | None = None

    def offer(self, s: Snapshot) -> None:
        if s.t_s < self._next_s and s.fault_code == self._fault:
            return
        self._next_s = s.t_s + self.period_s
        self._fault = s.fault_code
        if self._send(encode_view(s, self.limits)):
            self.sent += 1
        else:
            self.dropped += 1


class StatusView:
    """The drawing side (the recording process): each frame's line, redrawn in place on a terminal
    (``CLEAR_LINE``), or one line per ``PLAIN_PERIOD_S`` on anything else (a log file, a pipe)."""

    PLAIN_PERIOD_S = 1.0
    CLEAR_LINE = "\r\x1b[2K"

    def __init__(self, out: TextIO, clock: Callable[[], float]) -> None:
        self._out = out
        self._clock = clock
        self._interactive = out.isatty()
        self._plain_at = -math.inf
        self.drawn = 0
        self.bad_frames = 0

    def show(self, payload: bytes) -> None:
        try:
            snapshot, limits = decode_view(payload)
        except ValueError:
            self.bad_frames += 1
            return
        width = shutil.get_terminal_size((100, 24)).columns
        line = format_status(snapshot, limits, width)
        if self._interactive:
            self._out.write(self.CLEAR_LINE + line)
        elif self._clock() - self._plain_at >= self.PLAIN_PERIOD_S or snapshot.fault_code is not None:
            self._plain_at = self._clock()
            self._out.write(line + "\n")
        else:
            return
        self._out.flush()
        self.drawn += 1

    def end(self) -> None:
        """Move below the status line (the run's end)."""
        if self._interactive and self.drawn:
            self._out.write("\n")
            self._out.flush()
