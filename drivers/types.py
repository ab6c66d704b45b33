"""Data exchanged between the core and the drivers; every field carries its unit in its name.

Frames. The force/torque sensor reports in its *own frame* at its mount, as the device sends it (no
driver turns it); the core turns each sample into the *path frame* with the arm's kinematics and the
hardware profile's ``[mount]`` and removes the tool's weight (``cranifsm.motion.sensor_frame``). The
path frame: x along the milling feed direction, z up (vertical, away from the brain), y = z × x; there
the feed force is negative while the bone resists the feed and the vertical force positive while the
sheath is pressed up against the skull's lower surface, negative while it presses down on the dura
mater. Forces are those the environment exerts on the tool.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]


class Role(StrEnum):
    """The roles a hardware profile names a driver family for (``[drivers]``), defined once. A member
    is its text (the profile's key, ``TickInputs.read_errors``' key)."""

    ARM = "arm"
    FORCE_SENSOR = "force_sensor"
    CUTTER = "cutter"
    CONSOLE = "console"
    WORLD = "world"
    """The simulated world (simulated hardware only)."""


DEVICE_ROLES: tuple[Role, ...] = (Role.ARM, Role.FORCE_SENSOR, Role.CUTTER, Role.CONSOLE)
"""The device roles every hardware profile must name, in the order they are opened."""


@dataclass(frozen=True, slots=True)
class WrenchSample:
    """One force/torque sample as the sensor sent it (not tared).

    ``sequence`` grows by one per new sample; a repeated sequence means no new sample arrived.
    ``t_s`` is the time the sample was taken, on the loop's clock. ``overrange`` mirrors the sensor's
    saturation/status bit: the values may then be wrong even when finite.
    """

    t_s: float
    sequence: int
    fx_n: float
    fy_n: float
    fz_n: float
    tx_nm: float
    ty_nm: float
    tz_nm: float
    overrange: bool = False
    status: int = 0


@dataclass(frozen=True, slots=True)
class JointState:
    """The arm's measured joint state. ``fault`` is the arm controller's own fault flag (protective stop,
    joint limit, drive error); ``fault_code`` its vendor code, 0 when none.

    ``external_force_n``: the arm's own estimate of the external force on its tool, (Fx, Fy, Fz) in N
    in the arm's *base frame* (what UR RTDE's ``actual_TCP_force`` and Franka's ``O_F_ext_hat_K`` report),
    as the force the environment exerts on the tool (the F/T sensor's sign convention); None when the
    arm has no such estimate. It is a second force channel, independent of the F/T sensor, that the
    safety layer cross-checks the sensor against; the core rotates it into the path frame.
    """

    t_s: float
    positions_rad: FloatArray
    velocities_rad_s: FloatArray
    fault: bool = False
    fault_code: int = 0
    external_force_n: tuple[float, float, float] | None = None


@dataclass(frozen=True, slots=True)
class CutterStatus:
    """The milling-cutter control box: spindle, pedal and CiA 402-like drive state.

    The spindle only turns while the box is enabled *and* the supervisor holds the pedal (as on the
    B.Braun box of the paper). ``fault_code`` is a CiA 402 error code (0x603F), 0 when none.
    """

    t_s: float
    spindle_speed_rpm: float
    spindle_setpoint_rpm: float
    enabled: bool
    pedal_held: bool
    fault: bool = False
    fault_code: int = 0


@dataclass(frozen=True, slots=True)
class ConsoleState:
    """The operator console. ``confirm_requested`` and ``abort_requested`` are button presses latched by
    the driver since the previous read (edges, so no press is lost between ticks); ``estop_pressed`` is
    the level of the emergency-stop circuit."""

    t_s: float
    estop_pressed: bool
    confirm_requested: bool = False
    abort_requested: bool = False


@dataclass(frozen=True, slots=True)
class ArmCommand:
    """Joint velocity command, one value per joint."""

    joint_velocities_rad_s: FloatArray


@dataclass(frozen=True, slots=True)
class CutterCommand:
    """Spindle command: ``enabled`` False stops the spindle (controlled spin-down)."""

    enabled: bool
    spindle_speed_rpm: float
