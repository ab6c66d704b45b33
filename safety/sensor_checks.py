"""The force sensor's own checks, for the safety monitor: the sample's validity (non-finite or
overrange: ``sensor_invalid``), the force limits on the sample and on the force predicted over the
stopping horizon (``safety.margins``), and a sensor that has stopped delivering (``sensor_stale``: no
new sample for longer than the staleness bound (``safety.stale``), or the same sample repeated
``frozen_samples`` times).

Pure logic, time passed in; the state it keeps is the stopping margin's history and the frozen
sample's repeat count.
"""

from __future__ import annotations

import math

from safety import limits
from safety.codes import FaultCode
from safety.margins import Horizons, StoppingMargin
from safety.monitor_config import MonitorConfig
from safety.monitor_inputs import MonitorInputs
from safety.stale import is_stale
from safety.verdict import Trip


class SensorCheck:
    """The force sample's checks of one run (``check``: every tick)."""

    def __init__(
        self, config: MonitorConfig, frozen_samples: int, horizons: Horizons, stale_limit_s: float
    ) -> None:
        self.config = config
        self.stale_limit_s = stale_limit_s
        self.frozen_samples = frozen_samples
        self.horizons = horizons
        self._margin = StoppingMargin(horizons, config.sensor_period_s)
        self._last_values: tuple[float, ...] = ()
        self._repeats = 0

    def check(self, i: MonitorInputs, found: list[Trip]) -> None:
        """Append to ``found`` what this tick's force sample shows, in a fixed order."""
        c = self.config
        values = i.sample_values
        finite = all(map(math.isfinite, values))
        if not finite or i.sample_overrange:
            what = "overrange" if i.sample_overrange else "non-finite"
            found.append(Trip(FaultCode.SENSOR_INVALID, f"force sample is {what}"))
        elif i.forces_tared:
            if not (math.isfinite(i.feed_force_n) and math.isfinite(i.vertical_force_n)):
                found.append(Trip(FaultCode.SENSOR_INVALID, "tared force is non-finite"))
            if abs(i.feed_force_n) > c.feed_force_limit_n:
                found.append(
                    Trip(
                        FaultCode.FEED_FORCE_LIMIT,
                        f"|feed force| {abs(i.feed_force_n):.2f} N > {c.feed_force_limit_n} N",
                        {"feed_force_n": i.feed_force_n},
                    )
                )
            # The limit is the dura's: it holds for the sheath's contact, which the sensor reads plus the
            # cut's vertical component (at most cut_vertical_fraction_max·|feed| up; limits.py).
            # A burr at rest has no cut component (limits.SPINDLE_TURNING_RPM); an unknown speed (NaN)
            # counts as turning.
            turning = not i.spindle_speed_rpm <= limits.SPINDLE_TURNING_RPM
            floor_n = limits.contact_floor_n(
                i.vertical_force_n,
                i.feed_force_n if turning else 0.0,
                c.cut_vertical_fraction_max,
                c.feed_force_limit_n,
            )
            # A floor below the limit only through the cut's margin, while the feed force itself is
            # over its limit and the vertical reading within its own: the feed is the cause, and its
            # reaction (stop the feed, back off) takes the cut's vertical component away with the cut,
            # so the feed's code is the one latched (the prediction follows the same rule).
            margin_only = i.vertical_force_n >= c.vertical_force_limit_n and abs(i.feed_force_n) > (
                c.feed_force_limit_n
            )
            if floor_n < c.vertical_force_limit_n and not margin_only:
                found.append(
                    Trip(
                        FaultCode.VERTICAL_FORCE_LIMIT,
                        f"vertical force {i.vertical_force_n:.2f} N (sheath contact ≥ {floor_n:.2f} N at "
                        f"|feed| {abs(i.feed_force_n):.2f} N) < {c.vertical_force_limit_n} N",
                        {"vertical_force_n": i.vertical_force_n, "contact_floor_n": floor_n},
                    )
                )
            self._predicted(i, found, floor_n, margin_only)
        else:
            self._margin.reset()
        if is_stale(i.sample_age_s, self.stale_limit_s, bool(values)):
            found.append(
                Trip(
                    FaultCode.SENSOR_STALE,
                    f"no new force sample for {i.sample_age_s * 1000:.1f} ms "
                    f"(limit {self.stale_limit_s * 1000:.1f} ms)",
                    {"sample_age_s": i.sample_age_s},
                )
            )
        if i.sample_new and values:
            self._repeats = self._repeats + 1 if values == self._last_values else 0
            self._last_values = values
            if self._repeats >= self.frozen_samples:
                found.append(
                    Trip(
                        FaultCode.SENSOR_STALE,
                        f"force sample frozen: {self._repeats + 1} identical samples in a row",
                    )
                )

    def _predicted(self, i: MonitorInputs, found: list[Trip], floor_n: float, margin_only: bool) -> None:
        """The stopping margin (``safety.margins``): a force limit trips on the force predicted over the
        stopping horizon too, while the sample itself is still within it. The vertical prediction is of
        the sheath's contact floor ``floor_n`` (the quantity the vertical limit holds for); like the
        sampled floor it does not trip while ``margin_only`` (the feed itself is over its limit, so the
        floor's fall is the cut's margin growing with it: a −40 N feed spike moves the floor by up to
        0.3 × 30 N in one sample, which the clamped vertical rate extrapolates past the limit)."""
        c = self.config
        p = self._margin
        if i.sample_new:
            p.update(i.t_s, i.feed_force_n, floor_n)
        h = self.horizons
        if abs(i.feed_force_n) <= c.feed_force_limit_n and p.feed_magnitude_n > c.feed_force_limit_n:
            found.append(
                Trip(
                    FaultCode.FEED_FORCE_LIMIT,
                    f"|feed force| predicted {p.feed_magnitude_n:.2f} N > {c.feed_force_limit_n} N within "
                    f"{h.feed_s * 1000:.0f} ms (sample {i.feed_force_n:+.2f} N, rising "
                    f"{p.feed_magnitude_rate_n_s:.0f} N/s)",
                    {"feed_force_n": i.feed_force_n, "predicted_abs_feed_force_n": p.feed_magnitude_n},
                )
            )
        if (
            not margin_only
            and floor_n >= c.vertical_force_limit_n
            and p.vertical_n < c.vertical_force_limit_n
        ):
            found.append(
                Trip(
                    FaultCode.VERTICAL_FORCE_LIMIT,
                    f"sheath contact predicted ≥ {p.vertical_n:.2f} N < {c.vertical_force_limit_n} N within "
                    f"{h.vertical_s * 1000:.0f} ms (sample {i.vertical_force_n:+.2f} N, "
                    f"{p.vertical_rate_n_s:+.0f} N/s)",
                    {"vertical_force_n": i.vertical_force_n, "predicted_vertical_force_n": p.vertical_n},
                )
            )
