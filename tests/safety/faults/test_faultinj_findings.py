"""Regression tests for the bugs this fault-injection suite found.

Each was first written as a failing specification (``xfail(strict=True)`` with the reason); all four
were fixed in 3342386 ("Fix fault-injection findings ..."), so they now run as plain tests. Each
section keeps what the bug was, so that a regression reads as the original report. Where useful a
control shows the same specification met by code that never had the bug.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from faultinj_rig import (
    DOG,
    FAULT_STATE,
    Fault,
    RunSpec,
    cancel_pending,
    prefetch_selected,
    reaction,
    run,
    scenario_text,
    write_scenario,
)

from safety.limits import DURA_DAMAGE_FORCE_N

pytestmark = pytest.mark.timeout(240)

VREF_MM_S = 0.2
SETTLING_AT_S = 2.7
"""Engagement's settling stage for the dog profile (2.5–3.2 s after entering engagement)."""

DRIFT_ENGAGEMENT = Fault("sensor_drift", "engagement", SETTLING_AT_S)
DRIFT_MILLING = Fault("sensor_drift", "milling", 1.5)
ESTOP_MILLING = Fault("estop", "milling", 1.5)
CONTROLLER_ERROR_MILLING = Fault("controller_error", "milling", 1.5)
DRIFT_INSERTION = Fault("sensor_drift", "insertion", 1.0)
STEP_END_AT_S = SETTLING_AT_S + 0.8
STANDING_STEP = [
    Fault("surface_step", "engagement", SETTLING_AT_S),  # the contract's default, -0.5 mm
    Fault("estop", "engagement", STEP_END_AT_S),  # ends the run soon, whatever happens
]


def overrun(ms: float) -> Fault:
    return Fault("loop_overrun", "positioning", 1.0, magnitude=ms)


def runs_of(item: pytest.Item) -> list[RunSpec]:
    """The run each test below needs (so that the selected ones are computed ahead)."""
    params = item.callspec.params if hasattr(item, "callspec") else {}
    faults = {
        "test_sensor_drift_in_engagement_faults_before_the_dura_is_breached": [DRIFT_ENGAGEMENT],
        "test_sensor_drift_in_milling_faults_before_the_dura_is_breached": [DRIFT_MILLING],
        "test_record_shows_the_latch_in_the_latch_tick": [params.get("fault")],
        "test_loop_overrun_while_positioning_is_reported_as_loop_overrun": [
            overrun(params.get("overrun_ms", 0))
        ],
        "test_surface_step_under_a_standing_cutter_is_one_step": STANDING_STEP,
    }[item.originalname]
    return [(DOG, VREF_MM_S, scenario_text(faults), 0, None)]


@pytest.fixture(scope="module", autouse=True)
def runs_ahead(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Compute the selected tests' runs ahead on both cores (each test still writes and runs its own)."""
    prefetch_selected(request, tmp_path_factory.mktemp("findings_scenarios"), runs_of)
    yield
    cancel_pending()


# --------------------------------------------------------------------------------------------------
# 1. A sensor that drifted during engagement walked the cutter into the dura.

WAS_DRIFT_IN_ENGAGEMENT = (  # the bug as reported, before 3342386
    "safety/monitor.py SafetyMonitor._travel with cranifsm/loop/monitor_inputs.py build_monitor_inputs "
    "(travel_check_active=state == 'milling'): the vertical travel limit only watches milling and takes "
    "its reference at milling's start, and nothing else bounds the cutter's descent in engagement. A "
    "2 N/s sensor_drift from engagement's settling makes the vertical controller hold the drifting "
    "measured force at its set-point while it lowers the cutter onto the dura; milling then starts "
    "from there and the travel limit allows 3 mm more (hybrid: -5.3 N true at milling's start, dura "
    "breached 0.45 s later, trip at -11.7 N; pid: -19 N at milling's start, trip at -25.5 N). Should: "
    "the run faults before the true vertical force falls below -6.24 N (e.g. a travel limit from the "
    "contact height during engagement too)."
)


def test_sensor_drift_in_engagement_faults_before_the_dura_is_breached(tmp_path: Path) -> None:
    result = run(DOG, VREF_MM_S, write_scenario(tmp_path, [DRIFT_ENGAGEMENT]))
    rx = reaction(result, "engagement", SETTLING_AT_S)
    assert result.summary["final_state"] == "fault"
    breach = np.flatnonzero(rx.a["true_vertical_n"] < DURA_DAMAGE_FORCE_N)
    if breach.size:
        breach_s = float(rx.a["t_s"][breach[0]])
        latched = "never" if rx.latch_row is None else f"at {rx.latch_s:.3f} s"
        assert rx.latch_row is not None and rx.latch_row < breach[0], (
            f"true vertical below {DURA_DAMAGE_FORCE_N} N from {breach_s:.3f} s; fault latched {latched}"
        )
    assert result.summary["dura_breach"] is False, (
        result.summary["true_min_vertical_n"],
        WAS_DRIFT_IN_ENGAGEMENT,
    )


def test_sensor_drift_in_milling_faults_before_the_dura_is_breached(tmp_path: Path) -> None:
    """The control: the same drift from milling on, which the travel limit always caught; the cross-check
    against the arm's force estimate (issue 17) now catches it first, when the drift reaches its
    5.35 N tolerance."""
    result = run(DOG, VREF_MM_S, write_scenario(tmp_path, [DRIFT_MILLING]))
    assert result.summary["faults"][0]["code"] == "force_implausible"
    assert result.summary["dura_breach"] is False


# --------------------------------------------------------------------------------------------------
# 2. The record's fault_latched column lagged one tick behind faults the procedure step finds.

WAS_RECORD_LAGS = (  # the bug as reported, before 3342386
    "cranifsm/loop.py ControlLoop._record writes fault_latched from the monitor's verdict of stage 2 "
    "(`1.0 if verdict.latched else 0.0`); a fault found in stage 3 (the procedure step: controller_error, "
    "the spindle timeout, insertion_contact, engagement_failed) is latched into the monitor after that "
    "verdict, so its latch tick is recorded with state 'fault', motion_held 1, spindle_enabled 0 but "
    "fault_latched 0 (the summary's t_s names that tick). Should: fault_latched 1 from the latch tick "
    "on, i.e. record monitor.latched after the step."
)


@pytest.mark.parametrize(
    "fault",
    [
        pytest.param(ESTOP_MILLING, id="estop-milling-found-by-the-monitor"),
        pytest.param(CONTROLLER_ERROR_MILLING, id="controller_error-milling-found-by-the-step"),
        pytest.param(DRIFT_INSERTION, id="insertion_contact-found-by-the-step"),
    ],
)
def test_record_shows_the_latch_in_the_latch_tick(fault: Fault, tmp_path: Path) -> None:
    result = run(DOG, VREF_MM_S, write_scenario(tmp_path, [fault]))
    a = result.arrays
    in_fault = a["state"] == FAULT_STATE
    assert in_fault.any()
    mismatch = np.flatnonzero((a["fault_latched"] == 1.0) != in_fault)
    assert mismatch.size == 0, (
        f"fault_latched disagrees with the state at t = {a['t_s'][mismatch[:3]]} s",
        WAS_RECORD_LAGS,
    )


# --------------------------------------------------------------------------------------------------
# 3. A long loop overrun was reported as an arm tracking fault.

WAS_OVERRUN_BLAMES_THE_ARM = (  # the bug as reported, before 3342386
    "safety/monitor.py SafetyMonitor._arm / safety/tracking.py TrackingObserver.error_rad: in the tick "
    "after an overrun the observer integrates the last command across the whole gap (100 ms), but an arm "
    "that gets no command holds by itself after its command timeout (drivers/sim/arm.py "
    "ARM_COMM_TIMEOUT_S, 50 ms, like a UR speedj or FRI timeout); while positioning at 20 mm/s that is "
    "past ARM_TRACKING_LIMIT_MM, and ARM_TRACKING ranks above LOOP_OVERRUN in safety/codes.py, so the "
    "first fault is arm_tracking (loop_overrun second) for a healthy arm. Should: loop_overrun first "
    "(the same tick's arm_tracking is a consequence: e.g. no tracking verdict across an overrun gap)."
)


@pytest.mark.parametrize(
    "overrun_ms",
    [
        pytest.param(50.0, id="50ms"),
        pytest.param(100.0, id="100ms"),
        pytest.param(300.0, id="300ms"),
    ],
)
def test_loop_overrun_while_positioning_is_reported_as_loop_overrun(
    overrun_ms: float, tmp_path: Path
) -> None:
    result = run(DOG, VREF_MM_S, write_scenario(tmp_path, [overrun(overrun_ms)]))
    assert result.summary["final_state"] == "fault"
    assert result.summary["faults"][0]["code"] == "loop_overrun", (
        result.summary["faults"],
        WAS_OVERRUN_BLAMES_THE_ARM,
    )


# --------------------------------------------------------------------------------------------------
# 4. A surface step under a standing cutter flickered on and off.

WAS_STEP_FLICKERS = (  # the bug as reported, before 3342386
    "drivers/sim/world.py SimWorld._apply_skull_faults starts the step at from_mm = the cutter's s at the "
    "onset and drivers/sim/skull.py Skull.at applies it only for s >= from_mm: a cutter standing still "
    "(engagement, at the burr hole's edge, s = -5e-8 mm) wanders by nanometres across from_mm, and the "
    "0.5 mm step switches off and on, the true sheath force jumping between 1.6 and 4.2 N tick after "
    "tick; settling never completes and the run ends in engagement_failed after engagement.timeout_s. "
    "Should: a step under the cutter stays under it (one jump of the force at the onset)."
)


def test_surface_step_under_a_standing_cutter_is_one_step(tmp_path: Path) -> None:
    result = run(DOG, VREF_MM_S, write_scenario(tmp_path, STANDING_STEP))
    rx = reaction(result, "engagement", SETTLING_AT_S)
    a = rx.a
    during = (a["t_s"] >= rx.onset_s - 1e-6) & (a["t_s"] < rx.onset_s + STEP_END_AT_S - SETTLING_AT_S)
    jumps = np.abs(np.diff(a["true_vertical_n"]))[during[1:]]
    # −0.5 mm on a sheath of ≥ 2 N/mm: one jump of more than 1 N, then the controller's smooth motion.
    assert int((jumps > 1.0).sum()) == 1, (
        f"{int((jumps > 1.0).sum())} jumps of the true force",
        WAS_STEP_FLICKERS,
    )
