"""Collect force/torque samples over device time and describe the window (rate, gaps, validity)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cranifsm.operator.pacing import DeviceClock
from cranifsm.profiles import Channels
from drivers.errors import DriverError
from drivers.types import FloatArray, WrenchSample
from safety.overrun import DEFAULT_GAP_LIMIT_S
from safety.stale import stale_limit_s

TIMEOUT_PERIOD_FACTOR = 3.0
"""A window gives up after this many times the nominal time its samples should take (plus 1 s)."""
TIMEOUT_MARGIN_S = 1.0


@dataclass
class SampleWindow:
    """The new samples seen in a window (a repeated sequence number is no new sample), each with the
    device time it arrived at."""

    started_s: float
    samples: list[WrenchSample] = field(default_factory=list)
    arrivals_s: list[float] = field(default_factory=list)
    ended_s: float = 0.0
    read_errors: list[str] = field(default_factory=list)
    timed_out: bool = False

    @property
    def count(self) -> int:
        return len(self.samples)

    @property
    def rate_hz(self) -> float:
        """Mean arrival rate, from the first to the last new sample; NaN with fewer than two."""
        if self.count < 2 or self.arrivals_s[-1] <= self.arrivals_s[0]:
            return math.nan
        return (self.count - 1) / (self.arrivals_s[-1] - self.arrivals_s[0])

    @property
    def longest_gap_s(self) -> float:
        """The longest device time without a new sample: between two arrivals, from the window's start
        to the first, or from the last to the window's end."""
        edges = [self.started_s, *self.arrivals_s, self.ended_s]
        return max(b - a for a, b in itertools.pairwise(edges))

    def forces_n(self) -> FloatArray:
        """Shape (count, 3): Fx, Fy, Fz of every sample (N, untared, path frame)."""
        return np.array([(s.fx_n, s.fy_n, s.fz_n) for s in self.samples], dtype=float).reshape(-1, 3)

    @property
    def nonfinite(self) -> int:
        return sum(
            not all(math.isfinite(v) for v in (s.fx_n, s.fy_n, s.fz_n, s.tx_nm, s.ty_nm, s.tz_nm))
            for s in self.samples
        )

    @property
    def overrange(self) -> int:
        return sum(s.overrange for s in self.samples)


def collect(
    clock: DeviceClock,
    count: int,
    *,
    last_sequence: int = -1,
    every_tick: Callable[[], None] | None = None,
) -> tuple[SampleWindow, int]:
    """Tick until ``count`` new samples arrived (or a timeout: ``timed_out``); returns the window and
    the last sequence number seen, to chain windows. ``every_tick`` runs once per tick (e.g. commands
    that must be repeated every period). A sensor read error is recorded, not raised."""
    sensor = clock.hardware.force_sensor
    window = SampleWindow(started_s=clock.t_s)
    timeout_s = TIMEOUT_PERIOD_FACTOR * count / sensor.rate_hz + TIMEOUT_MARGIN_S
    while window.count < count:
        if clock.t_s - window.started_s > timeout_s:
            window.timed_out = True
            break
        try:
            sample = sensor.read()
        except DriverError as exc:
            window.read_errors.append(str(exc))
            sample = None
        if sample is not None and sample.sequence != last_sequence:
            last_sequence = sample.sequence
            window.samples.append(sample)
            window.arrivals_s.append(clock.t_s)
        if every_tick is not None:
            every_tick()
        if window.count < count:
            clock.tick()
    window.ended_s = clock.t_s
    return window, last_sequence


DEFAULT_SENSOR_LATENCY_S: float = Channels.model_fields["ft_latency_s"].default
"""The hardware profile's ``[channels] ft_latency_s`` default (``cranifsm.profiles.Channels``)."""


def staleness_limit_s(clock: DeviceClock, sensor_rate_hz: float, sensor_latency_s: float) -> float:
    """The longest gap between new samples the scripts accept: the safety monitor's staleness bound
    (``safety.stale``) under the tightest gap limit no profile tightens further, the highest feed
    set-point's (``safety.overrun.DEFAULT_GAP_LIMIT_S``: a procedure's own bound is this or longer
    unless its profile sets ``[limits] loop_gap_limit_ms``), at the clock's period. Raises
    ``StaleLimitError`` for a sensor too slow for it."""
    return stale_limit_s(DEFAULT_GAP_LIMIT_S, sensor_latency_s, clock.period_s, 1.0 / sensor_rate_hz)
