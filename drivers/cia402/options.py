"""The ``[cutter]`` options of a hardware profile for the ``cia402`` family, checked.

Every bad value is a ``DriverConfigError`` naming ``cutter.KEY`` and the accepted range; an unknown
key is one too. The defaults and their reasons:

- ``heartbeat_producer_ms`` 20: written to the drive's 0x1017 at set-up; five heartbeats fit in the
  default timeout, so one or two lost frames on a loaded bus do not trip it.
- ``heartbeat_timeout_ms`` 100: how long the driver trusts a silent drive. At the fastest feed
  (0.2 mm/s) the cutter moves 0.02 mm in that time, far below what the force limits protect, and the
  drive's own reaction (its 0x6007 abort-connection option) stops the spindle if the master is gone.
  CiA 301 has the consumer time above the producer time; it must be at least twice it here.
- ``pdo_timeout_ms`` 50: TPDOs come every drive cycle (5 ms at 200 Hz), so ten missing cycles mean
  the speed, pedal and state the driver reports are stale even while the heartbeat goes on.
- ``rpdo_deadline_ms`` 100: written to the drive's RPDO1 event timer (0x1400 sub 5), the drive's
  supervision of the controller. The driver sends RPDO1 every tick (5 ms); the loop's own watchdog
  stops the spindle after 100 ms without a tick when the process lives; this is the backstop when
  it does not: a dead controller leaves the spindle quick-stopping after 100 ms. 0: not written (a
  drive without RPDO deadline monitoring; then set its heartbeat consumer or node guarding instead).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers.cia402 import objects
from drivers.errors import DriverConfigError

OPTIONS_SOURCE = "hardware profile"
CAN_BITRATES = (10_000, 20_000, 50_000, 125_000, 250_000, 500_000, 800_000, 1_000_000)
"""The CiA 301 bit rates."""
MIN_HEARTBEAT_PRODUCER_MS = 1
MAX_HEARTBEAT_PRODUCER_MS = 1000
HEARTBEAT_TIMEOUT_FACTOR = 2.0
"""The timeout must be at least this many producer periods."""
MAX_TIMEOUT_MS = 1000.0
"""A drive silent for longer than a second must not still count as answering."""
MAX_SETUP_TIMEOUT_S = 30.0
MIN_RPDO_DEADLINE_MS = 10
DEFAULT_MAX_SPEED_RPM = 80_000.0
MAX_SPEED_LIMIT_RPM = 200_000.0
"""Above any craniotome motor: a larger value is a typo (e.g. a factor applied twice)."""
MAX_UNITS_PER_RPM = 10_000.0
"""The top speed in velocity units must fit the INTEGER32 target velocity (2.1e9 > 200,000 × 10,000)."""


@dataclass(frozen=True)
class CiA402Options:
    interface: str = "socketcan"
    channel: str = "can0"
    bitrate: int | None = 500_000
    node_id: int = 1
    heartbeat_producer_ms: int = 20
    heartbeat_timeout_ms: float = 100.0
    pdo_timeout_ms: float = 50.0
    rpdo_deadline_ms: int = 100
    velocity_units_per_rpm: float = 1.0
    pedal_bit: int = objects.DEFAULT_PEDAL_BIT
    max_speed_rpm: float = DEFAULT_MAX_SPEED_RPM
    setup_timeout_s: float = 2.0
    eds: Path = objects.EDS_PATH

    @property
    def heartbeat_timeout_s(self) -> float:
        return self.heartbeat_timeout_ms / 1000.0

    @property
    def pdo_timeout_s(self) -> float:
        return self.pdo_timeout_ms / 1000.0

    def describe(self) -> str:
        """``interface channel (bitrate), node N`` for messages."""
        rate = f" at {self.bitrate} bit/s" if self.bitrate else ""
        return f"{self.interface} channel {self.channel!r}{rate}, node {self.node_id}"


KNOWN = frozenset(CiA402Options.__dataclass_fields__)


def _bad(key: str, reason: str) -> DriverConfigError:
    return DriverConfigError(OPTIONS_SOURCE, f"cutter.{key}", reason)


def _number(options: Mapping[str, Any], key: str, default: float, low: float, high: float) -> float:
    value = options.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _bad(key, f"must be a number (got {value!r})")
    if not low < value <= high:
        raise _bad(key, f"{value} is outside ({low}, {high}]")
    return float(value)


def _integer(options: Mapping[str, Any], key: str, default: int, low: int, high: int) -> int:
    value = options.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int):
        raise _bad(key, f"must be an integer (got {value!r})")
    if not low <= value <= high:
        raise _bad(key, f"{value} is outside [{low}, {high}]")
    return value


def _text(options: Mapping[str, Any], key: str, default: str) -> str:
    value = options.get(key, default)
    if isinstance(value, int) and not isinstance(value, bool) and key == "channel":
        value = str(value)  # python-can accepts numbered channels (e.g. PCAN, Kvaser)
    if not isinstance(value, str) or not value.strip():
        raise _bad(key, f"must be a non-empty string (got {value!r})")
    return value


def _rpdo_deadline(options: Mapping[str, Any]) -> int:
    value = _integer(options, "rpdo_deadline_ms", 100, 0, int(MAX_TIMEOUT_MS))
    if 0 < value < MIN_RPDO_DEADLINE_MS:
        raise _bad(
            "rpdo_deadline_ms",
            f"{value} ms is under {MIN_RPDO_DEADLINE_MS} ms (two ticks at 200 Hz): "
            "one late tick would stop the spindle",
        )
    return value


def parse_options(options: Mapping[str, Any]) -> CiA402Options:
    """The checked options. Raises ``DriverConfigError``."""
    for key in options:
        if key not in KNOWN:
            raise _bad(key, f"unknown key (known: {', '.join(sorted(KNOWN))})")
    bitrate = options.get("bitrate", CiA402Options.bitrate)
    if bitrate is not None and (isinstance(bitrate, bool) or bitrate not in CAN_BITRATES):
        raise _bad("bitrate", f"{bitrate!r} is not a CiA 301 bit rate {list(CAN_BITRATES)}")
    producer_ms = _integer(
        options, "heartbeat_producer_ms", 20, MIN_HEARTBEAT_PRODUCER_MS, MAX_HEARTBEAT_PRODUCER_MS
    )
    timeout_ms = _number(options, "heartbeat_timeout_ms", 100.0, 0.0, MAX_TIMEOUT_MS)
    if timeout_ms < HEARTBEAT_TIMEOUT_FACTOR * producer_ms:
        raise _bad(
            "heartbeat_timeout_ms",
            f"{timeout_ms} ms is less than {HEARTBEAT_TIMEOUT_FACTOR:g} heartbeat periods "
            f"({producer_ms} ms each): one late heartbeat would trip it",
        )
    eds = options.get("eds", str(objects.EDS_PATH))
    if not isinstance(eds, str) or not Path(eds).is_file():
        raise _bad("eds", f"{eds!r} is not a file")
    return CiA402Options(
        interface=_text(options, "interface", CiA402Options.interface),
        channel=_text(options, "channel", CiA402Options.channel),
        bitrate=bitrate,
        node_id=_integer(options, "node_id", 1, objects.NODE_ID_MIN, objects.NODE_ID_MAX),
        heartbeat_producer_ms=producer_ms,
        heartbeat_timeout_ms=timeout_ms,
        pdo_timeout_ms=_number(options, "pdo_timeout_ms", 50.0, 0.0, MAX_TIMEOUT_MS),
        rpdo_deadline_ms=_rpdo_deadline(options),
        velocity_units_per_rpm=_number(options, "velocity_units_per_rpm", 1.0, 0.0, MAX_UNITS_PER_RPM),
        pedal_bit=_integer(options, "pedal_bit", objects.DEFAULT_PEDAL_BIT, 0, 31),
        max_speed_rpm=_number(options, "max_speed_rpm", DEFAULT_MAX_SPEED_RPM, 0.0, MAX_SPEED_LIMIT_RPM),
        setup_timeout_s=_number(options, "setup_timeout_s", 2.0, 0.0, MAX_SETUP_TIMEOUT_S),
        eds=Path(eds),
    )
