"""The cutter box: spin-up and spin-down ramps, pedal gating, the supervisor's timing, drive latch."""

from __future__ import annotations

import pytest
from simrig import make_rig, scenario

from drivers.sim.spindle import CUTTING_SPEED_FRACTION, QUICK_STOP_S, SpindleDrive
from drivers.sim.supervisor import PEDAL_REACTION_S
from drivers.types import CutterCommand

DT_S = 0.005
AWAY = {"start_s_mm": -20.0, "start_height_mm": 50.0}


def ticks(seconds: float) -> int:
    return round(seconds / DT_S)


def test_supervisor_presses_the_pedal_after_the_reaction_time() -> None:
    rig = make_rig(**AWAY)
    assert not rig.cutter.read_status().pedal_held
    for _ in range(ticks(1.0)):
        rig.step()
    assert not rig.cutter.read_status().pedal_held  # no pedal before engagement
    t_engage = rig.world.t_s
    rig.world.enter_phase("engagement", t_engage)
    for _ in range(ticks(PEDAL_REACTION_S) - 1):
        rig.step()
        assert not rig.cutter.read_status().pedal_held
    rig.step()
    assert rig.world.t_s == pytest.approx(t_engage + 0.3)
    assert rig.cutter.read_status().pedal_held
    rig.world.enter_phase("milling", rig.world.t_s)
    assert rig.cutter.read_status().pedal_held  # held through milling
    rig.world.enter_phase("retraction", rig.world.t_s)
    assert not rig.cutter.read_status().pedal_held  # let go at once


@pytest.mark.parametrize("phase", ["fault", "done"])
def test_supervisor_lets_go_on_fault_and_done(phase: str) -> None:
    rig = make_rig(**AWAY)
    rig.world.enter_phase("engagement", 0.0)
    for _ in range(ticks(0.5)):
        rig.step()
    assert rig.cutter.read_status().pedal_held
    rig.world.enter_phase(phase, rig.world.t_s)
    assert not rig.cutter.read_status().pedal_held


def test_spin_up_time_after_the_pedal() -> None:
    # 80000 rpm in spin_up_s = 1 s: 80000 rpm/s. A 60000 rpm set-point is reached 0.75 s after the pedal.
    rig = make_rig(**AWAY)
    rig.world.enter_phase("engagement", 0.0)
    speeds = []
    for _ in range(ticks(2.0)):
        rig.spin(60_000.0)
        status = rig.cutter.read_status()
        speeds.append(status.spindle_speed_rpm)
        rig.step()
    assert speeds[ticks(0.3)] == 0.0  # the pedal goes down at 0.3 s
    assert speeds[ticks(0.3 + 0.5)] == pytest.approx(40_000.0)
    assert speeds[ticks(0.3 + 0.75)] == pytest.approx(60_000.0)
    assert speeds[-1] == 60_000.0
    status = rig.cutter.read_status()
    assert status.enabled and status.spindle_setpoint_rpm == 60_000.0 and not status.fault


def test_pedal_gates_the_spindle_and_spin_down() -> None:
    rig = make_rig(scenario=scenario(spindle={"spin_up_s": 0.5, "spin_down_s": 2.0}), **AWAY)
    for _ in range(ticks(1.0)):
        rig.spin(80_000.0)
        rig.step()
    assert rig.cutter.read_status().spindle_speed_rpm == 0.0  # enabled, but no pedal
    rig.world.enter_phase("engagement", rig.world.t_s)
    for _ in range(ticks(1.0)):
        rig.spin(80_000.0)
        rig.step()
    assert rig.cutter.read_status().spindle_speed_rpm == 80_000.0
    rig.world.enter_phase("retraction", rig.world.t_s)
    for _ in range(ticks(0.5)):
        rig.spin(80_000.0)
        rig.step()
    # Down at 80000 rpm / 2 s = 40000 rpm/s for 0.5 s.
    assert rig.cutter.read_status().spindle_speed_rpm == pytest.approx(60_000.0)


def test_stop_is_a_quick_stop_from_any_thread() -> None:
    import threading

    rig = make_rig(scenario=scenario(spindle={"spin_up_s": 0.0, "spin_down_s": 0.0}), **AWAY)
    rig.world.enter_phase("engagement", 0.0)
    for _ in range(ticks(0.5)):
        rig.spin()
        rig.step()
    assert rig.cutter.read_status().spindle_speed_rpm == 60_000.0
    worker = threading.Thread(target=rig.cutter.stop)
    worker.start()
    worker.join()
    rig.step()
    status = rig.cutter.read_status()
    assert not status.enabled and status.spindle_speed_rpm == 0.0


def test_max_speed_option_sets_ramp_and_clamp() -> None:
    rig = make_rig(max_speed_rpm=40_000.0, **AWAY)
    rig.world.enter_phase("engagement", 0.0)
    for _ in range(ticks(0.3 + 0.5)):
        rig.spin(60_000.0)  # above the maximum: clamped to 40000
        rig.step()
    status = rig.cutter.read_status()
    assert status.spindle_setpoint_rpm == 40_000.0
    assert status.spindle_speed_rpm == pytest.approx(20_000.0)  # 40000 rpm/s for 0.5 s


def test_cutting_speed_threshold() -> None:
    drive = SpindleDrive(spin_up_s=1.0, spin_down_s=1.0)
    drive.set_command(True, 50_000.0)
    assert not drive.at_cutting_speed()
    drive.speed_rpm = 44_999.0  # just below 90 % of the set-point
    assert not drive.at_cutting_speed()
    drive.speed_rpm = CUTTING_SPEED_FRACTION * 50_000.0
    assert drive.at_cutting_speed()
    drive.set_command(False, 0.0)
    assert not drive.at_cutting_speed()  # a zero set-point never cuts


def test_drive_fault_latches_off_until_re_enabled() -> None:
    drive = SpindleDrive(spin_up_s=0.0, spin_down_s=0.0)
    drive.set_command(True, 60_000.0)
    conditions = {"pedal_held": True, "estop": False, "no_start": False, "stalled": False}
    drive.step(DT_S, drive_fault=False, **conditions)
    assert drive.speed_rpm == 60_000.0
    drive.step(DT_S, drive_fault=True, **conditions)
    assert drive.speed_rpm == 0.0 and not drive.enabled
    drive.set_command(True, 60_000.0)
    drive.step(DT_S, drive_fault=False, **conditions)
    assert drive.speed_rpm == 0.0  # still latched: enabling again is not enough
    drive.set_command(False, 60_000.0)
    drive.set_command(True, 60_000.0)
    drive.step(DT_S, drive_fault=False, **conditions)
    assert drive.speed_rpm == 60_000.0


def test_command_ignores_non_finite_speed() -> None:
    rig = make_rig(**AWAY)
    rig.cutter.command(CutterCommand(enabled=True, spindle_speed_rpm=float("nan")))
    assert rig.cutter.read_status().spindle_setpoint_rpm == 0.0


def test_a_quick_stop_brakes_a_slow_spin_down() -> None:
    """A 60 s spin-down (a coasting motor) still stops within the quick-stop ramp: 0.3 s from top speed,
    60,000 of 80,000 rpm in 0.225 s. An ordinary disable coasts at the spin-down rate."""
    slow = scenario(spindle={"spin_up_s": 0.0, "spin_down_s": 60.0})
    braked, coasting = make_rig(scenario=slow, **AWAY), make_rig(scenario=slow, **AWAY)
    for rig in (braked, coasting):
        rig.world.enter_phase("engagement", 0.0)
        for _ in range(ticks(0.5)):
            rig.spin()
            rig.step()
        assert rig.cutter.read_status().spindle_speed_rpm == 60_000.0
    braked.cutter.stop()
    coasting.cutter.command(CutterCommand(enabled=False, spindle_speed_rpm=60_000.0))
    for _ in range(ticks(QUICK_STOP_S * 0.75) - 1):
        braked.step()
        coasting.step()
    assert braked.cutter.read_status().spindle_speed_rpm > 0.0
    braked.step()
    coasting.step()
    assert braked.cutter.read_status().spindle_speed_rpm == 0.0
    assert coasting.cutter.read_status().spindle_speed_rpm == pytest.approx(60_000.0 - 80_000.0 * 0.225 / 60)


def test_enabling_again_ends_the_braking() -> None:
    drive = SpindleDrive(spin_up_s=0.0, spin_down_s=2.0)
    drive.set_command(True, 80_000.0)
    drive.step(DT_S, pedal_held=True, drive_fault=False, estop=False, no_start=False, stalled=False)
    drive.quick_stop()
    drive.set_command(True, 80_000.0)
    drive.set_command(False, 0.0)  # an ordinary disable after the restart: the ordinary spin-down
    drive.step(0.1, pedal_held=True, drive_fault=False, estop=False, no_start=False, stalled=False)
    assert drive.speed_rpm == pytest.approx(80_000.0 - 80_000.0 * 0.1 / 2.0)
