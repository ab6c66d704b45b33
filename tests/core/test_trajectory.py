"""The positioning move (cranifsm.motion.trajectory): hand-worked profiles, properties over random moves."""

from __future__ import annotations

import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cranifsm.motion.kinematics import (
    ResolvedRateController,
    diagonal_gain_1_s,
    geometric_jacobian,
    pose_error,
)
from cranifsm.motion.trajectory import MIN_MOVE_LENGTH_M, LinearMove
from drivers.dh import ArmModel, DHJoint, tool_pose
from drivers.types import FloatArray

EPS = sys.float_info.epsilon
FD_SAMPLES = 400
"""Samples per move for the finite-difference checks."""
SPEED_RTOL = 1e-12
"""a · t at t just below v/a can round to v_max plus an ulp or so; anything larger is a bug."""
TICK_S = 0.005
SIM_PROFILE = Path(__file__).resolve().parents[2] / "profiles" / "hardware" / "sim.toml"


def sim_arm() -> ArmModel:
    """The arm of the default hardware profile, read directly from its TOML (as in test_kinematics)."""
    arm = tomllib.loads(SIM_PROFILE.read_text())["arm"]
    joints = tuple(
        DHJoint(a, math.radians(al), d, math.radians(th), math.radians(lo), math.radians(up), math.radians(v))
        for a, al, d, th, lo, up, v in arm["dh"]
    )
    return ArmModel(joints, tuple(arm["tool_offset_m"]), tuple(math.radians(x) for x in arm["home_deg"]))


def second_difference_tolerance_m_s2(positions_m: FloatArray, step_s: float) -> float:
    """Rounding bound for |p(t+h) − 2 p(t) + p(t−h)| / h².

    In exact arithmetic the bound is a_max itself: s(t) is C¹ with |s''| ≤ a_max almost everywhere, and
    the second difference is the average of s'' under a triangular kernel of unit mass, so it never exceeds
    a_max even across the profile's corners. What remains is rounding: each coordinate of a sampled
    position is off by at most ~2 ulp of the largest coordinate (the start plus a direction times a
    distance), the second difference combines four such errors, and the vector norm adds √3, hence
    √3 · 4 · 2 · eps · max|p| / h².
    """
    scale_m = float(np.max(np.abs(positions_m))) + 1.0e-300
    return math.sqrt(3.0) * 8.0 * EPS * scale_m / (step_s * step_s)


def check_move(move: LinearMove, v_max: float, a_max: float) -> None:
    """Every property a move must have, whatever its numbers."""
    duration = move.duration_s
    assert math.isfinite(duration) and duration >= 0.0
    position, velocity = move.sample(0.0)
    np.testing.assert_array_equal(position, move.start_m)
    np.testing.assert_array_equal(velocity, np.zeros(3))
    end_position, end_velocity = move.sample(duration)
    np.testing.assert_array_equal(end_position, move.goal_m)
    np.testing.assert_array_equal(end_velocity, np.zeros(3))
    np.testing.assert_array_equal(move.sample(duration + 1.0)[0], move.goal_m)
    np.testing.assert_array_equal(move.sample(-1.0)[0], move.start_m)
    if duration == 0.0:
        return
    times = np.linspace(0.0, duration, FD_SAMPLES + 1)
    samples = [move.sample(float(t)) for t in times]
    positions = np.array([p for p, _ in samples])
    speeds = np.array([float(np.linalg.norm(v)) for _, v in samples])
    assert np.all(speeds <= v_max * (1.0 + SPEED_RTOL))
    assert move.peak_velocity_m_s <= v_max
    # Progress along the line never goes backwards and never leaves the segment.
    along = (positions - move.start_m) @ move.direction
    assert np.all(np.diff(along) >= -4.0 * EPS * (float(np.max(np.abs(positions))) + move.length_m))
    off_line = positions - move.start_m - np.outer(along, move.direction)
    assert float(np.max(np.linalg.norm(off_line, axis=1))) <= 1e-12 * (1.0 + move.length_m)
    step = duration / FD_SAMPLES
    second = (positions[2:] - 2.0 * positions[1:-1] + positions[:-2]) / (step * step)
    tolerance = second_difference_tolerance_m_s2(positions, step)
    assert float(np.max(np.linalg.norm(second, axis=1))) <= a_max * (1.0 + SPEED_RTOL) + tolerance
    # The sampled velocity is the derivative of the sampled position (central differences, mid-samples).
    first = (positions[2:] - positions[:-2]) / (2.0 * step)
    mid_velocities = np.array([v for _, v in samples[1:-1]])
    # Central-difference error is ≤ a_max · h / 2 across a corner of the profile.
    np.testing.assert_allclose(first, mid_velocities, atol=a_max * step / 2.0 + tolerance * step)


def test_trapezoid_hand_worked() -> None:
    # 0.1 m along a diagonal of the x–y plane: (0.06, 0.08, 0) has length 0.1.
    start = (0.5, 0.0, 0.3)
    goal = (0.56, 0.08, 0.3)
    move = LinearMove(start, goal, max_velocity_m_s=0.05, max_acceleration_m_s2=0.1)
    assert move.length_m == pytest.approx(0.1)
    assert move.peak_velocity_m_s == 0.05
    # 0.5 s at 0.1 m/s² up to 0.05 m/s over 0.0125 m; 0.075 m cruise at 0.05 m/s = 1.5 s; 0.5 s down.
    assert move.duration_s == pytest.approx(2.5, abs=1e-12)
    direction = np.array((0.6, 0.8, 0.0))
    expected = {  # t_s: (distance m, speed m/s)
        0.25: (0.003125, 0.025),
        0.5: (0.0125, 0.05),
        1.25: (0.05, 0.05),
        2.0: (0.0875, 0.05),
        2.25: (0.096875, 0.025),
    }
    for t_s, (distance_m, speed_m_s) in expected.items():
        position, velocity = move.sample(t_s)
        np.testing.assert_allclose(position, np.array(start) + distance_m * direction, atol=1e-14)
        np.testing.assert_allclose(velocity, speed_m_s * direction, atol=1e-14)
        assert move.progress(t_s) == pytest.approx((distance_m, speed_m_s), abs=1e-14)
    # progress() keeps its own contract outside the move: (0, 0) before, (length, 0) exactly after.
    for t_s in (-1.0, 0.0):
        assert move.progress(t_s) == (0.0, 0.0)
    for t_s in (move.duration_s, move.duration_s + 1e-9, 10.0):
        assert move.progress(t_s) == (move.length_m, 0.0)
    check_move(move, 0.05, 0.1)


def test_triangle_hand_worked() -> None:
    # 4 mm is shorter than v_max²/a_max = 25 mm: peak √(0.004 · 0.1) = 0.02 m/s after 0.2 s, T = 0.4 s.
    move = LinearMove((0.0, 0.0, 0.0), (0.0, 0.0, -0.004), max_velocity_m_s=0.05, max_acceleration_m_s2=0.1)
    assert move.peak_velocity_m_s == pytest.approx(0.02, abs=1e-15)
    assert move.duration_s == pytest.approx(0.4, abs=1e-14)
    for t_s, (distance_m, speed_m_s) in {
        0.1: (0.0005, 0.01),
        0.2: (0.002, 0.02),
        0.3: (0.0035, 0.01),
    }.items():
        position, velocity = move.sample(t_s)
        np.testing.assert_allclose(position, (0.0, 0.0, -distance_m), atol=1e-15)
        np.testing.assert_allclose(velocity, (0.0, 0.0, -speed_m_s), atol=1e-15)
    check_move(move, 0.05, 0.1)


def test_exactly_long_enough_to_touch_v_max() -> None:
    move = LinearMove((0.0, 0.0, 0.0), (0.025, 0.0, 0.0), max_velocity_m_s=0.05, max_acceleration_m_s2=0.1)
    assert move.peak_velocity_m_s == pytest.approx(0.05)
    assert move.duration_s == pytest.approx(1.0)
    check_move(move, 0.05, 0.1)


def test_zero_length_move_is_valid() -> None:
    move = LinearMove((0.1, 0.2, 0.3), (0.1, 0.2, 0.3), max_velocity_m_s=0.02, max_acceleration_m_s2=0.05)
    assert move.duration_s == 0.0
    assert move.length_m == 0.0
    assert move.peak_velocity_m_s == 0.0
    for t_s in (-1.0, 0.0, 0.5):
        position, velocity = move.sample(t_s)
        np.testing.assert_array_equal(position, (0.1, 0.2, 0.3))
        np.testing.assert_array_equal(velocity, np.zeros(3))
    check_move(move, 0.02, 0.05)


def test_samples_are_fresh_arrays() -> None:
    move = LinearMove((0.0, 0.0, 0.0), (0.01, 0.0, 0.0), 0.02, 0.05)
    position, _ = move.sample(move.duration_s)
    position[0] = 99.0
    assert move.goal_m[0] == 0.01
    with pytest.raises(ValueError):
        move.goal_m[0] = 1.0


@pytest.mark.parametrize(
    ("start", "goal", "v_max", "a_max"),
    [
        ((0.0, 0.0), (1.0, 0.0, 0.0), 0.1, 0.1),
        ((0.0, 0.0, math.nan), (1.0, 0.0, 0.0), 0.1, 0.1),
        ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.0, 0.1),
        ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 0.1, -1.0),
        ((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), math.inf, 0.1),
    ],
)
def test_bad_inputs_are_rejected(
    start: tuple[float, ...], goal: tuple[float, ...], v_max: float, a_max: float
) -> None:
    with pytest.raises(ValueError):
        LinearMove(start, goal, v_max, a_max)


def test_sample_pose_holds_orientation() -> None:
    down = np.diag((-1.0, 1.0, -1.0))
    move = LinearMove((0.5, 0.0, 0.3), (0.6, 0.0, 0.25), 0.02, 0.05)
    pose, twist = move.sample_pose(1.0, down)
    position, velocity = move.sample(1.0)
    np.testing.assert_array_equal(pose[:3, :3], down)
    np.testing.assert_array_equal(pose[:3, 3], position)
    np.testing.assert_array_equal(pose[3], (0.0, 0.0, 0.0, 1.0))
    np.testing.assert_array_equal(twist, np.concatenate((velocity, np.zeros(3))))


coordinate = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False)
offset = st.one_of(st.floats(min_value=-0.5, max_value=0.5, allow_nan=False), st.just(0.0))


@settings(max_examples=200, deadline=None)
@given(
    start=st.tuples(coordinate, coordinate, coordinate),
    delta=st.tuples(offset, offset, offset),
    v_max=st.floats(min_value=1e-3, max_value=1.0),
    a_max=st.floats(min_value=1e-3, max_value=10.0),
)
def test_random_moves(
    start: tuple[float, float, float], delta: tuple[float, float, float], v_max: float, a_max: float
) -> None:
    goal = tuple(s + d for s, d in zip(start, delta, strict=True))
    move = LinearMove(start, goal, v_max, a_max)
    # Time-optimality: T = L/v + v/a when v_max is reached, else 2√(L/a).
    length = math.hypot(*(g - s for g, s in zip(goal, start, strict=True)))
    if length < MIN_MOVE_LENGTH_M:
        assert move.duration_s == 0.0 and move.length_m == 0.0
    elif length >= v_max * v_max / a_max:
        assert move.duration_s == pytest.approx(length / v_max + v_max / a_max, rel=1e-12, abs=1e-300)
    else:
        assert move.duration_s == pytest.approx(2.0 * math.sqrt(length / a_max), rel=1e-12, abs=1e-300)
    check_move(move, v_max, a_max)


def test_resolved_rate_follows_a_positioning_move() -> None:
    """The two modules together: the arm tracks a 5 cm move from home with the tool held pointing down."""
    arm = sim_arm()
    controller = ResolvedRateController(arm, diagonal_gain_1_s(20.0, 20.0))
    q = np.array(arm.home_rad)
    _, start_pose = geometric_jacobian(arm, q)
    goal = start_pose[:3, 3] + (0.03, -0.02, 0.0335)
    move = LinearMove(start_pose[:3, 3], goal, max_velocity_m_s=0.02, max_acceleration_m_s2=0.05)
    held = start_pose[:3, :3].copy()
    worst_m = 0.0
    for k in range(round((move.duration_s + 0.5) / TICK_S)):
        desired, twist = move.sample_pose(k * TICK_S, held)
        command = controller.update(q, twist, desired)
        worst_m = max(worst_m, float(np.linalg.norm(command.pose_error[:3])))
        q = q + command.joint_velocities_rad_s * TICK_S
    final = pose_error(move.sample_pose(move.duration_s, held)[0], tool_pose(arm, q))
    assert worst_m < 1e-3
    assert float(np.linalg.norm(final[:3])) < 1e-5
    assert float(np.linalg.norm(final[3:])) < 1e-5
