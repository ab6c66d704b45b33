"""The simulated arm's joints: velocity tracking, joint limits, its own watchdog, and the tool tip.

Joint velocity commands are clamped to each joint's ``max_velocity_rad_s`` and followed through a
first-order lag (time constant τ); positions integrate the lagged velocity exactly for a command held
over the step:

    v ← c + (v − c)·e^(−dt/τ)        q ← q + c·dt − (c − v₀)·τ·(1 − e^(−dt/τ))

A joint that reaches a position limit stops there and the arm enters a protective stop, which latches
for the run (a real arm needs an operator to unlock it on its pendant): commands are then ignored and
every joint brakes to rest. Like a real arm controller the arm has a watchdog: a command older than
``ARM_COMM_TIMEOUT_S`` is replaced by a hold.

State is kept in Python lists: for 7 joints a loop over floats is several times faster than numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from drivers.dh import ArmModel
from drivers.sim.physics import lag_fraction

ARM_COMM_TIMEOUT_S = 0.05
"""The arm's own watchdog: it holds when no command arrived for this long (10 periods at 200 Hz, the
order of a UR ``speedj`` or FRI command timeout)."""

ARM_FAULT_NONE = 0
ARM_FAULT_PROTECTIVE_STOP = 3
"""Fault code of an injected ``arm_fault``: a protective stop (UR RTDE's safety_mode value)."""
ARM_FAULT_JOINT_LIMIT = 8
"""Fault code of a joint that reached its position limit (UR RTDE's safety_mode VIOLATION)."""

WATCHDOG_EPSILON_S = 1e-9
"""A command exactly ``ARM_COMM_TIMEOUT_S`` old is still obeyed, whatever the float rounding of time."""


class ToolKinematics:
    """The tool tip's position in the base frame from the joint angles (standard DH, position only).

    The point is carried from the tool frame back to the base one joint at a time: each link
    Rz(θ)·Tz(d)·Tx(a)·Rx(α) applied to a point costs a cos, a sin and ten multiplications, against a
    4×4 matrix product per joint in ``drivers.dh.tool_pose`` (same result, about 15× faster).
    """

    __slots__ = ("_links", "_tool")

    def __init__(self, model: ArmModel) -> None:
        # Per joint, innermost first: (theta_offset, cos α, sin α, a, d).
        self._links = tuple(
            (j.theta_offset_rad, math.cos(j.alpha_rad), math.sin(j.alpha_rad), j.a_m, j.d_m)
            for j in reversed(model.joints)
        )
        self._tool = tuple(float(c) for c in model.tool_offset_m)

    def position_m(self, q_rad: Sequence[float]) -> tuple[float, float, float]:
        """The tool tip (x, y, z) in metres in the arm's base frame."""
        x, y, z = self._tool
        i = len(self._links) - 1
        cos, sin = math.cos, math.sin
        for offset, ca, sa, a, d in self._links:
            theta = q_rad[i] + offset
            i -= 1
            ct, st = cos(theta), sin(theta)
            xa = x + a
            yr = ca * y - sa * z
            z = sa * y + ca * z + d
            x = ct * xa - st * yr
            y = st * xa + ct * yr
        return x, y, z


class ArmDynamics:
    """Joint positions and velocities, the newest command, and the protective-stop latch.

    ``command_rad_s`` is replaced by a single attribute assignment (``set_command``, ``hold``), so
    ``hold()`` from another thread is safe: ``step`` reads the attribute once.
    """

    __slots__ = (
        "_alpha",
        "_dt_s",
        "_lower",
        "_max_velocity",
        "_upper",
        "_zero",
        "command_rad_s",
        "dof",
        "last_command_s",
        "limit_stop",
        "positions_rad",
        "time_constant_s",
        "velocities_rad_s",
    )

    def __init__(self, model: ArmModel, time_constant_s: float) -> None:
        if len(model.home_rad) != model.dof:
            raise ValueError(f"home_rad has {len(model.home_rad)} values for {model.dof} joints")
        self.dof = model.dof
        self.time_constant_s = time_constant_s
        self._lower = [j.lower_rad for j in model.joints]
        self._upper = [j.upper_rad for j in model.joints]
        self._max_velocity = [j.max_velocity_rad_s for j in model.joints]
        self._zero = (0.0,) * self.dof
        self.positions_rad = [float(v) for v in model.home_rad]
        self.velocities_rad_s = [0.0] * self.dof
        self.command_rad_s: tuple[float, ...] = self._zero
        self.last_command_s = -math.inf
        self.limit_stop = False
        self._dt_s = -1.0
        self._alpha = 0.0

    def set_command(self, velocities_rad_s: Sequence[float], t_s: float) -> None:
        """Take a joint velocity command at world time ``t_s``, each joint clamped to its maximum.

        A command with a non-finite value is refused and replaced by a hold (an arm controller rejects
        such a packet). Raises ``ValueError`` if the command has the wrong number of joints.
        """
        if len(velocities_rad_s) != self.dof:
            raise ValueError(f"command has {len(velocities_rad_s)} joint velocities for {self.dof} joints")
        # One sum tells whether every value is finite (a NaN or an infinity makes it non-finite).
        if not math.isfinite(sum(velocities_rad_s)):
            self.command_rad_s = self._zero
        else:
            self.command_rad_s = tuple(
                [
                    vmax if v > vmax else -vmax if v < -vmax else float(v)
                    for v, vmax in zip(velocities_rad_s, self._max_velocity, strict=True)
                ]
            )
        self.last_command_s = t_s

    def hold(self) -> None:
        """Command zero velocity on every joint (one assignment: safe from any thread)."""
        self.command_rad_s = self._zero

    def step(self, dt_s: float, t_s: float, *, follow: bool) -> bool:
        """Advance the joints by ``dt_s`` from world time ``t_s``; False if the arm was at rest and stays
        there (so its tool has not moved).

        ``follow`` False makes the arm brake to rest whatever it was commanded (a stop, or a tracking
        fault); so do the protective-stop latch and the watchdog.
        """
        if dt_s != self._dt_s:
            self._dt_s = dt_s
            self._alpha = lag_fraction(dt_s, self.time_constant_s)
        alpha = self._alpha
        tau_alpha = self.time_constant_s * alpha
        command = self.command_rad_s
        fresh = t_s - self.last_command_s <= ARM_COMM_TIMEOUT_S + WATCHDOG_EPSILON_S
        if not (follow and fresh) or self.limit_stop:
            command = self._zero
        q = self.positions_rad
        v = self.velocities_rad_s
        if command is self._zero and not any(v):
            return False
        lower, upper = self._lower, self._upper
        for j in range(self.dof):
            c = command[j]
            v0 = v[j]
            qj = q[j] + c * dt_s - (c - v0) * tau_alpha
            vj = v0 + (c - v0) * alpha
            if qj > upper[j]:
                qj, vj = upper[j], 0.0
                self.limit_stop = True
            elif qj < lower[j]:
                qj, vj = lower[j], 0.0
                self.limit_stop = True
            q[j] = qj
            v[j] = vj
        return True
