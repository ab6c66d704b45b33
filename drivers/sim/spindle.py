"""The milling cutter's spindle drive, a CiA 402-like velocity drive behind the control box.

The spindle turns only while the box is enabled, the supervisor holds the pedal, and the drive is
healthy. Its speed ramps toward the set-point at ``max_speed / spin_up_s`` and down at
``max_speed / spin_down_s``. A drive fault or the hardware e-stop switches the drive off and *latches*
it off: as a CiA 402 drive after a fault or a safe-torque-off, it restarts only after it was commanded
disabled and then enabled again (no automatic restart, IEC 60204-1).

A quick stop (``quick_stop``, the box's stop input) brakes: the CiA 402 quick-stop ramp (object 0x6085,
quick-stop deceleration) takes the spindle from top speed to rest in ``QUICK_STOP_S``, or faster if its
ordinary spin-down is faster. The braking holds until the box is enabled again.
"""

from __future__ import annotations

import math

DEFAULT_MAX_SPEED_RPM = 80_000.0
"""The craniotome motor's top speed (the B.Braun/Aesculap class of the paper), unless the hardware
profile's cutter options set ``max_speed_rpm``."""

CUTTING_SPEED_FRACTION = 0.9
"""The burr cuts bone only at or above this fraction of its set-point; below it the cutter stalls."""

STALL_STOP_S = 0.01
"""A stalled burr stops from full speed within this time (two ticks at 200 Hz): the bone blocks it."""

QUICK_STOP_S = 0.3
"""The quick-stop ramp from top speed to rest: an electrically braked craniotome motor of the paper's
class stops within a few tenths of a second (80,000 rpm in 0.3 s is 28,000 rad/s², within what the
drive's braking resistor absorbs for a burr's small inertia)."""

CIA402_NO_FAULT = 0x0000
CIA402_OVERCURRENT = 0x2310
"""CiA 402 error code (object 0x603F) of an injected ``spindle_fault``: continuous over-current."""


class SpindleDrive:
    """Spindle speed, the box's command, and the drive's fault/e-stop restart latch.

    The command is one tuple attribute so ``quick_stop`` (from the watchdog's thread) is one
    assignment and never races half a command.
    """

    __slots__ = (
        "_braking",
        "_latched_off",
        "command",
        "max_speed_rpm",
        "speed_rpm",
        "spin_down_s",
        "spin_up_s",
    )

    def __init__(
        self, spin_up_s: float, spin_down_s: float, max_speed_rpm: float = DEFAULT_MAX_SPEED_RPM
    ) -> None:
        self.spin_up_s = spin_up_s
        self.spin_down_s = spin_down_s
        self.max_speed_rpm = max_speed_rpm
        self.speed_rpm = 0.0
        self.command: tuple[bool, float] = (False, 0.0)
        self._latched_off = False
        self._braking = False

    def set_command(self, enabled: bool, setpoint_rpm: float) -> None:
        """Enable/disable the drive and set its speed (clamped to 0 … max speed; a non-finite speed is
        taken as 0). A disable command also acknowledges a latched fault or e-stop."""
        setpoint = float(setpoint_rpm)
        setpoint = min(max(setpoint, 0.0), self.max_speed_rpm) if math.isfinite(setpoint) else 0.0
        if not enabled:
            self._latched_off = False
        else:
            self._braking = False
        self.command = (bool(enabled), setpoint)

    def quick_stop(self) -> None:
        """Disable the drive now, keeping the set-point (safe from any thread: the command is one
        assignment). Like any disable it acknowledges a latched fault or e-stop."""
        self.command = (False, self.command[1])
        self._latched_off = False
        self._braking = True

    @property
    def enabled(self) -> bool:
        """The drive's enable state: commanded on and not latched off by a fault or e-stop."""
        return self.command[0] and not self._latched_off

    @property
    def setpoint_rpm(self) -> float:
        return self.command[1]

    def at_cutting_speed(self) -> bool:
        """Whether the burr turns fast enough to cut (≥ ``CUTTING_SPEED_FRACTION`` of a set-point > 0)."""
        setpoint = self.command[1]
        return setpoint > 0.0 and self.speed_rpm >= CUTTING_SPEED_FRACTION * setpoint

    def step(
        self,
        dt_s: float,
        *,
        pedal_held: bool,
        drive_fault: bool,
        estop: bool,
        no_start: bool,
        stalled: bool,
    ) -> None:
        """Advance the speed by ``dt_s`` under the conditions at the step's start.

        ``no_start``: the drive takes the enable but produces no torque, so the spindle coasts down;
        ``stalled``: the burr is blocked and stops within ``STALL_STOP_S``.
        """
        if drive_fault or estop:
            self._latched_off = True
        running = self.enabled and pedal_held and not (drive_fault or estop or no_start)
        target = self.command[1] if running else 0.0
        speed = self.speed_rpm
        if stalled:
            speed = max(0.0, speed - self.max_speed_rpm * dt_s / STALL_STOP_S)
        elif speed < target:
            speed = (
                target
                if self.spin_up_s <= 0.0
                else min(target, speed + self.max_speed_rpm * dt_s / self.spin_up_s)
            )
        elif speed > target:
            down_s = min(self.spin_down_s, QUICK_STOP_S) if self._braking else self.spin_down_s
            speed = target if down_s <= 0.0 else max(target, speed - self.max_speed_rpm * dt_s / down_s)
        self.speed_rpm = speed
