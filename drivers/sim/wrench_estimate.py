"""The simulated arm's own external-force estimate: a second, independent force channel.

Real arms have one (a UR e-series' flange sensor through RTDE, Franka's and KUKA's estimate from joint
torques); it is far coarser than the F/T sensor. The simulated one reports the true force on the tool
(the same path-frame feed and vertical forces the F/T sensor sees, with no latency), rotated into the
arm's base frame, plus

- a seeded per-axis bias, Gaussian with std ``wrench_bias_n`` (a payload or torque-model error, constant
  over a run), and
- per-axis Gaussian noise of std ``wrench_noise_n``, drawn once per world step.

It has its own random stream, so the world's other draws are the same with and without it. Injected
sensor faults act on the F/T sensor only, never here, and so does the tool's tilt (the arm estimates the
force in its own base frame from its joints).
"""

from __future__ import annotations

import numpy as np

from drivers.sim.noise import NormalStream
from drivers.world import ArmParams

Vector = tuple[float, float, float]


class WrenchEstimate:
    """The arm's estimate at the world's current time: ``update`` each step, ``force_n`` to read."""

    __slots__ = ("_bias", "_noise_n", "_normals", "_x", "_y", "force_n")

    def __init__(self, params: ArmParams, rng: np.random.Generator, x_axis: Vector, y_axis: Vector) -> None:
        """``x_axis``/``y_axis``: the path frame's feed and lateral unit vectors in the base frame."""
        self._bias = tuple(float(b) for b in rng.normal(0.0, params.wrench_bias_n, 3))
        self._noise_n = float(params.wrench_noise_n)
        self._normals = NormalStream(rng)
        self._x, self._y = x_axis, y_axis
        self.force_n: Vector = (0.0, 0.0, 0.0)

    def update(self, feed_force_n: float, vertical_force_n: float, lateral_force_n: float = 0.0) -> None:
        """The true path-frame forces now: the new estimate."""
        x, y, b = self._x, self._y, self._bias
        noise = self._noise_n
        n0, n1, n2 = self._normals.next3()
        self.force_n = (
            feed_force_n * x[0] + lateral_force_n * y[0] + b[0] + noise * n0,
            feed_force_n * x[1] + lateral_force_n * y[1] + b[1] + noise * n1,
            vertical_force_n + b[2] + noise * n2,
        )
