"""SimFamily through the registry: every role from one family, one shared world, option checks."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from simrig import ARM_MODEL, PROFILE

from drivers.dh import tool_pose
from drivers.errors import DriverConfigError
from drivers.interfaces import Arm, Console, CutterBox, ForceSensor
from drivers.registry import DriverSession, Role, load_family, open_hardware
from drivers.sim import SimFamily, SimWorld
from drivers.types import ArmCommand, CutterCommand

ROLES: tuple[Role, ...] = ("world", "arm", "force_sensor", "cutter", "console")


def profile_roles() -> dict[Role, tuple[str, dict[str, Any]]]:
    """The roles of profiles/hardware/sim.toml with the options the profile gives them (the arm's
    options table is ``[arm.options]``, empty in sim.toml; the cutter's is ``[cutter]``)."""
    options: dict[str, dict[str, Any]] = {
        "arm": dict(PROFILE["arm"].get("options", {})),
        "cutter": dict(PROFILE["cutter"]),
    }
    return {role: (PROFILE["drivers"][role], options.get(role, {})) for role in ROLES}


def test_entry_point_loads_the_family() -> None:
    assert load_family("sim") is SimFamily
    assert SimFamily.roles == frozenset(ROLES)


def test_open_hardware_gives_every_role_on_one_world(session: DriverSession) -> None:
    hw = open_hardware(profile_roles(), session)
    try:
        assert isinstance(hw.world, SimWorld)
        assert isinstance(hw.arm, Arm) and isinstance(hw.force_sensor, ForceSensor)
        assert isinstance(hw.cutter, CutterBox) and isinstance(hw.console, Console)
        world = hw.world
        # The home pose of sim.toml is left of and above the entry point (0.6, 0, 0.15).
        home_tip = tool_pose(ARM_MODEL, np.array(ARM_MODEL.home_rad))[:3, 3]
        truth = world.truth()
        assert truth.path_position_mm == pytest.approx(1000 * (home_tip[0] - 0.600), abs=1e-9)
        assert truth.deformation_mm == pytest.approx(1000 * (home_tip[2] - 0.150), abs=1e-9)
        assert truth.feed_force_n == 0.0 and truth.vertical_force_n == 0.0
        # A command through the arm driver moves the world's arm at the next step.
        q0 = hw.arm.read_state().positions_rad.copy()
        command = np.zeros(ARM_MODEL.dof)
        command[0] = 0.1
        hw.arm.command_velocity(ArmCommand(command))
        hw.cutter.command(CutterCommand(enabled=True, spindle_speed_rpm=60_000.0))
        world.step(1.0 / session.loop_rate_hz)
        state = hw.arm.read_state()
        assert state.t_s == pytest.approx(0.005) and state.positions_rad[0] > q0[0]
        assert hw.cutter.read_status().spindle_setpoint_rpm == 60_000.0
        sample = hw.force_sensor.read()
        assert sample is not None and sample.t_s == pytest.approx(0.005)
        assert hw.console.read().t_s == pytest.approx(0.005)
    finally:
        hw.close()


def test_devices_opened_before_the_world_share_it(session: DriverSession) -> None:
    family = SimFamily(session)
    arm = family.open("arm", {})
    world = family.open("world", {})
    assert isinstance(world, SimWorld) and isinstance(arm, Arm)
    world.step(0.005)
    assert arm.read_state().t_s == pytest.approx(0.005)
    assert family.open("world", {}) is world


def test_no_world_setup_is_a_config_error() -> None:
    family = SimFamily(DriverSession(arm_model=ARM_MODEL, loop_rate_hz=200.0, world=None))
    with pytest.raises(DriverConfigError) as err:
        family.open("arm", {})
    assert err.value.key == "world"


@pytest.mark.parametrize(
    ("role", "options", "key"),
    [
        ("cutter", {"max_speed_rpm": -5.0}, "cutter.max_speed_rpm"),
        ("cutter", {"max_speed_rpm": "fast"}, "cutter.max_speed_rpm"),
        ("cutter", {"max_speed": 80000.0}, "cutter.max_speed"),
        ("force_sensor", {"noise_n": 0.1}, "force_sensor.noise_n"),  # rate_hz, latency_s only
        ("arm", {"dh": []}, "arm.dh"),
    ],
)
def test_bad_options_are_config_errors(
    session: DriverSession, role: Role, options: dict[str, Any], key: str
) -> None:
    with pytest.raises(DriverConfigError) as err:
        SimFamily(session).open(role, options)
    assert err.value.key == key


def test_cutter_option_sets_the_max_speed(session: DriverSession) -> None:
    family = SimFamily(session)
    cutter = family.open("cutter", {"max_speed_rpm": 40_000.0})
    assert isinstance(cutter, CutterBox)
    cutter.command(CutterCommand(enabled=True, spindle_speed_rpm=60_000.0))
    assert cutter.read_status().spindle_setpoint_rpm == 40_000.0


@pytest.mark.parametrize(
    ("feed_direction", "reason"),
    [
        ((0.0, 0.0, 1.0), "must be horizontal"),
        ((1.0, 0.0, 0.5), "must be horizontal"),
        ((0.0, 0.0, 0.0), "must be a non-zero vector"),
        ((math.nan, 0.0, 0.0), "must be a non-zero vector"),
        ((math.inf, 0.0, 0.0), "must be a non-zero vector"),
    ],
)
def test_a_bad_feed_direction_is_refused(
    session: DriverSession, feed_direction: tuple[float, float, float], reason: str
) -> None:
    assert session.world is not None
    bad = replace(session, world=replace(session.world, feed_direction=feed_direction))
    with pytest.raises(DriverConfigError, match=reason) as info:
        SimFamily(bad).open("world", {})
    assert info.value.key == "feed_direction"


def test_an_unknown_role_is_refused_not_opened_as_something_else(session: DriverSession) -> None:
    with pytest.raises(DriverConfigError, match="the simulated hardware has no such role") as info:
        SimFamily(session).open("gripper", {})  # type: ignore[arg-type]
    assert info.value.key == "gripper"
