"""What the procedure takes and gives each tick: the read stage's ``TickInputs`` and the ``Command``
it asks for before the safety gate. Defined with the procedure, the layer below the loop that fills
and carries them, so that neither imports the other both ways."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cranifsm.motion.frame import PathPosition
from drivers.types import ConsoleState, CutterCommand, CutterStatus, FloatArray, JointState, WrenchSample


@dataclass(slots=True)
class TickInputs:
    """Everything the read stage produced for one tick.

    Forces are tared and in the path frame (``feed_force_n`` = Fx, ``vertical_force_n`` = Fz); they are
    NaN when no valid sample exists. ``read_errors`` maps a role to the error its driver raised.
    ``jacobian`` and ``tool_pose`` come from the measured joint positions (None without them).
    ``arm_feed_force_n``/``arm_vertical_force_n``: the arm's own force estimate rotated into the path
    frame (NaN when the arm has none): the second force channel, for the safety layer's cross-check
    and the drift observer. ``drift_feed_n``/``drift_vertical_n``: the F/T's drift since the tare as
    the observer estimates it (``cranifsm.control.drift``; 0 while it has none). The forces above are
    the sensor's reading, which the safety layer checks; the controllers hold ``held_feed_n`` and
    ``held_vertical_n``, the reading less the drift.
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
    drift_feed_n: float = 0.0
    drift_vertical_n: float = 0.0
    drift_clamp_n: float = 0.0
    """The most the sensor can have drifted since the tare (N, ``DriftObserver.clamp_n``)."""
    drift_settle_s: float = 0.0
    """How long the observer's low-pass takes to settle after a step of the difference (3τ, s)."""

    @property
    def held_feed_n(self) -> float:
        """The feed force the controllers hold: the reading less the observed drift (N)."""
        return self.feed_force_n - self.drift_feed_n

    @property
    def held_vertical_n(self) -> float:
        """The vertical force the controllers hold: the reading less the observed drift (N)."""
        return self.vertical_force_n - self.drift_vertical_n


@dataclass(slots=True)
class Command:
    """What the procedure asks for in one tick, before the safety gate.

    ``joint_velocities_rad_s`` None means hold. ``feed_velocity_mm_s`` and ``vertical_velocity_mm_s``
    are the path-frame intents behind the joint velocities (the gate caps the feed intent; the
    vertical cap is on what the joint velocities themselves do along the cutter's axis).
    """

    joint_velocities_rad_s: FloatArray | None
    cutter: CutterCommand
    feed_velocity_mm_s: float = 0.0
    vertical_velocity_mm_s: float = 0.0

    @staticmethod
    def hold(cutter: CutterCommand) -> Command:
        return Command(None, cutter)


SPINDLE_OFF = CutterCommand(enabled=False, spindle_speed_rpm=0.0)
