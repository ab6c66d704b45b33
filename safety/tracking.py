"""Arm tracking supervision: does the arm follow the joint velocities the gate let through?

The observer integrates the commanded joint velocities through a first-order lag of the arm's nominal
time constant into an expected joint position and compares it with the measured one. A healthy arm
stays within a small error (model mismatch only); an arm that stops following (a stuck joint, a drive
that ignores its commands) drifts away at the commanded speed. Holding resets the expectation to the
measured position, so the observer never blames the arm for a stop it was told to make.

Detection bound: an arm that stops while commanded at joint speed ω trips after about
``ARM_TRACKING_LIMIT_RAD / ω`` (plus one time constant).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

ARM_TRACKING_LIMIT_RAD = 5e-4
"""Largest joint tracking error tolerated (≈ 0.25 mm at the tool for a 0.5 m lever)."""


class TrackingObserver:
    def __init__(self, time_constant_s: float, limit_rad: float = ARM_TRACKING_LIMIT_RAD) -> None:
        if not time_constant_s > 0.0:
            raise ValueError("time_constant_s must be positive")
        self.time_constant_s = time_constant_s
        self.limit_rad = limit_rad
        self._expected: list[float] | None = None
        self._velocity: list[float] | None = None
        self._command: list[float] | None = None
        self._t_s: float | None = None

    def reset(self) -> None:
        self._expected = self._velocity = self._command = None
        self._t_s = None

    def accepts(self, positions_rad: Sequence[float], velocities_rad_s: Sequence[float]) -> bool:
        """Whether a joint state has as many joints as the expectation and the last command."""
        n = len(positions_rad)
        if len(velocities_rad_s) != n:
            return False
        if self._expected is not None and len(self._expected) != n:
            return False
        return self._command is None or len(self._command) == n

    def commanded(self, joint_velocities_rad_s: Sequence[float] | None) -> None:
        """The command the gate let through this tick (None: hold)."""
        self._command = None if joint_velocities_rad_s is None else [float(v) for v in joint_velocities_rad_s]

    def error_rad(
        self, t_s: float, positions_rad: Sequence[float], velocities_rad_s: Sequence[float]
    ) -> float:
        """Advance the expectation to ``t_s`` under the last command and return the largest joint error."""
        measured = [float(q) for q in positions_rad]
        if self._expected is None or self._t_s is None or self._command is None:
            # Holding (or first tick): the arm is expected where it is.
            self._expected = measured
            self._velocity = [float(v) for v in velocities_rad_s]
            self._t_s = t_s
            return 0.0
        dt = t_s - self._t_s
        self._t_s = t_s
        if dt > 0.0:
            decay = math.exp(-dt / self.time_constant_s)
            assert self._velocity is not None
            new_expected = []
            new_velocity = []
            for q, v, c in zip(self._expected, self._velocity, self._command, strict=True):
                # Exact integral of a first-order lag toward c over dt.
                new_expected.append(q + c * dt - (c - v) * self.time_constant_s * (1.0 - decay))
                new_velocity.append(c + (v - c) * decay)
            self._expected, self._velocity = new_expected, new_velocity
        return max(abs(e - m) for e, m in zip(self._expected, measured, strict=True))
