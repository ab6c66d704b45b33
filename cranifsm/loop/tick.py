"""The data of one control tick: what was read, what the procedure commands, and the tick's whole
outcome."""

from __future__ import annotations

from dataclasses import dataclass, field

from cranifsm.path_frame import PathPosition
from cranifsm.vocabulary import Stage, State
from drivers.types import ConsoleState, CutterCommand, CutterStatus, FloatArray, JointState, WrenchSample
from drivers.world import GroundTruth
from safety.codes import FaultCode
from safety.gate import GateMode, GateResult
from safety.monitor import Verdict


@dataclass(slots=True)
class TickInputs:
    """Everything the read stage produced for one tick.

    Forces are tared and in the path frame (``feed_force_n`` = Fx, ``vertical_force_n`` = Fz); they are
    NaN when no valid sample exists. ``read_errors`` maps a role to the error its driver raised.
    ``jacobian`` and ``tool_pose`` come from the measured joint positions (None without them).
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


@dataclass(frozen=True, slots=True)
class TickOutcome:
    """One tick's whole outcome, frozen: what was read, what the procedure commanded, what the gate
    let through and wrote, and what state the procedure and the safety monitor were in after it. The
    run's table (``results.table.RunRecord``), the recording's tick message
    (``recording.tick_message``) and so the summary are all built from it.

    ``state`` and ``stage`` are the procedure's after the tick's step; ``verdict`` is the monitor's
    check of this tick's inputs (stage 2); ``latched`` the monitor's latched code after the step (its
    own reported faults included); ``truth`` the simulated world's ground truth (None with real
    hardware).
    """

    tick: int
    inputs: TickInputs
    command: Command
    mode: GateMode
    result: GateResult
    verdict: Verdict
    state: State
    stage: Stage
    latched: FaultCode | None
    truth: GroundTruth | None
