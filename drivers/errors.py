"""One exception per driver failure mode (the python-can way: callers catch what they can handle)."""

from __future__ import annotations


class DriverError(Exception):
    """Base class of every driver error."""


class DriverNotFoundError(DriverError):
    """No driver family of that name is registered under the entry-point group ``cranifsm.drivers``."""


class DriverUnavailableError(DriverNotFoundError):
    """The family is registered but cannot be imported: a package it needs is not installed. ``str()``
    is one line naming the family, the missing module and the extra that installs it."""


class DriverConfigError(DriverError):
    """A driver's configuration (hardware profile section or scenario file) is invalid.

    ``source`` names the file, ``key`` the dotted key path, ``reason`` says what is wrong; ``str()`` is
    one line: ``source: key: reason``.
    """

    def __init__(self, source: str, key: str, reason: str) -> None:
        self.source = source
        self.key = key
        self.reason = reason
        super().__init__(f"{source}: {key}: {reason}")


class DriverRoleError(DriverError):
    """The family cannot provide the role a hardware profile asked of it."""


class ArmCommunicationError(DriverError):
    """The arm controller did not answer (link down, timeout)."""


class SensorCommunicationError(DriverError):
    """The force/torque sensor link failed (socket, serial port or CAN bus error)."""


class CutterCommunicationError(DriverError):
    """The milling-cutter control box did not answer (lost heartbeat, bus error)."""


class ConsoleCommunicationError(DriverError):
    """The operator console did not answer."""
