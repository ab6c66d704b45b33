"""The PID baseline of the paper's experiments, with its Table II gains (Kp 0.8, Ki 0.3, Kd 0.2).

The paper gives no units for its gains, so this PID acts on the *relative* force error

    ê = (F_desired − F_measured) / |F_desired|                 (dimensionless)

and its output is a velocity, scaled by a profile-given ``output_scale_mm_s``:

    out = scale · (Kp · ê + Ki · ∫ê dt + Kd · dê/dt),   clamped to [output_min_mm_s, output_max_mm_s].

Kp is dimensionless, Ki in 1/s and Kd in s (our reading of Table II). Details:

* Derivative on the measurement: dê/dt is taken as −(dF̃/dt) / |F_desired|, with F̃ the measured force
  through a first-order low-pass of time constant ``derivative_filter_time_constant_s`` (default 0.05 s).
  The sensor resolves 1/16 N; unfiltered, one quantisation step in one 5 ms tick would be a 12.5 N/s
  spike. Differentiating the measurement rather than the error also means a set-point change gives no
  derivative kick. The first update after :meth:`Pid.reset` starts the filter at that measurement, so it
  has no derivative term either.
* Integral: rectangle rule, ∫ê dt += ê · dt with dt the time since the previous update (none at the
  first update). The integral *term* Ki ∫ê dt is stored, so changing the gains (as a fuzzy PID does every
  tick, eq. 15) never makes the output jump. Anti-windup is twofold: the term is clamped to
  ±``integral_limit`` (in units of the output scale), and it is integrated only as far as puts the output
  on its limit, never beyond (conditional integration): while saturated it holds, and the output leaves
  the limit as soon as the error reverses.

Worked example, the vertical loop. The output is the cutter's velocity along its own axis in mm/s,
positive *up* (away from the brain): a positive error, too little vertical force, raises the cutter so
that the J-shaped sheath presses harder against the skull's lower surface. With F_vertical,d = 2.0 N,
scale 1.0 mm/s, limits ±2.0 mm/s::

    pid = Pid(output_scale_mm_s=1.0, output_min_mm_s=-2.0, output_max_mm_s=2.0)
    pid.update(0.000, 2.0, 1.5)   # ê = (2.0 − 1.5)/2.0 = 0.25 → 1.0 · 0.8 · 0.25 = 0.2 mm/s up
    pid.update(0.005, 2.0, 1.5)   # + 0.3 · 0.25 · 0.005 = 0.000375 → 0.200375 mm/s (no change, no D)
    pid.update(0.010, 2.0, 2.5)   # pressed too hard: ê = −0.25, the cutter goes down

Worked example, the feed loop. The output is a correction added to the reference feed velocity,
v_feed = V_ref + out. The feed force is negative (the bone pushes against the feed), so pass magnitudes:
``desired_n`` = |F_feed,d| and ``measured_n`` = −F_feed (equal to |F_feed| while cutting; prefer the
sign flip to ``abs()``, which would rectify the sensor noise around zero before contact). Then too much
feed force gives a negative error and slows the feed. With V_ref = 0.1 mm/s, |F_feed,d| = 5.0 N,
scale = V_ref and limits [−V_ref, +V_ref] (the feed never reverses and never exceeds 2 V_ref)::

    feed = Pid(output_scale_mm_s=0.1, output_min_mm_s=-0.1, output_max_mm_s=0.1)
    v_feed = 0.1 + feed.update(t_s, 5.0, -(-6.0))   # ê = (5 − 6)/5 = −0.2 → 0.1 − 0.016 = 0.084 mm/s

Pure: time is an argument, no clock reads, no I/O; per update a handful of float operations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

KP_TABLE_II = 0.8
"""Proportional gain, paper Table II (on the relative error: dimensionless)."""

KI_TABLE_II_PER_S = 0.3
"""Integral gain, paper Table II, read as 1/s (multiplies ∫ê dt, in s)."""

KD_TABLE_II_S = 0.2
"""Derivative gain, paper Table II, read as s (multiplies dê/dt, in 1/s)."""

DERIVATIVE_FILTER_TIME_CONSTANT_S = 0.05
"""Low-pass on the measurement before differentiation: 10 ticks at 200 Hz, so a 1/16 N quantisation step
moves the derivative by at most 1/16 N per 0.05 s = 1.25 N/s instead of 12.5 N/s, while the loop's
intended dynamics (the cutting force settles in about 0.15 s, sheath contact in tenths of a second) pass."""

DEFAULT_INTEGRAL_LIMIT = 1.0
"""|Ki ∫ê dt| never exceeds this: the integral alone may command at most one output scale (the output
the proportional term gives at ê = 1/Kp)."""


@dataclass(frozen=True, slots=True)
class PidGains:
    """PID gains on the relative force error: ``kp`` dimensionless, ``ki_per_s`` in 1/s, ``kd_s`` in s.
    Defaults are the paper's Table II. All must be finite and non-negative."""

    kp: float = KP_TABLE_II
    ki_per_s: float = KI_TABLE_II_PER_S
    kd_s: float = KD_TABLE_II_S

    def __post_init__(self) -> None:
        for name in ("kp", "ki_per_s", "kd_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"PID gain {name} must be finite and non-negative, got {value!r}")


class Pid:
    """A PID on the relative force error, with a filtered derivative on the measurement and anti-windup.

    ``update(t_s, desired_n, measured_n)`` returns the output in mm/s, within
    [``output_min_mm_s``, ``output_max_mm_s``]. ``desired_n`` must be non-zero (the error is relative to
    it); non-finite inputs and a time that does not advance raise ``ValueError`` and leave the state as
    it was. See the module docstring for the law, the sign conventions of the two loops and examples.
    """

    __slots__ = (
        "_filter_time_constant_s",
        "_filtered_n",
        "_gains",
        "_integral",
        "_integral_limit",
        "_last_t_s",
        "_output_max_mm_s",
        "_output_min_mm_s",
        "_output_scale_mm_s",
        "_saturated",
    )

    def __init__(
        self,
        *,
        output_scale_mm_s: float,
        output_min_mm_s: float,
        output_max_mm_s: float,
        gains: PidGains | None = None,
        integral_limit: float = DEFAULT_INTEGRAL_LIMIT,
        derivative_filter_time_constant_s: float = DERIVATIVE_FILTER_TIME_CONSTANT_S,
    ) -> None:
        if not (math.isfinite(output_scale_mm_s) and output_scale_mm_s > 0.0):
            raise ValueError(f"output_scale_mm_s must be positive and finite, got {output_scale_mm_s!r}")
        if not (math.isfinite(output_min_mm_s) and math.isfinite(output_max_mm_s)):
            raise ValueError("output limits must be finite")
        if not output_min_mm_s < output_max_mm_s:
            raise ValueError(
                f"output_min_mm_s {output_min_mm_s} must be below output_max_mm_s {output_max_mm_s}"
            )
        if not (math.isfinite(integral_limit) and integral_limit >= 0.0):
            raise ValueError(f"integral_limit must be finite and non-negative, got {integral_limit!r}")
        if not (
            math.isfinite(derivative_filter_time_constant_s) and derivative_filter_time_constant_s >= 0.0
        ):
            raise ValueError("derivative_filter_time_constant_s must be finite and non-negative")
        self._gains = PidGains() if gains is None else gains
        self._output_scale_mm_s = float(output_scale_mm_s)
        self._output_min_mm_s = float(output_min_mm_s)
        self._output_max_mm_s = float(output_max_mm_s)
        self._integral_limit = float(integral_limit)
        self._filter_time_constant_s = float(derivative_filter_time_constant_s)
        self._integral = 0.0
        self._filtered_n = 0.0
        self._last_t_s: float | None = None
        self._saturated = False

    @property
    def gains(self) -> PidGains:
        return self._gains

    @gains.setter
    def gains(self, gains: PidGains) -> None:
        """New gains take effect at the next update; the stored integral term is kept (bumpless)."""
        self._gains = gains

    @property
    def integral(self) -> float:
        """The integral term Ki ∫ê dt (dimensionless; times the output scale it is mm/s)."""
        return self._integral

    @property
    def saturated(self) -> bool:
        """Whether the last update's output was at a limit (clamped, or integration stopped there)."""
        return self._saturated

    def reset(self) -> None:
        """Forget the integral, the derivative filter and the last time; the next update starts afresh."""
        self._integral = 0.0
        self._filtered_n = 0.0
        self._last_t_s = None
        self._saturated = False

    def track(self, t_s: float, measured_n: float) -> None:
        """Follow ``measured_n`` at ``t_s`` without acting (the output is held at 0 meanwhile): the
        derivative filter takes the value and the clock moves on, the integral stays as it was, so the
        next ``update`` neither integrates the held time nor kicks on the measurement's jump. Before the
        first update (or after a reset) it does nothing. Non-finite inputs are ignored."""
        if self._last_t_s is None or not (math.isfinite(t_s) and math.isfinite(measured_n)):
            return
        if t_s > self._last_t_s:
            self._filtered_n = measured_n
            self._last_t_s = t_s

    def update(self, t_s: float, desired_n: float, measured_n: float) -> float:
        """The output (mm/s) at time ``t_s`` for the set-point ``desired_n`` and measurement ``measured_n``.

        The first update after construction or :meth:`reset` is proportional only (no dt to integrate or
        differentiate over). Later updates need ``t_s`` later than the previous one.
        """
        if not (math.isfinite(t_s) and math.isfinite(desired_n) and math.isfinite(measured_n)):
            raise ValueError(
                f"non-finite PID input: t_s={t_s!r}, desired_n={desired_n!r}, measured_n={measured_n!r}"
            )
        if desired_n == 0.0:
            raise ValueError("desired_n must be non-zero: the error is relative to it")
        gains = self._gains
        reference_n = abs(desired_n)
        error = (desired_n - measured_n) / reference_n
        integral = self._integral
        if self._last_t_s is None:
            filtered_n = measured_n
            derivative = 0.0
        else:
            dt_s = t_s - self._last_t_s
            if not dt_s > 0.0:
                raise ValueError(f"time must advance between updates: t_s={t_s!r} after {self._last_t_s!r}")
            alpha = dt_s / (self._filter_time_constant_s + dt_s)
            filtered_n = self._filtered_n + alpha * (measured_n - self._filtered_n)
            # dê/dt on the measurement: ê falls as the measured force rises.
            derivative = -gains.kd_s * (filtered_n - self._filtered_n) / (dt_s * reference_n)
            integral += gains.ki_per_s * error * dt_s
            integral = min(max(integral, -self._integral_limit), self._integral_limit)
        proportional = gains.kp * error
        scale = self._output_scale_mm_s
        # Conditional integration: integrate only up to the value that puts the output on its limit,
        # never beyond (and never unwind because of it, when P or D alone already saturate).
        stopped = False
        at_upper = self._output_max_mm_s / scale - proportional - derivative
        at_lower = self._output_min_mm_s / scale - proportional - derivative
        if integral > self._integral and integral > at_upper:
            integral = max(self._integral, at_upper)
            stopped = True
        elif integral < self._integral and integral < at_lower:
            integral = min(self._integral, at_lower)
            stopped = True
        output = scale * (proportional + integral + derivative)
        clamped = min(max(output, self._output_min_mm_s), self._output_max_mm_s)
        self._saturated = stopped or clamped != output
        self._integral = integral
        self._filtered_n = filtered_n
        self._last_t_s = t_s
        return clamped
