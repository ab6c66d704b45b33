"""The self-test: exercise each driver without cutting.

- ``arm.read``: the state answers, joints finite, within limits, no fault.
- ``arm.jog``: one joint (the last by default: a wrist rotation about the tool axis, which keeps the
  cutter tip in place) turns ``JOG_ANGLE_RAD`` at ``JOG_SPEED_RAD_S`` and back, commanded every period;
  it passes when the joint got within ``JOG_TOLERANCE_RAD`` of the target, came back within it of where
  it started, and no other joint moved more than that.
- ``arm.hold``: after ``HOLD_WAIT_S`` of ``hold()`` every joint is slower than ``ARM_AT_REST_RAD_S`` and
  none moved more than ``JOG_TOLERANCE_RAD``.
- ``force_sensor``: ``SENSOR_SAMPLES`` new samples arrive at the nominal rate (± 5 %), all finite, none
  overrange, with no gap longer than the safety monitor's staleness limit.
- ``cutter.status``: the box answers with no drive fault.
- ``cutter.spindle``: if the supervisor holds the pedal within ``PEDAL_WAIT_S``, the spindle is enabled
  at ``SPINDLE_TEST_RPM`` (low), must reach ``AT_SPEED_FRACTION`` of it within ``SPINDLE_TIMEOUT_S``,
  is disabled and must fall below ``SPINDLE_STOPPED_RPM`` within the same time. Without the pedal (or
  with ``spindle=False``) the check is ``SKIP``: the status alone was checked. On simulated hardware the
  simulated supervisor holds the pedal once told that engagement began, so the test tells the world
  that (``enter_phase("engagement")``) while it waits, and that the procedure is over afterwards.
- ``console``: it answers and the e-stop is released, read at the start (nothing moves otherwise: the
  jog and the spindle run then fail as not run) and again at the end.

Exit status (scripts/self_test.py): 0 only if no check failed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cranifsm.operator.checks import Check, Verdict
from cranifsm.operator.hardware import read_once
from cranifsm.operator.pacing import DeviceClock
from cranifsm.operator.sampling import DEFAULT_SENSOR_LATENCY_S, collect, staleness_limit_s
from cranifsm.operator.tare_check import RATE_TOLERANCE_FRACTION
from cranifsm.procedure.machine import ARM_AT_REST_RAD_S, SPINDLE_STOPPED_RPM
from cranifsm.vocabulary import State
from drivers.errors import DriverError
from drivers.types import ArmCommand, CutterCommand
from safety.limits import JOINT_VELOCITY_LIMIT_RAD_S
from safety.stale import StaleLimitError

JOG_ANGLE_RAD = 0.05
"""2.9°: small enough to be harmless with the cutter mounted, large enough to see."""
JOG_SPEED_RAD_S = 0.05
"""Capped by the safety layer's joint-velocity limit and the joint's own maximum."""
JOG_TOLERANCE_RAD = 0.005
HOLD_WAIT_S = 0.5
SENSOR_SAMPLES = 200
SPINDLE_TEST_RPM = 5000.0
"""Well below the cutting speed (80,000 rpm): the burr turns, it does not cut."""
AT_SPEED_FRACTION = 0.95
SPINDLE_TIMEOUT_S = 5.0
PEDAL_WAIT_S = 10.0


@dataclass(frozen=True)
class SelfTestSettings:
    jog_joint: int | None = None
    """1-based joint to jog; None: the last joint."""
    spindle: bool = True
    """Run the spindle (if the pedal is held); False: cutter status only."""
    sensor_latency_s: float = DEFAULT_SENSOR_LATENCY_S
    """The hardware profile's ``[channels] ft_latency_s``, for the staleness bound."""


Notify = Callable[[str], None]


def run_self_test(clock: DeviceClock, settings: SelfTestSettings, notify: Notify = print) -> list[Check]:
    """Run every check in order; ``notify`` shows the operator what is about to happen."""
    hw = clock.hardware
    first = {c.name: c for c in read_once(hw)}
    # Nothing moves unless the console answers with the e-stop released (the e-stop circuit would
    # stop the motion anyway; the check says why instead of reporting a jog that did not move).
    blocked = "not run: the console check failed" if first["console"].failed else None
    checks = [Check("arm.read", first["arm"].verdict, first["arm"].detail)]
    if first["arm"].failed or blocked:
        checks.append(Check.of("arm.jog", False, blocked or "not run: the arm state check failed"))
    else:
        joint = (settings.jog_joint or hw.arm.model.dof) - 1
        notify(f"Jogging joint {joint + 1} by {JOG_ANGLE_RAD} rad at {JOG_SPEED_RAD_S} rad/s and back.")
        checks.append(_jog(clock, joint))
    checks.append(_hold(clock))
    checks.append(_sensor(clock, settings.sensor_latency_s))
    checks.append(Check("cutter.status", first["cutter"].verdict, first["cutter"].detail))
    if first["cutter"].failed or blocked:
        checks.append(Check.of("cutter.spindle", False, blocked or "not run: the cutter status check failed"))
    elif not settings.spindle:
        checks.append(Check("cutter.spindle", Verdict.SKIP, "not run (--no-spindle): status only"))
    else:
        checks.append(_spindle(clock, notify))
    checks.append(read_once(hw)[3])
    if clock.watchdog_tripped:
        checks.append(Check.of("watchdog", False, "the self-test stopped ticking: the watchdog held the arm"))
    return checks


def _positions(clock: DeviceClock) -> np.ndarray:
    return np.array(clock.hardware.arm.read_state().positions_rad, dtype=float)


def _jog(clock: DeviceClock, joint: int) -> Check:
    arm = clock.hardware.arm
    dof = arm.model.dof
    if not 0 <= joint < dof:
        return Check.of("arm.jog", False, f"joint {joint + 1} does not exist (the arm has {dof})")
    try:
        start = _positions(clock)
        speed = min(JOG_SPEED_RAD_S, JOINT_VELOCITY_LIMIT_RAD_S, arm.model.joints[joint].max_velocity_rad_s)
        duration_s = JOG_ANGLE_RAD / speed
        _move(clock, joint, speed, duration_s)
        out = _positions(clock)
        _move(clock, joint, -speed, duration_s)
        back = _positions(clock)
    except DriverError as exc:
        arm.hold()
        return Check.of("arm.jog", False, f"arm link: {exc}")
    moved = out[joint] - start[joint]
    returned = back[joint] - start[joint]
    drift = np.abs(np.delete(np.vstack([out - start, back - start]), joint, axis=1))
    others = float(np.max(drift)) if drift.size else 0.0
    ok = (
        abs(moved - JOG_ANGLE_RAD) <= JOG_TOLERANCE_RAD
        and abs(returned) <= JOG_TOLERANCE_RAD
        and others <= JOG_TOLERANCE_RAD
    )
    return Check.of(
        "arm.jog",
        ok,
        f"joint {joint + 1} out {moved:+.4f} rad (target {JOG_ANGLE_RAD:+.4f}), back to {returned:+.4f} rad, "
        f"other joints {others:.4f} rad (tolerance {JOG_TOLERANCE_RAD} rad)",
    )


def _move(clock: DeviceClock, joint: int, speed_rad_s: float, duration_s: float) -> None:
    """Command ``speed_rad_s`` on ``joint`` every period for ``duration_s``, then hold until at rest."""
    arm = clock.hardware.arm
    command = np.zeros(arm.model.dof)
    command[joint] = speed_rad_s
    end_s = clock.t_s + duration_s
    while clock.t_s < end_s - 1e-9:
        arm.command_velocity(ArmCommand(command))
        clock.tick()
    _settle(clock)


def _settle(clock: DeviceClock) -> float:
    """Hold and tick until every joint is at rest or ``HOLD_WAIT_S`` passed; the last max speed."""
    arm = clock.hardware.arm
    end_s = clock.t_s + HOLD_WAIT_S
    while True:
        arm.hold()
        speed = float(np.max(np.abs(arm.read_state().velocities_rad_s)))
        if speed < ARM_AT_REST_RAD_S or clock.t_s >= end_s:
            return speed
        clock.tick()


def _hold(clock: DeviceClock) -> Check:
    """Hold for ``HOLD_WAIT_S``: every joint must end at rest and none may creep."""
    arm = clock.hardware.arm
    try:
        _settle(clock)
        start = _positions(clock)
        end_s = clock.t_s + HOLD_WAIT_S
        while clock.t_s < end_s - 1e-9:
            arm.hold()
            clock.tick()
        state = arm.read_state()
    except DriverError as exc:
        arm.hold()
        return Check.of("arm.hold", False, f"arm link: {exc}")
    speed = float(np.max(np.abs(state.velocities_rad_s)))
    creep = float(np.max(np.abs(np.array(state.positions_rad, dtype=float) - start)))
    return Check.of(
        "arm.hold",
        speed < ARM_AT_REST_RAD_S and creep <= JOG_TOLERANCE_RAD,
        f"max joint speed {speed:.4f} rad/s (limit {ARM_AT_REST_RAD_S}), moved {creep:.4f} rad "
        f"in {HOLD_WAIT_S} s of hold",
    )


def _sensor(clock: DeviceClock, latency_s: float) -> Check:
    sensor = clock.hardware.force_sensor
    nominal_hz = sensor.rate_hz
    window, _ = collect(clock, SENSOR_SAMPLES, every_tick=clock.hardware.arm.hold)
    rate = window.rate_hz
    problems = []
    try:
        gap_limit_s = staleness_limit_s(clock, nominal_hz, latency_s)
    except StaleLimitError as exc:
        gap_limit_s = math.inf
        problems.append(str(exc))
    if window.timed_out:
        problems.append(f"only {window.count} of {SENSOR_SAMPLES} samples arrived")
    if window.read_errors:
        problems.append(f"{len(window.read_errors)} read errors")
    if not (math.isfinite(rate) and abs(rate - nominal_hz) <= RATE_TOLERANCE_FRACTION * nominal_hz):
        problems.append(f"rate {rate:.1f} Hz off the nominal {nominal_hz:.1f} Hz")
    if window.longest_gap_s > gap_limit_s + 1e-9:
        problems.append(f"a gap of {window.longest_gap_s * 1000:.1f} ms (limit {gap_limit_s * 1000:.1f} ms)")
    if window.nonfinite:
        problems.append(f"{window.nonfinite} non-finite samples")
    if window.overrange:
        problems.append(f"{window.overrange} overrange samples")
    detail = (
        f"{window.count} samples at {rate:.1f} Hz (nominal {nominal_hz:.1f}), all finite, none overrange"
        if not problems
        else "; ".join(problems)
    )
    return Check.of("force_sensor", not problems, detail)


def _spindle(clock: DeviceClock, notify: Notify) -> Check:
    hw = clock.hardware
    cutter = hw.cutter
    world = hw.world
    notify(
        f"Spindle test: hold the pedal within {PEDAL_WAIT_S:.0f} s "
        f"(the spindle runs at {SPINDLE_TEST_RPM:.0f} rpm, well below cutting speed)."
    )
    if world is not None:
        world.enter_phase(State.ENGAGEMENT, clock.t_s)  # the simulated supervisor presses the pedal
    try:
        end_s = clock.t_s + PEDAL_WAIT_S
        while not cutter.read_status().pedal_held:
            if clock.t_s >= end_s:
                reason = f"pedal not held within {PEDAL_WAIT_S:.0f} s: status only"
                return Check("cutter.spindle", Verdict.SKIP, reason)
            clock.tick()
        started_s = clock.t_s
        reached_s = _spin_until(clock, lambda rpm: rpm >= AT_SPEED_FRACTION * SPINDLE_TEST_RPM, enabled=True)
        stop_from_s = clock.t_s
        stopped_s = _spin_until(clock, lambda rpm: rpm < SPINDLE_STOPPED_RPM, enabled=False)
    except DriverError as exc:
        return Check.of("cutter.spindle", False, f"cutter link: {exc}")
    finally:
        cutter.stop()
        if world is not None:
            world.enter_phase(State.DONE, clock.t_s)  # the simulated supervisor lets go
    if reached_s is None:
        reason = f"not at {SPINDLE_TEST_RPM:.0f} rpm within {SPINDLE_TIMEOUT_S} s, or a drive fault"
        return Check.of("cutter.spindle", False, reason)
    if stopped_s is None:
        reason = f"not stopped within {SPINDLE_TIMEOUT_S} s of the disable, or a drive fault"
        return Check.of("cutter.spindle", False, reason)
    return Check.of(
        "cutter.spindle",
        True,
        f"{SPINDLE_TEST_RPM:.0f} rpm reached in {reached_s - started_s:.2f} s, "
        f"below {SPINDLE_STOPPED_RPM:.0f} rpm {stopped_s - stop_from_s:.2f} s after the disable",
    )


def _spin_until(clock: DeviceClock, done: Callable[[float], bool], *, enabled: bool) -> float | None:
    """Command the spindle every period until ``done(speed)``; the device time it was, or None."""
    cutter = clock.hardware.cutter
    end_s = clock.t_s + SPINDLE_TIMEOUT_S
    command = CutterCommand(enabled=enabled, spindle_speed_rpm=SPINDLE_TEST_RPM if enabled else 0.0)
    while True:
        status = cutter.read_status()
        if status.fault:
            return None
        if done(status.spindle_speed_rpm):
            return clock.t_s
        if clock.t_s >= end_s:
            return None
        cutter.command(command)
        clock.hardware.arm.hold()
        clock.tick()
