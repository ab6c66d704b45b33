"""The data of one control tick: what was read, and what the procedure commands."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from drivers.types import ConsoleState, CutterCommand, CutterStatus, FloatArray, JointState, WrenchSample


@dataclass(slots=True)
class PathPosition:
    """The cutter tip in the path frame (mm), from the arm's forward kinematics: ``s_mm`` along the
    path from the burr hole's edge, ``lateral_mm`` across it, ``height_mm`` above the entry point."""

    s_mm: float
    lateral_mm: float
    height_mm: float


@dataclass(slots=True)
class TickInputs:
    """Everything the read stage produced for one tick.

    Forces are tared and in the path frame (``feed_force_n`` = Fx, ``vertical_force_n`` = Fz); they are
    NaN when no valid sample exists. ``read_errors`` maps a role to the error its driver raised.
    ``jacobian`` and ``tool_pose`` come from the measured joint positions (None without them).
    ``arm_feed_force_n``/``arm_vertical_force_n``: the arm's own force estimate rotated into the path
    frame (NaN when the arm has none): the second force channel, for the safety layer's cross-check.
    """

    t_s: float
    wrench: WrenchSample | None
    new_sample: bool
    feed_force_n: float
    vertical_force_n: float
    joints: JointState | None
    cutter: CutterStatus | None
    console: ConsoleState | None
    tool_pose: FloatArray | None = None
    jacobian: FloatArray | None = None
    path: PathPosition | None = None
    read_errors: dict[str, str] = field(default_factory=dict)
    arm_feed_force_n: float = math.nan
    arm_vertical_force_n: float = math.nan


@dataclass(slots=True)
class Command:
    """What the procedure asks for in one tick, before the safety gate.

    ``joint_velocities_rad_s`` None means hold. ``feed_velocity_mm_s`` and ``vertical_velocity_mm_s``
    are the path-frame intents behind the joint velocities (the gate checks them against the caps).
    """

    joint_velocities_rad_s: FloatArray | None
    cutter: CutterCommand
    feed_velocity_mm_s: float = 0.0
    vertical_velocity_mm_s: float = 0.0

    @staticmethod
    def hold(cutter: CutterCommand) -> Command:
        return Command(None, cutter)


SPINDLE_OFF = CutterCommand(enabled=False, spindle_speed_rpm=0.0)
