"""The driver interfaces the core programs against.

Contract for every method that sends a command: it returns quickly (well under one control period) and
never blocks on the device. ``hold()`` and ``stop()`` are the emergency paths: they must be safe to call
from another thread (the safety watchdog's) at any time, must not raise, and must leave the device in
its safe state (arm holding position, spindle stopped) even if the link is half broken.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from drivers.dh import ArmModel
from drivers.types import ArmCommand, ConsoleState, CutterCommand, CutterStatus, JointState, WrenchSample


class Driver:
    """Common life cycle: drivers are opened by their family and closed once."""

    def close(self) -> None:
        """Release the device; the default has nothing to release."""


class Arm(Driver, ABC):
    """A joint-velocity-controlled robot arm."""

    @property
    @abstractmethod
    def model(self) -> ArmModel:
        """The arm's kinematic description (DH table, joint limits, tool offset)."""

    @abstractmethod
    def read_state(self) -> JointState:
        """The newest joint state. Raises ``ArmCommunicationError`` when the arm does not answer."""

    @abstractmethod
    def command_velocity(self, command: ArmCommand) -> None:
        """Send joint velocities for the next period. Raises ``ArmCommunicationError``."""

    @abstractmethod
    def hold(self) -> None:
        """Stop all joints and hold position. Thread-safe, never raises."""


class ForceSensor(Driver, ABC):
    """A 6-axis force/torque sensor streaming at ``rate_hz``."""

    @property
    @abstractmethod
    def rate_hz(self) -> float:
        """The sensor's sample rate."""

    @abstractmethod
    def read(self) -> WrenchSample | None:
        """The newest sample (the same object again if none arrived since), or None before the first.
        Raises ``SensorCommunicationError`` when the link fails."""


class CutterBox(Driver, ABC):
    """The milling-cutter control box: spindle drive and the supervisor's pedal."""

    @abstractmethod
    def read_status(self) -> CutterStatus:
        """Spindle speed, set-point, pedal and drive state. Raises ``CutterCommunicationError``."""

    @abstractmethod
    def command(self, command: CutterCommand) -> None:
        """Enable/disable the spindle and set its speed. Raises ``CutterCommunicationError``."""

    @abstractmethod
    def stop(self) -> None:
        """Stop the spindle now (quick stop). Thread-safe, never raises."""


class Console(Driver, ABC):
    """The operator console: emergency stop, confirm and abort buttons."""

    @abstractmethod
    def read(self) -> ConsoleState:
        """The console state; button presses are latched until read. Raises ``ConsoleCommunicationError``."""
