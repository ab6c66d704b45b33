"""``SimFamily``: the simulated hardware as a driver family (entry point ``sim``).

One family instance builds one ``SimWorld`` from the session's ``WorldSetup`` and arm model, on the
first ``open`` of any role, and attaches every device it opens to that same world.

Options per role (from the hardware profile): ``cutter`` takes ``max_speed_rpm`` (default 80000,
range ``MAX_SPEED_RPM``); ``force_sensor`` takes ``rate_hz`` (samples per second, default the
scenario's, 200) and ``latency_s`` (the sample's age, s, rounded to whole sample periods; default the
scenario's one period), which a scenario's own ``[sensor]`` values override, within the scenario's
sensor ranges; the other roles take none (the arm's kinematics come from the session's ``ArmModel``,
the world's from its ``WorldSetup``). An unknown key or a value out of range is a ``DriverConfigError``
(the core reports it as bad input in the hardware profile).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

from drivers.bounds import Range
from drivers.errors import DriverConfigError
from drivers.interfaces import Driver
from drivers.registry import DriverFamily, DriverSession
from drivers.sim.devices import SimArm, SimConsole, SimCutterBox, SimForceSensor
from drivers.sim.spindle import DEFAULT_MAX_SPEED_RPM
from drivers.sim.world import SimWorld
from drivers.types import Role
from drivers.world import SimulatedWorld

OPTIONS_SOURCE = "hardware profile"
"""``DriverConfigError.source`` for bad driver options (the family is not told the file's name)."""

KNOWN_OPTIONS: dict[str, frozenset[str]] = {
    "world": frozenset(),
    "arm": frozenset(),
    "force_sensor": frozenset({"rate_hz", "latency_s"}),
    "cutter": frozenset({"max_speed_rpm"}),
    "console": frozenset(),
}

MAX_SPEED_RPM = Range(
    1000.0, 200_000.0, "rpm",
    "the drive's top speed: craniotomes turn 40,000-90,000 rpm; 200,000 is a dental turbine's",
)  # fmt: skip


class SimFamily(DriverFamily):
    """Every role of the simulated hardware, sharing one world."""

    roles: ClassVar[frozenset[str]] = frozenset({"world", "arm", "force_sensor", "cutter", "console"})

    def __init__(self, session: DriverSession) -> None:
        super().__init__(session)
        self._world: SimWorld | None = None

    @property
    def world(self) -> SimWorld:
        """The family's world, built on first need. Raises ``DriverConfigError`` without a world setup."""
        if self._world is None:
            setup = self.session.world
            if setup is None:
                raise DriverConfigError(
                    OPTIONS_SOURCE,
                    "world",
                    "the simulated hardware needs a world setup (DriverSession.world)",
                )
            self._world = SimWorld(setup, self.session.arm_model)
        return self._world

    def open(self, role: Role, options: Mapping[str, Any]) -> Driver | SimulatedWorld:
        known = KNOWN_OPTIONS.get(role)
        if known is None:
            raise DriverConfigError(OPTIONS_SOURCE, role, "the simulated hardware has no such role")
        for key in options:
            if key not in known:
                raise DriverConfigError(OPTIONS_SOURCE, f"{role}.{key}", "unknown key")
        world = self.world
        if role == Role.WORLD:
            return world
        if role == Role.ARM:
            return SimArm(world)
        if role == Role.FORCE_SENSOR:
            rate_hz = _number(options, "rate_hz", low=0.0)
            latency_s = _number(options, "latency_s", low=0.0, inclusive=True)
            try:
                world.configure_sensor(rate_hz, latency_s)
            except ValueError as exc:
                raise DriverConfigError(OPTIONS_SOURCE, "force_sensor", str(exc).splitlines()[0]) from None
            return SimForceSensor(world)
        if role == Role.CUTTER:
            return SimCutterBox(world, _max_speed_rpm(options))
        return SimConsole(world)

    def close(self) -> None:
        self._world = None


def _max_speed_rpm(options: Mapping[str, Any]) -> float:
    value = options.get("max_speed_rpm", DEFAULT_MAX_SPEED_RPM)
    try:
        result: float = MAX_SPEED_RPM.validate(value)
    except ValueError as exc:
        raise DriverConfigError(OPTIONS_SOURCE, "cutter.max_speed_rpm", f"{exc} (got {value!r})") from None
    return result


def _number(options: Mapping[str, Any], key: str, *, low: float, inclusive: bool = False) -> float | None:
    """The force sensor's option ``key`` as a float (None when absent); above ``low`` (or equal, if
    ``inclusive``) and finite, else ``DriverConfigError``."""
    if key not in options:
        return None
    value = options[key]
    number = not isinstance(value, bool) and isinstance(value, int | float) and math.isfinite(value)
    if not number or not (value >= low if inclusive else value > low):
        bound = f"at least {low}" if inclusive else f"above {low}"
        raise DriverConfigError(
            OPTIONS_SOURCE, f"force_sensor.{key}", f"must be a finite number {bound} (got {value!r})"
        )
    return float(value)
