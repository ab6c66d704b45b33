"""The command gate, mode by mode. Imports only ``safety`` and numpy."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from safety import limits
from safety.gate import CommandGate, GateMode, GateResult

NAN = math.nan
INF = math.inf
RPM = 80_000.0
CAP = limits.JOINT_VELOCITY_LIMIT_RAD_S
FEED_CAP = limits.FEED_VELOCITY_LIMIT_MM_S
THRESHOLD = limits.FEED_FORCE_LIMIT_N


def q(*values: float) -> np.ndarray:
    return np.array(values, dtype=float)


def apply(gate: CommandGate | None = None, **changes: Any) -> GateResult:
    """The gate's answer to a healthy milling command (NORMAL, 0.1 mm/s feed, spindle on, -5 N) with
    ``changes`` applied."""
    command: dict[str, Any] = {
        "mode": GateMode.NORMAL,
        "joint_velocities_rad_s": q(0.01, -0.02, 0.0, 0.03, 0.0, -0.01, 0.005),
        "feed_velocity_mm_s": 0.1,
        "spindle_enabled": True,
        "spindle_speed_rpm": RPM,
        "feed_force_n": -5.0,
        **changes,
    }
    return (gate or CommandGate()).apply(**command)


def expect_stopped(result: GateResult) -> None:
    """Hold, spindle stopped, vetoed."""
    assert result.joint_velocities_rad_s is None
    assert result.spindle_enabled is False
    assert result.spindle_speed_rpm == 0.0
    assert result.vetoed


def expect_passed_unchanged(result: GateResult, joints: np.ndarray) -> None:
    assert result.joint_velocities_rad_s is not None
    np.testing.assert_array_equal(result.joint_velocities_rad_s, joints)
    assert not result.vetoed and not result.clamped


# ---------------------------------------------------------------------- LATCHED
@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"joint_velocities_rad_s": None},
        {"joint_velocities_rad_s": q(5.0, -5.0)},
        {"joint_velocities_rad_s": q(NAN, 0.0)},
        {"feed_velocity_mm_s": -0.2},
        {"feed_force_n": NAN},
        {"spindle_speed_rpm": NAN},
        {"spindle_enabled": False, "spindle_speed_rpm": 0.0},
    ],
)
def test_latched_always_holds_and_stops_the_spindle(changes: dict[str, Any]) -> None:
    result = apply(mode=GateMode.LATCHED, **changes)
    expect_stopped(result)
    assert result.reason == "fault latched"


# ---------------------------------------------------------------------- NORMAL
def test_normal_passes_a_command_within_the_caps_unchanged() -> None:
    joints = q(0.01, -0.02, 0.0, 0.03, 0.0, -0.01, 0.005)
    result = apply(joint_velocities_rad_s=joints)
    expect_passed_unchanged(result, joints)
    assert result.spindle_enabled and result.spindle_speed_rpm == RPM


def test_normal_passes_a_command_exactly_at_the_caps_unchanged() -> None:
    joints = q(CAP, -CAP, 0.5)
    expect_passed_unchanged(apply(joint_velocities_rad_s=joints, feed_velocity_mm_s=FEED_CAP), joints)
    expect_passed_unchanged(apply(joint_velocities_rad_s=joints, feed_velocity_mm_s=-FEED_CAP), joints)


def test_normal_passes_a_hold() -> None:
    result = apply(joint_velocities_rad_s=None)
    assert result.joint_velocities_rad_s is None
    assert not result.vetoed
    assert result.spindle_enabled and result.spindle_speed_rpm == RPM


def test_joint_velocities_are_scaled_uniformly_to_the_cap_direction_kept() -> None:
    joints = q(0.5, -4.0, 2.0, 0.0, 1.0, -0.25, 3.0)
    result = apply(joint_velocities_rad_s=joints, feed_velocity_mm_s=0.0)
    out = result.joint_velocities_rad_s
    assert out is not None and result.clamped and not result.vetoed
    assert float(np.max(np.abs(out))) == pytest.approx(CAP, rel=1e-15)
    np.testing.assert_allclose(out, joints / 4.0, rtol=1e-15)  # one factor for every joint
    assert np.all(np.sign(out) == np.sign(joints))
    assert result.spindle_enabled and result.spindle_speed_rpm == RPM


def test_just_above_the_joint_cap_is_scaled() -> None:
    result = apply(joint_velocities_rad_s=q(math.nextafter(CAP, INF), 0.5))
    assert result.clamped
    assert result.joint_velocities_rad_s is not None
    assert float(np.max(np.abs(result.joint_velocities_rad_s))) <= CAP


def test_tightened_joint_cap() -> None:
    gate = CommandGate(joint_velocity_limit_rad_s=0.25)
    result = apply(gate, joint_velocities_rad_s=q(-1.0, 0.5), feed_velocity_mm_s=0.0)
    assert result.joint_velocities_rad_s is not None and result.clamped
    np.testing.assert_allclose(result.joint_velocities_rad_s, [-0.25, 0.125], rtol=1e-15)


@pytest.mark.parametrize("feed", [1.0, -1.0, 0.75, -5.0, 1e12])
def test_feed_velocity_beyond_its_cap_scales_the_whole_command(feed: float) -> None:
    joints = q(0.1, -0.2, 0.05)
    result = apply(joint_velocities_rad_s=joints, feed_velocity_mm_s=feed)
    assert result.joint_velocities_rad_s is not None and result.clamped
    scale = FEED_CAP / abs(feed)
    np.testing.assert_allclose(result.joint_velocities_rad_s, joints * scale, rtol=1e-15)
    assert abs(feed) * scale == pytest.approx(FEED_CAP, rel=1e-15)


def test_feed_cap_and_joint_cap_together_take_the_smaller_scale() -> None:
    joints = q(2.0, -1.0)  # joint cap alone: ×0.5, so the feed would be 0.8 mm/s > 0.5
    result = apply(joint_velocities_rad_s=joints, feed_velocity_mm_s=1.6)
    assert result.joint_velocities_rad_s is not None
    np.testing.assert_allclose(result.joint_velocities_rad_s, joints * (0.5 / 1.6), rtol=1e-15)

    joints = q(4.0, -1.0)  # joint cap: ×0.25 makes the feed 0.15 mm/s, within its cap
    result = apply(joint_velocities_rad_s=joints, feed_velocity_mm_s=0.6)
    assert result.joint_velocities_rad_s is not None
    np.testing.assert_allclose(result.joint_velocities_rad_s, joints * 0.25, rtol=1e-15)


def test_tightened_feed_cap() -> None:
    gate = CommandGate(feed_velocity_limit_mm_s=0.2)
    joints = q(0.1, 0.1)
    expect_passed_unchanged(apply(gate, joint_velocities_rad_s=joints, feed_velocity_mm_s=0.2), joints)
    result = apply(gate, joint_velocities_rad_s=joints, feed_velocity_mm_s=0.4)
    assert result.joint_velocities_rad_s is not None
    np.testing.assert_allclose(result.joint_velocities_rad_s, joints / 2.0, rtol=1e-15)


@pytest.mark.parametrize(
    "changes",
    [
        {"joint_velocities_rad_s": q(0.1, NAN, 0.0)},
        {"joint_velocities_rad_s": q(INF, 0.0)},
        {"joint_velocities_rad_s": q(0.0, -INF)},
        {"feed_velocity_mm_s": NAN},
        {"feed_velocity_mm_s": INF},
        {"feed_velocity_mm_s": -INF},
    ],
)
def test_non_finite_motion_command_is_refused_with_a_hold(changes: dict[str, Any]) -> None:
    result = apply(**changes)
    expect_stopped(result)
    assert result.reason == "non-finite motion command"


@pytest.mark.parametrize("rpm", [NAN, INF, -INF, -1.0])
@pytest.mark.parametrize("mode", [GateMode.NORMAL, GateMode.SAFE_RETRACTION])
def test_invalid_spindle_speed_is_refused_with_a_stop(mode: GateMode, rpm: float) -> None:
    expect_stopped(apply(mode=mode, spindle_speed_rpm=rpm))
    expect_stopped(apply(mode=mode, spindle_speed_rpm=rpm, joint_velocities_rad_s=None))


@pytest.mark.parametrize("force", [THRESHOLD, -THRESHOLD, 29.999])
def test_feed_force_at_the_threshold_does_not_stop_the_motion(force: float) -> None:
    joints = q(0.01, 0.02)
    expect_passed_unchanged(apply(joint_velocities_rad_s=joints, feed_force_n=force), joints)


@pytest.mark.parametrize(
    "force", [math.nextafter(THRESHOLD, INF), math.nextafter(-THRESHOLD, -INF), 45.0, -INF, INF]
)
def test_feed_force_beyond_the_threshold_stops_the_motion_eq16(force: float) -> None:
    result = apply(feed_force_n=force)
    assert result.joint_velocities_rad_s is None
    assert result.vetoed and result.reason == "eq16"
    # The gate stops the motion; the spindle command itself passes (the loop quick-stops on a veto).
    assert result.spindle_enabled and result.spindle_speed_rpm == RPM


def test_tightened_feed_force_threshold() -> None:
    gate = CommandGate(feed_force_limit_n=12.0)
    joints = q(0.01)
    expect_passed_unchanged(apply(gate, joint_velocities_rad_s=joints, feed_force_n=-12.0), joints)
    assert apply(gate, feed_force_n=-12.5).joint_velocities_rad_s is None


def test_nan_feed_force_stops_the_motion() -> None:
    assert apply(feed_force_n=NAN).joint_velocities_rad_s is None


def test_scaled_command_never_exceeds_a_tightened_cap_even_by_rounding() -> None:
    cap = 0.8439003008779418
    gate = CommandGate(joint_velocity_limit_rad_s=cap)
    result = apply(gate, joint_velocities_rad_s=q(-7.244297899705523, -8.982441751733507, 6.990005556719304))
    assert result.joint_velocities_rad_s is not None
    assert float(np.max(np.abs(result.joint_velocities_rad_s))) <= cap


# ---------------------------------------------------------------------- SAFE_RETRACTION
def test_safe_retraction_forces_the_spindle_off() -> None:
    for joints in (None, q(0.01, -0.01)):
        result = apply(mode=GateMode.SAFE_RETRACTION, joint_velocities_rad_s=joints, feed_velocity_mm_s=0.0)
        assert result.spindle_enabled is False and result.spindle_speed_rpm == 0.0


@pytest.mark.parametrize("feed", [0.1, 1e-12, FEED_CAP, 3.0])
def test_safe_retraction_refuses_forward_feed(feed: float) -> None:
    result = apply(mode=GateMode.SAFE_RETRACTION, feed_velocity_mm_s=feed)
    expect_stopped(result)
    assert "forward" in result.reason


@pytest.mark.parametrize("feed", [0.0, -0.1, -FEED_CAP])
def test_safe_retraction_allows_backward_feed_and_lifting(feed: float) -> None:
    joints = q(0.01, -0.03, 0.02)
    result = apply(mode=GateMode.SAFE_RETRACTION, joint_velocities_rad_s=joints, feed_velocity_mm_s=feed)
    assert result.joint_velocities_rad_s is not None
    np.testing.assert_array_equal(result.joint_velocities_rad_s, joints)
    assert not result.vetoed
    assert result.spindle_enabled is False


def test_safe_retraction_still_caps_the_backward_motion() -> None:
    joints = q(3.0, -1.5)
    result = apply(mode=GateMode.SAFE_RETRACTION, joint_velocities_rad_s=joints, feed_velocity_mm_s=-2.0)
    assert result.joint_velocities_rad_s is not None and result.clamped
    np.testing.assert_allclose(result.joint_velocities_rad_s, joints * (FEED_CAP / 2.0), rtol=1e-15)


def test_safe_retraction_refuses_non_finite_commands() -> None:
    expect_stopped(
        apply(mode=GateMode.SAFE_RETRACTION, joint_velocities_rad_s=q(NAN), feed_velocity_mm_s=-0.1)
    )
    expect_stopped(apply(mode=GateMode.SAFE_RETRACTION, feed_velocity_mm_s=NAN))


# ---------------------------------------------------------------------- construction
@pytest.mark.parametrize(
    "changes",
    [
        {"joint_velocity_limit_rad_s": math.nextafter(CAP, INF)},
        {"joint_velocity_limit_rad_s": 0.0},
        {"joint_velocity_limit_rad_s": -1.0},
        {"joint_velocity_limit_rad_s": NAN},
        {"joint_velocity_limit_rad_s": INF},
        {"feed_velocity_limit_mm_s": math.nextafter(FEED_CAP, INF)},
        {"feed_velocity_limit_mm_s": 0.0},
        {"feed_velocity_limit_mm_s": NAN},
        {"feed_force_limit_n": math.nextafter(THRESHOLD, INF)},
        {"feed_force_limit_n": 0.0},
        {"feed_force_limit_n": NAN},
        {"feed_force_limit_n": INF},
    ],
)
def test_constructor_refuses_caps_looser_than_the_hard_limits(changes: dict[str, float]) -> None:
    with pytest.raises(ValueError, match="not looser than the hard limit"):
        CommandGate(**changes)


def test_constructor_accepts_the_hard_limits_and_tighter_caps() -> None:
    gate = CommandGate()
    assert gate.joint_velocity_limit_rad_s == CAP
    assert gate.feed_velocity_limit_mm_s == FEED_CAP
    assert gate.feed_force_limit_n == THRESHOLD
    CommandGate(0.1, 0.05, 10.0)
