"""The F/T-against-arm cross-check's state (``ChannelCheck``): checks 1 and 1b of
``safety.plausibility``, whose docstring derives every tolerance; this module keeps the windows.

Pure logic: plain numbers in, a ``Disagreement`` out; no I/O, no clock reads.
"""

from __future__ import annotations

import math

from safety.plausibility import (
    FT_FREE_AIR_N,
    SPREAD_FACTOR,
    ArmChannel,
    ChannelAccuracy,
    Disagreement,
)
from safety.windows import SlidingRange, SlidingSum, StepSums


class _Axis:
    """One force axis's windows over the run's pairs (cleared together): the differences d over check
    1's window (with their squares while qualifying), the tared F/T values (only while qualifying:
    their mean judges whether the window is free air), the step check's two windows of d (fed once
    qualified) and the arm's estimates for both checks' ranges (``safety.windows``)."""

    __slots__ = ("arm", "diff", "ft", "steps")

    def __init__(self, n: int, k: int, latency_samples: int) -> None:
        self.diff = SlidingSum(n)
        self.ft = SlidingSum(n)
        self.steps = StepSums(k, n)
        # The longest span a range is taken over: the step check's k + N samples and the n_L before.
        self.arm = SlidingRange(k + n + latency_samples)

    def clear(self) -> None:
        self.diff.clear()
        self.ft.clear()
        self.steps.clear()
        self.arm.clear()


class ChannelCheck:
    """The F/T-against-arm cross-check (check 1 of the module): feed it every tick.

    Each new pair costs O(1) whatever the windows' lengths: running sums (the same floats, in the same
    order, as a window summed the same way from its start), running extremes of the arm's estimates,
    tolerances precomputed for the run (``Tolerances``), and the arm's range looked at only when a
    difference is beyond the least tolerance (``Tolerances``: the same decision).
    """

    def __init__(self, accuracy: ChannelAccuracy) -> None:
        self.accuracy = accuracy
        n, k, lat = accuracy.window_samples, accuracy.step_samples, accuracy.latency_samples
        self.tolerances = accuracy.tolerances()
        """This run's tolerances (``Tolerances``)."""
        self._window_samples = n
        self._window_span = n + lat
        """Check 1's range: the arm's estimates over its window and the n_L samples before it."""
        self._step_span = k + n + lat
        """Check 1b's range: over both its windows and the n_L samples before them."""
        self._least_window_n = self.tolerances.least_window_n
        self._least_step_n = self.tolerances.least_step_n
        self._step_window_s = k * accuracy.sample_period_s
        self._feed = _Axis(n, k, lat)
        self._vertical = _Axis(n, k, lat)
        self._qualified_at = 0
        """The arm stream's index of the first pair fed while qualified (the step check's start)."""
        self._empty = True
        self.channel = ArmChannel.WAITING
        self.note = ""
        """Why the arm's channel was disqualified ("" otherwise)."""
        self.found: Disagreement | None = None
        """The disagreement that condemned the F/T sensor (reported once; None before)."""

    def check(
        self,
        tared: bool,
        new_sample: bool,
        ft_feed_n: float,
        ft_vertical_n: float,
        arm_feed_n: float,
        arm_vertical_n: float,
    ) -> Disagreement | None:
        """One tick: the tared F/T forces and the arm's estimate (NaN: none), path frame."""
        channel = self.channel
        if channel is ArmChannel.DISQUALIFIED or self.found is not None:
            return None
        if not tared:
            self._restart(ArmChannel.WAITING)
            return None
        if not new_sample:
            return None
        isfinite = math.isfinite
        if not (
            isfinite(ft_feed_n)
            and isfinite(ft_vertical_n)
            and isfinite(arm_feed_n)
            and isfinite(arm_vertical_n)
        ):
            # No pair this sample: a missing estimate is the arm's business, a non-finite F/T sample
            # the monitor's (sensor_invalid). Stale pairs are not averaged across the gap.
            self._clear()
            return None
        self._empty = False
        feed, vertical = self._feed, self._vertical
        d_feed_n = ft_feed_n - arm_feed_n
        d_vertical_n = ft_vertical_n - arm_vertical_n
        feed.arm.push(arm_feed_n)
        vertical.arm.push(arm_vertical_n)
        if channel is not ArmChannel.QUALIFIED:
            if channel is ArmChannel.WAITING:
                self.channel = ArmChannel.QUALIFYING
            feed.diff.add(d_feed_n)
            vertical.diff.add(d_vertical_n)
            feed.ft.add(ft_feed_n)
            vertical.ft.add(ft_vertical_n)
            if feed.diff.full:
                self._qualify()
            return None
        # Qualified: the squares and the F/T's own mean judge only the qualifying window (a channel
        # qualifies again only after a restart, which clears them).
        feed.diff.add_sum_only(d_feed_n)
        vertical.diff.add_sum_only(d_vertical_n)
        feed.steps.add(d_feed_n)
        vertical.steps.add(d_vertical_n)
        if not feed.diff.full:
            return None
        n = self._window_samples
        least = self._least_window_n
        for axis, windows in (("feed", feed), ("vertical", vertical)):
            mean = windows.diff.sum / n
            if abs(mean) <= least:
                continue  # within T at any range: the arm's range need not be looked at
            tolerance = self.tolerances.window_n(windows.arm.range_of_last(self._window_span))
            if abs(mean) > tolerance:
                self.found = Disagreement(axis, mean, tolerance, self.accuracy.window_s)
                return self.found
        least = self._least_step_n
        for axis, windows in (("feed", feed), ("vertical", vertical)):
            steps = windows.steps
            if not steps.full:
                continue
            step_n = steps.step
            if abs(step_n) <= least:
                continue  # within T_step at any range (``Tolerances``)
            arm = windows.arm
            start = max(self._qualified_at, arm.count - self._step_span)
            step_tolerance = self.tolerances.step_n(arm.range_since(start))
            if abs(step_n) > step_tolerance:
                self.found = Disagreement(axis, step_n, step_tolerance, self._step_window_s, step=True)
                return self.found
        return None

    def _qualify(self) -> None:
        acc = self.accuracy
        axes = (("feed", self._feed), ("vertical", self._vertical))
        if any(abs(windows.ft.mean) > FT_FREE_AIR_N for _, windows in axes):
            self._clear()  # the F/T does not read free air: no verdict on the arm from this window
            return
        spread_limit = SPREAD_FACTOR * acc.sample_std_n
        for axis, windows in axes:
            window = windows.diff
            if abs(window.mean) > acc.qualification_n:
                self._disqualify(
                    f"{axis} estimate {-window.mean:+.2f} N in free air (bias beyond "
                    f"{acc.qualification_n:.2f} N)"
                )
                return
            if window.std > spread_limit:
                self._disqualify(f"{axis} estimate noise {window.std:.2f} N (above {spread_limit:.2f} N)")
                return
        self.channel = ArmChannel.QUALIFIED
        self._qualified_at = self._feed.arm.count

    def _disqualify(self, why: str) -> None:
        self.channel = ArmChannel.DISQUALIFIED
        self.note = f"the arm's force estimate is not used: {why}"
        self._clear()

    def _restart(self, channel: ArmChannel) -> None:
        self.channel = channel
        self._clear()

    def _clear(self) -> None:
        if self._empty:
            return  # nothing fed since the last clear (the untared ticks: every one restarts)
        self._feed.clear()
        self._vertical.clear()
        self._qualified_at = 0
        self._empty = True
