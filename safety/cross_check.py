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
from safety.windows import AxisWindows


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
        self._least_window_n = self.tolerances.least_window_n
        self._least_step_n = self.tolerances.least_step_n
        self._step_window_s = k * accuracy.sample_period_s
        self._feed = AxisWindows(n, k, lat)
        self._vertical = AxisWindows(n, k, lat)
        self._axes = (("feed", self._feed), ("vertical", self._vertical))
        self._step_samples = k
        self._step_pairs = k + n
        """Pairs fed as qualified that fill both step windows."""
        self._pairs = 0
        """Pairs fed since the last clear (0: the windows are empty)."""
        self._qualified_at = 0
        """``_pairs`` when the channel qualified (the step windows count from the next pair)."""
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
        pairs = self._pairs = self._pairs + 1
        feed, vertical = self._feed, self._vertical
        if channel is not ArmChannel.QUALIFIED:
            if channel is ArmChannel.WAITING:
                self.channel = ArmChannel.QUALIFYING
            feed.add_qualifying(ft_feed_n, ft_feed_n - arm_feed_n, arm_feed_n)
            vertical.add_qualifying(ft_vertical_n, ft_vertical_n - arm_vertical_n, arm_vertical_n)
            if pairs >= self._window_samples:
                self._qualify()
            return None
        # Qualified: the squares and the F/T's own mean judge only the qualifying window (a channel
        # qualifies again only after a restart, which clears them).
        feed.add_qualified(ft_feed_n - arm_feed_n, arm_feed_n)
        vertical.add_qualified(ft_vertical_n - arm_vertical_n, arm_vertical_n)
        n = self._window_samples
        if pairs < n:
            return None  # check 1's window is not full (both axes are fed and cleared together)
        # Check 1, then check 1b, each feed before vertical. Within the least tolerance at range 0 a
        # difference is within it at any range (``Tolerances``): the range is not scanned.
        feed_mean, vertical_mean = feed.d_sum / n, vertical.d_sum / n
        least = self._least_window_n
        if abs(feed_mean) > least or abs(vertical_mean) > least:
            for (axis, windows), mean in zip(self._axes, (feed_mean, vertical_mean), strict=True):
                if abs(mean) <= least:
                    continue
                tolerance = self.tolerances.window_n(windows.window_arm_range_n())
                if abs(mean) > tolerance:
                    self.found = Disagreement(axis, mean, tolerance, self.accuracy.window_s)
                    return self.found
        if pairs - self._qualified_at < self._step_pairs:
            return None  # the step windows are not full
        # The short window's mean less the baseline's, both full (k and N differences).
        k = self._step_samples
        feed_step = feed.short_sum / k - feed.base_sum / n
        vertical_step = vertical.short_sum / k - vertical.base_sum / n
        least = self._least_step_n
        if abs(feed_step) > least or abs(vertical_step) > least:
            for (axis, windows), step_n in zip(self._axes, (feed_step, vertical_step), strict=True):
                if abs(step_n) <= least:
                    continue
                step_tolerance = self.tolerances.step_n(windows.step_arm_range_n())
                if abs(step_n) > step_tolerance:
                    self.found = Disagreement(axis, step_n, step_tolerance, self._step_window_s, step=True)
                    return self.found
        return None

    def _qualify(self) -> None:
        acc = self.accuracy
        axes = self._axes
        if any(abs(windows.ft_mean_n) > FT_FREE_AIR_N for _, windows in axes):
            self._clear()  # the F/T does not read free air: no verdict on the arm from this window
            return
        spread_limit = SPREAD_FACTOR * acc.sample_std_n
        for axis, windows in axes:
            mean_n, std_n = windows.mean_n, windows.std_n
            if abs(mean_n) > acc.qualification_n:
                self._disqualify(
                    f"{axis} estimate {-mean_n:+.2f} N in free air (bias beyond {acc.qualification_n:.2f} N)"
                )
                return
            if std_n > spread_limit:
                self._disqualify(f"{axis} estimate noise {std_n:.2f} N (above {spread_limit:.2f} N)")
                return
        self.channel = ArmChannel.QUALIFIED
        self._qualified_at = self._pairs
        self._feed.qualified()
        self._vertical.qualified()

    def _disqualify(self, why: str) -> None:
        self.channel = ArmChannel.DISQUALIFIED
        self.note = f"the arm's force estimate is not used: {why}"
        self._clear()

    def _restart(self, channel: ArmChannel) -> None:
        self.channel = channel
        self._clear()

    def _clear(self) -> None:
        if not self._pairs:
            return  # nothing fed since the last clear (the untared ticks: every one restarts)
        self._feed.clear()
        self._vertical.clear()
        self._pairs = self._qualified_at = 0
