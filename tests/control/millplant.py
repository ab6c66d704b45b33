"""A small milling plant for closed-loop controller tests, written from DESIGN.md section 4 (not from
``drivers.sim``): a first-order cutting-force lag, a spring sheath, an arm lag and a quantised sensor.

* Cutting: F* = −k·h·hard(s)·(max(v, 0)/1 mm/s)^a, reached through a first-order lag (0.15 s), plus
  cutting noise: a first-order (0.3 s) random process of std ``noise_fraction``·|F|·(v/0.2 mm/s).
* Sheath: z = cutter height − lower-surface height(s); F_vertical = k_c(z)·z for z ≥ 0 with k_c linear
  from 2 N/mm at z = 0 to 5 N/mm at z = 1.5 mm (held beyond), and 2 N/mm·z on the dura for z < 0.
* Arm: the commanded feed and vertical velocities are followed through a 0.02 s first-order lag.
* Sensor: the true forces ``latency_ticks`` ticks ago (one by default) + Gaussian noise (0.02 N)
  quantised to 1/16 N.

``tick_s`` is the plant's step (the loop period, 5 ms by default); the lags are discretised as
x += T/(τ + T)·(target − x) (backward Euler), the cutting noise exactly.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

TICK_S = 0.005
CUTTING_K_N_PER_MM = 5.75
CUTTING_EXPONENT = 0.8
CUTTING_LAG_S = 0.15
NOISE_CORRELATION_S = 0.3
NOISE_REFERENCE_MM_S = 0.2
SHEATH_STIFFNESS_N_PER_MM = ((0.0, 2.0), (1.5, 5.0))
DURA_STIFFNESS_N_PER_MM = 2.0
ARM_LAG_S = 0.02
SENSOR_NOISE_N = 0.02
SENSOR_RESOLUTION_N = 1.0 / 16.0


def _interp(table: tuple[tuple[float, float], ...], x: float) -> float:
    xs = [p[0] for p in table]
    ys = [p[1] for p in table]
    return float(np.interp(x, xs, ys))


@dataclass
class MillPlant:
    thickness_mm: float = 5.5
    hard_spots: tuple[tuple[float, float, float], ...] = ()
    surface_mm: tuple[tuple[float, float], ...] = ((0.0, 0.0), (2.0, 0.2), (4.0, 0.35), (6.0, 0.1))
    noise_fraction: float = 0.01
    seed: int = 1
    tick_s: float = TICK_S
    latency_ticks: int = 1
    s_mm: float = 0.0
    height_mm: float = 0.0
    feed_mm_s: float = 0.0
    vertical_mm_s: float = 0.0
    cutting_n: float = 0.0
    noise_state: float = 0.0
    _delayed_true: deque[tuple[float, float]] = field(init=False)
    _rng: np.random.Generator = field(init=False)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)
        self._delayed_true = deque([self.true_forces()] * self.latency_ticks, maxlen=self.latency_ticks)

    def hardness(self) -> float:
        factor = 1.0
        for start, end, f in self.hard_spots:
            if start <= self.s_mm < end:
                factor *= f
        return factor

    def true_forces(self) -> tuple[float, float]:
        """(feed, vertical) true forces in N, sensor signs."""
        scale = self.noise_fraction * abs(self.cutting_n) * max(self.feed_mm_s, 0.0) / NOISE_REFERENCE_MM_S
        feed_n = self.cutting_n + scale * self.noise_state
        z = self.height_mm - _interp(self.surface_mm, self.s_mm)
        vertical_n = _interp(SHEATH_STIFFNESS_N_PER_MM, z) * z if z >= 0.0 else DURA_STIFFNESS_N_PER_MM * z
        return feed_n, vertical_n

    def measure(self) -> tuple[float, float]:
        """The sample the controller sees this tick: the truth ``latency_ticks`` ago, noisy and quantised."""

        def q(x: float) -> float:
            noisy = x + float(self._rng.normal(0.0, SENSOR_NOISE_N))
            return round(noisy / SENSOR_RESOLUTION_N) * SENSOR_RESOLUTION_N

        feed, vertical = self._delayed_true[0]
        return q(feed), q(vertical)

    def step(self, feed_cmd_mm_s: float, vertical_cmd_mm_s: float) -> None:
        self._delayed_true.append(self.true_forces())
        tick_s = self.tick_s
        a_arm = tick_s / (ARM_LAG_S + tick_s)
        self.feed_mm_s += a_arm * (feed_cmd_mm_s - self.feed_mm_s)
        self.vertical_mm_s += a_arm * (vertical_cmd_mm_s - self.vertical_mm_s)
        self.s_mm += self.feed_mm_s * tick_s
        self.height_mm += self.vertical_mm_s * tick_s
        target = (
            -CUTTING_K_N_PER_MM
            * self.thickness_mm
            * self.hardness()
            * max(self.feed_mm_s, 0.0) ** CUTTING_EXPONENT
        )
        self.cutting_n += tick_s / (CUTTING_LAG_S + tick_s) * (target - self.cutting_n)
        rho = math.exp(-tick_s / NOISE_CORRELATION_S)
        self.noise_state = rho * self.noise_state + math.sqrt(1 - rho * rho) * float(self._rng.normal())
