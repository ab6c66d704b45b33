"""A smooth, velocity- and acceleration-limited straight-line move, for positioning the cutter.

The tool tip travels the segment from ``start_m`` to ``goal_m`` with the time-optimal profile under a speed
limit v_max and an acceleration limit a_max: accelerate at a_max, cruise at v_max, decelerate at a_max
(trapezoidal); when the segment is shorter than v_max²/a_max it never reaches v_max and the profile is
triangular, peaking at √(L · a_max). Distance along the line, with t from the move's start:

    s(t) = a t² / 2                      0 ≤ t < t_a          (t_a = v_peak / a)
         = a t_a² / 2 + v_peak (t − t_a)   t_a ≤ t < T − t_a
         = L − a (T − t)² / 2              T − t_a ≤ t ≤ T      (T = 2 t_a + (L − v_peak t_a) / v_peak)

Position is continuous with a continuous velocity (C¹); the acceleration jumps between +a, 0 and −a
(not jerk-limited). Worked example: L = 0.1 m, v_max = 0.05 m/s, a_max = 0.1 m/s² gives t_a = 0.5 s over
0.0125 m, a 1.5 s cruise over 0.075 m, and T = 2.5 s.

Orientation is not part of the move: the tool keeps the orientation it is given (pointing down while
positioning), see :meth:`LinearMove.sample_pose`. Pure: time is an argument, no clock reads; before the
start the move holds the start, after ``duration_s`` it holds the goal exactly, at zero velocity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from drivers.types import FloatArray

POSITION_SIZE = 3

MIN_MOVE_LENGTH_M = 1e-12
"""A move shorter than this (a picometre) is no move: it stays at the start and ends at once, which also
keeps subnormal lengths out of the square roots."""


def _vector3(name: str, value: FloatArray | Sequence[float]) -> FloatArray:
    vector = np.array(value, dtype=np.float64)
    if vector.shape != (POSITION_SIZE,) or not np.all(np.isfinite(vector)):
        raise ValueError(f"{name} must be 3 finite values, got {value!r}")
    vector.flags.writeable = False
    return vector


def _positive(name: str, value: float) -> float:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return float(value)


class LinearMove:
    """A time-optimal trapezoidal (or triangular) move along the straight line from start to goal.

    ``max_velocity_m_s`` (v_max) and ``max_acceleration_m_s2`` (a_max) must be positive; the tool's speed
    never exceeds v_max and its acceleration never exceeds a_max in magnitude. A zero-length move is
    valid: its duration is 0 and it holds the goal. Immutable after construction.
    """

    __slots__ = (
        "_accelerate_s",
        "_acceleration_m_s2",
        "_decelerate_from_s",
        "_direction",
        "_duration_s",
        "_goal_m",
        "_length_m",
        "_peak_velocity_m_s",
        "_ramp_m",
        "_start_m",
    )

    def __init__(
        self,
        start_m: FloatArray | Sequence[float],
        goal_m: FloatArray | Sequence[float],
        max_velocity_m_s: float,
        max_acceleration_m_s2: float,
    ) -> None:
        self._start_m = _vector3("start_m", start_m)
        self._goal_m = _vector3("goal_m", goal_m)
        v_max = _positive("max_velocity_m_s", max_velocity_m_s)
        a_max = _positive("max_acceleration_m_s2", max_acceleration_m_s2)
        delta_m = self._goal_m - self._start_m
        length_m = math.hypot(*delta_m.tolist())  # no underflow for tiny moves, unlike squaring
        self._length_m = length_m
        self._acceleration_m_s2 = a_max
        if length_m < MIN_MOVE_LENGTH_M:
            length_m = 0.0
            self._length_m = 0.0
            self._goal_m = self._start_m  # read-only, shared
            self._direction = np.zeros(POSITION_SIZE)
            peak = 0.0
        else:
            self._direction = delta_m / length_m
            # Accelerating to v_max and braking back takes v_max²/a_max of the line; shorter lines peak lower.
            peak = v_max if length_m >= v_max * v_max / a_max else math.sqrt(length_m * a_max)
        self._direction.flags.writeable = False
        self._peak_velocity_m_s = peak
        accelerate_s = peak / a_max
        ramp_m = 0.5 * peak * accelerate_s
        cruise_s = (length_m - 2.0 * ramp_m) / peak if peak > 0.0 else 0.0
        self._accelerate_s = accelerate_s
        self._ramp_m = ramp_m
        self._decelerate_from_s = accelerate_s + max(cruise_s, 0.0)
        self._duration_s = self._decelerate_from_s + accelerate_s

    @property
    def start_m(self) -> FloatArray:
        """The start position (read-only view)."""
        return self._start_m

    @property
    def goal_m(self) -> FloatArray:
        """The goal position (read-only view)."""
        return self._goal_m

    @property
    def direction(self) -> FloatArray:
        """Unit vector from start to goal (zeros for a zero-length move; read-only view)."""
        return self._direction

    @property
    def length_m(self) -> float:
        return self._length_m

    @property
    def duration_s(self) -> float:
        """T: the time from the move's start until it rests at the goal."""
        return self._duration_s

    @property
    def peak_velocity_m_s(self) -> float:
        """v_max for a trapezoidal move, √(L · a_max) for a triangular one, 0 for a zero-length one."""
        return self._peak_velocity_m_s

    def progress(self, t_s: float) -> tuple[float, float]:
        """(distance travelled along the line (m), speed (m/s)) at ``t_s`` from the move's start.

        Before the start: (0, 0); from ``duration_s`` on: (``length_m``, 0) exactly.
        """
        if t_s <= 0.0:
            return 0.0, 0.0
        if t_s >= self._duration_s:
            return self._length_m, 0.0
        a = self._acceleration_m_s2
        if t_s < self._accelerate_s:
            return 0.5 * a * t_s * t_s, a * t_s
        if t_s < self._decelerate_from_s:
            return self._ramp_m + self._peak_velocity_m_s * (
                t_s - self._accelerate_s
            ), self._peak_velocity_m_s
        remaining_s = self._duration_s - t_s
        return self._length_m - 0.5 * a * remaining_s * remaining_s, a * remaining_s

    def sample(self, t_s: float) -> tuple[FloatArray, FloatArray]:
        """(position (m), velocity (m/s)), base frame, at ``t_s`` from the move's start; new arrays.

        From ``duration_s`` on, the position is exactly ``goal_m`` and the velocity exactly zero.
        """
        if t_s >= self._duration_s:
            return self._goal_m.copy(), np.zeros(POSITION_SIZE)
        distance_m, speed_m_s = self.progress(t_s)
        return self._start_m + self._direction * distance_m, self._direction * speed_m_s

    def sample_pose(self, t_s: float, rotation: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(pose 4×4, twist 6) at ``t_s`` with the tool's orientation held at ``rotation`` (3×3): the
        desired pose and feed-forward twist (angular part zero) for the resolved-rate controller."""
        position_m, velocity_m_s = self.sample(t_s)
        pose = np.eye(4)
        pose[:3, :3] = rotation
        pose[:3, 3] = position_m
        twist = np.zeros(2 * POSITION_SIZE)
        twist[:POSITION_SIZE] = velocity_m_s
        return pose, twist
