"""The safety monitor's settings: the named bounds its checks use and ``MonitorConfig``, which only
tightens the hard limits of ``safety.limits`` and rejects anything that would switch a check off.

Pure definitions; ``safety.monitor`` re-exports every public name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from safety import limits
from safety.frozen import frozen_samples_for
from safety.overrun import DEFAULT_GAP_LIMIT_S
from safety.plausibility import ChannelAccuracy
from safety.tracking import ARM_TRACKING_LIMIT_MM, ARM_TRACKING_PERSIST_S

_STATED = ChannelAccuracy()
FROZEN_SAMPLES = frozen_samples_for(
    _STATED.ft_noise_n, _STATED.ft_resolution_n, 1.0 / _STATED.sample_period_s
)
"""A new sample repeating the previous one (all six channels identical) this many times in a row, i.e.
FROZEN_SAMPLES + 1 identical samples, is a frozen sensor: 540 at 200 Hz (2.7 s) for the stated
0.02 N noise on a 1/16 N grid. Derived in ``safety.frozen`` so that a live sensor half as noisy as
stated (0.01 N), at rest with its channels anywhere on the grid, reads as frozen less than once in
10⁴ runs (the former 271 came from squaring the chance of a run and did for about one run in a
hundred). ``MonitorConfig.frozen_samples`` None derives it from the config's own stated accuracy and
sample period."""


OVERRUN_PERIODS = 1.0
"""A tick that finishes later than this many periods after its deadline left the arm without a command
for a whole period (it held by itself): the tracking supervision restarts. Whether the gap is a fault
is ``MonitorConfig.loop_gap_limit_s`` (``safety.overrun``)."""

DEFAULT_ARM_TIME_CONSTANT_S = 0.02
"""The arm's nominal joint-velocity lag, for tracking supervision (``safety.tracking``: the healthy
band around it)."""


@dataclass(frozen=True, slots=True)
class MonitorConfig:
    feed_force_limit_n: float = limits.FEED_FORCE_LIMIT_N
    vertical_force_limit_n: float = limits.VERTICAL_FORCE_LIMIT_N
    vertical_travel_limit_mm: float = limits.VERTICAL_TRAVEL_LIMIT_MM
    vertical_descent_limit_mm: float = limits.VERTICAL_DESCENT_LIMIT_MM
    cut_vertical_fraction_max: float = limits.CUT_VERTICAL_FRACTION_MAX
    """The bound on the cut's vertical component per N of |feed force| (``limits.
    CUT_VERTICAL_FRACTION_MAX``): the vertical force limit holds for the sheath's contact floor
    ``vertical − this·|feed|``. Larger is tighter; below the hard bound it loosens and is rejected."""
    sensor_period_s: float = 0.005
    loop_period_s: float = 0.005
    spindle_at_speed_fraction: float = 0.95
    arm_time_constant_s: float = DEFAULT_ARM_TIME_CONSTANT_S
    arm_tracking_limit_mm: float = ARM_TRACKING_LIMIT_MM
    arm_tracking_persist_s: float = ARM_TRACKING_PERSIST_S
    frozen_samples: int | None = None
    """Repeats that make the sensor frozen; None: derived from ``channel_accuracy``'s stated F/T noise
    and resolution at ``sensor_period_s`` (``safety.frozen``)."""
    channel_accuracy: ChannelAccuracy = field(default_factory=ChannelAccuracy)
    """The F/T sensor's and the arm estimate's stated accuracies, for the cross-check."""
    surface_rise_mm: float = 0.5
    """How far the lower surface may rise above the entry's along the path (the profile's
    ``surface_range_mm`` high end), for the kinematic dura floor."""
    loop_gap_limit_s: float = DEFAULT_GAP_LIMIT_S
    """The longest gap between two commands that is not a ``loop_overrun`` (``safety.overrun``: from the
    feed force's margin, the feed-velocity limit and the bone's stiffness). Longer than a period."""

    def __post_init__(self) -> None:
        # Loosening first (an infinite limit loosens), then what comparisons cannot see (NaN).
        if self.feed_force_limit_n > limits.FEED_FORCE_LIMIT_N:
            raise ValueError(
                f"feed force limit {self.feed_force_limit_n} N loosens {limits.FEED_FORCE_LIMIT_N} N"
            )
        if self.vertical_force_limit_n < limits.VERTICAL_FORCE_LIMIT_N:
            raise ValueError(
                f"vertical force limit {self.vertical_force_limit_n} N loosens "
                f"{limits.VERTICAL_FORCE_LIMIT_N} N"
            )
        if self.vertical_travel_limit_mm > limits.VERTICAL_TRAVEL_LIMIT_MM:
            raise ValueError("vertical travel limit loosens the hard limit")
        if not self.cut_vertical_fraction_max >= limits.CUT_VERTICAL_FRACTION_MAX:  # NaN: rejected too
            raise ValueError(
                f"cut vertical fraction bound {self.cut_vertical_fraction_max} loosens "
                f"{limits.CUT_VERTICAL_FRACTION_MAX}"
            )
        if self.vertical_descent_limit_mm > limits.VERTICAL_DESCENT_LIMIT_MM:
            raise ValueError("vertical descent limit loosens the hard limit")
        for name in (
            "feed_force_limit_n",
            "vertical_force_limit_n",
            "vertical_travel_limit_mm",
            "vertical_descent_limit_mm",
            "cut_vertical_fraction_max",
            "sensor_period_s",
            "loop_period_s",
            "spindle_at_speed_fraction",
            "arm_time_constant_s",
            "arm_tracking_limit_mm",
            "arm_tracking_persist_s",
            "surface_rise_mm",
            "loop_gap_limit_s",
        ):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        for name in (
            "feed_force_limit_n",
            "vertical_travel_limit_mm",
            "sensor_period_s",
            "loop_period_s",
            "arm_time_constant_s",
            "arm_tracking_limit_mm",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be positive")
        if not self.loop_gap_limit_s > self.loop_period_s:
            raise ValueError("loop_gap_limit_s must be longer than the loop period (every tick would trip)")
        if not self.arm_tracking_persist_s >= 0.0:
            raise ValueError("arm_tracking_persist_s must be ≥ 0")
        if not self.surface_rise_mm >= 0.0:
            raise ValueError("surface_rise_mm must be ≥ 0")
        if not 0.0 < self.spindle_at_speed_fraction <= 1.0:
            raise ValueError("spindle_at_speed_fraction must be in (0, 1]")
        if not self.vertical_force_limit_n < 0.0:
            raise ValueError("vertical_force_limit_n must be negative")
        # None (derived) or an integer ≥ 1: no value switches the frozen-sensor check off.
        if self.frozen_samples is None:
            return
        if isinstance(self.frozen_samples, bool) or not isinstance(self.frozen_samples, int):
            raise ValueError(f"frozen_samples must be an integer, got {self.frozen_samples!r}")
        if self.frozen_samples < 1:
            raise ValueError(f"frozen_samples must be at least 1, got {self.frozen_samples}")
