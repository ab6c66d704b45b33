"""The sensor frame: a sample in the sensor's axes turned into the path frame with the arm's kinematics,
the tool's weight removed at every orientation, and a tare that survives a change of orientation.

The reference computations here are built independently of ``cranifsm.motion.sensor_frame`` and
``drivers.mount``: rotations from Rodrigues' formula in numpy, the flange's rotation from the plain
numpy forward kinematics (``drivers.dh.joint_frames``)."""

from __future__ import annotations

import math
from typing import Any, cast

import numpy as np
import pytest

from cranifsm.control.drift import DriftObserver
from cranifsm.loop.sensing import ForceTare, Sensing
from cranifsm.motion.frame import PathFrame
from cranifsm.motion.sensor_frame import NotOrientedError, SensorFrame
from drivers.dh import ArmModel, DHJoint, joint_frames
from drivers.mount import STANDARD_GRAVITY_M_S2, SensorMount, rotation_from_rpy_deg
from drivers.registry import Hardware
from drivers.types import JointState, WrenchSample

G = STANDARD_GRAVITY_M_S2


def rodrigues(axis: tuple[float, float, float], angle_deg: float) -> np.ndarray:
    """The rotation by ``angle_deg`` about ``axis``: I + sin θ K + (1 − cos θ) K²."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    kx = np.array(((0.0, -k[2], k[1]), (k[2], 0.0, -k[0]), (-k[1], k[0], 0.0)))
    t = math.radians(angle_deg)
    result: np.ndarray = np.eye(3) + math.sin(t) * kx + (1.0 - math.cos(t)) * kx @ kx
    return result


def as_rows(m: np.ndarray) -> Any:
    return tuple(tuple(float(c) for c in row) for row in m)


# A 6-joint arm (UR5e-like DH); the flange's rotation from joint_frames, the numpy reference.
ARM = ArmModel(
    tuple(
        DHJoint(a, math.radians(alpha), d, 0.0, -2 * math.pi, 2 * math.pi, 3.0)
        for a, alpha, d in (
            (0.0, 90.0, 0.1625),
            (-0.425, 0.0, 0.0),
            (-0.3922, 0.0, 0.0),
            (0.0, 90.0, 0.1333),
            (0.0, -90.0, 0.0997),
            (0.0, 0.0, 0.0996),
        )
    ),
    (0.0, 0.0, 0.150),
    (0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0),
)
POSES = [
    np.asarray(ARM.home_rad),
    np.array((0.3, -1.2, 1.4, -1.9, -1.4, 0.7)),
    np.array((-0.8, -2.0, 0.9, -0.2, 1.1, -2.5)),
    np.array((1.9, -0.4, -1.0, 2.2, 0.4, 1.3)),
]
FRAME = PathFrame((0.5, -0.1, 0.2), (0.6, 0.8, 0.0))  # a feed direction off the base's x
MOUNT = SensorMount.from_rpy_deg((10.0, -20.0, 90.0), (5.0, -3.0, 30.0), 0.8, (4.0, -3.0, 60.0))


def flange_rotation(q: np.ndarray) -> np.ndarray:
    rotation: np.ndarray = joint_frames(ARM, q)[-1][:3, :3]
    return rotation


def path_rotation() -> np.ndarray:
    return np.vstack((FRAME.x, FRAME.y, FRAME.z))


def mount_rotation() -> np.ndarray:
    """The profile's (10, −20, 90)° as rotations about the fixed x, then y, then z axes."""
    return rodrigues((0, 0, 1), 90.0) @ rodrigues((0, 1, 0), -20.0) @ rodrigues((1, 0, 0), 10.0)


def oriented(q: np.ndarray) -> SensorFrame:
    frame = SensorFrame(MOUNT, FRAME, ARM.tool_offset_m)
    frame.orient(as_rows(flange_rotation(q)))
    return frame


def test_roll_pitch_yaw_are_rotations_about_the_fixed_axes_in_that_order() -> None:
    assert np.allclose(np.array(MOUNT.rotation), mount_rotation(), atol=1e-12)
    # 90° of yaw takes the sensor's x onto the flange's y (its connector turned sideways).
    assert np.allclose(np.array(rotation_from_rpy_deg(0.0, 0.0, 90.0)) @ (1, 0, 0), (0, 1, 0), atol=1e-12)


def test_no_force_before_the_first_orientation() -> None:
    frame = SensorFrame(MOUNT, FRAME, ARM.tool_offset_m)
    assert not frame.oriented
    with pytest.raises(NotOrientedError):
        frame.force_to_path((1.0, 2.0, 3.0))


@pytest.mark.parametrize("q", POSES, ids=range(len(POSES)))
def test_a_force_is_turned_into_the_path_frame_and_the_weight_removed(q: np.ndarray) -> None:
    force_s = np.array((1.5, -2.0, 4.0))
    expected = path_rotation() @ flange_rotation(q) @ mount_rotation() @ force_s + (0.0, 0.0, 0.8 * G)
    assert np.allclose(oriented(q).force_to_path(tuple(force_s)), expected, atol=1e-12)


@pytest.mark.parametrize("q", POSES, ids=range(len(POSES)))
def test_the_tools_weight_alone_reads_as_nothing_at_every_orientation(q: np.ndarray) -> None:
    to_sensor = (path_rotation() @ flange_rotation(q) @ mount_rotation()).T
    weight_s = to_sensor @ (0.0, 0.0, -0.8 * G)  # what the sensor feels of the hanging tool
    torque_s = np.cross(np.array(MOUNT.tool_centre_of_mass_m), weight_s)
    frame = oriented(q)
    assert np.allclose(frame.weight_in_sensor_n(), weight_s, atol=1e-12)
    assert np.allclose(frame.force_to_path(tuple(weight_s)), 0.0, atol=1e-12)
    force, torque = frame.wrench_to_path(tuple(weight_s), tuple(torque_s))
    assert np.allclose(force, 0.0, atol=1e-12) and np.allclose(torque, 0.0, atol=1e-12)


def test_the_poses_really_turn_the_weight() -> None:
    """The orientations above differ enough that an uncompensated weight would show (N)."""
    weights = [np.array(oriented(q).weight_in_sensor_n()) for q in POSES]
    assert min(np.linalg.norm(a - b) for i, a in enumerate(weights) for b in weights[i + 1 :]) > 1.0


@pytest.mark.parametrize("q", POSES, ids=range(len(POSES)))
def test_a_force_at_the_tip_has_no_torque_about_the_tip(q: np.ndarray) -> None:
    to_sensor = (path_rotation() @ flange_rotation(q) @ mount_rotation()).T
    contact_p = np.array((-5.0, 0.7, 2.0))  # feed resisted, a little lateral, the sheath pressed up
    contact_s = to_sensor @ contact_p
    # The tip from the sensor's origin, in the sensor's axes: the tool offset minus the mount's offset.
    tip_s = mount_rotation().T @ (np.array(ARM.tool_offset_m) - np.array(MOUNT.offset_m))
    weight_s = to_sensor @ (0.0, 0.0, -0.8 * G)
    force_s = contact_s + weight_s
    torque_s = np.cross(tip_s, contact_s) + np.cross(np.array(MOUNT.tool_centre_of_mass_m), weight_s)
    force, torque = oriented(q).wrench_to_path(tuple(force_s), tuple(torque_s))
    assert np.allclose(force, contact_p, atol=1e-12)
    assert np.allclose(torque, 0.0, atol=1e-12)
    # Off the tip the same force has a moment: 1 N·m about the sensor's z shows about the tip.
    _, twisted = oriented(q).wrench_to_path(tuple(force_s), tuple(np.add(torque_s, (0.0, 0.0, 1.0))))
    assert np.linalg.norm(twisted) == pytest.approx(1.0)


# ---- the loop's read stage: the tare of the compensated reading ------------------------------------


class FakeArm:
    def __init__(self) -> None:
        self.q = POSES[0]

    def read_state(self) -> JointState:
        return JointState(0.0, self.q, np.zeros(6))


class FakeSensor:
    """A sensor at rest: the tool's weight at the arm's orientation plus a zero offset of its own."""

    OFFSET_N = (0.3, -0.2, 0.4)

    def __init__(self, arm: FakeArm, mass_kg: float) -> None:
        self.arm, self.mass_kg, self.sequence = arm, mass_kg, 0

    def read(self) -> WrenchSample:
        to_sensor = (path_rotation() @ flange_rotation(self.arm.q) @ mount_rotation()).T
        w = to_sensor @ (0.0, 0.0, -self.mass_kg * G) + self.OFFSET_N
        self.sequence += 1
        return WrenchSample(0.0, self.sequence, float(w[0]), float(w[1]), float(w[2]), 0.0, 0.0, 0.0)


class Quiet:
    def read_status(self) -> None:
        return None

    def read(self) -> None:
        return None


def sensing(mass_kg: float) -> tuple[Sensing, FakeArm]:
    arm = FakeArm()
    hardware = cast(Hardware, type("H", (), {})())
    hardware.arm = cast(Any, arm)
    hardware.force_sensor = cast(Any, FakeSensor(arm, mass_kg))
    hardware.cutter = hardware.console = cast(Any, Quiet())
    return Sensing(hardware, ARM, FRAME, ForceTare(), MOUNT), arm


def test_a_tare_then_a_new_orientation_brings_back_neither_the_weight_nor_the_offset() -> None:
    s, arm = sensing(MOUNT.tool_mass_kg)
    s.tare.begin(5)
    for _ in range(5):
        s.read(0.0)
    assert s.tare.done
    assert s.tare.offset_n == pytest.approx(FakeSensor.OFFSET_N, abs=1e-12)  # the weight is not in it
    for q in POSES[1:]:
        arm.q = q
        inputs = s.read(0.0)
        assert inputs.feed_force_n == pytest.approx(0.0, abs=1e-9)
        assert inputs.vertical_force_n == pytest.approx(0.0, abs=1e-9)


def test_a_wrong_tool_mass_shows_when_the_orientation_changes() -> None:
    """The same tare with a tool 0.3 kg heavier than the profile says: exact where it was tared, off by
    the mass error's weight turned with the arm elsewhere (what tare_check.py looks for)."""
    s, arm = sensing(MOUNT.tool_mass_kg + 0.3)
    s.tare.begin(5)
    for _ in range(5):
        inputs = s.read(0.0)
    assert inputs.vertical_force_n == pytest.approx(0.0, abs=1e-9)
    arm.q = POSES[2]
    inputs = s.read(0.0)
    error_n = math.hypot(inputs.feed_force_n, inputs.vertical_force_n)
    assert 0.3 < error_n <= 2 * 0.3 * G


def test_a_sample_read_again_keeps_the_forces_of_its_arrival() -> None:
    """No new sample this tick: the old one is not turned again with the arm's newer orientation."""
    s, arm = sensing(MOUNT.tool_mass_kg + 0.3)  # a mass error, so the orientation shows in the force
    sensor = cast(FakeSensor, s._hw.force_sensor)
    first = s.read(0.0)
    arm.q = POSES[2]
    sensor.sequence -= 1  # the sensor sends the same sample again
    again = s.read(0.0)
    assert not again.new_sample
    assert (again.feed_force_n, again.vertical_force_n) == (first.feed_force_n, first.vertical_force_n)
    fresh = s.read(0.0)  # a new sample at the new orientation: turned with it
    assert fresh.new_sample and abs(fresh.feed_force_n - first.feed_force_n) > 0.05


def test_the_drift_observer_is_tared_once_per_tare_not_every_tick() -> None:
    """The sensing stage re-tares the drift observer when a new tare holds (``ForceTare.tares``), once:
    re-tared every tick, it would never correct anything, and nothing would fail loudly."""

    class Counting(DriftObserver):
        __slots__ = ("calls",)

        def __init__(self) -> None:
            super().__init__()
            self.calls = 0

        def tared(self, t_s: float) -> None:
            self.calls += 1
            super().tared(t_s)

    s, _ = sensing(MOUNT.tool_mass_kg)
    drift = Counting()
    s = Sensing(s._hw, ARM, FRAME, ForceTare(), MOUNT, drift)
    s.tare.begin(5)
    for i in range(50):
        s.read(0.005 * i)
    assert s.tare.tares == 1 and drift.calls == 1
    s.tare.begin(5)
    for i in range(50, 100):
        s.read(0.005 * i)
    assert s.tare.tares == 2 and drift.calls == 2
