"""``NetFTFamily``: the ATI Net F/T over UDP as a driver family (name ``ati_netft``, role ``force_sensor``).

Options (the hardware profile's ``[force_sensor]`` table):

- ``host`` (required): the box's IP address or name;
- ``port``: its RDT port (default 49152);
- ``rate_hz``: the RDT output rate configured on the box (default 1000; the box offers up to 7000);
- ``counts_per_force``, ``counts_per_torque``: the box's calibration counts per N and per N·m (default
  1,000,000 each; read them from the box's web page or ``netftapi2.xml``: cfgcpf, cfgcpt);
- ``timeout_ms``: no record for this long is a ``SensorTimeoutError`` (default 100);
- ``start_timeout_ms``: how long opening waits for the first record (default 1000).
"""

from __future__ import annotations

import socket
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from drivers.ati_netft.codec import DEFAULT_COUNTS_PER_FORCE, DEFAULT_COUNTS_PER_TORQUE, RDT_PORT
from drivers.ati_netft.driver import NetFTSensor
from drivers.errors import DriverConfigError
from drivers.interfaces import Driver
from drivers.options import OPTIONS_SOURCE, check_keys, number, text
from drivers.registry import DriverFamily, Role
from drivers.world import SimulatedWorld

KNOWN_OPTIONS = frozenset(
    {"host", "port", "rate_hz", "counts_per_force", "counts_per_torque", "timeout_ms", "start_timeout_ms"}
)
DEFAULT_RATE_HZ = 1000.0
MAX_RATE_HZ = 7000.0
"""The Net F/T's fastest RDT output rate."""
DEFAULT_TIMEOUT_MS = 100.0
"""20 periods of the 200 Hz loop: longer than the safety monitor's staleness limit (which trips first),
short enough that a dead link is named within a tenth of a second."""
DEFAULT_START_TIMEOUT_MS = 1000.0
MAX_TIMEOUT_MS = 10_000.0
MAX_COUNTS = 1e9


class NetFTFamily(DriverFamily):
    """The force-sensor role over ATI's RDT protocol."""

    roles: ClassVar[frozenset[str]] = frozenset({"force_sensor"})

    def open(self, role: Role, options: Mapping[str, Any]) -> Driver | SimulatedWorld:
        if role != "force_sensor":
            raise DriverConfigError(OPTIONS_SOURCE, role, "the ati_netft family provides force_sensor only")
        return open_netft(options)


@dataclass(frozen=True)
class NetFTSettings:
    """The checked options (see the module)."""

    host: str
    port: int
    rate_hz: float
    counts_per_force: float
    counts_per_torque: float
    timeout_s: float
    start_timeout_s: float


def netft_settings(options: Mapping[str, Any], role: str = "force_sensor") -> NetFTSettings:
    """Check the options without touching the network (a name is resolved only at open). Raises
    ``DriverConfigError``."""
    check_keys(role, options, KNOWN_OPTIONS)
    return NetFTSettings(
        host=text(role, options, "host"),
        port=int(number(role, options, "port", RDT_PORT, 1, 65535, integer=True)),
        rate_hz=number(role, options, "rate_hz", DEFAULT_RATE_HZ, 1.0, MAX_RATE_HZ),
        counts_per_force=number(role, options, "counts_per_force", DEFAULT_COUNTS_PER_FORCE, 1.0, MAX_COUNTS),
        counts_per_torque=number(
            role, options, "counts_per_torque", DEFAULT_COUNTS_PER_TORQUE, 1.0, MAX_COUNTS
        ),
        timeout_s=number(role, options, "timeout_ms", DEFAULT_TIMEOUT_MS, 1.0, MAX_TIMEOUT_MS) / 1000.0,
        start_timeout_s=number(
            role, options, "start_timeout_ms", DEFAULT_START_TIMEOUT_MS, 1.0, MAX_TIMEOUT_MS
        )
        / 1000.0,
    )


def open_netft(options: Mapping[str, Any], role: str = "force_sensor") -> NetFTSensor:
    """A ``NetFTSensor`` from checked options. Raises ``DriverConfigError`` and ``SensorNoAnswerError``."""
    settings = netft_settings(options, role)
    return NetFTSensor(
        _resolve(role, settings.host),
        settings.port,
        rate_hz=settings.rate_hz,
        counts_per_force=settings.counts_per_force,
        counts_per_torque=settings.counts_per_torque,
        timeout_s=settings.timeout_s,
        start_timeout_s=settings.start_timeout_s,
    )


def _resolve(role: str, host: str) -> str:
    """The IPv4 address of ``host``. Raises ``DriverConfigError`` for a name that does not resolve."""
    try:
        infos = socket.getaddrinfo(host, None, socket.AF_INET, socket.SOCK_DGRAM)
    except (OSError, UnicodeError) as exc:
        raise DriverConfigError(OPTIONS_SOURCE, f"{role}.host", f"cannot resolve {host!r}: {exc}") from None
    return str(infos[0][4][0])
