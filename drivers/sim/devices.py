"""The device drivers of the simulated hardware: thin views of one ``SimWorld``.

Each reads the world's state at the world's current time and writes its commands into the world; the
next ``SimWorld.step`` acts on them. Injected device faults show here as a real device would show
them: an exception for a lost link, a fault flag and code for a stopped arm or drive.
"""

from __future__ import annotations

import threading

import numpy as np

from drivers.dh import ArmModel
from drivers.errors import ArmCommunicationError, CutterCommunicationError
from drivers.interfaces import Arm, Console, CutterBox, ForceSensor
from drivers.sim.arm import ARM_FAULT_JOINT_LIMIT, ARM_FAULT_NONE, ARM_FAULT_PROTECTIVE_STOP
from drivers.sim.records import make_console_state, make_cutter_status, make_joint_state
from drivers.sim.spindle import CIA402_NO_FAULT, CIA402_OVERCURRENT
from drivers.sim.world import SimWorld
from drivers.types import ArmCommand, ConsoleState, CutterCommand, CutterStatus, JointState, WrenchSample


class SimArm(Arm):
    """The simulated arm.

    ``arm_comm_loss``: ``read_state`` and ``command_velocity`` raise ``ArmCommunicationError``; the arm
    keeps the last command it received for ``ARM_COMM_TIMEOUT_S`` and then holds (its own watchdog).
    ``arm_fault`` and a joint reaching its limit: a protective stop (fault flag and code; commands are
    ignored and the joints brake to rest). The e-stop circuit holds the arm too, without a fault flag
    (the console reports the e-stop). ``arm_tracking``: commands are accepted but the joints brake to
    rest, with no fault flag. ``hold()`` always reaches the arm (as through a real arm's stop input).
    """

    time_calls = False  # in-memory reads of the world: not worth two clock reads a call

    def __init__(self, world: SimWorld) -> None:
        super().__init__()
        self._world = world

    @property
    def model(self) -> ArmModel:
        return self._world.arm_model

    def _check_link(self) -> None:
        if self._world.faults.armed and self._world.fault_active("arm_comm_loss"):
            raise ArmCommunicationError("simulated arm: no answer from the arm controller (arm_comm_loss)")

    def _fault_code(self) -> int:
        if self._world.arm.limit_stop:
            return ARM_FAULT_JOINT_LIMIT
        if self._world.faults.armed and self._world.fault_active("arm_fault"):
            return ARM_FAULT_PROTECTIVE_STOP
        return ARM_FAULT_NONE

    def _read_state(self) -> JointState:
        self._check_link()
        world = self._world
        code = self._fault_code()
        arm = world.arm
        estimate = world.wrench_estimate
        return make_joint_state(
            world.t_s,
            np.array(arm.positions_rad),
            np.array(arm.velocities_rad_s),
            code != ARM_FAULT_NONE,
            code,
            None if estimate is None else estimate.force_n,
        )

    def _command_velocity(self, command: ArmCommand) -> None:
        """Send joint velocities. Raises ``ArmCommunicationError`` on a lost link and ``ValueError`` for a
        command with the wrong number of joints; ignored while the arm is stopped."""
        self._check_link()
        world = self._world
        if self._fault_code() != ARM_FAULT_NONE or (world.faults.armed and world.fault_active("estop")):
            return
        velocities = command.joint_velocities_rad_s
        values = velocities.tolist() if isinstance(velocities, np.ndarray) else list(velocities)
        world.arm.set_command(values, world.t_s)

    def _hold(self) -> None:
        self._world.arm.hold()


class SimForceSensor(ForceSensor):
    """The simulated F/T sensor (see ``drivers.sim.sensor`` for what a sample contains)."""

    time_calls = False  # in-memory reads of the world: not worth two clock reads a call

    def __init__(self, world: SimWorld) -> None:
        super().__init__()
        self._world = world

    @property
    def rate_hz(self) -> float:
        return self._world.sensor.rate_hz

    def _read(self) -> WrenchSample | None:
        sample = self._world.sensor.latest
        if sample is not self._last_sample and sample is not None:
            self.counters.frames += 1
        return sample


class SimCutterBox(CutterBox):
    """The simulated cutter control box: spindle drive and the supervisor's pedal.

    ``spindle_fault``: the drive reports a CiA 402 fault (``CIA402_OVERCURRENT``) and spins down; after
    it, as after an e-stop, the drive restarts only once it was commanded disabled and enabled again.
    ``cutter_comm_loss``: the box does not answer: ``read_status`` raises ``CutterCommunicationError``
    and commands do not reach the drive; ``stop()`` still stops the spindle (a real drive's own
    deadline monitoring quick-stops it when its master's commands stop; over CiA 402 the kind stops
    the drive's heartbeat, which the cia402 driver supervises).
    """

    time_calls = False  # in-memory reads of the world: not worth two clock reads a call

    def __init__(self, world: SimWorld, max_speed_rpm: float) -> None:
        super().__init__()
        self._world = world
        world.spindle.max_speed_rpm = max_speed_rpm

    def _read_status(self) -> CutterStatus:
        world = self._world
        if world.faults.armed and world.fault_active("cutter_comm_loss"):
            raise CutterCommunicationError("simulated cutter box: no answer (cutter_comm_loss)")
        spindle = world.spindle
        fault = world.faults.armed and world.fault_active("spindle_fault")
        setpoint_rpm = spindle.command[1]
        return make_cutter_status(
            world.t_s,
            spindle.speed_rpm,
            setpoint_rpm,
            spindle.enabled,
            world.pedal_held(),
            fault,
            CIA402_OVERCURRENT if fault else CIA402_NO_FAULT,
        )

    def _command(self, command: CutterCommand) -> None:
        world = self._world
        if world.faults.armed and world.fault_active("cutter_comm_loss"):
            raise CutterCommunicationError("simulated cutter box: no answer (cutter_comm_loss)")
        world.spindle.set_command(command.enabled, command.spindle_speed_rpm)

    def _stop(self) -> None:
        self._world.spindle.quick_stop()


class SimConsole(Console):
    """The simulated operator console. The e-stop level follows the injected ``estop`` fault; tests and
    scripts press the buttons with ``press_confirm()`` and ``press_abort()`` (from any thread). The
    simulated supervisor presses abort once when the run outlasts their patience
    (``supervisor.GIVE_UP_S``)."""

    time_calls = False  # in-memory reads of the world: not worth two clock reads a call

    def __init__(self, world: SimWorld) -> None:
        super().__init__()
        self._world = world
        self._lock = threading.Lock()
        self._confirm = False
        self._abort = False
        self._gave_up = False

    def press_confirm(self) -> None:
        """Press the confirm button (latched until the next ``read``)."""
        with self._lock:
            self._confirm = True

    def press_abort(self) -> None:
        """Press the abort button (latched until the next ``read``)."""
        with self._lock:
            self._abort = True

    def _read(self) -> ConsoleState:
        confirm = abort = False
        # Reading two bools needs no lock; only taking a press (read and clear) does.
        if self._confirm or self._abort:
            with self._lock:
                confirm, abort = self._confirm, self._abort
                self._confirm = self._abort = False
        world = self._world
        if not self._gave_up and world.supervisor.gives_up(world.t_s):
            self._gave_up = True
            abort = True
        estop = world.faults.armed and world.fault_active("estop")
        return make_console_state(world.t_s, estop, confirm, abort)
