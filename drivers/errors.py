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


class DriverContractError(DriverError):
    """A driver's hook returned something its interface does not allow (a family's bug, not the device's)."""


class SensorFrameError(DriverError):
    """Bytes from the force/torque sensor are not a valid frame (length, header, CRC). Codecs raise a
    subclass of it; drivers count it as a bad frame and go on."""


class SensorNoAnswerError(SensorCommunicationError):
    """The force/torque sensor sent nothing valid within its start-up timeout (wrong address, port or baud
    rate, a device that is off, or a peer that speaks another protocol)."""


class SensorTimeoutError(SensorCommunicationError):
    """The force/torque sensor stopped streaming: nothing valid for longer than its receive timeout."""


class SensorLinkError(SensorCommunicationError):
    """The transport to the force/torque sensor failed (socket or serial-port error)."""


class SensorOpenError(SensorCommunicationError):
    """The transport to the force/torque sensor cannot be opened (no such serial port, no permission)."""


class SensorSetupError(SensorCommunicationError):
    """The force/torque sensor answered a set-up command with an error (a setting it does not accept)."""
