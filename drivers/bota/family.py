"""``BotaFamily``: Bota Systems gen0 serial F/T sensors as a driver family (name ``bota_serial``, role
``force_sensor``).

Options (the hardware profile's ``[force_sensor]`` table):

- ``port`` (required): the serial device, e.g. ``/dev/ttyUSB0`` (a udev symlink by serial number is
  better: ``/dev/serial/by-id/...``);
- ``baud_rate``: 9600, 57600, 115200, 230400 or 460800 (default 460800, the sensor's default);
- ``sinc_length``: the sensor's filter length, 51 to 512 (default 256: 200 Hz);
- ``timeout_ms``: no valid frame for this long is a ``SensorTimeoutError`` (default 100);
- ``setup_timeout_ms``: how long each set-up command waits for its reply (default 3000: the sensor
  reboots when the port opens).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from drivers.bota.codec import (
    BAUD_RATES,
    DEFAULT_BAUD_RATE,
    DEFAULT_SINC_LENGTH,
    SINC_LENGTH_MAX,
    SINC_LENGTH_MIN,
)
from drivers.bota.driver import BotaSerialSensor
from drivers.errors import DriverConfigError
from drivers.interfaces import Driver
from drivers.options import OPTIONS_SOURCE, check_keys, number, text
from drivers.registry import DriverFamily, Role
from drivers.world import SimulatedWorld

KNOWN_OPTIONS = frozenset({"port", "baud_rate", "sinc_length", "timeout_ms", "setup_timeout_ms"})
DEFAULT_TIMEOUT_MS = 100.0
"""20 periods at 200 Hz: longer than the safety monitor's staleness limit (which trips first)."""
DEFAULT_SETUP_TIMEOUT_MS = 3000.0
"""The sensor reboots when the port opens and answers after about 3 s (the vendor's driver waits 3 s)."""
MAX_TIMEOUT_MS = 10_000.0


class BotaFamily(DriverFamily):
    """The force-sensor role over Bota's gen0 serial protocol."""

    roles: ClassVar[frozenset[str]] = frozenset({"force_sensor"})

    def open(self, role: Role, options: Mapping[str, Any]) -> Driver | SimulatedWorld:
        if role != "force_sensor":
            raise DriverConfigError(OPTIONS_SOURCE, role, "the bota_serial family provides force_sensor only")
        return open_bota(options)


@dataclass(frozen=True)
class BotaSettings:
    """The checked options (see the module)."""

    port: str
    baud_rate: int
    sinc_length: int
    timeout_s: float
    setup_timeout_s: float


def bota_settings(options: Mapping[str, Any], role: str = "force_sensor") -> BotaSettings:
    """Check the options without opening the port. Raises ``DriverConfigError``."""
    check_keys(role, options, KNOWN_OPTIONS)
    port = text(role, options, "port")
    baud = int(number(role, options, "baud_rate", DEFAULT_BAUD_RATE, 0, 10**7, integer=True))
    if baud not in BAUD_RATES:
        raise DriverConfigError(
            OPTIONS_SOURCE,
            f"{role}.baud_rate",
            f"must be one of {', '.join(map(str, BAUD_RATES))} (got {baud})",
        )
    sinc = number(
        role, options, "sinc_length", DEFAULT_SINC_LENGTH, SINC_LENGTH_MIN, SINC_LENGTH_MAX, integer=True
    )
    timeout_ms = number(role, options, "timeout_ms", DEFAULT_TIMEOUT_MS, 1.0, MAX_TIMEOUT_MS)
    setup_ms = number(role, options, "setup_timeout_ms", DEFAULT_SETUP_TIMEOUT_MS, 1.0, MAX_TIMEOUT_MS)
    return BotaSettings(port, baud, int(sinc), timeout_ms / 1000.0, setup_ms / 1000.0)


def open_bota(options: Mapping[str, Any], role: str = "force_sensor") -> BotaSerialSensor:
    """A ``BotaSerialSensor`` from checked options. Raises ``DriverConfigError`` and the sensor's errors."""
    settings = bota_settings(options, role)
    return BotaSerialSensor(
        settings.port,
        baud_rate=settings.baud_rate,
        sinc_length=settings.sinc_length,
        timeout_s=settings.timeout_s,
        setup_timeout_s=settings.setup_timeout_s,
    )
