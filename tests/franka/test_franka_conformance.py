"""Conformance of the Franka driver over libfranka's real protocol (TCP 1337 and UDP), against franky-sim.

franky-sim is an independent implementation of the robot side of libfranka's network protocol (a MuJoCo
FR3), so everything here crosses a real socket to code that is not ours. The same tests run against a
real arm: set ``CRANIFSM_FRANKA_HOST`` (the arm must be unlocked, FCI active, in free space: the
motions are 0.1 rad/s of joint 7 for a fraction of a second). Tests that kill the peer then skip.
Bad-peer tests always use loopback listeners of their own.

franky-sim's clock may run slower than the wall clock on a loaded machine (its physics steps are
computed, not paced): the assertions read the robot's own time where it matters.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import numpy as np
import pytest
from franka_rig import REAL_HOST, LoopbackPeer, SimServer, fr3_model, need_franky_sim, wait_until

from drivers.dh import ArmModel, tool_pose
from drivers.errors import ArmCommunicationError, DriverConfigError
from drivers.franka.family import FrankaFamily, connect_robot, franka_settings, open_franka
from drivers.interfaces import Arm
from drivers.registry import DriverSession
from drivers.types import ArmCommand, JointState

pytestmark = pytest.mark.timeout(300)
SIM_ONLY = pytest.mark.skipif(REAL_HOST is not None, reason="kills or replaces the peer: franky-sim only")
JOINT_7_RAD_S = 0.1
OPTIONS = {"realtime": "ignore", "deadman_ms": 50.0, "state_timeout_ms": 1000.0, "connect_timeout_ms": 5000.0}
"""Looser than the example's 20 ms deadman and 50 ms state timeout: franky-sim computes its physics
without pacing, and on this shared machine its state stood still for 55 ms at a time (a real arm's
state comes every millisecond). ``test_a_state_standing_still_is_a_lost_link`` checks the timeout itself."""


@pytest.fixture(scope="module")
def host() -> Iterator[str]:
    if REAL_HOST is not None:
        pytest.importorskip("franky", reason="franky-control is not installed")
        yield REAL_HOST
        return
    need_franky_sim()
    server = SimServer()
    try:
        yield server.host
    finally:
        server.kill()


def _open(host: str, **options: object) -> Arm:
    session = DriverSession(arm_model=fr3_model(), loop_rate_hz=200.0)
    driver = FrankaFamily(session).open("arm", {"host": host, **OPTIONS, **options})
    assert isinstance(driver, Arm)
    return driver


WALL_LIMIT_S = 120.0
"""franky-sim's clock ran ten times slower than the wall clock here under load: motions are timed on the
robot's clock, and the wall clock only bounds how long a test may take."""


def _run(arm: Arm, velocities: list[float] | None, robot_s: float, period_s: float = 0.005) -> JointState:
    """Command ``velocities`` (None: send nothing) once per ``period_s`` of wall time until the robot's
    own clock has advanced by ``robot_s``; return the last state read."""
    start = arm.read_state()
    wall_end = time.monotonic() + WALL_LIMIT_S
    state = start
    while state.t_s - start.t_s < robot_s:
        assert time.monotonic() < wall_end, f"the robot's clock did not advance {robot_s} s"
        if velocities is not None:
            arm.command_velocity(ArmCommand(np.array(velocities)))
        time.sleep(period_s)
        state = arm.read_state()
    return state


def _joint_7_rate_rad_s(arm: Arm, velocities: list[float] | None, robot_s: float) -> float:
    """Joint 7's mean speed over ``robot_s`` of robot time (from positions: the velocity signal of the
    simulated arm is noisy)."""
    before = arm.read_state()
    after = _run(arm, velocities, robot_s)
    return float(after.positions_rad[6] - before.positions_rad[6]) / (after.t_s - before.t_s)


def test_open_reads_an_advancing_state_with_the_second_force_channel(host: str) -> None:
    arm = _open(host)
    try:
        first = arm.read_state()
        wait_until(lambda: arm.read_state().t_s > first.t_s, timeout_s=2.0)
        state = arm.read_state()
        assert len(state.positions_rad) == 7 and len(state.velocities_rad_s) == 7
        assert state.external_force_n is not None and len(state.external_force_n) == 3
        assert not state.fault
        assert arm.counters.frames >= 2
    finally:
        arm.close()


AT_REST_RAD_S = 1e-3
"""No joint faster than this (from positions over ``REST_WINDOW_S`` of the robot's clock) before poses
are compared."""
REST_WINDOW_S = 0.05
REST_STATES = 20
"""States averaged per configuration (each of a new robot time)."""
POSE_JOINTS = "q_d" if REAL_HOST is None else "q"
"""The joints the arm's own ``O_T_EE`` is computed from. libfranka's ``O_T_EE`` is the measured pose
(from ``q``); franky-sim's is its kinematics at the desired joints ``q_d``: measured here at rest, its
``O_T_EE`` stood still to the bit over 0.35 s while ``q`` moved by 2e-4 rad, the model at ``q_d`` matched
it within 2e-5 mm and at ``q`` only within 0.015-0.033 mm (``q`` − ``q_d`` up to 1.8e-3 rad: the
simulated controller's error under gravity). So on franky-sim the model is compared at ``q_d``. While
the arm moves the two also differ in time (the former check during a motion: 0.031 mm)."""
MODEL_BOUND_MM = 0.01
MOTIONS_RAD_S = (
    [0.1, -0.1, 0.1, 0.1, 0.1, -0.1, 0.1],
    [-0.1, 0.1, 0.1, -0.1, -0.1, 0.1, 0.1],
)
"""Two 0.4 s joint-velocity motions: the arm is compared at three configurations (the start and after
each), every joint moved by about 0.04 rad between them."""


def _state_at_rest(robot: Any) -> Any:
    """The robot's state once no joint moved faster than ``AT_REST_RAD_S`` over ``REST_WINDOW_S`` of
    its own clock."""
    wall_end = time.monotonic() + WALL_LIMIT_S
    before = robot.state
    while True:
        assert time.monotonic() < wall_end, f"the arm did not come to rest within {WALL_LIMIT_S} s"
        time.sleep(0.01)
        after = robot.state
        dt_s = float(after.time.to_sec()) - float(before.time.to_sec())
        if dt_s < REST_WINDOW_S:
            continue
        speed_rad_s = float(np.max(np.abs(np.subtract(after.q, before.q)))) / dt_s
        if speed_rad_s < AT_REST_RAD_S:
            return after
        before = after


def _mean_flange_offset_mm(robot: Any, flange_model: ArmModel) -> tuple[float, np.ndarray]:
    """The norm of the mean, over ``REST_STATES`` states at rest (each a new robot time), of the
    model's flange position at ``POSE_JOINTS`` minus the arm's (``O_T_EE · F_T_EE⁻¹``), in mm; and
    the mean joints."""
    state = _state_at_rest(robot)
    offsets, joints, last_s = [], [], -math.inf
    wall_end = time.monotonic() + WALL_LIMIT_S
    while len(offsets) < REST_STATES:
        assert time.monotonic() < wall_end, "the robot's clock stood still"
        t_s = float(state.time.to_sec())
        if t_s > last_s:
            last_s = t_s
            q = np.asarray(getattr(state, POSE_JOINTS), dtype=float)
            theirs = np.asarray(state.O_T_EE.matrix) @ np.linalg.inv(np.asarray(state.F_T_EE.matrix))
            offsets.append(tool_pose(flange_model, q)[:3, 3] - theirs[:3, 3])
            joints.append(q)
        time.sleep(0.002)
        state = robot.state
    return float(np.linalg.norm(np.mean(offsets, axis=0))) * 1000.0, np.mean(joints, axis=0)


def _mismatches_at_rest(host: str, model: ArmModel) -> list[tuple[float, np.ndarray]]:
    """The flange mismatch (mm) and the joints, at rest at the start and after each of
    ``MOTIONS_RAD_S``. The robot is released whatever happens: franky serves one client at a time, and
    a failure's traceback (this frame, the helpers' frames) would keep the connection open and make
    every later test's connect time out, so a failure is re-raised only after the release, without
    the frames that hold the robot."""
    import franky

    robot = connect_robot(franky, franka_settings({"host": host, **OPTIONS}, 200.0))
    failure = None
    seen: list[tuple[float, np.ndarray]] = []
    try:
        for velocities in (None, *MOTIONS_RAD_S):
            if velocities is not None:
                robot.move(franky.JointVelocityMotion(velocities, franky.Duration(400)))
                robot.join_motion()
            seen.append(_mean_flange_offset_mm(robot, replace(model, tool_offset_m=(0.0, 0.0, 0.0))))
    except Exception as exc:  # re-raised below, once the robot is released
        failure = f"{type(exc).__name__}: {exc}"
    robot = None
    if failure is not None:
        pytest.fail(failure)
    return seen


def test_the_profile_model_is_the_arm_model_at_rest_in_several_configurations(host: str) -> None:
    """The example profile's FR3 puts the flange where franky-sim's own kinematics do, at the start and
    after each of two motions, compared at rest (``AT_REST_RAD_S``), so that it tests the model and not
    the timing within a state (the independent check of drivers/franka/model.py on a live arm)."""
    seen = _mismatches_at_rest(host, fr3_model())
    for (_, before), (_, after) in itertools.pairwise(seen):
        assert float(np.max(np.abs(after - before))) > 0.02, (before, after)  # a new configuration
    errors_mm = [error for error, _ in seen]
    assert max(errors_mm) < MODEL_BOUND_MM, f"the flange differs by {errors_mm} mm"


def test_a_velocity_command_turns_the_joint_and_hold_brings_it_to_rest(host: str) -> None:
    arm = _open(host)
    command = [0.0] * 6 + [JOINT_7_RAD_S]
    try:
        _run(arm, command, robot_s=0.1)  # past the ramp of libfranka's rate limiter
        rate = _joint_7_rate_rad_s(arm, command, robot_s=0.2)
        assert rate == pytest.approx(JOINT_7_RAD_S, rel=0.3)
        others = arm.read_state().velocities_rad_s[:6]
        assert np.all(np.abs(others) < JOINT_7_RAD_S), others
        arm.hold()
        _run(arm, None, robot_s=0.2)
        assert abs(_joint_7_rate_rad_s(arm, None, robot_s=0.1)) < 0.05 * JOINT_7_RAD_S
    finally:
        arm.close()


def test_the_deadman_stops_the_arm_when_commands_stop(host: str) -> None:
    """The controller dies mid-motion: no hold, no more commands. The arm comes to rest by itself
    after the deadman, on the robot's clock."""
    arm = _open(host)
    command = [0.0] * 6 + [JOINT_7_RAD_S]
    try:
        _run(arm, command, robot_s=0.1)
        assert _joint_7_rate_rad_s(arm, command, robot_s=0.1) > 0.5 * JOINT_7_RAD_S
        _run(arm, None, robot_s=OPTIONS["deadman_ms"] / 1000.0 + 0.2)
        assert abs(_joint_7_rate_rad_s(arm, None, robot_s=0.1)) < 0.05 * JOINT_7_RAD_S
    finally:
        arm.close()


def test_a_profile_for_another_arm_is_refused(host: str) -> None:
    """A base height 5 mm off (a different arm, or a typo) is refused at open, naming the key."""
    model = fr3_model()
    first = model.joints[0]
    wrong = replace(model, joints=(replace(first, d_m=first.d_m + 0.005), *model.joints[1:]))
    with pytest.raises(DriverConfigError, match="does not describe this arm") as info:
        open_franka(franka_settings({"host": host, **OPTIONS}, 200.0), wrong)
    assert info.value.key == "arm.dh"


@SIM_ONLY
def test_a_killed_peer_is_a_lost_link_and_hold_never_raises() -> None:
    need_franky_sim()
    server = SimServer()
    arm = _open(server.host)
    try:
        _run(arm, [0.0] * 7, robot_s=0.02)
        server.kill()
        with pytest.raises(ArmCommunicationError, match="franka"):
            wait_until(lambda: arm.read_state() is None, timeout_s=5.0)
        arm.hold()  # must not raise (franky queues an asynchronous motion without a link check)
    finally:
        server.kill()
        arm.close()


def test_a_state_standing_still_is_a_lost_link() -> None:
    """The robot's time not advancing for ``state_timeout_s`` (on the host's clock) is a lost link, even
    though franky keeps returning the last state without an error."""
    pytest.importorskip("franky", reason="franky-control is not installed")
    from types import SimpleNamespace

    from drivers.franka.driver import FrankaArm
    from drivers.franka.timing import FrankaTiming

    now = [0.0]
    frozen = SimpleNamespace(
        time=SimpleNamespace(to_sec=lambda: 1.0), q=[0.0] * 7, dq=[0.0] * 7, O_F_ext_hat_K=[0.0] * 6
    )
    robot = SimpleNamespace(state=frozen, has_errors=False)
    arm = FrankaArm(
        robot, fr3_model(), FrankaTiming(deadman_s=0.02, state_timeout_s=0.05), clock=lambda: now[0]
    )
    arm.read_state()
    now[0] = 0.05
    arm.read_state()  # 50 ms: still within
    now[0] = 0.051
    with pytest.raises(ArmCommunicationError, match="stood still for 51 ms"):
        arm.read_state()
    assert arm.counters.timeouts == 1


def test_no_listener_is_one_line_at_once() -> None:
    pytest.importorskip("franky", reason="franky-control is not installed")
    started = time.monotonic()
    with pytest.raises(ArmCommunicationError) as info:
        _open("127.0.0.78")
    assert time.monotonic() - started < 2.0
    assert "127.0.0.78:1337" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("garbage", [False, True], ids=["silent", "garbage"])
def test_a_peer_that_is_not_an_fci_ends_within_the_connect_timeout(garbage: bool) -> None:
    """libfranka alone would wait for ever on both (seen: still waiting after 100 s)."""
    pytest.importorskip("franky", reason="franky-control is not installed")
    peer = LoopbackPeer("127.0.0.79" if garbage else "127.0.0.80", garbage=garbage)
    try:
        started = time.monotonic()
        with pytest.raises(ArmCommunicationError, match="handshake") as info:
            _open(peer.host, connect_timeout_ms=500.0)
        assert time.monotonic() - started < 3.0
        assert "\n" not in str(info.value)
    finally:
        peer.close()


@SIM_ONLY
def test_enforced_real_time_without_a_real_time_kernel_says_what_to_do(host: str) -> None:
    from pathlib import Path

    version = Path("/proc/version").read_text()
    if "PREEMPT_RT" in version or "PREEMPT RT" in version:
        pytest.skip("this kernel is real-time")
    with pytest.raises(ArmCommunicationError, match='realtime = "ignore"'):
        _open(host, realtime="enforce")
