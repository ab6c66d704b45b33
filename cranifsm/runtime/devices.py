"""Open and close a run's hardware: every role of a hardware profile through the driver registry, and
for simulated hardware the world with the run's skull, scenario and seed."""

from __future__ import annotations

from typing import Any

from cranifsm.profiles import HardwareProfile
from drivers.registry import DriverSession, Hardware, open_hardware
from drivers.types import Role
from drivers.world import Scenario, SkullSpec, WorldSetup


def open_devices(
    hw_profile: HardwareProfile, skull: SkullSpec, scenario: Scenario, seed: int, realtime: bool = True
) -> Hardware:
    """Open every role of ``hw_profile``; a simulated world gets ``skull``, ``scenario`` and ``seed``;
    ``realtime``: whether the loop runs on the wall clock.
    Raises ``DriverError`` subclasses when a device cannot be reached (``DriverConfigError`` on bad
    options)."""
    model = hw_profile.arm.model()
    rate_hz = hw_profile.loop.rate_hz
    world_setup = None
    if hw_profile.simulated:
        world_setup = WorldSetup(
            skull=skull,
            scenario=scenario,
            entry_point_m=hw_profile.setup.entry_point_m,
            feed_direction=hw_profile.setup.feed_direction,
            seed=seed,
            loop_rate_hz=rate_hz,
            mount=hw_profile.mount.sensor_mount(),
        )
    session = DriverSession(
        arm_model=model, loop_rate_hz=rate_hz, world=world_setup, seed=seed, realtime=realtime
    )
    roles: dict[Role, tuple[str, Any]] = {
        Role(role): (name, hw_profile.role_options(role)) for role, name in hw_profile.drivers.items()
    }
    return open_hardware(roles, session)


def close_devices(hardware: Hardware) -> None:
    """Hold the arm, stop the spindle, then close every driver. The hold and the stop are tried even
    when one of them raises (a lost link must not keep the other device running), and the first error
    is raised after the drivers were closed."""
    errors: list[Exception] = []
    for stop in (hardware.arm.hold, hardware.cutter.stop):
        try:
            stop()
        except Exception as exc:
            errors.append(exc)
    try:
        hardware.close()
    except Exception as exc:
        errors.append(exc)
    if errors:
        raise errors[0]
