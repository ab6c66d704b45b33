"""The simulated sensor reports in its own frame at the hardware profile's mount, its tool's weight as it
sees it; the core's sensor frame turns that back into path-frame contact forces, exactly for an exact
arm and within the calibration error's share for the world's miscalibrated one."""

from __future__ import annotations

import numpy as np
import pytest
from simrig import ARM_MODEL, DOG_SKULL, FEED_DIRECTION, IDEAL_SENSOR, entry_point_for, scenario

from cranifsm.motion.frame import PathFrame
from cranifsm.motion.sensor_frame import SensorFrame
from cranifsm.profiles import load_hardware_profile
from cranifsm.runtime.request import REPO_ROOT
from drivers.dh import tool_pose
from drivers.mount import IDENTITY, SensorMount, transpose
from drivers.sim.sensor_pose import REUSE_BELOW_RAD, SensorPose
from drivers.sim.world import SimWorld
from drivers.world import WorldSetup

SIM_MOUNT = load_hardware_profile(REPO_ROOT / "profiles" / "hardware" / "sim.toml").mount.sensor_mount()
CONTACT_N = (-5.0, 0.4, 2.0)
"""Path-frame contact forces of milling: the feed resisted (5 N), a little lateral, the 2 N press."""


def world(mount: SensorMount | None, seed: int = 3, realistic: bool = False) -> SimWorld:
    entry = entry_point_for(-20.0, 50.0)  # far from the skull: no contact
    sections = {"sensor": dict(IDEAL_SENSOR)}
    setup = WorldSetup(
        skull=DOG_SKULL,
        scenario=scenario(realistic=realistic, **sections),
        entry_point_m=entry,
        feed_direction=FEED_DIRECTION,
        seed=seed,
        loop_rate_hz=200.0,
        mount=mount,
    )
    return SimWorld(setup, ARM_MODEL)


def core_frame(w: SimWorld, q: np.ndarray) -> SensorFrame:
    """The core's sensor frame from the profile's nominal kinematics at ``q``."""
    frame = SensorFrame(
        SIM_MOUNT, PathFrame(w.setup.entry_point_m, w.setup.feed_direction), ARM_MODEL.tool_offset_m
    )
    r = tool_pose(ARM_MODEL, q)[:3, :3]
    frame.orient(tuple(tuple(float(c) for c in row) for row in r))  # type: ignore[arg-type]
    return frame


def poses() -> list[np.ndarray]:
    home = np.asarray(ARM_MODEL.home_rad, dtype=float)
    moved = [home.copy() for _ in range(3)]
    moved[0][1] += 0.2  # the shoulder: ~0.1 m of tool travel, the tool tilts with it
    moved[1][5] -= 0.3  # the wrist
    moved[2][6] += 1.0  # about the tool's axis
    return [home, *moved]


def test_the_default_simulated_mount_is_not_the_identity() -> None:
    assert not np.allclose(np.array(SIM_MOUNT.rotation), np.array(IDENTITY))
    assert SIM_MOUNT.offset_m != (0.0, 0.0, 0.0)


def test_at_rest_the_raw_sample_is_the_weight_in_the_sensors_axes() -> None:
    """The tool points down and the sensor's z runs along it: the hanging tool reads +m·g on the sensor's
    z (within the seeded zero offset), where a path-aligned sensor read −m·g."""
    w = world(SIM_MOUNT)
    w.step(0.005)
    sample = w.sensor.latest
    assert sample is not None
    bias_n = 0.5
    assert sample.fz_n == pytest.approx(SIM_MOUNT.tool_weight_n, abs=bias_n)
    unmounted = world(None)
    unmounted.step(0.005)
    assert unmounted.sensor.latest is not None
    assert unmounted.sensor.latest.fz_n == pytest.approx(-SIM_MOUNT.tool_weight_n, abs=bias_n)


@pytest.mark.parametrize("k", range(4))
def test_an_exact_arm_gives_back_the_contact_forces_at_every_pose(k: int) -> None:
    """The sim's rotation (its own rotation-only kinematics) against the core's (the DH chain), at
    each pose: the sensor-frame wrench of contact + weight comes back as the contact alone."""
    w = world(SIM_MOUNT)
    q = poses()[k]
    true_pose = SensorPose(w.calibration.model, w.calibration.tool_tilt, SIM_MOUNT, *_axes(w))
    w.sensor.orient(true_pose.sensor_from_path(q.tolist()))
    felt = w.sensor.in_sensor_axes(*CONTACT_N)
    core = core_frame(w, q)
    assert np.allclose(
        np.array(true_pose.sensor_from_path(q.tolist())), np.array(transpose(core.to_path)), atol=1e-12
    )
    force, torque = core.wrench_to_path(felt[:3], felt[3:])
    assert np.allclose(force, CONTACT_N, atol=1e-9)
    assert np.allclose(torque, 0.0, atol=1e-9)  # a contact at the tip, the weight's torque removed


def _axes(w: SimWorld) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    frame = PathFrame(w.setup.entry_point_m, w.setup.feed_direction)
    x = (float(frame.x[0]), float(frame.x[1]), float(frame.x[2]))
    y = (float(frame.y[0]), float(frame.y[1]), float(frame.y[2]))
    return x, y


def calibration_error_n(seed: int) -> float:
    """The largest error (N) of the core's tared, compensated path force against the truth, over the
    poses, for the default world's calibration error of ``seed``: tared at home, at rest."""
    w = world(SIM_MOUNT, seed=seed, realistic=True)
    true_pose = SensorPose(w.calibration.model, w.calibration.tool_tilt, SIM_MOUNT, *_axes(w))
    home, *others = poses()

    def felt(q: np.ndarray, contact: tuple[float, float, float]) -> tuple[float, float, float]:
        w.sensor.orient(true_pose.sensor_from_path(q.tolist()))
        f = w.sensor.in_sensor_axes(*contact)
        return f[0], f[1], f[2]

    core = core_frame(w, home)
    rest = felt(home, (0.0, 0.0, 0.0))
    weight = core.weight_in_sensor_n()
    offset = tuple(r - g for r, g in zip(rest, weight, strict=True))  # what the tare keeps
    worst = 0.0
    for q in [home, *others]:
        core = core_frame(w, q)
        raw = felt(q, CONTACT_N)
        got = core.force_to_path(tuple(r - o for r, o in zip(raw, offset, strict=True)))  # type: ignore[arg-type]
        worst = max(worst, float(np.linalg.norm(np.subtract(got, CONTACT_N))))
    return worst


def test_the_calibration_error_leaves_hundredths_of_a_newton() -> None:
    """With the default world's errors (0.1° per joint zero and tool tilt, 0.3 mm) the sensor's axes are
    off the profile's by ~0.3° (nine errors of 0.1°): the contact forces' cross-talk is ~5.4 N · 5 mrad
    ≈ 0.03 N, and the weight's (4.9 N), tared at home, comes back only as far as the error changes over
    the poses. Bounded by 0.1 N on every seed: 5 % of the 2 N set-point and 1.25 % of the 8 N between it
    and the vertical-force limit (−6 N; docs/devices.md, Frames). Not zero: the world really is
    miscalibrated."""
    errors = [calibration_error_n(seed) for seed in range(8)]
    print("calibration error per seed (N):", " ".join(f"{e:.4f}" for e in errors))
    assert max(errors) < 0.1
    assert min(errors) > 1e-4


@pytest.mark.parametrize("name", ["hil-ur", "hil-netft-cia402", "hil-bota-cia402"])
def test_the_emulators_world_serves_sensor_frame_data_of_the_profiles_mount(name: str) -> None:
    """``cranifsm emulate`` builds its world with the profile's mount, so what the emulated sensor sends
    is in the axes the core will turn back with the same profile: at rest, nothing but the sensor's
    seeded zero offset once the weight is removed, and the weight itself in the raw sample."""
    import argparse

    from cranifsm.cli.emulate import _world_setup

    path = REPO_ROOT / "profiles" / "hardware" / f"{name}.toml"  # this tree's, not the installed copy
    args = argparse.Namespace(hardware=path, scenario=None, seed=0, profile=None)
    _, hardware, setup = _world_setup(args)
    mount = hardware.mount.sensor_mount()
    assert setup.mount == mount and not np.allclose(np.array(mount.rotation), np.array(IDENTITY))
    model = hardware.arm.model()
    w = SimWorld(setup, model)
    w.step(0.005)
    sample = w.sensor.latest
    assert sample is not None
    frame = SensorFrame(mount, PathFrame(setup.entry_point_m, setup.feed_direction), model.tool_offset_m)
    r = tool_pose(model, np.asarray(model.home_rad))[:3, :3]
    frame.orient(tuple(tuple(float(c) for c in row) for row in r))  # type: ignore[arg-type]
    raw = (sample.fx_n, sample.fy_n, sample.fz_n)
    bias_n = 0.5 * 3**0.5 + 0.1  # the seeded zero offset, ±0.5 N per axis; 0.1 N for calibration and noise
    assert np.linalg.norm(frame.force_to_path(raw)) < bias_n
    assert np.linalg.norm(raw) == pytest.approx(mount.tool_weight_n, abs=bias_n)


def test_a_rotation_reused_for_a_small_joint_motion_errs_by_at_most_that_motion() -> None:
    w = world(SIM_MOUNT)
    pose = SensorPose(w.calibration.model, w.calibration.tool_tilt, SIM_MOUNT, *_axes(w))
    home = np.asarray(ARM_MODEL.home_rad, dtype=float)
    first = np.array(pose.sensor_from_path(home.tolist()))
    nudged = home.copy()
    nudged[[0, 3, 5]] += 0.3 * REUSE_BELOW_RAD  # Σ|Δq| = 0.9 of the threshold: reused
    exact = np.array(
        SensorPose(w.calibration.model, w.calibration.tool_tilt, SIM_MOUNT, *_axes(w)).sensor_from_path(
            nudged.tolist()
        )
    )
    reused = np.array(pose.sensor_from_path(nudged.tolist()))
    assert np.array_equal(reused, first) and not np.array_equal(exact, first)
    assert np.abs(reused - exact).max() <= REUSE_BELOW_RAD
    nudged[1] += 0.2 * REUSE_BELOW_RAD  # now 1.1 of it: computed afresh
    fresh = np.array(pose.sensor_from_path(nudged.tolist()))
    assert not np.array_equal(fresh, first)
