"""The command gate between the controllers and the drivers: every arm and cutter command passes it,
and its result is the whole write of a tick: the arm's (hold, or these joint velocities) and the
cutter box's (its quick stop, or this spindle command). The loop only carries it out.

- ``NORMAL``: joint velocities are scaled uniformly (direction kept) to the joint-velocity cap, so
  that the feed velocity stays within its cap, and, while the cutter is in the bone
  (``vertical_row_mm_per_rad`` given), so that its speed along its axis stays within the vertical
  velocity cap; a feed force beyond the threshold stops the motion, as
  eq. (16) stops the feed (the gate stops every axis: the monitor trips a fault in the same tick, and a
  fault holds the arm).
- ``LATCHED`` (a fault is latched): every motion is vetoed (hold) and the spindle quick-stopped.
- ``RELIEVE`` (a fault is latched and its reaction is a relieve motion, ``safety.reaction``): the
  spindle stays quick-stopped; the motion passes the joint, feed and vertical caps, and is held if it
  would feed forward (its intent) or move the cutter down (``row · q̇``, what the joints do).
- ``SAFE_RETRACTION`` (after an acknowledged fault): motion allowed but never forward along the path,
  and the spindle stays off.

Non-finite commands never pass: they are replaced by a hold. Every veto (a latched fault, an invalid
or non-finite command, eq. (16)'s force threshold, forward feed in a safe retraction) also
quick-stops the spindle: a stop is never half a stop.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from enum import Enum
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from safety import limits

FloatArray = npt.NDArray[np.float64]


class GateMode(Enum):
    NORMAL = "normal"
    LATCHED = "latched"
    RELIEVE = "relieve"
    SAFE_RETRACTION = "safe_retraction"


class GateResult(NamedTuple):
    """The whole write of one tick, immutable (a named tuple: built in every tick, at a third of a
    frozen dataclass's cost, which sets each field through ``object.__setattr__``).

    Arm: ``joint_velocities_rad_s`` None means hold, else command these. Cutter: ``quick_stop`` means
    the cutter box's quick stop (``CutterBox.stop``), else the command (``spindle_enabled``,
    ``spindle_speed_rpm``). ``vetoed``: the command was replaced by a stop (and the spindle
    quick-stopped); ``clamped``: the velocities were scaled down to a cap; ``reason`` says which.
    ``relieving``: a latched fault's relieve motion (the arm moves, the spindle is quick-stopped).
    """

    joint_velocities_rad_s: FloatArray | None
    spindle_enabled: bool
    spindle_speed_rpm: float
    vetoed: bool
    clamped: bool
    reason: str = ""
    relieving: bool = False

    @property
    def quick_stop(self) -> bool:
        """The cutter box gets its quick stop instead of a command: on every veto and every relieve."""
        return self.vetoed or self.relieving

    @property
    def spindle_on(self) -> bool:
        """The spindle is commanded on by this write."""
        return self.spindle_enabled and not self.quick_stop


RELIEVE_DOWN_TOLERANCE_MM_S = 1e-3
"""A relieve motion's speed down the cutter's axis tolerated as rounding (1 µm/s: under a micrometre over
a whole back-off); anything faster down is held."""


def _stop(reason: str) -> GateResult:
    return GateResult(None, False, 0.0, vetoed=True, clamped=False, reason=reason)


class CommandGate:
    def __init__(
        self,
        joint_velocity_limit_rad_s: float = limits.JOINT_VELOCITY_LIMIT_RAD_S,
        feed_velocity_limit_mm_s: float = limits.FEED_VELOCITY_LIMIT_MM_S,
        feed_force_limit_n: float = limits.FEED_FORCE_LIMIT_N,
        vertical_velocity_limit_mm_s: float = limits.VERTICAL_VELOCITY_LIMIT_MM_S,
    ) -> None:
        if not 0.0 < joint_velocity_limit_rad_s <= limits.JOINT_VELOCITY_LIMIT_RAD_S:
            raise ValueError("joint velocity cap must be positive and not looser than the hard limit")
        if not 0.0 < feed_velocity_limit_mm_s <= limits.FEED_VELOCITY_LIMIT_MM_S:
            raise ValueError("feed velocity cap must be positive and not looser than the hard limit")
        if not 0.0 < feed_force_limit_n <= limits.FEED_FORCE_LIMIT_N:
            raise ValueError("feed force threshold must be positive and not looser than the hard limit")
        if not 0.0 < vertical_velocity_limit_mm_s <= limits.VERTICAL_VELOCITY_LIMIT_MM_S:
            raise ValueError("vertical velocity cap must be positive and not looser than the hard limit")
        self.joint_velocity_limit_rad_s = joint_velocity_limit_rad_s
        self.vertical_velocity_limit_mm_s = vertical_velocity_limit_mm_s
        self.feed_velocity_limit_mm_s = feed_velocity_limit_mm_s
        self.feed_force_limit_n = feed_force_limit_n

    def apply(
        self,
        *,
        mode: GateMode,
        joint_velocities_rad_s: FloatArray | None,
        feed_velocity_mm_s: float,
        spindle_enabled: bool,
        spindle_speed_rpm: float,
        feed_force_n: float,
        vertical_row_mm_per_rad: Sequence[float] | None = None,
        cap_vertical: bool = False,
    ) -> GateResult:
        """The write for one command. ``cap_vertical``: the cutter is in the bone and its speed along
        its axis is capped; ``vertical_row_mm_per_rad`` is then the path-frame z row of the arm's
        Jacobian at the measured joints (mm/s of the tool tip along the cutter's axis per rad/s of each
        joint), and the cap is on ``row · q̇``, what the joint velocities actually do, not on what the
        command says it intends: the resolved-rate solve adds its tracking correction to the intent
        (measured: 2.56 mm/s of vertical speed for an intended 2.0), and a phase could intend one thing
        and command another. Without a row the command is held."""
        if mode is GateMode.RELIEVE:
            return self._relieve(joint_velocities_rad_s, feed_velocity_mm_s, vertical_row_mm_per_rad)
        if mode is GateMode.LATCHED:
            return _stop("fault latched")
        if not math.isfinite(spindle_speed_rpm) or spindle_speed_rpm < 0.0:
            return _stop("invalid spindle command")
        if mode is GateMode.SAFE_RETRACTION:
            spindle_enabled, spindle_speed_rpm = False, 0.0
        if joint_velocities_rad_s is None:
            return GateResult(None, spindle_enabled, spindle_speed_rpm, vetoed=False, clamped=False)
        # On Python floats: for a handful of joints this is several times cheaper than numpy's calls.
        velocities = joint_velocities_rad_s.tolist()
        if not math.isfinite(feed_velocity_mm_s) or not all(map(math.isfinite, velocities)):
            return _stop("non-finite motion command")
        if not abs(feed_force_n) <= self.feed_force_limit_n:  # eq. (16): stop beyond the threshold, or NaN
            return GateResult(
                None, spindle_enabled, spindle_speed_rpm, vetoed=True, clamped=False, reason="eq16"
            )
        if mode is GateMode.SAFE_RETRACTION and feed_velocity_mm_s > 0.0:
            return _stop("no forward feed during a safe retraction")
        scale = 1.0
        peak = max(map(abs, velocities))
        if peak > self.joint_velocity_limit_rad_s:
            scale = self.joint_velocity_limit_rad_s / peak
        if abs(feed_velocity_mm_s) * scale > self.feed_velocity_limit_mm_s:
            scale = self.feed_velocity_limit_mm_s / abs(feed_velocity_mm_s)
        if cap_vertical:
            if vertical_row_mm_per_rad is None:
                return _stop("no Jacobian to bound the vertical speed")
            if len(vertical_row_mm_per_rad) != len(velocities):
                return _stop("Jacobian row and command differ in length")
            vertical = abs(sum(map(operator.mul, vertical_row_mm_per_rad, velocities)))
            if not math.isfinite(vertical):
                return _stop("non-finite motion command")
            if vertical * scale > self.vertical_velocity_limit_mm_s:
                scale = self.vertical_velocity_limit_mm_s / vertical
        if scale < 1.0:
            # Clipped as well: the product can round one float step above the cap.
            cap = self.joint_velocity_limit_rad_s
            return GateResult(
                np.clip(joint_velocities_rad_s * scale, -cap, cap),
                spindle_enabled,
                spindle_speed_rpm,
                vetoed=False,
                clamped=True,
                reason="velocity cap",
            )
        return GateResult(
            joint_velocities_rad_s, spindle_enabled, spindle_speed_rpm, vetoed=False, clamped=False
        )

    def _relieve(
        self,
        joint_velocities_rad_s: FloatArray | None,
        feed_velocity_mm_s: float,
        vertical_row_mm_per_rad: Sequence[float] | None,
    ) -> GateResult:
        """A latched fault's relieve motion: never forward, never down, within every cap; the spindle
        quick-stopped. Anything else is a hold (and the quick stop)."""
        if joint_velocities_rad_s is None:
            return _stop("fault latched")
        velocities = joint_velocities_rad_s.tolist()
        if not math.isfinite(feed_velocity_mm_s) or not all(map(math.isfinite, velocities)):
            return _stop("non-finite relieve command")
        if feed_velocity_mm_s > 0.0:
            return _stop("a relieve never feeds forward")
        if vertical_row_mm_per_rad is None or len(vertical_row_mm_per_rad) != len(velocities):
            return _stop("no Jacobian row to check the relieve's vertical motion")
        vertical = sum(map(operator.mul, vertical_row_mm_per_rad, velocities))
        if not vertical >= -RELIEVE_DOWN_TOLERANCE_MM_S:
            return _stop("a relieve never moves down")
        scale = 1.0
        peak = max(map(abs, velocities))
        if peak > self.joint_velocity_limit_rad_s:
            scale = self.joint_velocity_limit_rad_s / peak
        if abs(feed_velocity_mm_s) * scale > self.feed_velocity_limit_mm_s:
            scale = self.feed_velocity_limit_mm_s / abs(feed_velocity_mm_s)
        if vertical * scale > self.vertical_velocity_limit_mm_s:
            scale = self.vertical_velocity_limit_mm_s / vertical
        cap = self.joint_velocity_limit_rad_s
        return GateResult(
            np.clip(joint_velocities_rad_s * scale, -cap, cap),
            False,
            0.0,
            vetoed=False,
            clamped=scale < 1.0,
            reason="relieve",
            relieving=True,
        )
