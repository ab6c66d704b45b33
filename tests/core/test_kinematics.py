"""Resolved-rate control (cranifsm.motion.kinematics) on the iiwa-like arm of profiles/hardware/sim.toml."""

from __future__ import annotations

import math
import re
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest

from cranifsm.motion.kinematics import (
    MAX_DAMPING,
    SINGULAR_REGION_SIGMA,
    ResolvedRateController,
    damping_sq,
    diagonal_gain_1_s,
    geometric_jacobian,
    pose_error,
    rotation_vector,
    solve_damped_least_squares,
)
from drivers.dh import ArmModel, DHJoint, joint_frames, tool_pose
from drivers.types import FloatArray

SIM_PROFILE = Path(__file__).resolve().parents[2] / "profiles" / "hardware" / "sim.toml"
FD_STEP_RAD = 1e-6
"""Central differences: truncation error ~ h² · |third derivative| ≈ 1e-12, rounding ~ 1e-16 / h ≈ 1e-10."""
FD_TOLERANCE = 1e-8
GAIN_1_S = 10.0
TICK_S = 0.005
"""200 Hz, the default loop rate."""


def sim_arm() -> ArmModel:
    """The arm of the default hardware profile, read directly from its TOML (no profile machinery)."""
    arm = tomllib.loads(SIM_PROFILE.read_text())["arm"]
    joints = tuple(
        DHJoint(
            a_m=a,
            alpha_rad=math.radians(alpha),
            d_m=d,
            theta_offset_rad=math.radians(offset),
            lower_rad=math.radians(lower),
            upper_rad=math.radians(upper),
            max_velocity_rad_s=math.radians(vmax),
        )
        for a, alpha, d, offset, lower, upper, vmax in arm["dh"]
    )
    return ArmModel(joints, tuple(arm["tool_offset_m"]), tuple(math.radians(x) for x in arm["home_deg"]))


def rodrigues(rotation_vector_rad: FloatArray) -> FloatArray:
    """exp of a rotation vector, written independently of the module under test."""
    theta = float(np.linalg.norm(rotation_vector_rad))
    if theta == 0.0:
        return np.eye(3)
    ax, ay, az = rotation_vector_rad / theta
    k = np.array(((0.0, -az, ay), (az, 0.0, -ax), (-ay, ax, 0.0)))
    return np.eye(3) + math.sin(theta) * k + (1.0 - math.cos(theta)) * (k @ k)


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return sim_arm()


def random_configurations(model: ArmModel, count: int, seed: int) -> list[FloatArray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(model.lower_rad, model.upper_rad) for _ in range(count)]


def test_home_pose_points_straight_down(arm: ArmModel) -> None:
    _, tool = geometric_jacobian(arm, np.array(arm.home_rad))
    np.testing.assert_allclose(tool[:3, 3], (0.556, 0.0, 0.248), atol=1e-3)
    np.testing.assert_allclose(tool[:3, 2], (0.0, 0.0, -1.0), atol=1e-12)


def test_jacobian_matches_finite_differences_of_tool_pose(arm: ArmModel) -> None:
    for q in [np.array(arm.home_rad), *random_configurations(arm, 8, seed=1)]:
        jacobian, tool = geometric_jacobian(arm, q)
        np.testing.assert_array_equal(tool, tool_pose(arm, q))
        for i in range(arm.dof):
            step = np.zeros(arm.dof)
            step[i] = FD_STEP_RAD
            plus, minus = tool_pose(arm, q + step), tool_pose(arm, q - step)
            linear = (plus[:3, 3] - minus[:3, 3]) / (2 * FD_STEP_RAD)
            # Base-frame angular velocity: the rotation from the minus pose to the plus pose, per 2h.
            angular = rotation_vector(plus[:3, :3] @ minus[:3, :3].T) / (2 * FD_STEP_RAD)
            np.testing.assert_allclose(jacobian[:3, i], linear, atol=FD_TOLERANCE)
            np.testing.assert_allclose(jacobian[3:, i], angular, atol=FD_TOLERANCE)


@pytest.mark.parametrize(
    "angle_rad", [0.0, 1e-9, 1e-5, 0.3, 2.0, 3.0, math.pi - 0.05, math.pi - 1e-7, math.pi]
)
def test_rotation_vector_inverts_rodrigues(angle_rad: float) -> None:
    rng = np.random.default_rng(7)
    for _ in range(20):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        rotation = rodrigues(angle_rad * axis)
        recovered = rotation_vector(rotation)
        np.testing.assert_allclose(rodrigues(recovered), rotation, atol=1e-12)
        assert float(np.linalg.norm(recovered)) == pytest.approx(angle_rad, abs=1e-12)
        if angle_rad < math.pi - 1e-6:  # at π the axis's sign is arbitrary
            np.testing.assert_allclose(recovered, angle_rad * axis, atol=1e-12)


def test_pose_error_is_desired_minus_actual_in_base_frame() -> None:
    actual = np.eye(4)
    actual[:3, :3] = rodrigues(np.array((0.0, 0.0, 0.5)))
    actual[:3, 3] = (0.5, 0.1, 0.2)
    offset_rad = np.array((0.01, -0.02, 0.03))
    desired = np.eye(4)
    desired[:3, :3] = rodrigues(offset_rad) @ actual[:3, :3]
    desired[:3, 3] = actual[:3, 3] + (0.01, 0.0, -0.002)
    np.testing.assert_allclose(pose_error(desired, actual), (0.01, 0.0, -0.002, *offset_rad), atol=1e-15)
    np.testing.assert_allclose(pose_error(actual, actual), np.zeros(6), atol=1e-15)


def test_damping_is_zero_outside_the_singular_region_and_smooth_inside() -> None:
    assert damping_sq(SINGULAR_REGION_SIGMA) == 0.0
    assert damping_sq(1.0) == 0.0
    assert damping_sq(0.0) == pytest.approx(MAX_DAMPING**2)
    assert damping_sq(0.5 * SINGULAR_REGION_SIGMA) == pytest.approx(0.75 * MAX_DAMPING**2)
    just_inside = damping_sq(SINGULAR_REGION_SIGMA * (1.0 - 1e-9))
    assert 0.0 < just_inside < 1e-8 * MAX_DAMPING**2  # continuous at the region's edge


def test_resolved_rate_reproduces_a_reachable_twist(arm: ArmModel) -> None:
    controller = ResolvedRateController(arm, diagonal_gain_1_s(GAIN_1_S, GAIN_1_S))
    twist = np.array((2e-3, -1e-3, 5e-4, 0.01, -0.02, 0.005))
    tested = 0
    for q in [np.array(arm.home_rad), *random_configurations(arm, 30, seed=2)]:
        jacobian, tool = geometric_jacobian(arm, q)
        command = controller.update(q, twist, tool)  # on the desired pose: no feedback term
        if np.linalg.svd(jacobian, compute_uv=False)[-1] < 2 * SINGULAR_REGION_SIGMA:
            continue
        tested += 1
        assert command.damping_sq == 0.0
        assert command.velocity_scale == 1.0
        np.testing.assert_allclose(command.pose_error, np.zeros(6), atol=1e-15)
        np.testing.assert_allclose(jacobian @ command.joint_velocities_rad_s, twist, atol=1e-14)
    assert tested >= 10


def test_singular_straight_up_arm_gives_finite_bounded_velocities(arm: ArmModel) -> None:
    q = np.zeros(arm.dof)
    jacobian, tool = geometric_jacobian(arm, q)
    rng = np.random.default_rng(3)
    for _ in range(50):
        twist = rng.normal(size=6) * 1e-3
        solved = solve_damped_least_squares(jacobian, twist)
        assert solved.sigma_min == pytest.approx(0.0, abs=1e-12)
        assert solved.damping_sq == pytest.approx(MAX_DAMPING**2)
        assert np.all(np.isfinite(solved.solution))
        # With ε = λ_max the damped inverse's norm is at most 1/ε.
        assert np.linalg.norm(solved.solution) <= np.linalg.norm(twist) / SINGULAR_REGION_SIGMA * (1 + 1e-12)
    controller = ResolvedRateController(arm, diagonal_gain_1_s(GAIN_1_S, GAIN_1_S))
    desired = tool.copy()
    desired[:3, 3] += (0.01, 0.01, -0.01)
    command = controller.update(q, np.array((0.01, 0, 0, 0, 0, 0.1)), desired)
    assert np.all(np.isfinite(command.joint_velocities_rad_s))
    assert np.all(np.abs(command.joint_velocities_rad_s) <= arm.max_velocity_rad_s * (1 + 1e-12))


def offset_pose(
    pose: FloatArray, position_m: tuple[float, float, float], rotation_rad: FloatArray
) -> FloatArray:
    moved = pose.copy()
    moved[:3, :3] = rodrigues(rotation_rad) @ pose[:3, :3]
    moved[:3, 3] += position_m
    return moved


def test_closed_loop_removes_a_position_and_orientation_offset(arm: ArmModel) -> None:
    controller = ResolvedRateController(arm, diagonal_gain_1_s(GAIN_1_S, GAIN_1_S))
    q = np.array(arm.home_rad)
    _, start = geometric_jacobian(arm, q)
    axis = np.array((1.0, -2.0, 0.5)) / np.linalg.norm((1.0, -2.0, 0.5))
    desired = offset_pose(start, (0.006, -0.008, 0.0), math.radians(2.0) * axis)  # 1 cm, 2°
    initial = pose_error(desired, start)
    assert float(np.linalg.norm(initial[:3])) == pytest.approx(0.01)
    assert float(np.linalg.norm(initial[3:])) == pytest.approx(math.radians(2.0))
    zero_twist = np.zeros(6)
    for _ in range(round(2.0 / TICK_S)):
        command = controller.update(q, zero_twist, desired)
        q = q + command.joint_velocities_rad_s * TICK_S
    error = pose_error(desired, tool_pose(arm, q))
    assert float(np.linalg.norm(error[:3])) < 1e-5
    assert float(np.linalg.norm(error[3:])) < 1e-4


def test_velocity_limit_scales_uniformly_and_keeps_direction(arm: ArmModel) -> None:
    controller = ResolvedRateController(arm, diagonal_gain_1_s(GAIN_1_S, GAIN_1_S))
    q = np.array(arm.home_rad)
    jacobian, tool = geometric_jacobian(arm, q)
    twist = np.array((0.5, 0.2, -0.3, 0.0, 0.0, 1.0))  # far too fast
    unlimited = solve_damped_least_squares(jacobian, twist).solution
    command = controller.update(q, twist, tool)
    limit = arm.max_velocity_rad_s
    assert command.velocity_scale < 1.0
    assert float(np.max(np.abs(command.joint_velocities_rad_s) / limit)) == pytest.approx(1.0)
    np.testing.assert_allclose(command.joint_velocities_rad_s, command.velocity_scale * unlimited, rtol=1e-12)
    # The tool still moves along the requested twist, only slower.
    np.testing.assert_allclose(
        jacobian @ command.joint_velocities_rad_s, command.velocity_scale * twist, atol=1e-12
    )


def test_tighter_velocity_limit_is_honoured(arm: ArmModel) -> None:
    cap = np.full(arm.dof, 0.1)
    controller = ResolvedRateController(arm, diagonal_gain_1_s(GAIN_1_S, GAIN_1_S), max_velocity_rad_s=cap)
    q = np.array(arm.home_rad)
    _, tool = geometric_jacobian(arm, q)
    command = controller.update(q, np.array((0.2, 0, 0, 0, 0, 0)), tool)
    assert float(np.max(np.abs(command.joint_velocities_rad_s))) == pytest.approx(0.1)


@pytest.mark.parametrize(
    "gain",
    [
        np.eye(5),
        np.diag((1.0, 1.0, 1.0, 1.0, 1.0, 0.0)),
        np.diag((1.0, 1.0, 1.0, 1.0, 1.0, -1.0)),
        np.eye(6) + np.triu(np.ones((6, 6)), 1),
        np.full((6, 6), np.nan),
    ],
    ids=["shape", "semidefinite", "indefinite", "asymmetric", "nan"],
)
def test_bad_gain_is_rejected(arm: ArmModel, gain: FloatArray) -> None:
    with pytest.raises(ValueError):
        ResolvedRateController(arm, gain)


def test_the_undamped_fast_path_is_taken_exactly_outside_the_singular_region(arm: ArmModel) -> None:
    """Outside the region (σ_min > ε) the solve skips the SVD and reports no σ_min; its solution is the
    SVD's pseudo-inverse solution. Inside it, σ_min is J's smallest singular value and λ² > 0."""
    rng = np.random.default_rng(11)
    outside = inside = 0
    for q in random_configurations(arm, 400, seed=4):
        jacobian, _ = geometric_jacobian(arm, q)
        sigma_min = np.linalg.svd(jacobian, compute_uv=False)[-1]
        twist = rng.normal(size=6) * 1e-2
        solved = solve_damped_least_squares(jacobian, twist)
        if sigma_min > SINGULAR_REGION_SIGMA:
            outside += 1
            assert solved.sigma_min is None
            assert solved.damping_sq == 0.0
            pseudo_inverse_solution = np.linalg.pinv(jacobian) @ twist
            np.testing.assert_allclose(solved.solution, pseudo_inverse_solution, rtol=1e-9, atol=1e-15)
        else:
            inside += 1
            assert solved.sigma_min == pytest.approx(sigma_min, abs=1e-12)
            assert solved.damping_sq == pytest.approx(damping_sq(sigma_min), abs=1e-15)
    assert outside >= 100 and inside >= 20


def test_update_from_a_precomputed_jacobian_is_the_same(arm: ArmModel) -> None:
    controller = ResolvedRateController(arm, diagonal_gain_1_s(GAIN_1_S, GAIN_1_S))
    q = random_configurations(arm, 1, seed=5)[0]
    jacobian, tool = geometric_jacobian(arm, q)
    desired = offset_pose(tool, (0.001, 0.0, -0.002), np.array((0.0, 0.01, 0.0)))
    twist = np.array((1e-3, 0.0, 0.0, 0.0, 0.0, 0.0))
    direct = controller.update(q, twist, desired)
    reused = controller.update_from_jacobian(jacobian, tool, twist, desired)
    np.testing.assert_array_equal(direct.joint_velocities_rad_s, reused.joint_velocities_rad_s)
    np.testing.assert_array_equal(direct.pose_error, reused.pose_error)


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_non_finite_jacobian_is_refused_not_solved(arm: ArmModel, bad: float) -> None:
    """An error (the loop faults controller_error), never NaN joint velocities."""
    jacobian, _ = geometric_jacobian(arm, np.array(arm.home_rad))
    jacobian[2, 3] = bad
    with pytest.raises(np.linalg.LinAlgError, match="non-finite Jacobian"):
        solve_damped_least_squares(jacobian, np.full(6, 1e-3))


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"max_velocity_rad_s": np.full(6, 1.0)}, "max_velocity_rad_s must be 7 positive finite values"),
        ({"max_velocity_rad_s": np.array((1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0))}, "positive finite"),
        ({"max_velocity_rad_s": np.array((1.0, 1.0, 1.0, -1.0, 1.0, 1.0, 1.0))}, "positive finite"),
        ({"max_velocity_rad_s": np.array((1.0, 1.0, 1.0, math.inf, 1.0, 1.0, 1.0))}, "positive finite"),
        ({"singular_region": 0.0}, "singular_region must be > 0"),
        ({"singular_region": -0.01}, "singular_region must be > 0"),
        ({"singular_region": math.nan}, "singular_region must be > 0"),
        ({"max_damping": -0.001}, "max_damping >= 0"),
        ({"max_damping": math.nan}, "max_damping >= 0"),
    ],
    ids=[
        "length",
        "zero",
        "negative",
        "inf",
        "region0",
        "region_negative",
        "region_nan",
        "damping",
        "damping_nan",
    ],
)
def test_bad_limits_and_damping_are_rejected(arm: ArmModel, options: dict[str, object], message: str) -> None:
    gain = diagonal_gain_1_s(GAIN_1_S, GAIN_1_S)
    with pytest.raises(ValueError, match=re.escape(message)):
        ResolvedRateController(arm, gain, **options)  # type: ignore[arg-type]


def test_zero_damping_is_allowed(arm: ArmModel) -> None:
    """max_damping = 0 (no damping even at a singularity) is a valid, if unwise, choice."""
    controller = ResolvedRateController(arm, diagonal_gain_1_s(GAIN_1_S, GAIN_1_S), max_damping=0.0)
    q = np.array(arm.home_rad)
    command = controller.update(q, np.zeros(6), tool_pose(arm, q))
    assert command.damping_sq == 0.0


def test_a_jacobian_with_fewer_rows_than_six_is_solved(arm: ArmModel) -> None:
    """The damped least squares takes any wide J (rows ≤ columns), e.g. the position rows alone: there
    it is J⁺ v outside the singular region, and damped (finite, J x ≠ v) inside it."""
    rng = np.random.default_rng(12)
    jacobian, _ = geometric_jacobian(arm, random_configurations(arm, 1, seed=6)[0])
    position_rows = jacobian[:3]
    v = rng.normal(size=3) * 1e-2
    solved = solve_damped_least_squares(position_rows, v)
    assert solved.sigma_min is None
    np.testing.assert_allclose(solved.solution, np.linalg.pinv(position_rows) @ v, rtol=1e-9, atol=1e-15)
    nearly_singular = np.vstack((position_rows[:2], position_rows[1] + 1e-9 * position_rows[0]))
    damped = solve_damped_least_squares(nearly_singular, v)
    assert damped.sigma_min is not None and damped.damping_sq > 0.0
    assert np.all(np.isfinite(damped.solution))


def test_jacobian_columns_are_the_joint_frames_axes_and_lever_arms(arm: ArmModel) -> None:
    """The one-pass Jacobian against the plain numpy chain of 4×4 transforms (``joint_frames``): column i
    is (z_i × (p − o_i), z_i) with z_i, o_i from frame i and p the tool tip."""
    for q in random_configurations(arm, 20, seed=7):
        jacobian, tool = geometric_jacobian(arm, q)
        frames = joint_frames(arm, q)
        np.testing.assert_allclose(tool, frames[-1], atol=1e-15)
        tip = frames[-1][:3, 3]
        for i in range(arm.dof):
            axis, origin = frames[i][:3, 2], frames[i][:3, 3]
            np.testing.assert_allclose(jacobian[:3, i], np.cross(axis, tip - origin), atol=1e-15)
            np.testing.assert_allclose(jacobian[3:, i], axis, atol=1e-15)


def test_the_singular_region_test_is_silent_and_leaves_numpy_error_state_alone(arm: ArmModel) -> None:
    """Inside the singular region the Cholesky test fails (NaN, numpy's invalid flag): no warning comes
    out of the solve, and numpy's error state is the caller's again afterwards, also after a raise."""
    jacobian, _ = geometric_jacobian(arm, np.zeros(arm.dof))  # straight up: singular
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(invalid="raise"):
            solved = solve_damped_least_squares(jacobian, np.full(6, 1e-3))
            assert solved.sigma_min is not None  # the test failed and the SVD path was taken
            with pytest.raises(FloatingPointError):
                np.sqrt(np.array(-1.0))
        with pytest.raises(RuntimeWarning):
            np.sqrt(np.array(-1.0))
        with pytest.raises(np.linalg.LinAlgError):
            solve_damped_least_squares(np.full((6, 7), np.nan), np.zeros(6))
        with pytest.raises(RuntimeWarning):
            np.sqrt(np.array(-1.0))


def test_a_diagonal_gain_gives_the_matrix_products_bits(arm: ArmModel) -> None:
    """With a diagonal K_p the controller multiplies element by element; that must be the matrix
    product K_p · e of eq. (17) to the last bit (the runs are compared tick for tick)."""
    gain = diagonal_gain_1_s(GAIN_1_S, 0.5 * GAIN_1_S)
    controller = ResolvedRateController(arm, gain)
    rng = np.random.default_rng(21)
    for q in random_configurations(arm, 200, seed=9):
        jacobian, tool = geometric_jacobian(arm, q)
        desired = tool.copy()
        desired[:3, 3] += rng.normal(size=3) * 1e-3
        twist = rng.normal(size=6) * 1e-3
        command = controller.update_from_jacobian(jacobian, tool, twist, desired)
        error = pose_error(desired, tool)
        solved = solve_damped_least_squares(jacobian, twist + gain @ error)
        expected = solved.solution * command.velocity_scale
        np.testing.assert_array_equal(command.joint_velocities_rad_s, expected)
