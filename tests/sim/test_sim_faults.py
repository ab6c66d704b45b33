"""Every injected fault kind: its effect through the devices and the world inside its window, not
before it, not after it, and never when its phase is not entered.

Timeline of each run: idle and engagement at 0 s (the supervisor's pedal goes down at 0.3 s), milling
entered at 0.6 s, the fault at ``at_s`` = 0.5 s for 0.8 s: active on [1.1 s, 1.9 s); the run ends at 2.6 s.
The cutter sits engaged under the bone at s = 0.3 mm, 0.5 mm up, the spindle at 60000 rpm.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError
from simrig import ARM_MODEL, Rig, make_rig, scenario

from drivers.errors import ArmCommunicationError, CutterCommunicationError
from drivers.sim.arm import ARM_COMM_TIMEOUT_S, ARM_FAULT_PROTECTIVE_STOP
from drivers.sim.faults import FaultSchedule
from drivers.sim.sensor import SENSOR_STATUS_OVERRANGE
from drivers.sim.spindle import CIA402_OVERCURRENT
from drivers.types import ArmCommand, ConsoleState, CutterStatus, JointState, WrenchSample
from drivers.world import FAULT_KINDS, FaultSpec, GroundTruth, SoftwareFaults

T_MILL_S = 0.6
AT_S = 0.5
DURATION_S = 0.8
ON_S = T_MILL_S + AT_S
OFF_S = ON_S + DURATION_S
END_S = 2.6
START_S_MM = 0.3
"""In the burr hole's edge zone: no stall spring while the spindle comes up to speed."""
HEIGHT_MM = 0.5
FEED_START_S = 0.6
FEED_MM_S = 0.2
TICK_S = 0.005
EDGE_S = 1e-6
"""Tick times are sums of 5 ms steps: compare them with window edges to a microsecond."""
SPIN_RPM = 60_000.0
JOINT7_RAD_S = 0.3
"""A turn of the last joint: it spins the tool about its own axis, so the tip stays put."""
BASE_SCENARIO: dict[str, Any] = {
    "sensor": {"resolution_n": 0.0},  # unquantised, so two genuine samples never repeat exactly
    "spindle": {"spin_up_s": 0.2, "spin_down_s": 0.2},
}


@dataclass
class Observation:
    """What one tick read, before it commanded anything."""

    t_s: float
    sample: WrenchSample
    previous_sample: WrenchSample
    state: JointState | None  # None: read_state raised ArmCommunicationError
    status: CutterStatus
    previous_status: CutterStatus
    console: ConsoleState
    software: SoftwareFaults
    truth: GroundTruth
    command_raised: bool
    cutter_raised: bool
    baseline: dict[str, float] = field(default_factory=dict)


@dataclass
class Case:
    kind: str
    probe: Callable[[Observation], bool]
    settle_on_s: float = 0.0
    """Time after the onset from which the effect must show (dynamic effects need a moment)."""
    settle_off_s: float = 0.0
    """Time after the end from which the effect must be gone."""
    scenario: dict[str, Any] = field(default_factory=dict)
    feed: bool = False
    one_tick: bool = False
    turn_joint7: bool = False


def _same_values(a: WrenchSample, b: WrenchSample) -> bool:
    return (a.fx_n, a.fy_n, a.fz_n, a.tx_nm, a.ty_nm, a.tz_nm) == (
        b.fx_n,
        b.fy_n,
        b.fz_n,
        b.tx_nm,
        b.ty_nm,
        b.tz_nm,
    )


# -5.75 · 5.5 · 0.2^0.8 = -8.727 N at the case's feed; hard_bone triples it.
FEED_FORCE_N = -8.727

CASES = [
    Case("sensor_dropout", lambda o: o.sample is o.previous_sample),
    Case(
        "sensor_freeze",
        lambda o: (
            o.sample.sequence == o.previous_sample.sequence + 1 and _same_values(o.sample, o.previous_sample)
        ),
    ),
    Case("sensor_nan", lambda o: math.isnan(o.sample.fx_n)),
    Case("sensor_spike", lambda o: o.sample.fx_n < -30.0),
    Case(
        "sensor_drift",
        lambda o: o.sample.fx_n - o.baseline["fx"] > 0.01,  # 2 N/s: 0.02 N after 10 ms
        settle_on_s=0.012,
        scenario={"sensor": {"noise_n": 0.0, "resolution_n": 0.0}},
    ),
    Case(
        "sensor_bias",
        lambda o: o.sample.fx_n - o.baseline["fx"] > 9.0,  # the default 10 N
        scenario={"sensor": {"noise_n": 0.0, "resolution_n": 0.0}},
    ),
    Case(
        "sensor_overrange", lambda o: o.sample.overrange and bool(o.sample.status & SENSOR_STATUS_OVERRANGE)
    ),
    Case("arm_comm_loss", lambda o: o.state is None and o.command_raised),
    Case(
        "arm_fault",
        lambda o: o.state is not None and o.state.fault and o.state.fault_code == ARM_FAULT_PROTECTIVE_STOP,
    ),
    Case(
        "arm_tracking",
        lambda o: (
            o.state is not None
            and abs(o.state.velocities_rad_s[6]) < 0.1 * JOINT7_RAD_S
            and not o.state.fault
        ),
        settle_on_s=0.1,
        settle_off_s=0.1,
        turn_joint7=True,
    ),
    Case(
        "spindle_stall",
        lambda o: o.previous_status.pedal_held and o.status.enabled and o.status.spindle_speed_rpm == 0.0,
        settle_on_s=0.011,
        settle_off_s=0.011,
    ),
    Case(
        "spindle_no_start",
        lambda o: (
            o.previous_status.pedal_held
            and o.status.enabled
            and o.status.spindle_speed_rpm <= o.previous_status.spindle_speed_rpm
        ),
        settle_on_s=0.006,
        settle_off_s=0.006,
        scenario={"spindle": {"spin_up_s": 8.0, "spin_down_s": 1.0}},  # still spinning up at the end
    ),
    Case("cutter_comm_loss", lambda o: o.cutter_raised),
    Case("spindle_fault", lambda o: o.status.fault and o.status.fault_code == CIA402_OVERCURRENT),
    Case("pedal_release", lambda o: not o.status.pedal_held and o.t_s > 0.3 + EDGE_S),
    Case("estop", lambda o: o.console.estop_pressed),
    Case("loop_overrun", lambda o: o.software.extra_compute_s == pytest.approx(0.050), one_tick=True),
    Case("controller_error", lambda o: o.software.controller_raises),
    Case(
        "hard_bone",
        lambda o: o.truth.feed_force_n < 2.0 * FEED_FORCE_N,  # the lag crosses 2·F0 after τ·ln 2 = 0.1 s
        settle_on_s=0.25,
        settle_off_s=0.25,
        feed=True,
    ),
    Case("surface_step", lambda o: o.truth.deformation_mm > 0.75, settle_on_s=0.006, settle_off_s=0.006),
]


def _merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    merged = {key: dict(value) for key, value in base.items()}
    for key, value in extra.items():
        merged.setdefault(key, {}).update(value)
    return merged


def run_case(case: Case, *, enter_milling: bool) -> list[tuple[float, bool]]:
    """Run the timeline; return (tick time, probe) for every tick."""
    sections = _merge(BASE_SCENARIO, case.scenario)
    sections["faults"] = [{"kind": case.kind, "phase": "milling", "at_s": AT_S, "duration_s": DURATION_S}]
    rig = make_rig(scenario=scenario(**sections), start_s_mm=START_S_MM, start_height_mm=-0.3)
    world = rig.world
    world.enter_phase("idle", 0.0)
    world.enter_phase("engagement", 0.0)
    previous_sample = rig.sensor.read()
    previous_status = rig.cutter.read_status()
    assert previous_sample is not None
    baseline: dict[str, float] = {}
    records: list[tuple[float, bool]] = []
    for _ in range(round(END_S / TICK_S)):
        t = world.t_s
        if enter_milling and abs(t - T_MILL_S) < EDGE_S:
            world.enter_phase("milling", t)
        sample = rig.sensor.read()
        assert sample is not None
        if t < EDGE_S:
            baseline["fx"] = sample.fx_n
        try:
            state: JointState | None = rig.arm.read_state()
        except ArmCommunicationError:
            state = None
        try:
            status = rig.cutter.read_status()
            cutter_raised = False
        except CutterCommunicationError:
            status, cutter_raised = previous_status, True
        command_raised = command(rig, case, t)
        observation = Observation(
            t_s=t,
            sample=sample,
            previous_sample=previous_sample,
            state=state,
            status=status,
            previous_status=previous_status,
            console=rig.console.read(),
            software=world.software_faults(),
            truth=world.truth(),
            command_raised=command_raised,
            cutter_raised=cutter_raised,
            baseline=baseline,
        )
        if t > EDGE_S:  # the first tick has no previous one to compare with
            records.append((t, bool(case.probe(observation))))
        previous_sample, previous_status = sample, status
        rig.step()
    return records


def command(rig: Rig, case: Case, t: float) -> bool:
    """This tick's commands; True if the arm's link refused them."""
    with contextlib.suppress(CutterCommunicationError):  # cutter_comm_loss: the box does not answer
        rig.spin(SPIN_RPM)
    s_mm = START_S_MM + (FEED_MM_S * (t - FEED_START_S) if case.feed and t > FEED_START_S else 0.0)
    try:
        rig.move(s_mm, HEIGHT_MM, v_s_mm_s=FEED_MM_S if case.feed and t > FEED_START_S else 0.0)
        if case.turn_joint7:
            qd = np.zeros(ARM_MODEL.dof)
            qd[6] = JOINT7_RAD_S
            rig.arm.command_velocity(ArmCommand(qd))
    except ArmCommunicationError:
        return True
    return False


def test_every_fault_kind_has_a_case() -> None:
    assert sorted(c.kind for c in CASES) == sorted(FAULT_KINDS)


@pytest.mark.parametrize("case", CASES, ids=[c.kind for c in CASES])
def test_fault_acts_in_its_window_only(case: Case) -> None:
    records = run_case(case, enter_milling=True)
    for t, active in records:
        if t < ON_S - EDGE_S:
            assert not active, f"{case.kind} acts at {t:.3f} s, before its onset"
        elif case.one_tick:
            assert active is (t < ON_S + EDGE_S), f"{case.kind} at {t:.3f} s"
        elif ON_S + case.settle_on_s - EDGE_S <= t < OFF_S - EDGE_S:
            assert active, f"{case.kind} does not act at {t:.3f} s"
        elif t >= OFF_S + case.settle_off_s - EDGE_S:
            assert not active, f"{case.kind} still acts at {t:.3f} s, after its end"


@pytest.mark.parametrize("case", CASES, ids=[c.kind for c in CASES])
def test_fault_never_acts_without_its_phase(case: Case) -> None:
    records = run_case(case, enter_milling=False)
    assert not any(active for _, active in records)


# --------------------------------------------------------------------------------------------------
# Details of single kinds


def rig_with(faults: list[dict[str, Any]], **sections: dict[str, Any]) -> Rig:
    merged = _merge(BASE_SCENARIO, sections)
    merged["faults"] = faults
    rig = make_rig(scenario=scenario(**merged), start_s_mm=START_S_MM, start_height_mm=-0.3)
    rig.world.enter_phase("engagement", 0.0)
    return rig


def hold_tick(rig: Rig) -> Callable[[float], None]:
    def tick(t: float) -> None:
        rig.spin(SPIN_RPM)
        with contextlib.suppress(ArmCommunicationError):
            rig.move(START_S_MM, HEIGHT_MM)

    return tick


def test_spike_without_duration_hits_one_sample() -> None:
    rig = rig_with([{"kind": "sensor_spike", "phase": "milling", "at_s": 0.5}])
    rig.run(1.0, hold_tick(rig))
    rig.world.enter_phase("milling", rig.world.t_s)
    spiked = []
    for _ in range(200):
        rig.step()
        sample = rig.sensor.read()
        assert sample is not None
        if sample.fx_n < -30.0:
            spiked.append(sample.t_s)
    assert spiked == [pytest.approx(1.5)]


def test_drift_fault_ramps_fx_and_fz() -> None:
    rig = rig_with(
        [{"kind": "sensor_drift", "phase": "milling", "at_s": 0.5, "magnitude": 2.0}],
        sensor={"noise_n": 0.0, "drift_n_per_min": 0.0},
    )
    rig.run(1.0, hold_tick(rig))
    rig.world.enter_phase("milling", rig.world.t_s)
    rig.run(0.5, hold_tick(rig))
    before = rig.sensor.read()
    rig.run(0.25, hold_tick(rig))
    after = rig.sensor.read()
    assert before is not None and after is not None
    # 2 N/s for 0.25 s = 0.5 N on the feed and vertical axes (the held cutter's true force is steady).
    assert after.fx_n - before.fx_n == pytest.approx(0.5, abs=0.01)
    assert after.fz_n - before.fz_n == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize(
    ("kind", "axis", "feed_n", "vertical_n"),
    [
        ("sensor_drift", "feed", 0.5, 0.0),
        ("sensor_drift", "vertical", 0.0, 0.5),
        ("sensor_drift", "both", 0.5, 0.5),
        ("sensor_bias", "feed", -3.0, 0.0),
        ("sensor_bias", "vertical", 0.0, -3.0),
        ("sensor_bias", None, -3.0, -3.0),
    ],
)
def test_drift_and_bias_act_on_their_axis(
    kind: str, axis: str | None, feed_n: float, vertical_n: float
) -> None:
    """A drift (2 N/s for 0.25 s: 0.5 N) or a bias (−3 N) on the axis it names; both when left out."""
    fault: dict[str, object] = {"kind": kind, "phase": "milling", "at_s": 0.5}
    fault["magnitude"] = 2.0 if kind == "sensor_drift" else -3.0
    if axis is not None:
        fault["axis"] = axis
    rig = rig_with([fault], sensor={"noise_n": 0.0, "drift_n_per_min": 0.0})
    rig.run(1.0, hold_tick(rig))
    rig.world.enter_phase("milling", rig.world.t_s)
    rig.run(0.495, hold_tick(rig))
    before = rig.sensor.read()
    rig.run(0.25, hold_tick(rig))
    after = rig.sensor.read()
    assert before is not None and after is not None
    assert after.fx_n - before.fx_n == pytest.approx(feed_n, abs=0.04)
    assert after.fz_n - before.fz_n == pytest.approx(vertical_n, abs=0.04)


def test_axis_is_refused_for_kinds_without_one() -> None:
    with pytest.raises(ValidationError, match="axis applies to"):
        FaultSpec(kind="sensor_spike", axis="feed")
    with pytest.raises(ValidationError):
        FaultSpec(kind="sensor_bias", axis="lateral")  # type: ignore[arg-type]


def test_comm_loss_keeps_the_last_command_then_the_arm_holds() -> None:
    rig = rig_with([{"kind": "arm_comm_loss", "phase": "milling", "at_s": 0.0}])
    qd = np.zeros(ARM_MODEL.dof)
    qd[6] = JOINT7_RAD_S
    for _ in range(40):
        rig.arm.command_velocity(ArmCommand(qd))
        rig.step()
    rig.world.enter_phase("milling", rig.world.t_s)
    with pytest.raises(ArmCommunicationError):
        rig.arm.read_state()
    with pytest.raises(ArmCommunicationError):
        rig.arm.command_velocity(ArmCommand(np.zeros(ARM_MODEL.dof)))
    rig.arm.hold()  # never raises, even with the link down
    # hold() reached the arm: it brakes at once rather than after the watchdog's 50 ms.
    rig.step()
    assert rig.world.arm.velocities_rad_s[6] < JOINT7_RAD_S
    # Without the hold, the last command runs for the watchdog's timeout, then the arm brakes.
    rig2 = rig_with([{"kind": "arm_comm_loss", "phase": "milling", "at_s": 0.0}])
    for _ in range(40):
        rig2.arm.command_velocity(ArmCommand(qd))
        rig2.step()
    rig2.world.enter_phase("milling", rig2.world.t_s)
    for _ in range(round(ARM_COMM_TIMEOUT_S / TICK_S)):
        rig2.step()
    assert rig2.world.arm.velocities_rad_s[6] == pytest.approx(JOINT7_RAD_S, rel=1e-3)
    for _ in range(20):
        rig2.step()
    assert abs(rig2.world.arm.velocities_rad_s[6]) < 0.05 * JOINT7_RAD_S


def test_arm_fault_stops_the_arm_and_ignores_commands() -> None:
    rig = rig_with([{"kind": "arm_fault", "phase": "milling", "at_s": 0.0}])
    qd = np.zeros(ARM_MODEL.dof)
    qd[6] = JOINT7_RAD_S
    for _ in range(40):
        rig.arm.command_velocity(ArmCommand(qd))
        rig.step()
    rig.world.enter_phase("milling", rig.world.t_s)
    for _ in range(40):
        rig.arm.command_velocity(ArmCommand(qd))
        rig.step()
    state = rig.arm.read_state()
    assert state.fault and abs(state.velocities_rad_s[6]) < 1e-3


def test_spindle_fault_spins_down_and_needs_a_re_enable() -> None:
    rig = rig_with([{"kind": "spindle_fault", "phase": "milling", "at_s": 0.0, "duration_s": 0.5}])
    rig.run(1.0, hold_tick(rig))
    assert rig.cutter.read_status().spindle_speed_rpm == SPIN_RPM
    rig.world.enter_phase("milling", rig.world.t_s)
    rig.run(0.3, hold_tick(rig))
    status = rig.cutter.read_status()
    assert status.fault and status.spindle_speed_rpm == 0.0 and not status.enabled
    rig.run(0.5, hold_tick(rig))  # the fault is over, the box still commanded enabled
    status = rig.cutter.read_status()
    assert not status.fault and status.spindle_speed_rpm == 0.0
    rig.cutter.stop()  # disable (acknowledges), then enable again
    rig.run(0.5, hold_tick(rig))
    assert rig.cutter.read_status().spindle_speed_rpm == SPIN_RPM


def test_estop_stops_spindle_and_arm_by_itself() -> None:
    rig = rig_with([{"kind": "estop", "phase": "milling", "at_s": 0.0}])
    qd = np.zeros(ARM_MODEL.dof)
    qd[6] = JOINT7_RAD_S

    def tick(t: float) -> None:
        rig.spin(SPIN_RPM)
        rig.arm.command_velocity(ArmCommand(qd))

    rig.run(1.0, tick)
    assert rig.cutter.read_status().spindle_speed_rpm == SPIN_RPM
    rig.world.enter_phase("milling", rig.world.t_s)
    rig.run(0.5, tick)  # the software keeps commanding: the e-stop circuit wins
    assert rig.console.read().estop_pressed
    status = rig.cutter.read_status()
    assert status.spindle_speed_rpm == 0.0 and not status.enabled
    assert abs(rig.arm.read_state().velocities_rad_s[6]) < 1e-3


def test_a_command_sent_during_an_estop_is_dropped_not_kept_for_after() -> None:
    """A stopped arm ignores commands: one sent inside the e-stop does not start the arm when the
    e-stop clears, though it is still within the command timeout then."""
    estop_s = 0.3
    rig = rig_with([{"kind": "estop", "phase": "milling", "at_s": 0.0, "duration_s": estop_s}])
    qd = np.zeros(ARM_MODEL.dof)
    qd[6] = JOINT7_RAD_S
    rig.world.enter_phase("milling", rig.world.t_s)
    rig.run(estop_s - ARM_COMM_TIMEOUT_S / 2, lambda t: None)
    assert rig.console.read().estop_pressed
    rig.arm.command_velocity(ArmCommand(qd))  # inside the e-stop, and within the timeout of its end
    rig.run(ARM_COMM_TIMEOUT_S / 2 + rig.dt_s, lambda t: None)
    assert not rig.console.read().estop_pressed
    assert rig.arm.read_state().velocities_rad_s[6] == 0.0


def test_surface_step_starts_just_behind_the_cutter() -> None:
    rig = rig_with([{"kind": "surface_step", "phase": "milling", "at_s": 0.0, "magnitude": -0.5}])
    rig.run(1.0, hold_tick(rig))
    rig.world.enter_phase("milling", rig.world.t_s)
    rig.run(0.1, hold_tick(rig))
    truth = rig.world.truth()
    # The lower surface 0.5 mm lower under the cutter: deformation 1.0 mm, k_c(1.0) = 4 N/mm → 4 N.
    assert truth.deformation_mm == pytest.approx(1.0, abs=1e-3)
    assert truth.vertical_force_n == pytest.approx(4.0, abs=0.01)
    skull = rig.world.skull
    # The step starts SURFACE_STEP_BEHIND_MM behind the cutter, so a standing cutter stays on it.
    from drivers.sim.world import SURFACE_STEP_BEHIND_MM

    assert skull.surface_mm(START_S_MM - SURFACE_STEP_BEHIND_MM - 0.01) == 0.0
    assert skull.surface_mm(START_S_MM - SURFACE_STEP_BEHIND_MM + 0.01) == -0.5


def test_faults_count_from_the_first_entry_of_their_phase() -> None:
    schedule = FaultSchedule([FaultSpec(kind="estop", phase="milling", at_s=1.0, duration_s=0.5)])
    assert not schedule.is_active("estop", 1.5)
    schedule.enter_phase("milling", 0.5)
    schedule.enter_phase("milling", 10.0)  # a second entry does not re-time it
    assert not schedule.is_active("estop", 1.49)
    assert schedule.is_active("estop", 1.5)
    assert schedule.is_active("estop", 1.99)
    assert not schedule.is_active("estop", 2.0)
    assert not schedule.is_active("estop", 11.0)
    assert schedule.phase_entry_s("milling") == 0.5
    assert schedule.phase_entry_s("retraction") is None
