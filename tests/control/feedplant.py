"""The feed axis of the simulated world, from its own laws (``drivers.sim.physics``, the scenario's
defaults in ``drivers.world``), for the bound tests of the feed loop: the cutting force
F* = −k·h(s)·hard(s)·v^a through the cut's exact first-order lag, the arm's velocity lag, the sensor's
latency and 1/16 N quantisation, optionally a gap of air before the cut face and the sheath's sliding
drag, and the control loop's order (a command computed from this tick's
sample moves the arm from the next tick on). No noise unless ``noise_fraction`` is given (most bounds are
about the loop's dynamics; the noise bound is about the cutting noise, as the world draws it). The
vertical force is held at its set-point (the feed loop does not depend on it).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from cranifsm.control.base import MillingController
from drivers.sim.noise import NormalStream, OrnsteinUhlenbeck
from drivers.sim.physics import (
    SLIDING_VELOCITY_MM_S,
    cutting_force_target_n,
    cutting_noise_std_n,
    lag_fraction,
)
from drivers.world import ArmParams, CuttingParams, SensorParams

TICK_S = 0.005
VERTICAL_N = 2.0
COMMAND_DELAY_TICKS = 2
"""Ticks from a command to the arm's lag starting to follow it. Measured on the simulated world (goat,
0.2 mm/s, the first milling ticks): after a 0 → 0.5 mm/s step of the command, the true feed velocity
had reached 0, 12, 32, 50, 65 % one to five ticks later, slower than the arm's 0.02 s lag alone
(22, 39, 53 % from the first tick): the loop's order and the resolved-rate motion add about two ticks."""


@dataclass
class FeedPlant:
    thickness_mm: Sequence[tuple[float, float]]
    """(path position mm, thickness mm), piecewise-linear."""
    hard_spots: Sequence[tuple[float, float, float]] = ()
    face_mm: float = -1.0e9
    """Where the bone's cut face is: no cutting force before it (a gap of air to cross; none by default)."""
    drag_n: float = 0.0
    """The sliding sheath's drag (N, a magnitude), full once the feed exceeds 0.01 mm/s, less below
    (``drivers.sim.physics.sheath_drag_n``)."""
    cutting: CuttingParams = field(default_factory=CuttingParams)
    arm: ArmParams = field(default_factory=ArmParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    position_gain_per_s: float | None = None
    """K_p of eq. (17)'s resolved-rate tracking (the reference pose integrates the command and K_p
    pulls the arm onto it, ``cranifsm.motion.reference``), None: the arm follows the command alone."""
    noise_fraction: float = 0.0
    """The cutting noise as the world draws it (``drivers.sim.physics.cutting_noise_std_n``: this fraction
    of |F_cut| at 0.2 mm/s, growing with the feed; band-limited with ``cutting.noise_correlation_s``),
    added to the true force; 0: none."""
    noise_seed: int = 0
    s_mm: float = 0.0
    velocity_mm_s: float = 0.0
    noise_n: float = 0.0
    """The cutting noise in the true force this tick (N, the sensor's sign)."""
    force_n: float = 0.0
    cut_n: float = 0.0

    def __post_init__(self) -> None:
        self._samples: deque[float] = deque([0.0] * (self.sensor.latency_ticks + 1))
        self._commands: deque[float] = deque([0.0] * COMMAND_DELAY_TICKS)
        self._arm_step = lag_fraction(TICK_S, self.arm.time_constant_s)
        self._cut_step = lag_fraction(TICK_S, self.cutting.time_constant_s)
        self._reference_mm = 0.0
        self._noise = OrnsteinUhlenbeck(
            self.cutting.noise_correlation_s, NormalStream(np.random.default_rng(self.noise_seed))
        )

    def hardness(self) -> float:
        factor = 1.0
        for start, end, f in self.hard_spots:
            if start <= self.s_mm < end:
                factor *= f
        return factor

    def measure(self) -> float:
        """The feed sample the controller sees: the true force ``latency_ticks`` ago, quantised."""
        q = self.sensor.resolution_n
        return round(self._samples[0] / q) * q

    def step(self, command_mm_s: float) -> None:
        if self.position_gain_per_s is not None:
            tracking_mm_s = self.position_gain_per_s * (self._reference_mm - self.s_mm)
            self._reference_mm += command_mm_s * TICK_S
            command_mm_s += tracking_mm_s
        self._commands.append(command_mm_s)
        applied = self._commands.popleft()
        self.velocity_mm_s += (applied - self.velocity_mm_s) * self._arm_step
        self.s_mm += self.velocity_mm_s * TICK_S
        positions, values = zip(*self.thickness_mm, strict=True)
        thickness = float(np.interp(self.s_mm, positions, values))
        cut = self.cutting
        target = cutting_force_target_n(
            cut.k_n_per_mm, thickness, self.hardness(), self.velocity_mm_s, cut.velocity_exponent
        )
        if self.s_mm < self.face_mm:
            target = 0.0
        self.cut_n += (target - self.cut_n) * self._cut_step
        sigma_n = cutting_noise_std_n(self.noise_fraction, self.cut_n, self.velocity_mm_s)
        self.noise_n = sigma_n * self._noise.step(TICK_S) if self.s_mm >= self.face_mm else 0.0
        self.force_n = (
            self.cut_n
            + self.noise_n
            - self.drag_n * min(max(self.velocity_mm_s / SLIDING_VELOCITY_MM_S, -1.0), 1.0)
        )
        self._samples.append(self.force_n)
        self._samples.popleft()


def mill(plant: FeedPlant, controller: MillingController, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Mill for ``duration_s`` from the first milling tick: (t_s, true |feed force| N) per tick."""
    t_s, force = [], []
    t = 0.0
    while t < duration_s:
        out = controller.mill(t, plant.measure(), VERTICAL_N)
        plant.step(out.feed_velocity_mm_s)
        t += TICK_S
        t_s.append(t)
        force.append(-plant.force_n)
    return np.array(t_s), np.array(force)
