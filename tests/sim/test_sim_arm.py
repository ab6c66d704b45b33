"""The simulated arm: forward kinematics, velocity lag, clamp, joint limits, hold, watchdog."""

from __future__ import annotations

import dataclasses
import math
import threading

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from simrig import ARM_MODEL, make_rig

from drivers.dh import tool_pose
from drivers.sim.arm import ARM_COMM_TIMEOUT_S, ARM_FAULT_JOINT_LIMIT, ArmDynamics, ToolKinematics
from drivers.types import ArmCommand

DT_S = 0.005
TAU_S = 0.02  # the scenario default arm time constant
AWAY = {"start_s_mm": -20.0, "start_height_mm": 50.0}


def joint_command(j: int, velocity_rad_s: float) -> ArmCommand:
    v = np.zeros(ARM_MODEL.dof)
    v[j] = velocity_rad_s
    return ArmCommand(v)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(min_value=-2.5, max_value=2.5), min_size=7, max_size=7))
def test_fast_kinematics_matches_dh(q: list[float]) -> None:
    expected = tool_pose(ARM_MODEL, np.array(q))[:3, 3]
    assert ToolKinematics(ARM_MODEL).position_m(q) == pytest.approx(tuple(expected), abs=1e-12)


def test_velocity_lag_63_percent_after_tau() -> None:
    rig = make_rig(**AWAY)
    c = 0.5
    q0 = rig.arm.read_state().positions_rad[2]
    for _ in range(round(TAU_S / DT_S)):
        rig.arm.command_velocity(joint_command(2, c))
        rig.step()
    state = rig.arm.read_state()
    assert state.velocities_rad_s[2] == pytest.approx(c * (1 - math.exp(-1)), rel=1e-9)
    # q(τ) − q0 = c·τ − c·τ·(1 − e^(−1)) = c·τ·e^(−1)
    assert state.positions_rad[2] - q0 == pytest.approx(c * TAU_S * math.exp(-1), rel=1e-9)
    assert not state.fault


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_velocity_clamped_to_the_joint_maximum(sign: float) -> None:
    rig = make_rig(**AWAY)
    vmax = math.radians(85.0)  # joint 1's limit in sim.toml
    for _ in range(round(10 * TAU_S / DT_S)):
        rig.arm.command_velocity(joint_command(0, sign * 10.0))
        rig.step()
    assert rig.arm.read_state().velocities_rad_s[0] == pytest.approx(sign * vmax, rel=1e-4)


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["upper", "lower"])
def test_joint_limit_protective_stop(sign: float) -> None:
    rig = make_rig(**AWAY)
    limit = sign * math.radians(170.0)  # joint 1's limits in sim.toml: ±170°, home 0°
    for _ in range(round(3.0 / DT_S)):  # 170° at 85°/s takes 2 s
        rig.arm.command_velocity(joint_command(0, sign * 10.0))
        rig.step()
    state = rig.arm.read_state()
    assert state.fault and state.fault_code == ARM_FAULT_JOINT_LIMIT
    assert state.positions_rad[0] == limit
    assert np.all(np.abs(state.velocities_rad_s) < 1e-9)
    # Commands are ignored: the arm does not move back.
    for _ in range(50):
        rig.arm.command_velocity(joint_command(0, -sign * 1.0))
        rig.step()
    after = rig.arm.read_state()
    assert after.positions_rad[0] == limit and after.fault


def test_hold_brakes_to_rest_and_works_from_another_thread() -> None:
    rig = make_rig(**AWAY)
    for _ in range(40):
        rig.arm.command_velocity(joint_command(3, 0.4))
        rig.step()
    assert rig.arm.read_state().velocities_rad_s[3] == pytest.approx(0.4, rel=1e-3)
    worker = threading.Thread(target=rig.arm.hold)
    worker.start()
    worker.join()
    for _ in range(round(10 * TAU_S / DT_S)):
        rig.step()
    state = rig.arm.read_state()
    # From 0.4 rad/s, ten time constants leave 0.4 · e^(−10) ≈ 2e-5 rad/s.
    assert abs(state.velocities_rad_s[3]) < 1e-4
    assert not state.fault


def test_watchdog_holds_after_the_command_timeout() -> None:
    rig = make_rig(**AWAY)
    for _ in range(40):
        rig.arm.command_velocity(joint_command(3, 0.4))
        rig.step()
    # No more commands: the last one is kept for 50 ms, then the arm brakes.
    for _ in range(round(ARM_COMM_TIMEOUT_S / DT_S)):
        rig.step()
    assert rig.arm.read_state().velocities_rad_s[3] == pytest.approx(0.4, rel=1e-3)
    for _ in range(round(5 * TAU_S / DT_S)):
        rig.step()
    assert rig.arm.read_state().velocities_rad_s[3] == pytest.approx(0.4 * math.exp(-5), rel=0.3)


def test_non_finite_command_holds() -> None:
    rig = make_rig(**AWAY)
    for _ in range(40):
        rig.arm.command_velocity(joint_command(3, 0.4))
        rig.step()
    bad = np.zeros(ARM_MODEL.dof)
    bad[1] = math.nan
    for _ in range(40):
        rig.arm.command_velocity(ArmCommand(bad))
        rig.step()
    assert np.all(np.abs(rig.arm.read_state().velocities_rad_s) < 1e-3)


def test_wrong_length_command_is_refused() -> None:
    rig = make_rig(**AWAY)
    with pytest.raises(ValueError, match="command has 3 joint velocities for 7 joints"):
        rig.arm.command_velocity(ArmCommand(np.zeros(3)))


def test_a_home_of_the_wrong_length_is_refused() -> None:
    model = dataclasses.replace(ARM_MODEL, home_rad=ARM_MODEL.home_rad[:3])
    with pytest.raises(ValueError, match="home_rad has 3 values for 7 joints"):
        ArmDynamics(model, TAU_S)


def test_step_says_whether_the_arm_moved() -> None:
    """False only while the arm rests and is commanded to rest (the world then skips its tool pose).

    That is the arm before its first motion: once it has moved, the geometric lag leaves a subnormal
    velocity (1e-323 rad/s) that rounds back to itself, so it never again rests exactly."""
    arm = ArmDynamics(ARM_MODEL, TAU_S)
    assert arm.step(DT_S, 0.0, follow=True) is False
    arm.set_command((0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0), 0.0)
    assert arm.step(DT_S, 0.0, follow=True) is True
    arm.hold()
    assert arm.step(DT_S, DT_S, follow=True) is True  # still braking


def test_state_arrays_are_copies() -> None:
    rig = make_rig(**AWAY)
    state = rig.arm.read_state()
    state.positions_rad[0] = 99.0
    assert rig.arm.read_state().positions_rad[0] == pytest.approx(ARM_MODEL.home_rad[0])
    assert rig.arm.model is ARM_MODEL
