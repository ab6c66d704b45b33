"""The command gate between the controllers and the drivers: every command passes it.

It clamps joint velocities to the caps (uniformly, so the direction is kept), refuses non-finite values,
and vetoes all motion and the spindle once a fault is latched, except the safe retraction after an
acknowledgement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from safety import limits


@dataclass(frozen=True, slots=True)
class GateResult:
    """``joint_velocities_rad_s`` None: hold. ``vetoed``: the command was replaced by a stop."""

    joint_velocities_rad_s: npt.NDArray[np.float64] | None
    spindle_enabled: bool
    spindle_speed_rpm: float
    vetoed: bool
    clamped: bool
    reason: str = ""


class CommandGate:
    def __init__(
        self,
        joint_velocity_limit_rad_s: float = limits.JOINT_VELOCITY_LIMIT_RAD_S,
        feed_velocity_limit_mm_s: float = limits.FEED_VELOCITY_LIMIT_MM_S,
        vertical_velocity_limit_mm_s: float = limits.VERTICAL_VELOCITY_LIMIT_MM_S,
    ) -> None:
        if joint_velocity_limit_rad_s > limits.JOINT_VELOCITY_LIMIT_RAD_S:
            raise ValueError("joint velocity cap loosens the hard limit")
        if feed_velocity_limit_mm_s > limits.FEED_VELOCITY_LIMIT_MM_S:
            raise ValueError("feed velocity cap loosens the hard limit")
        self.joint_velocity_limit_rad_s = joint_velocity_limit_rad_s
        self.feed_velocity_limit_mm_s = feed_velocity_limit_mm_s
        self.vertical_velocity_limit_mm_s = vertical_velocity_limit_mm_s

    def apply(
        self,
        *,
        fault_latched: bool,
        retraction_allowed: bool,
        joint_velocities_rad_s: npt.NDArray[np.float64] | None,
        feed_velocity_mm_s: float,
        spindle_enabled: bool,
        spindle_speed_rpm: float,
    ) -> GateResult:
        if fault_latched and not retraction_allowed:
            return GateResult(
                None,
                False,
                0.0,
                vetoed=joint_velocities_rad_s is not None or spindle_enabled,
                clamped=False,
                reason="fault latched",
            )
        if fault_latched:
            spindle_enabled, spindle_speed_rpm = False, 0.0  # retraction never runs the spindle
        if not math.isfinite(spindle_speed_rpm):
            return GateResult(
                None, False, 0.0, vetoed=True, clamped=False, reason="non-finite spindle command"
            )
        if joint_velocities_rad_s is None:
            return GateResult(None, spindle_enabled, spindle_speed_rpm, vetoed=False, clamped=False)
        if not math.isfinite(feed_velocity_mm_s) or not np.all(np.isfinite(joint_velocities_rad_s)):
            return GateResult(
                None, False, 0.0, vetoed=True, clamped=False, reason="non-finite motion command"
            )
        scale = 1.0
        peak = float(np.max(np.abs(joint_velocities_rad_s)))
        if peak > self.joint_velocity_limit_rad_s:
            scale = self.joint_velocity_limit_rad_s / peak
        if abs(feed_velocity_mm_s) * scale > self.feed_velocity_limit_mm_s:
            scale = self.feed_velocity_limit_mm_s / abs(feed_velocity_mm_s)
        if scale < 1.0:
            return GateResult(
                joint_velocities_rad_s * scale,
                spindle_enabled,
                spindle_speed_rpm,
                vetoed=False,
                clamped=True,
                reason="velocity cap",
            )
        return GateResult(
            joint_velocities_rad_s, spindle_enabled, spindle_speed_rpm, vetoed=False, clamped=False
        )
