"""Arm tracking supervision: does the cutter go where the gate's joint velocities send it?

**What it protects.** The force loops and every kinematic check assume the arm carries out what it is
commanded. A stuck or failed joint (a drive that ignores its commands) or a runaway (a joint that moves
by itself) breaks that: the cutter ends up somewhere the controller did not send it. What matters is
where the *cutter* is, in mm at the tool, not a joint angle, and a real arm's joint-velocity lag is
known only roughly: the check must accept any plausible lag and still catch a failure quickly.

**Expectation as a band.** The observer integrates the commanded joint velocities through a first-order
lag three times, with the fastest and the slowest time constant a healthy arm may have
(``time_constant_range_s``, by default ``ARM_TIME_CONSTANT_RANGE_FACTORS`` × the hardware profile's
nominal: 0.01–0.05 s for the default 0.02 s) and their geometric mean. For a command that keeps its
sign over the last few time constants the position of a first-order lag is monotone in its time
constant (its derivative in τ, −∫ c(s)·(u/τ²)·e^(−u/τ) ds, has the sign of −c), so every arm lag in
the range puts the joint between the expectations. Where the command reverses the order of the
expectations turns over and an in-between lag can stray outside them for a moment: with the middle
lag by at most ``REVERSAL_BLIND_SPOT_S`` × |Δv| (measured on square-wave reversals of every lag in the
range; 2 lags would leave 3.5 ms, 5 lags 0.4 ms), 0.005 mm for a reversal at the in-bone speed cap
(±2 mm/s) and 0.05 mm at positioning's 20 mm/s. The joint's deviation is its distance outside the
expectations' hull (0 inside); the tool's deviation is the Jacobian times the joint deviations (mm at
the tool tip; without a Jacobian, a conservative ``FALLBACK_LEVER_MM`` per rad of each joint). Holding
resets the expectation to the measured state, so the observer never blames the arm for a stop it was
told to make.

**The bound: beyond ARM_TRACKING_LIMIT_MM for longer than ARM_TRACKING_PERSIST_S.**

- X = ``ARM_TRACKING_LIMIT_MM`` = 0.5 mm. In the bone the cutter sits in its kerf with the sheath under
  the skull's lower surface: an unseen vertical error of 0.5 mm changes the sheath force by at most
  5 N/mm × 0.5 = 2.5 N (the stiffest sheath of the default k_c table), or presses the stiffest dura
  (``limits.MAX_DURA_STIFFNESS_N_PER_MM``, 4 N/mm) with 2 N: a third of the −6 N limit, so the
  tracking error alone never takes the dura to its limit; sideways, 0.5 mm is a quarter of a 2 mm
  craniotome kerf, within the play of the cutter in its own cut. Model error beyond the band (joint
  friction, a lag that is not first-order, a command that reverses) stays well below it: at the
  fastest in-bone tool speed (``limits.VERTICAL_VELOCITY_LIMIT_MM_S``, 2 mm/s) the whole band is
  2 mm/s × 0.04 s = 0.08 mm wide, and a reversal's blind spot is 0.005 mm.
- Y = ``ARM_TRACKING_PERSIST_S`` = 0.05 s: a deviation that lasts less is not acted on (a single late
  joint state, a command reversal inside the band's blind spot). In Y a failed arm moves at most the
  in-bone speed cap × Y = 2 mm/s × 0.05 s = 0.1 mm further, a fifth of X, so the cutter is never more
  than X + 0.1 mm off when the fault latches.

Detection: an arm that stops while its tool is commanded at v trips after about X/v + τ_max + Y
(the slow expectation lags by τ_max): 25 ms + 0.1 s at 20 mm/s (positioning), 2.6 s at 0.2 mm/s
(milling, where 0.5 mm of missing feed is 2.5 s of it). A runaway joint trips Y after its tool moved X.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

ARM_TRACKING_LIMIT_MM = 0.5
"""X: the tool deviation beyond the healthy-lag band that is a tracking fault (see the module)."""

ARM_TRACKING_PERSIST_S = 0.05
"""Y: how long the deviation must stay beyond X before it trips (see the module)."""

ARM_TIME_CONSTANT_RANGE_FACTORS = (0.5, 2.5)
"""The healthy arm's lag, as factors of the hardware profile's nominal time constant: a real arm's
joint-velocity lag depends on its payload, pose and drive tuning, and may be half to 2.5 times the
stated one (0.01–0.05 s for a nominal 0.02 s)."""

REVERSAL_BLIND_SPOT_S = 1.3e-3
"""At a command reversal of |Δv| a healthy arm's lag in the range strays outside the three expectations
by at most this × |Δv| (measured: 2.5 mrad for a ±1 rad/s square wave, 0.1–1 s periods)."""

FALLBACK_LEVER_MM = 1000.0
"""Without a Jacobian a joint's deviation counts this many mm at the tool per rad: the longest lever
of a 7-DOF arm of this size (shoulder to tool tip, ~1 m), so the estimate errs on the large side."""

MM_PER_M = 1000.0
TIME_EPSILON_S = 1e-9
"""Tick times are sums of periods: a deviation beyond the limit for Y s compares equal to Y."""


def time_constant_range_s(nominal_s: float) -> tuple[float, float]:
    """The healthy lag range for a nominal time constant (``ARM_TIME_CONSTANT_RANGE_FACTORS``)."""
    low, high = ARM_TIME_CONSTANT_RANGE_FACTORS
    return (low * nominal_s, high * nominal_s)


class TrackingVerdict(NamedTuple):
    """One tick's tracking result: ``deviation_mm`` at the tool beyond the band, ``beyond_s`` how long
    it has been beyond the limit (0 when within), ``tripped`` whether that is longer than allowed.
    Immutable (a named tuple: built in every tick with a deviation, at a third of a frozen
    dataclass's cost)."""

    deviation_mm: float
    beyond_s: float
    tripped: bool


WITHIN = TrackingVerdict(0.0, 0.0, False)


class _Lag:
    """One first-order-lag expectation of the joints (positions and velocities, rad and rad/s)."""

    __slots__ = ("positions", "time_constant_s", "velocities")

    def __init__(self, time_constant_s: float, positions: list[float], velocities: list[float]) -> None:
        self.time_constant_s = time_constant_s
        self.positions = positions
        self.velocities = velocities


class TrackingObserver:
    """The band of healthy-lag expectations and the persistence of a deviation beyond the limit.

    ``time_constant_range_s``: the fastest and slowest healthy lag (s, 0 < low ≤ high).
    """

    def __init__(
        self,
        time_constant_range_s: tuple[float, float],
        limit_mm: float = ARM_TRACKING_LIMIT_MM,
        persist_s: float = ARM_TRACKING_PERSIST_S,
    ) -> None:
        low, high = time_constant_range_s
        if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low <= high):
            raise ValueError("time_constant_s must be positive (the range as 0 < low ≤ high)")
        self.time_constant_range_s = (float(low), float(high))
        self.limit_mm = limit_mm
        self.persist_s = persist_s
        self._lags: tuple[_Lag, ...] | None = None
        self._dt_s = math.nan
        self._decays = (0.0, 1.0, 0.0, 1.0, 0.0, 1.0)
        """exp(−dt/τ) and 1 − exp(−dt/τ) of the fast, middle and slow lags for ``_dt_s``, computed once
        per step length (the loop's period, nearly always)."""
        self._command: list[float] | None = None
        self._t_s: float | None = None
        self._beyond_since_s: float | None = None

    def reset(self) -> None:
        self._lags = None
        self._command = None
        self._t_s = None
        self._beyond_since_s = None

    def accepts(self, positions_rad: Sequence[float], velocities_rad_s: Sequence[float]) -> bool:
        """Whether a joint state has as many joints as the expectation and the last command."""
        n = len(positions_rad)
        if len(velocities_rad_s) != n:
            return False
        if self._lags is not None and len(self._lags[0].positions) != n:
            return False
        return self._command is None or len(self._command) == n

    def commanded(self, joint_velocities_rad_s: Sequence[float] | None) -> None:
        """The command the gate let through this tick (None: hold)."""
        self._command = None if joint_velocities_rad_s is None else list(map(float, joint_velocities_rad_s))

    def deviation_rad(
        self, t_s: float, positions_rad: Sequence[float], velocities_rad_s: Sequence[float]
    ) -> list[float]:
        """Advance the band to ``t_s`` under the last command; per joint, the measured position's signed
        distance outside the band (0 inside it)."""
        if self._lags is None or self._t_s is None or self._command is None:
            # Holding (or first tick): the arm is expected where it is, at the speed it has.
            measured = [float(q) for q in positions_rad]
            v = [float(x) for x in velocities_rad_s]
            low, high = self.time_constant_range_s
            taus = (low, math.sqrt(low * high), high)
            self._lags = tuple(_Lag(tau, list(measured), list(v)) for tau in taus)
            self._t_s = t_s
            self._beyond_since_s = None
            return [0.0] * len(measured)
        dt = t_s - self._t_s
        self._t_s = t_s
        if dt > 0.0:
            return self._advance_and_compare(dt, positions_rad)
        fast, middle, slow = self._lags
        out = []
        for m, a, b, c in zip(positions_rad, fast.positions, middle.positions, slow.positions, strict=True):
            lo = min(a, b, c)
            hi = max(a, b, c)
            out.append(m - hi if m > hi else m - lo if m < lo else 0.0)
        return out

    def _advance_and_compare(self, dt_s: float, measured: Sequence[float]) -> list[float]:
        """Advance the three expectations by ``dt_s`` under the last command, in place, and compare the
        measured positions with them: one pass over the joints (this runs in every tick). The
        arithmetic is the exact integral of a first-order lag, in a fixed order of operations (the
        same floats whatever the caller); the hull's bounds are ``min``/``max`` of the three, written
        out (the same comparisons, without three calls per joint)."""
        assert self._lags is not None and self._command is not None
        command = self._command
        n_joints = len(measured)
        fast, middle, slow = self._lags
        if len(command) != n_joints or len(fast.positions) != n_joints:
            raise ValueError(f"{len(command)} commanded joints for {len(fast.positions)} expected")
        if dt_s != self._dt_s:
            self._dt_s = dt_s
            df = math.exp(-dt_s / fast.time_constant_s)
            dm = math.exp(-dt_s / middle.time_constant_s)
            ds = math.exp(-dt_s / slow.time_constant_s)
            self._decays = (df, 1.0 - df, dm, 1.0 - dm, ds, 1.0 - ds)
        df, gf, dm, gm, ds, gs = self._decays
        pf, vf, tf = fast.positions, fast.velocities, fast.time_constant_s
        pm, vm, tm = middle.positions, middle.velocities, middle.time_constant_s
        ps, vs, ts = slow.positions, slow.velocities, slow.time_constant_s
        out = []
        for n in range(n_joints):
            c = command[n]
            # Exact integral of a first-order lag toward c over dt, for each expectation.
            v = vf[n]
            a = pf[n] = pf[n] + c * dt_s - (c - v) * tf * gf
            vf[n] = c + (v - c) * df
            v = vm[n]
            b = pm[n] = pm[n] + c * dt_s - (c - v) * tm * gm
            vm[n] = c + (v - c) * dm
            v = vs[n]
            e = ps[n] = ps[n] + c * dt_s - (c - v) * ts * gs
            vs[n] = c + (v - c) * ds
            m = measured[n]
            # min(a, b, e) and max(a, b, e): the first of equals, as the builtins keep it.
            lo = hi = a
            if b < lo:
                lo = b
            elif b > hi:
                hi = b
            if e < lo:
                lo = e
            elif e > hi:
                hi = e
            out.append(m - hi if m > hi else m - lo if m < lo else 0.0)
        return out

    def check(
        self,
        t_s: float,
        positions_rad: Sequence[float],
        velocities_rad_s: Sequence[float],
        tool_jacobian_m_per_rad: Sequence[Sequence[float]] | npt.NDArray[np.float64] | None = None,
    ) -> TrackingVerdict:
        """One tick: the tool's deviation beyond the band (mm) and whether it has lasted too long.

        ``tool_jacobian_m_per_rad``: the tool tip's linear Jacobian rows (x, y, z; m per rad) at the
        measured joints, the first three rows of what is given (a 6-row Jacobian's angular rows are
        ignored; a numpy array is converted only in a tick with a deviation); None:
        ``FALLBACK_LEVER_MM`` per rad of each joint's deviation.
        """
        d = self.deviation_rad(t_s, positions_rad, velocities_rad_s)
        if not any(d):
            self._beyond_since_s = None
            return WITHIN
        if tool_jacobian_m_per_rad is not None:
            # Only here, in the few ticks with a deviation, are the rows turned into floats: an array
            # (the arm's 6-row Jacobian: its angular rows are not the tool's mm) is taken as given.
            rows = tool_jacobian_m_per_rad[:3]
            to_list = getattr(rows, "tolist", None)
            n_joints = len(d)
            squared = 0.0
            for row in to_list() if to_list is not None else rows:
                if len(row) != n_joints:
                    raise ValueError(f"a Jacobian row of {len(row)} joints for {n_joints}")
                component = sum(map(operator.mul, row, d))
                squared += component * component
            deviation_mm = MM_PER_M * math.sqrt(squared)
        else:
            deviation_mm = FALLBACK_LEVER_MM * sum(map(abs, d))
        if not deviation_mm > self.limit_mm:
            self._beyond_since_s = None
            return TrackingVerdict(deviation_mm, 0.0, False)
        if self._beyond_since_s is None:
            self._beyond_since_s = t_s
        beyond_s = t_s - self._beyond_since_s
        return TrackingVerdict(deviation_mm, beyond_s, beyond_s >= self.persist_s - TIME_EPSILON_S)
