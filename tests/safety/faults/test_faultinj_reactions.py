"""Reactions that relieve (issue 17, point 4; ``safety.reaction``), on whole simulated runs.

The specification: after a vertical-force fault the sheath is lifted off the dura (was: −6.8 N held to
the end after a surface step in retraction, main@26a4645); after a feed-force fault the cutter backs off
along the kerf; a relieve motion never moves further than its bound nor down (nor forward), begins after
the latch tick's hold and ends in a hold; and it is not carried on when the arm itself is faulted. The
summary's ``reactions`` and the recording's ``reaction``/``reaction_ended`` events say what ran.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from faultinj_rig import (
    DOG,
    GOAT,
    PERIOD_S,
    Fault,
    RunData,
    RunSpec,
    cancel_pending,
    prefetch_selected,
    run,
    scenario_text,
    write_scenario,
)

from cranifsm.profiles import load_hardware_profile
from cranifsm.runtime.request import DEFAULT_HARDWARE
from safety.limits import VERTICAL_VELOCITY_LIMIT_MM_S
from safety.plausibility import ChannelAccuracy
from safety.reaction import BACK_OFF_MAX_MM, LIFT_MAX_MM

pytestmark = pytest.mark.timeout(600)

SHORT_PATH = {"skull": {"path_mm": 1.0}}
HARD_SPOT_AT_S = 8.0
"""While cutting at the set-point: milling's approach meets bone up to 5.3 s into milling (0.1 mm of air
at 0.018 mm/s, dog at 0.1 mm/s), and the feed has settled a second or two later."""
STEP_IN_RETRACTION = Fault("surface_step", "retraction", 0.02, magnitude=4.0)
"""The lower surface steps 4 mm up over the sheath as the retraction starts: −6.8 N true on the dura."""

CASES: dict[str, tuple[Path, tuple[Fault, ...], dict[str, Any], str | None]] = {
    "lift-after-a-surface-step": (DOG, (STEP_IN_RETRACTION,), SHORT_PATH, None),
    "back-off-after-a-hard-spot-pid": (
        DOG,
        (Fault("hard_bone", "milling", HARD_SPOT_AT_S, magnitude=14.0),),
        {},
        "pid",
    ),
    "back-off-after-a-hard-spot-hybrid": (
        DOG,
        (Fault("hard_bone", "milling", HARD_SPOT_AT_S, magnitude=14.0),),
        {},
        "hybrid",
    ),
    "back-off-goat": (GOAT, (Fault("hard_bone", "milling", HARD_SPOT_AT_S, magnitude=10.0),), {}, None),
    "arm-lost-during-the-lift": (
        DOG,
        (STEP_IN_RETRACTION, Fault("arm_comm_loss", "retraction", 0.5)),
        SHORT_PATH,
        None,
    ),
}

RELIEVED_TOLERANCE_N = ChannelAccuracy().ft_resolution_n + 6 * ChannelAccuracy().ft_noise_n
"""The lift ends when the tared vertical force reads 0 N or more: the true force is then within the
sensor's resolution and six noise stds of it."""

DOWN_TOLERANCE_MM = 1e-3
"""A micrometre: the resolved rate's rounding over a relieve."""

ARM_TIME_CONSTANT_S = load_hardware_profile(DEFAULT_HARDWARE).arm.time_constant_s
"""The simulated arm's velocity lag τ (profiles/hardware/sim.toml: 20 ms)."""


def coast_down_mm(height_mm: np.ndarray, latch: int) -> float:
    """How far the cutter still sinks after the relieve's first row from the motion it had before the
    latch, whatever is commanded from then on (measured: 1.02 µm after a hard spot in the dog's milling,
    the vertical controller having moved it down at 51 µm/s).

    The arm follows its joint-velocity command through a first-order lag τ: after the latch tick's hold
    (command 0) the velocity decays as v₀·e^(−t/τ), so one period moves the cutter v₀·τ·(1 − e^(−T/τ))
    and what is left after it is v₀·τ·e^(−T/τ), the first step over (e^(T/τ) − 1). The first step is the
    latch row's height minus the next row's (each row's height is measured at its tick's start, so the
    world step between them is the first one under the hold). A relieve's own motion is never down (the
    gate holds anything with ``row · q̇`` below −1 µm/s); this coast is the milling's, and no reaction can
    undo it short of moving the cutter up."""
    first_step_mm = float(height_mm[latch] - height_mm[latch + 1])
    return max(0.0, first_step_mm) / math.expm1(PERIOD_S / ARM_TIME_CONSTANT_S)


def spec(name: str) -> RunSpec:
    profile, faults, tables, controller = CASES[name]
    return (profile, 0.2, scenario_text(faults, tables), 0, controller)


@pytest.fixture(scope="module", autouse=True)
def runs_ahead(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    def runs_of(item: pytest.Item) -> list[RunSpec]:
        params = item.callspec.params if hasattr(item, "callspec") else {}
        names = [params["case"]] if "case" in params else list(getattr(item.function, "cases", ()))
        return [spec(n) for n in names]

    prefetch_selected(request, tmp_path_factory.mktemp("reaction_scenarios"), runs_of)
    yield
    cancel_pending()


def run_case(tmp_path: Path, name: str) -> RunData:
    profile, faults, tables, controller = CASES[name]
    return run(profile, 0.2, write_scenario(tmp_path, faults, tables), controller=controller)


def rows(result: RunData) -> tuple[dict[str, Any], int, int]:
    """The first reaction and the rows its motion starts and ends at (the end: the run's last row if it
    was still moving)."""
    reaction = result.summary["reactions"][0]
    t = result.arrays["t_s"]
    start = int(np.flatnonzero(t >= reaction["started_s"] - 1e-9)[0])
    ended = reaction["ended_s"]
    end = int(np.flatnonzero(t >= ended - 1e-9)[0]) if ended is not None else t.size - 1
    return reaction, start, end


def test_a_lift_takes_the_sheath_off_the_dura_after_a_vertical_fault(tmp_path: Path) -> None:
    result = run_case(tmp_path, "lift-after-a-surface-step")
    s, a = result.summary, result.arrays
    assert s["final_state"] == "fault" and s["faults"][0]["code"] == "vertical_force_limit"
    reaction, _, end = rows(result)
    assert (reaction["reaction"], reaction["end"]) == ("lift", "relieved"), reaction
    assert float(np.nanmin(a["true_vertical_n"])) < -6.0  # the step pressed the dura beyond the limit
    # ... and from the relief's end to the run's, the sheath no longer presses it.
    assert float(np.min(a["true_vertical_n"][end:])) >= -RELIEVED_TOLERANCE_N
    events = [e.event for e in result.events]
    assert "reaction" in events and "reaction_ended" in events


@pytest.mark.parametrize("case", [c for c in CASES if c != "arm-lost-during-the-lift"])
def test_a_relieve_stays_within_its_bound_never_goes_down_and_ends_in_a_hold(
    tmp_path: Path, case: str
) -> None:
    result = run_case(tmp_path, case)
    a = result.arrays
    reaction, start, end = rows(result)
    latch = int(np.flatnonzero(a["t_s"] >= reaction["latched_s"] - 1e-9)[0])
    assert start == latch + 1  # the latch tick holds: the feed stops first
    assert a["motion_held"][latch] == 1.0
    height, s_mm = a["height_mm"][start:], a["s_mm"][start:]
    coast_mm = coast_down_mm(a["height_mm"], latch)
    # At most the vertical velocity cap in the bone times the lag (2 mm/s × 20 ms = 40 µm).
    assert coast_mm <= VERTICAL_VELOCITY_LIMIT_MM_S * ARM_TIME_CONSTANT_S, coast_mm
    floor_mm = height[0] - coast_mm - DOWN_TOLERANCE_MM
    assert float(np.min(height)) >= floor_mm, "a relieve moved the cutter down"
    if reaction["reaction"] == "lift":
        assert float(np.max(height)) - height[0] <= LIFT_MAX_MM
    else:
        assert reaction["reaction"] == "back_off"
        assert s_mm[0] - float(np.min(s_mm)) <= BACK_OFF_MAX_MM
        assert s_mm[0] - float(np.min(s_mm)) > BACK_OFF_MAX_MM / 2  # it did back off
        assert result.summary["true_max_abs_feed_n"] <= 30.0
    assert (a["motion_held"][end:] == 1.0).all(), "no hold after the relieve"
    assert (a["spindle_enabled"][latch:] == 0.0).all()


def test_an_arm_fault_during_a_relieve_ends_it_in_a_hold(tmp_path: Path) -> None:
    result = run_case(tmp_path, "arm-lost-during-the-lift")
    codes = [f["code"] for f in result.summary["faults"]]
    assert codes[:2] == ["vertical_force_limit", "arm_comm_lost"], codes
    reaction, _, end = rows(result)
    assert reaction["end"] == "arm_faulted", reaction
    assert reaction["moved_mm"] < LIFT_MAX_MM
    assert (result.arrays["motion_held"][end:] == 1.0).all()
