"""The procedure state machine: every transition, and every guard both letting it through and refusing.

Each test builds one tick's inputs by hand (time passed in, no hardware), offers an event and checks
where the machine went, in the style of PX4's failsafe tests.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cranifsm.control import feed_physics
from cranifsm.control.base import MillingOutput
from cranifsm.errors import ProcedureError
from cranifsm.loop.sensing import ForceTare
from cranifsm.motion.frame import PathFrame, PathPosition
from cranifsm.motion.kinematics import ResolvedRateController, diagonal_gain_1_s, geometric_jacobian
from cranifsm.motion.reference import Motion
from cranifsm.procedure import Procedure, ProcedureConfig
from cranifsm.procedure.edge_stop import BACK_OFF_MM, WALL_N
from cranifsm.procedure.engagement_probe import (
    CALIBRATION_HEIGHT_MM,
    FOOT_MARGIN_MM,
    PROBE_DURA_N,
    PROBE_LOWEST_MM,
    REGISTRATION_HEIGHT_MM,
    SURFACE_UNCERTAINTY_MM,
    probe_bottom_mm,
)
from cranifsm.procedure.insertion_point import INSERTION_POINT_MM, SLIDE_FEED_LIMIT_N, SLIDE_SPEED_MM_S
from cranifsm.procedure.io import TickInputs
from cranifsm.procedure.machine import BREAKTHROUGH_ZONE_MM, UNLOAD_FLOOR_MARGIN_MM, UNLOAD_STOP_S
from cranifsm.profiles import load_animal_profile, load_hardware_profile
from drivers.sim.physics import BURR_HOLE_EDGE_TOLERANCE_MM
from drivers.types import ConsoleState, CutterStatus, JointState, WrenchSample
from safety.codes import FaultCode
from safety.plausibility import DURA_ALLOWANCE_MM

REPO = Path(__file__).resolve().parents[2]
PROFILE = load_animal_profile(REPO / "profiles" / "dog.toml")
HARDWARE = load_hardware_profile(REPO / "profiles" / "hardware" / "sim.toml")
MODEL = HARDWARE.arm.model()
HOME = np.array(MODEL.home_rad)
JACOBIAN, TOOL = geometric_jacobian(MODEL, HOME)
APPROACH_MM = PROFILE.positioning.approach_height_mm
DEPTH_MM = -PROFILE.insertion_below_surface_mm
RPM = PROFILE.engagement.spindle_speed_rpm


class FakeController:
    name = "fake"

    def __init__(self) -> None:
        self.resets = 0

    def reset(self, t_s: float) -> None:
        self.resets += 1

    def engage(self, t_s: float, vertical_n: float) -> float:
        return 0.0

    def mill(self, t_s: float, feed_n: float, vertical_n: float) -> MillingOutput:
        return MillingOutput(0.1, 0.0)


def inputs(
    t_s: float = 0.0,
    *,
    path: PathPosition | None = None,
    feed_n: float = 0.0,
    vertical_n: float = 0.0,
    joint_speed_rad_s: float = 0.0,
    arm_fault: bool = False,
    spindle_rpm: float = 0.0,
    enabled: bool = False,
    pedal: bool = False,
    cutter_fault: bool = False,
    estop: bool = False,
    wrench: bool = True,
    errors: dict[str, str] | None = None,
) -> TickInputs:
    sample = WrenchSample(t_s, 1, feed_n, 0.0, vertical_n, 0.0, 0.0, 0.0) if wrench else None
    return TickInputs(
        t_s=t_s,
        wrench=sample,
        new_sample=True,
        feed_force_n=feed_n,
        vertical_force_n=vertical_n,
        joints=JointState(t_s, HOME.copy(), np.full(7, joint_speed_rad_s), fault=arm_fault),
        cutter=CutterStatus(t_s, spindle_rpm, RPM if enabled else 0.0, enabled, pedal, fault=cutter_fault),
        console=ConsoleState(t_s, estop_pressed=estop),
        tool_pose=TOOL,
        jacobian=JACOBIAN,
        path=path or PathPosition(0.0, 0.0, 100.0),
        read_errors=errors or {},
    )


@pytest.fixture
def events() -> list[tuple[str, float, dict[str, Any]]]:
    return []


@pytest.fixture
def proc(events: list[tuple[str, float, dict[str, Any]]]) -> Procedure:
    frame = PathFrame(HARDWARE.setup.entry_point_m, HARDWARE.setup.feed_direction)
    rr = ResolvedRateController(MODEL, diagonal_gain_1_s(20.0, 20.0))
    return Procedure(
        ProcedureConfig(PROFILE, 0.1, PROFILE.skull.path_mm),
        FakeController(),
        Motion(frame, rr),
        ForceTare(),
        0.005,
        lambda e, t, v: events.append((e, t, v)),
    )


AT_APPROACH = PathPosition(INSERTION_POINT_MM, 0.0, APPROACH_MM)
AT_DEPTH = PathPosition(0.0, 0.0, DEPTH_MM)
"""At depth at the path's planned start: where insertion's slide ends."""


def to_positioning(p: Procedure) -> None:
    assert p.begin(inputs(0.0))
    assert p.state == "positioning"


def to_insertion(p: Procedure) -> None:
    to_positioning(p)
    p.tare.done = True
    assert p.fire("positioned", inputs(6.0, path=AT_APPROACH))
    assert p.state == "insertion"


def to_engagement(p: Procedure) -> None:
    to_insertion(p)
    p.step(inputs(12.0, path=AT_DEPTH))  # the slide has arrived: the step offers ``inserted``
    assert p.state == "engagement"


def engaged_inputs(t_s: float, **kw: Any) -> TickInputs:
    base: dict[str, Any] = {
        "path": AT_DEPTH,
        "vertical_n": 2.0,
        "spindle_rpm": RPM,
        "enabled": True,
        "pedal": True,
    }
    base.update(kw)
    return inputs(t_s, **base)


def to_milling(p: Procedure) -> None:
    to_engagement(p)
    p.step(engaged_inputs(12.005))  # spin_up → raising (pedal held, at speed)
    p.step(engaged_inputs(12.010))  # raising → settling (force above the contact fraction)
    p.step(engaged_inputs(12.015))  # settling: in band from here
    # A live sensor's reading changes within the hold (a bit-exact repeat for a whole hold may be a
    # frozen sensor: cranifsm.procedure.engagement_settle).
    p.step(engaged_inputs(12.015 + PROFILE.engagement.settle_s, vertical_n=2.0 + 1.0 / 64.0))
    assert p.state == "milling"


AT_PATH_END = PathPosition(PROFILE.skull.path_mm, 0.0, 0.6)


def to_retraction(p: Procedure) -> None:
    to_milling(p)
    # The burr cut up to the path's end, then broke through into the end's burr hole.
    assert not p.fire("path_complete", engaged_inputs(79.995, path=AT_PATH_END, feed_n=-5.0))
    assert p.fire("path_complete", engaged_inputs(80.0, path=AT_PATH_END))
    assert p.state == "retraction"


# ---------------------------------------------------------------- structure


def test_no_auto_transitions_bypass_guards(proc: Procedure) -> None:
    assert not hasattr(proc, "to_milling") and not hasattr(proc, "to_done")
    assert not proc.fire("path_complete", inputs())  # not an event of idle
    assert not proc.request_acknowledge(0.0)  # nothing to acknowledge
    assert proc.state == "idle"


def test_entries_and_exits_are_emitted(
    proc: Procedure, events: list[tuple[str, float, dict[str, Any]]]
) -> None:
    to_positioning(proc)
    names = [(e, v.get("state")) for e, _, v in events if e in ("state_entered", "state_exited")]
    assert names == [("state_exited", "idle"), ("state_entered", "positioning")]
    assert proc.states_visited == ["idle", "positioning"]


# ---------------------------------------------------------------- start


def test_start_passes_with_healthy_hardware(proc: Procedure) -> None:
    to_positioning(proc)


@pytest.mark.parametrize(
    "bad",
    [
        {"arm_fault": True},
        {"cutter_fault": True},
        {"estop": True},
        {"wrench": False},
        {"errors": {"arm": "link down"}},
    ],
    ids=["arm_fault", "cutter_fault", "estop", "no_sample", "read_error"],
)
def test_start_refused_when_hardware_not_ready(proc: Procedure, bad: dict[str, Any]) -> None:
    assert not proc.begin(inputs(0.0, **bad))
    assert proc.state == "idle"


# ---------------------------------------------------------------- positioned


def test_positioned_needs_pose_rest_and_tare(proc: Procedure) -> None:
    to_positioning(proc)
    off_pose = PathPosition(0.0, 0.0, APPROACH_MM + 1.0)
    assert not proc.fire("positioned", inputs(6.0, path=off_pose)) or proc.state != "insertion"
    proc.tare.done = True
    assert not proc.fire("positioned", inputs(6.0, path=off_pose))  # at_approach_pose refuses
    assert not proc.fire(
        "positioned", inputs(6.0, path=AT_APPROACH, joint_speed_rad_s=0.1)
    )  # arm_at_rest refuses
    assert proc.state == "positioning"
    assert proc.fire("positioned", inputs(6.0, path=AT_APPROACH))
    assert proc.state == "insertion"


def test_positioned_refused_until_tared(proc: Procedure) -> None:
    to_positioning(proc)
    assert not proc.fire("positioned", inputs(6.0, path=AT_APPROACH))
    assert proc.state == "positioning"


def test_positioning_tares_at_rest_after_arrival(proc: Procedure) -> None:
    to_positioning(proc)
    t = 0.0
    while not proc.tare.active and t < 30.0:
        t += 0.005
        proc.step(inputs(t, path=AT_APPROACH))
    assert proc.tare.active, "the tare never began at rest on the approach pose"
    assert t >= PROFILE.positioning.settle_s


# ---------------------------------------------------------------- insertion


def test_inserted_needs_depth_and_the_slide(proc: Procedure) -> None:
    to_insertion(proc)
    assert not proc.fire("inserted", inputs(8.0, path=PathPosition(0.0, 0.0, DEPTH_MM + 0.5)))
    assert not proc.fire("inserted", inputs(12.0, path=AT_DEPTH))  # at depth, not yet slid
    assert proc.state == "insertion"
    proc.step(inputs(12.0, path=AT_DEPTH))
    assert proc.state == "engagement"


def test_the_insertion_point_clears_the_rim_at_the_worst_stated_error() -> None:
    """Registration 0.3 mm and calibration 0.6 mm along the feed: the cutter inserted at the insertion
    point stands at most 0.5 mm past the real edge, where the burr still passes down through the hole
    (the simulated world's edge zone); at the planned edge it stood up to 0.9 mm past it (seed 1058)."""
    worst_mm = REGISTRATION_HEIGHT_MM + CALIBRATION_HEIGHT_MM
    assert worst_mm == pytest.approx(0.9)
    assert INSERTION_POINT_MM + worst_mm <= BURR_HOLE_EDGE_TOLERANCE_MM + 1e-12
    assert 0.0 + worst_mm > BURR_HOLE_EDGE_TOLERANCE_MM  # the planned edge did not


def test_the_slide_at_depth_goes_forward_to_the_planned_start(proc: Procedure) -> None:
    to_insertion(proc)
    start = PathPosition(INSERTION_POINT_MM, 0.0, DEPTH_MM)
    command = proc.step(inputs(11.0, path=start))
    assert proc.stage == "sliding"
    assert command.feed_velocity_mm_s == pytest.approx(SLIDE_SPEED_MM_S)
    assert proc.state == "insertion"


def test_the_slide_stops_at_the_wall_and_backs_off(
    proc: Procedure, events: list[tuple[str, float, dict[str, Any]]]
) -> None:
    """The feed reading shows the hole's wall: back off by BACK_OFF_MM, then insertion is over there."""
    to_insertion(proc)
    wall = PathPosition(-0.2, 0.0, DEPTH_MM)
    proc.step(inputs(11.0, path=PathPosition(INSERTION_POINT_MM, 0.0, DEPTH_MM)))
    command = proc.step(inputs(11.005, path=wall, feed_n=-(WALL_N + 0.1)))
    assert proc.stage == "backing_off"
    assert command.feed_velocity_mm_s == pytest.approx(-SLIDE_SPEED_MM_S)
    assert [v["s_mm"] for e, _, v in events if e == "insertion_wall"] == [pytest.approx(-0.2)]
    proc.step(inputs(11.01, path=PathPosition(-0.2 - BACK_OFF_MM / 2, 0.0, DEPTH_MM), feed_n=-0.5))
    assert proc.state == "insertion"
    proc.step(inputs(11.015, path=PathPosition(-0.2 - BACK_OFF_MM - 0.001, 0.0, DEPTH_MM)))
    assert proc.state == "engagement"


def test_the_slide_pushing_beyond_its_feed_limit_is_insertion_contact(proc: Procedure) -> None:
    to_insertion(proc)
    proc.step(inputs(11.0, path=PathPosition(INSERTION_POINT_MM, 0.0, DEPTH_MM)))
    proc.step(inputs(11.005, path=PathPosition(-0.3, 0.0, DEPTH_MM), feed_n=-(WALL_N + 0.1)))
    with pytest.raises(ProcedureError) as info:
        proc.step(inputs(11.01, path=PathPosition(-0.29, 0.0, DEPTH_MM), feed_n=-(SLIDE_FEED_LIMIT_N + 0.1)))
    assert info.value.code == "insertion_contact"


def test_insertion_descends(proc: Procedure) -> None:
    to_insertion(proc)
    command = proc.step(inputs(6.005, path=AT_APPROACH))
    assert command.vertical_velocity_mm_s == pytest.approx(-PROFILE.insertion.speed_mm_s)


def test_unexpected_contact_during_insertion_raises(proc: Procedure) -> None:
    to_insertion(proc)
    with pytest.raises(ProcedureError) as info:
        proc.step(
            inputs(7.0, path=PathPosition(0.0, 0.0, 5.0), vertical_n=PROFILE.insertion.contact_limit_n + 0.1)
        )
    assert info.value.code == "insertion_contact"


# ---------------------------------------------------------------- engagement


def test_engagement_starts_the_spindle(proc: Procedure) -> None:
    to_engagement(proc)
    command = proc.step(inputs(12.005, path=AT_DEPTH))
    assert command.cutter.enabled and command.cutter.spindle_speed_rpm == RPM


@pytest.mark.parametrize(
    "bad",
    [{"spindle_rpm": 0.5 * RPM}, {"pedal": False}, {"vertical_n": 1.0}],
    ids=["spindle_at_speed", "pedal_held", "vertical_force_settled"],
)
def test_engaged_refused(proc: Procedure, bad: dict[str, Any]) -> None:
    to_engagement(proc)
    t = 12.0
    for _ in range(400):  # 2 s, far beyond settle_s
        t += 0.005
        proc.step(engaged_inputs(t, **bad))
    assert proc.state == "engagement"


def test_engagement_settles_then_mills(proc: Procedure) -> None:
    to_milling(proc)
    assert proc.milling_started_s == pytest.approx(12.015 + PROFILE.engagement.settle_s)


def test_engagement_spindle_timeout_is_a_fault(proc: Procedure) -> None:
    to_engagement(proc)
    t = 12.0
    with pytest.raises(ProcedureError) as info:
        while t < 12.0 + PROFILE.engagement.spindle_timeout_s + 1.0:
            t += 0.005
            proc.step(engaged_inputs(t, spindle_rpm=0.0))
    assert info.value.code == "spindle_fault"


def raise_without_contact(proc: Procedure) -> None:
    """Spin-up done, then a raise of max_raise_mm + 0.1 mm that meets nothing."""
    proc.step(engaged_inputs(12.005, vertical_n=0.0))  # spin-up done → raising
    raised = PathPosition(0.0, 0.0, DEPTH_MM + PROFILE.engagement.max_raise_mm + 0.1)
    proc.step(engaged_inputs(12.5, vertical_n=0.0, path=raised))


def test_a_raise_without_contact_probes_below_the_insertion_depth(proc: Procedure) -> None:
    """The real lower surface may be lower than planned (registration, calibration): the first raise
    that meets nothing descends, at the raise speed, to PROBE_LOWEST_MM below the planned surface, then
    raises again."""
    to_engagement(proc)
    raise_without_contact(proc)
    assert proc.stage == "probing"
    command = proc.step(engaged_inputs(12.51, vertical_n=0.0, path=AT_DEPTH))
    assert proc.stage == "probing"
    assert command.vertical_velocity_mm_s == pytest.approx(-PROFILE.engagement.raise_speed_mm_s)
    bottom = PathPosition(0.0, 0.0, -PROBE_LOWEST_MM)
    command = proc.step(engaged_inputs(12.52, vertical_n=0.0, path=bottom))
    assert proc.stage == "raising"
    assert command.vertical_velocity_mm_s == 0.0
    command = proc.step(engaged_inputs(12.53, vertical_n=0.0, path=bottom))
    assert command.vertical_velocity_mm_s == pytest.approx(PROFILE.engagement.raise_speed_mm_s)


def test_the_probe_stops_where_the_reading_shows_the_dura(proc: Procedure) -> None:
    """A reading PROBE_DURA_N below zero: the foot is under the lower surface; raise from there and
    settle on the contact the second raise finds."""
    to_engagement(proc)
    raise_without_contact(proc)
    above_bottom = PathPosition(0.0, 0.0, DEPTH_MM - 0.1)
    proc.step(engaged_inputs(12.51, vertical_n=-PROBE_DURA_N + 0.05, path=above_bottom))
    assert proc.stage == "probing"
    proc.step(engaged_inputs(12.52, vertical_n=-PROBE_DURA_N - 0.01, path=above_bottom))
    assert proc.stage == "raising"
    proc.step(engaged_inputs(12.53, vertical_n=2.0, path=AT_DEPTH))
    assert proc.stage == "settling"


def test_engagement_without_contact_after_the_probe_fails(proc: Procedure) -> None:
    """No bone found by the raise, the probe and a second raise: engagement_failed, saying so."""
    to_engagement(proc)
    raise_without_contact(proc)
    bottom = PathPosition(0.0, 0.0, -PROBE_LOWEST_MM)
    proc.step(engaged_inputs(12.6, vertical_n=0.0, path=bottom))
    assert proc.stage == "raising"
    with pytest.raises(ProcedureError) as info:
        raised = PathPosition(0.0, 0.0, -PROBE_LOWEST_MM + PROFILE.engagement.max_raise_mm + 0.1)
        proc.step(engaged_inputs(13.0, vertical_n=0.0, path=raised))
    assert info.value.code == "engagement_failed"
    assert "after probing" in info.value.detail


def test_a_profile_inserting_as_deep_as_the_probe_may_go_gets_no_probe() -> None:
    assert probe_bottom_mm(PROFILE.insertion_below_surface_mm) == -PROBE_LOWEST_MM
    assert probe_bottom_mm(PROBE_LOWEST_MM) is None
    # The shipped profiles: the probe reaches a real surface SURFACE_UNCERTAINTY_MM below the plan with
    # FOOT_MARGIN_MM to spare, and indents a surface just under the insertion depth by no more than the
    # stiffest dura allows at the limit.
    for name in ("dog", "goat"):
        depth_mm = load_animal_profile(REPO / "profiles" / f"{name}.toml").insertion_below_surface_mm
        bottom_mm = probe_bottom_mm(depth_mm)
        assert bottom_mm is not None
        assert -bottom_mm >= SURFACE_UNCERTAINTY_MM + FOOT_MARGIN_MM - 1e-9
        assert -bottom_mm - depth_mm <= DURA_ALLOWANCE_MM
    # An insertion that stops above the planned surface: the probe goes no more than the dura's
    # allowance below it.
    assert probe_bottom_mm(-0.5) == pytest.approx(-1.0)  # 1.5 mm below an insertion 0.5 mm above


def test_engagement_that_never_settles_fails_at_its_time_limit(proc: Procedure) -> None:
    """In contact but never in band for settle_s: the whole engagement's time limit ends it."""
    to_engagement(proc)
    e = PROFILE.engagement
    band_n = e.settle_band_pct / 100.0 * 2.0
    proc.step(engaged_inputs(12.005))  # spin-up done → raising
    proc.step(engaged_inputs(12.010))  # in contact → settling
    t, k = 12.010, 0
    with pytest.raises(ProcedureError) as info:
        while t < 12.0 + e.timeout_s + 1.0:
            t, k = t + 0.005, k + 1
            # In band and out of it on alternate ticks: settling restarts every other tick.
            proc.step(engaged_inputs(t, vertical_n=2.0 + (0.0 if k % 2 else 2.0 * band_n)))
    assert info.value.code == "engagement_failed"
    assert f"not engaged within {e.timeout_s} s" in info.value.detail
    assert 12.0 + e.timeout_s < t <= 12.0 + e.timeout_s + 0.01


# ---------------------------------------------------------------- milling


def test_path_complete_needs_path_end(proc: Procedure) -> None:
    to_milling(proc)
    assert not proc.fire(
        "path_complete", engaged_inputs(50.0, path=PathPosition(PROFILE.skull.path_mm - 0.1, 0.0, 0.6))
    )
    assert proc.state == "milling"
    command = proc.step(engaged_inputs(50.005, path=PathPosition(3.0, 0.0, 0.6), feed_n=-5.0))
    assert command.feed_velocity_mm_s == pytest.approx(0.1)


def test_milling_approaches_the_bone_before_the_controller_feeds(
    proc: Procedure, events: list[tuple[str, float, dict[str, Any]]]
) -> None:
    """Until the feed force shows bone, milling feeds at the approach speed with the controller's feed
    loop not run; at contact the controller takes over and ``bone_contact`` is emitted."""
    to_milling(proc)
    v_a = feed_physics.approach_velocity_mm_s(0.1, feed_physics.ASSUMED_VELOCITY_EXPONENT)
    assert proc.approach_velocity_mm_s == pytest.approx(v_a)
    sliding = engaged_inputs(13.0, path=PathPosition(0.05, 0.0, 0.6), feed_n=-0.4)  # the sheath's drag
    assert proc.step(sliding).feed_velocity_mm_s == pytest.approx(v_a)
    assert proc.bone_contact_s is None
    cutting = engaged_inputs(13.5, path=PathPosition(0.1, 0.0, 0.6), feed_n=-2.0)
    assert proc.step(cutting).feed_velocity_mm_s == pytest.approx(0.1)  # the controller's
    assert proc.bone_contact_s == 13.5
    assert next(e for e in events if e[0] == "bone_contact")[2]["approach_mm"] == pytest.approx(0.1)


def test_an_approach_that_meets_no_bone_ends_in_engagement_failed(proc: Procedure) -> None:
    to_milling(proc)
    within = engaged_inputs(20.0, path=PathPosition(feed_physics.APPROACH_MAX_MM - 0.01, 0.0, 0.6))
    assert proc.step(within).feed_velocity_mm_s == pytest.approx(proc.approach_velocity_mm_s)
    beyond = engaged_inputs(20.005, path=PathPosition(feed_physics.APPROACH_MAX_MM + 0.01, 0.0, 0.6))
    with pytest.raises(ProcedureError) as info:
        proc.step(beyond)
    assert info.value.code == FaultCode.ENGAGEMENT_FAILED
    assert "no bone contact" in info.value.detail


def test_milling_ends_at_the_breakthrough_or_a_zone_past_the_planned_end(proc: Procedure) -> None:
    """Still cutting at the planned end: milling goes on (bone is left); at the breakthrough, or at the
    latest ``BREAKTHROUGH_ZONE_MM`` past the end, it ends."""
    to_milling(proc)
    end_mm = PROFILE.skull.path_mm
    assert not proc.fire("path_complete", engaged_inputs(50.0, path=AT_PATH_END, feed_n=-5.0))
    beyond = PathPosition(end_mm + BREAKTHROUGH_ZONE_MM - 0.01, 0.0, 0.6)
    assert not proc.fire("path_complete", engaged_inputs(50.005, path=beyond, feed_n=-5.0))
    # Too early: air a zone and more before the end is no breakthrough.
    early = PathPosition(end_mm - BREAKTHROUGH_ZONE_MM - 0.01, 0.0, 0.6)
    assert not proc.fire("path_complete", engaged_inputs(50.010, path=early))
    past = PathPosition(end_mm + BREAKTHROUGH_ZONE_MM, 0.0, 0.6)
    assert proc.fire("path_complete", engaged_inputs(50.015, path=past, feed_n=-5.0))


# ---------------------------------------------------------------- retraction


def test_retraction_stops_spindle_and_ends_done(proc: Procedure) -> None:
    to_retraction(proc)
    command = proc.step(engaged_inputs(80.005, path=PathPosition(6.0, 0.0, 0.6)))
    assert not command.cutter.enabled
    clear = PathPosition(6.0, 0.0, APPROACH_MM)
    assert not proc.fire(
        "retracted", engaged_inputs(90.0, path=clear, spindle_rpm=RPM)
    )  # spindle_stopped refuses
    assert not proc.fire("retracted", inputs(90.0, path=PathPosition(6.0, 0.0, 2.0)))  # at_clear_pose refuses
    assert proc.state == "retraction"
    assert proc.fire("retracted", inputs(90.0, path=clear))
    assert proc.state == "done"


def test_at_the_clear_height_retraction_holds_until_the_spindle_has_stopped(proc: Procedure) -> None:
    to_retraction(proc)
    path_end_mm = PROFILE.skull.path_mm + PROFILE.retraction.exit_beyond_path_mm
    proc.step(engaged_inputs(80.005, path=PathPosition(6.0, 0.0, 0.6), vertical_n=0.0))  # unloaded
    assert proc.stage == "exit"
    proc.step(engaged_inputs(80.010, path=PathPosition(path_end_mm, 0.0, 0.6), vertical_n=0.0))
    assert proc.stage == "lift"
    below = PathPosition(path_end_mm, 0.0, APPROACH_MM - 1.0)
    rising = proc.step(engaged_inputs(85.0, path=below, vertical_n=0.0))
    assert rising.joint_velocities_rad_s is not None and rising.vertical_velocity_mm_s > 0.0
    # Clear of the skull while the spindle still turns: not retracted yet, and the arm stops rising.
    above = PathPosition(path_end_mm, 0.0, APPROACH_MM + 0.01)
    held = proc.step(engaged_inputs(86.0, path=above, vertical_n=0.0))
    assert proc.state == "retraction"
    assert held.joint_velocities_rad_s is None


def test_unload_ends_at_its_depth_limit_when_the_force_does_not_fall(proc: Procedure) -> None:
    to_retraction(proc)  # unload starts at the height the path ended at, 0.6 mm
    r = PROFILE.retraction
    still_loaded = r.unload_force_n + 0.5
    proc.step(engaged_inputs(80.005, path=PathPosition(6.0, 0.0, 0.6), vertical_n=still_loaded))
    assert proc.stage == "unload"
    lowered = PathPosition(6.0, 0.0, 0.6 - r.max_unload_mm - 0.01)  # just past the limit
    proc.step(engaged_inputs(80.5, path=lowered, vertical_n=still_loaded))
    assert proc.stage == "exit"


def test_unload_judges_the_sheath_on_the_reading_less_the_drift(proc: Procedure) -> None:
    """Envelope seed 1236: a free sheath read +0.26 N, all of it the sensor's drift since the tare; the
    unload holds the load the controllers hold (the reading less the observed drift)."""
    to_retraction(proc)
    r = PROFILE.retraction
    drifted = r.unload_force_n + 0.06
    at_end = PathPosition(6.0, 0.0, 0.6)
    still = engaged_inputs(80.005, path=at_end, vertical_n=drifted)
    proc.step(still)
    assert proc.stage == "unload"  # no drift known: the reading is the load
    free = engaged_inputs(80.010, path=at_end, vertical_n=drifted)
    free.drift_vertical_n = drifted
    proc.step(free)
    assert proc.stage == "exit"


def test_unload_stops_above_the_floor_by_the_slowest_arms_coast() -> None:
    """After the stop the arm runs on by v·(τ + 2T): the envelope's slowest arm, 0.05 s, at 2 mm/s."""
    coast_mm = PROFILE.retraction.speed_mm_s * (0.05 + 2 * 0.005)
    assert coast_mm < UNLOAD_FLOOR_MARGIN_MM
    assert coast_mm <= PROFILE.retraction.speed_mm_s * UNLOAD_STOP_S


def test_retraction_after_fault_ends_aborted(proc: Procedure) -> None:
    to_milling(proc)
    proc.trip("estop", "pressed", 30.0)
    assert not proc.fire("acknowledge", inputs(31.0, path=PathPosition(3.0, 0.0, 0.6)))
    assert proc.state == "fault", "acknowledge needs the operator's request (guard fault_acknowledged)"
    assert proc.request_acknowledge(31.0)
    assert proc.state == "retraction"
    assert proc.fire("retracted", inputs(60.0, path=PathPosition(-1.0, 0.0, APPROACH_MM)))
    assert proc.state == "aborted"


# ---------------------------------------------------------------- fault


@pytest.mark.parametrize("driver", [to_positioning, to_insertion, to_engagement, to_milling, to_retraction])
def test_trip_from_every_active_state_latches_code(proc: Procedure, driver: Any) -> None:
    driver(proc)
    before = proc.state
    proc.trip("feed_force_limit", "31 N", 99.0, {"feed_force_n": -31.0})
    assert proc.state == "fault"
    assert proc.latched_fault is not None
    assert (proc.latched_fault.code, proc.latched_fault.state, proc.latched_fault.t_s) == (
        "feed_force_limit",
        before,
        99.0,
    )
    command = proc.step(replace(inputs(99.005), path=PathPosition(3.0, 0.0, 0.6)))
    assert command.joint_velocities_rad_s is None and not command.cutter.enabled


def test_trip_from_idle(proc: Procedure) -> None:
    proc.trip("estop", "pressed", 0.0)
    assert proc.state == "fault"


def test_further_trips_are_recorded_not_relatched(proc: Procedure) -> None:
    to_milling(proc)
    proc.trip("pedal_released", "let go", 30.0)
    proc.trip("spindle_fault", "slow", 30.1)
    assert proc.latched_fault is not None and proc.latched_fault.code == "pedal_released"
    assert [f.code for f in proc.faults] == ["pedal_released", "spindle_fault"]


def test_acknowledge_refused_while_arm_faulted(proc: Procedure) -> None:
    to_milling(proc)
    proc.trip("arm_fault", "protective stop", 30.0)
    proc.step(inputs(31.0, arm_fault=True))  # the tick's inputs: the arm still faulted
    assert not proc.request_acknowledge(31.0)
    assert proc.state == "fault"


def test_fault_stays_latched_without_acknowledgement(proc: Procedure) -> None:
    to_milling(proc)
    proc.trip("estop", "pressed", 30.0)
    t = 30.0
    for _ in range(1000):
        t += 0.005
        proc.step(inputs(t))
    assert proc.state == "fault"


def test_trip_after_done_is_not_latched(
    proc: Procedure, events: list[tuple[str, float, dict[str, Any]]]
) -> None:
    to_retraction(proc)
    assert proc.fire("retracted", inputs(90.0, path=PathPosition(6.0, 0.0, APPROACH_MM)))
    proc.trip("estop", "pressed", 91.0)
    assert proc.state == "done" and not proc.faults
    assert events[-1][0] == "fault_after_end"


# ---------------------------------------------------------------- operator confirmation (guided runs)


@pytest.fixture
def guided(events: list[tuple[str, float, dict[str, Any]]]) -> Procedure:
    frame = PathFrame(HARDWARE.setup.entry_point_m, HARDWARE.setup.feed_direction)
    rr = ResolvedRateController(MODEL, diagonal_gain_1_s(20.0, 20.0))
    return Procedure(
        ProcedureConfig(PROFILE, 0.1, PROFILE.skull.path_mm, operator_confirms=True),
        FakeController(),
        Motion(frame, rr),
        ForceTare(),
        0.005,
        lambda e, t, v: events.append((e, t, v)),
    )


def confirming(tick: TickInputs, confirm: bool = True) -> TickInputs:
    return replace(tick, console=ConsoleState(tick.t_s, estop_pressed=False, confirm_requested=confirm))


def test_unattended_procedure_needs_no_confirmation(
    proc: Procedure, events: list[tuple[str, float, dict[str, Any]]]
) -> None:
    to_insertion(proc)
    proc.step(inputs(8.0, path=AT_DEPTH))
    assert proc.state == "engagement"
    assert "awaiting_confirm" not in [v.get("stage") for e, _, v in events if e == "stage"]


def test_guided_insertion_waits_at_depth_for_the_operator(guided: Procedure) -> None:
    to_insertion(guided)
    t = 8.0
    for _ in range(400):  # 2 s at depth without a confirm
        t += 0.005
        command = guided.step(inputs(t, path=AT_DEPTH))
    assert guided.state == "insertion"
    assert guided.stage == "awaiting_confirm"
    assert guided.awaiting_operator == "confirm_alignment"
    assert not command.cutter.enabled, "the spindle stays off while the operator checks the alignment"
    assert not guided.fire("inserted", inputs(t, path=AT_DEPTH))  # operator_confirmed refuses


def test_guided_confirm_while_waiting_starts_engagement(
    guided: Procedure, events: list[tuple[str, float, dict[str, Any]]]
) -> None:
    to_insertion(guided)
    guided.step(inputs(8.0, path=AT_DEPTH))
    guided.step(confirming(inputs(8.005, path=AT_DEPTH)))
    assert guided.state == "engagement"
    assert ("operator_confirmed", 8.005) in [(e, t) for e, t, _ in events]
    command = guided.step(inputs(8.010, path=AT_DEPTH))
    assert command.cutter.enabled
    assert guided.awaiting_operator == "hold_pedal"
    guided.step(engaged_inputs(8.015))
    assert guided.awaiting_operator is None  # the pedal is held


def test_stage_belongs_to_its_state(proc: Procedure) -> None:
    to_engagement(proc)
    assert proc.stage == "spin_up"
    for k in range(3):  # spin_up → raising → settling
        proc.step(engaged_inputs(12.005 + 0.005 * k))
    assert proc.stage == "settling"
    proc.step(engaged_inputs(12.015 + PROFILE.engagement.settle_s, vertical_n=2.0 + 1.0 / 64.0))  # live
    assert proc.state == "milling" and proc.stage == ""


def test_guided_confirm_pressed_during_the_descent_does_not_count(guided: Procedure) -> None:
    to_insertion(guided)
    guided.step(confirming(inputs(7.0, path=PathPosition(0.0, 0.0, 5.0))))  # still descending
    guided.step(inputs(8.0, path=AT_DEPTH))
    guided.step(inputs(8.005, path=AT_DEPTH))
    assert guided.state == "insertion" and guided.awaiting_operator == "confirm_alignment"


def test_guided_confirm_on_the_first_tick_at_depth_does_not_count(guided: Procedure) -> None:
    to_insertion(guided)
    guided.step(confirming(inputs(8.0, path=AT_DEPTH)))  # the wait begins with this tick
    assert guided.state == "insertion"
    guided.step(confirming(inputs(8.005, path=AT_DEPTH)))
    assert guided.state == "engagement"


def test_a_fault_after_an_acknowledged_one_is_the_latched_fault(proc: Procedure) -> None:
    to_milling(proc)
    proc.trip("estop", "pressed", 30.0)
    assert proc.request_acknowledge(31.0)
    assert proc.latched_fault is None  # retracting
    proc.trip("operator_abort", "abort pressed", 32.0)
    assert proc.latched_fault is not None
    assert (proc.latched_fault.code, proc.latched_fault.state) == ("operator_abort", "retraction")


# ---------------------------------------------------------------- ticks without an arm reading


def without_arm(t_s: float) -> TickInputs:
    """A tick whose arm read failed: no joints, so no pose, Jacobian or path position."""
    return replace(
        inputs(t_s, errors={"arm": "no answer"}), joints=None, tool_pose=None, jacobian=None, path=None
    )


@pytest.mark.parametrize(
    ("driver", "t_s"),
    [
        (to_positioning, 0.005),
        (to_insertion, 6.005),
        (to_engagement, 12.005),
        (to_milling, 12.02 + PROFILE.engagement.settle_s),
        (to_retraction, 80.005),
    ],
)
def test_a_tick_without_an_arm_reading_holds_and_moves_on_nowhere(
    proc: Procedure, driver: Any, t_s: float
) -> None:
    """The monitor faults a lost arm link; the procedure's own part is never to raise or move on it.
    ``t_s``: the tick after the one that brought the procedure to its state."""
    driver(proc)
    before = proc.state
    command = proc.step(without_arm(t_s))
    assert command.joint_velocities_rad_s is None
    assert proc.state == before


def shifted_tool(dx_m: float) -> Any:
    pose = TOOL.copy()
    pose[0, 3] += dx_m
    return pose


def test_holding_makes_the_measured_pose_the_reference(proc: Procedure) -> None:
    """So that motion after a hold starts from where the arm is, not from where it was told to be."""
    to_milling(proc)
    proc.trip("estop", "pressed", 30.0)
    pose = shifted_tool(0.002)
    proc.step(replace(engaged_inputs(30.005), tool_pose=pose))
    np.testing.assert_array_equal(proc.motion.reference_pose, pose)


def test_retraction_starts_from_the_measured_pose(proc: Procedure) -> None:
    """Entering retraction straight from milling (no hold between) resets the reference too."""
    to_milling(proc)
    for k in range(1, 21):  # milling advances the reference along the feed
        proc.step(engaged_inputs(20.0 + 0.005 * k))
    assert not np.array_equal(proc.motion.reference_pose, TOOL)
    pose = shifted_tool(-0.001)
    cutting = replace(engaged_inputs(79.995, path=AT_PATH_END, feed_n=-5.0), tool_pose=pose)
    assert not proc.fire("path_complete", cutting)
    end = replace(engaged_inputs(80.0, path=AT_PATH_END), tool_pose=pose)
    assert proc.fire("path_complete", end)
    np.testing.assert_array_equal(proc.motion.reference_pose, pose)
