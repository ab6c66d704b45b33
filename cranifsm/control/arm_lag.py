"""The arm's velocity lag, measured while it moves: commanded against measured joint velocities.

The feed loop's phase margin depends on how fast the arm follows a feed command
(``cranifsm.control.feed_physics``: the feed loop's lags). A hardware profile states a nominal time
constant, but arms of one model differ and a payload, a controller setting or a worn joint changes it
(0.01–0.05 s for UR, Franka and KUKA arms against the profiles' 0.02 s). So it is measured on the arm at
hand: while positioning moves it (a trapezoidal move of tens of mm/s, every joint accelerating and
decelerating), each new pair of the command sent and the joint velocities measured a tick later is
fitted to the first-order lag the loop is modelled with,

    q̇(k) − q̇(k−1) = α · (q̇_cmd(k−1−d) − q̇(k−1)),    τ = −T / ln(1 − α),

pooled over the joints, by least squares for each candidate pipeline delay d = 0…``MAX_DELAY_TICKS``
ticks; the d with the least residual is taken (a command path with more latency than the lag model fits
worse at the wrong d). T is the measured tick. The fit is used only with enough excitation
(``MIN_EXCITATION_RAD2_S2``) and an α in (0, 1); otherwise there is no estimate and the controller
falls back on the profile's nominal lag.

Pure arithmetic on what it is given; no clock, no I/O.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

MAX_DELAY_TICKS = 3
"""The longest command pipeline fitted (ticks beyond the one in which the arm starts to follow)."""

MIN_EXCITATION_RAD2_S2 = 1.0e-4
"""Σ (q̇_cmd − q̇)² over the fit, (rad/s)², below which there is no estimate: a positioning move of
20 mm/s accelerating at 50 mm/s² gives ~1e−2 on the simulated arm; an arm that barely moved, or an arm
at rest, says nothing about its lag."""

MIN_TIME_CONSTANT_S = 0.001
MAX_TIME_CONSTANT_S = 0.5
"""An estimate is clipped to this range (a lag beyond 0.5 s is no velocity-controlled arm)."""


@dataclass(frozen=True, slots=True)
class ArmLag:
    """The fitted lag: ``time_constant_s`` τ and ``delay_ticks`` d of the command pipeline."""

    time_constant_s: float
    delay_ticks: int


class ArmLagEstimator:
    """Least-squares fit of the first-order joint-velocity lag (module docstring)."""

    __slots__ = ("_commands", "_dt_sum_s", "_measured", "_n", "_sxx", "_sxy", "_syy", "_t_s")

    def __init__(self) -> None:
        self._commands: deque[tuple[float, ...]] = deque(maxlen=MAX_DELAY_TICKS + 1)
        self._measured: tuple[float, ...] | None = None
        self._t_s: float | None = None
        self._sxx = [0.0] * (MAX_DELAY_TICKS + 1)
        self._sxy = [0.0] * (MAX_DELAY_TICKS + 1)
        self._syy = 0.0
        self._dt_sum_s = 0.0
        self._n = 0

    def update(self, t_s: float, commanded_rad_s: Iterable[float], measured_rad_s: Iterable[float]) -> None:
        """One tick: the joint velocities ``measured_rad_s`` now, and the command ``commanded_rad_s``
        sent this tick (which the next ticks' measurements answer). Non-finite values skip the tick and
        restart the pairing."""
        command = tuple(float(c) for c in commanded_rad_s)
        measured = tuple(float(m) for m in measured_rad_s)
        if not (all(map(math.isfinite, command)) and all(map(math.isfinite, measured))) or len(
            command
        ) != len(measured):
            self._commands.clear()
            self._measured = None
            self._t_s = None
            return
        previous = self._measured
        if previous is not None and self._t_s is not None and len(self._commands) == self._commands.maxlen:
            self._n += 1
            self._dt_sum_s += t_s - self._t_s
            newest_first = list(reversed(self._commands))  # [0]: sent at k−1
            for m, p in zip(measured, previous, strict=True):
                self._syy += (m - p) * (m - p)
            for d in range(MAX_DELAY_TICKS + 1):
                cmd = newest_first[d]
                for c, m, p in zip(cmd, measured, previous, strict=True):
                    x = c - p
                    self._sxx[d] += x * x
                    self._sxy[d] += x * (m - p)
        self._commands.append(command)
        self._measured = measured
        self._t_s = t_s

    def estimate(self) -> ArmLag | None:
        """The best-fitting (τ, d), or None without enough excitation or a plausible α."""
        if self._n == 0:
            return None
        best: tuple[float, int, float] | None = None
        for d in range(MAX_DELAY_TICKS + 1):
            sxx, sxy = self._sxx[d], self._sxy[d]
            if sxx < MIN_EXCITATION_RAD2_S2:
                continue
            alpha = sxy / sxx
            residual = self._syy - sxy * alpha
            if 0.0 < alpha < 1.0 and (best is None or residual < best[2]):
                best = (alpha, d, residual)
        if best is None:
            return None
        alpha, d, _ = best
        period_s = self._dt_sum_s / self._n
        tau_s = -period_s / math.log(1.0 - alpha)
        return ArmLag(min(max(tau_s, MIN_TIME_CONSTANT_S), MAX_TIME_CONSTANT_S), d)
