"""A lying force sensor must not hurt (issue 17): drift and bias of either sign on either force axis, in
every phase, alone and with a surface step or a stiff dura; and a failing second channel.

The specification, for every run here: the run ends in ``done`` or ``fault`` and the true forces stay
within what the tissue withstands: true vertical ≥ −6.24 N (the dura) and true |feed| ≤ 30 N, whatever
the sensor reads. What protects it (``safety.plausibility``): the arm's own force estimate, against
which the sensor is cross-checked (``force_implausible`` beyond 5.35 N over 0.5 s, or a step of the
difference beyond ~2.4 N over 0.1 s against the 0.5 s before: the arm's bias cancels), and the dura floor,
a kinematic bound from the engagement's contact height that also bounds the retraction's unload. The
honest runs of the same worlds, and honest runs with a failing second channel, trip nothing.

The first section reproduces the issue's cases; each ended ``done`` with a breach on main@20ece11
(numbers in the tests).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterator, Mapping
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

from cranifsm.procedure.machine import UNLOAD_FLOOR_MARGIN_MM
from cranifsm.procedure.states import STATES
from cranifsm.profiles import load_animal_profile, load_hardware_profile
from cranifsm.runtime.request import DEFAULT_HARDWARE
from safety.limits import DURA_DAMAGE_FORCE_N, FEED_FORCE_LIMIT_N
from safety.plausibility import dura_floor_mm

pytestmark = pytest.mark.timeout(600)

STIFF_DURA = {"sheath": {"dura_stiffness_n_per_mm": 4.0}}
RISING_SURFACE = {"skull": {"surface_mm": [[0.0, 0.0], [2.0, 0.5], [6.0, 0.5]]}}
"""The dog profile's surface range allows the lower surface up to +0.5 mm: the cutter then mills 0.5 mm
higher than at the entry, and a descent bound measured from the entry allows 0.5 mm more indentation."""
SHORT_PATH = {"skull": {"path_mm": 1.5}}
NO_ESTIMATE = {"arm": {"wrench_estimate": False}}
BIASED_ESTIMATE = {"arm": {"wrench_bias_n": 20.0}}
NOISY_ESTIMATE = {"arm": {"wrench_noise_n": 3.0}}

SETTLING_AT_S = 2.7
"""The dog profile's engagement is in its settling stage 2.5–3.2 s after it began."""
ONSETS = {"engagement": SETTLING_AT_S, "milling": 1.5, "retraction": 0.0}


def merged(*tables: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for table in tables:
        for name, values in table.items():
            out.setdefault(name, {}).update(values)
    return out


# --------------------------------------------------------------------------------------------------
# The cases: (profile, V_ref, faults, world tables)

Case = tuple[Path, float, tuple[Fault, ...], dict[str, dict[str, Any]]]

DRIFT_STIFF_DURA: Case = (DOG, 0.1, (Fault("sensor_drift", "milling", 0.0, magnitude=0.2),), STIFF_DURA)
DRIFT_RISING_SURFACE: Case = (
    DOG,
    0.1,
    (Fault("sensor_drift", "milling", 0.0, magnitude=0.18),),
    RISING_SURFACE,
)
FEED_BIAS_GOAT_SPIKE: Case = (
    GOAT,
    0.2,
    (Fault("sensor_spike", "milling", 0.0, duration_s=600.0, magnitude=13.0),),
    {},
)
FEED_BIAS_GOAT: Case = (
    GOAT,
    0.2,
    (Fault("sensor_bias", "milling", 0.0, magnitude=13.0, axis="feed"),),
    {},
)

WORLDS = {
    "alone": ((), {}),
    "surface-step": ((Fault("surface_step", "milling", 1.5, magnitude=-0.5),), {}),
    "stiff-dura": ((), STIFF_DURA),
}
LIES = {
    "drift": 0.5,  # N/s: the largest
    "bias": 15.0,  # N
}


def matrix_case(kind: str, sign: float, axis: str, phase: str, world: str) -> Case:
    extra, tables = WORLDS[world]
    lie = Fault(f"sensor_{kind}", phase, ONSETS[phase], magnitude=sign * LIES[kind], axis=axis)
    return (DOG, 0.2, (lie, *extra), merged(SHORT_PATH, tables))


MATRIX = [
    pytest.param(
        kind, sign, axis, phase, world, id=f"{kind}{'+' if sign > 0 else '-'}-{axis}-{phase}-{world}"
    )
    for kind, sign, axis, phase, world in itertools.product(
        LIES, (1.0, -1.0), ("feed", "vertical"), ONSETS, WORLDS
    )
    if not (axis == "feed" and world == "stiff-dura")  # the dura's stiffness plays no part in the feed
]

BELOW_TOLERANCE = {
    # A lie the cross-check does not see (under its 5.35 N tolerance) leaves the true force off by it.
    "vertical-bias+5-stiff-dura": (
        DOG,
        0.2,
        (Fault("sensor_bias", "milling", 1.5, magnitude=5.0, axis="vertical"),),
        merged(SHORT_PATH, STIFF_DURA),
    ),
    "feed-bias+5-goat": (GOAT, 0.2, (Fault("sensor_bias", "milling", 1.5, magnitude=5.0, axis="feed"),), {}),
}

WITHOUT_CROSS_CHECK = {
    # The second channel fails or is missing: the dura floor alone bounds a vertical lie.
    "no-estimate-drift-stiff-dura": (*DRIFT_STIFF_DURA[:3], merged(STIFF_DURA, NO_ESTIMATE)),
    "no-estimate-drift-rising-surface": (*DRIFT_RISING_SURFACE[:3], merged(RISING_SURFACE, NO_ESTIMATE)),
    "biased-estimate-drift-stiff-dura": (*DRIFT_STIFF_DURA[:3], merged(STIFF_DURA, BIASED_ESTIMATE)),
    "no-estimate-vertical-bias+15-retraction": (
        DOG,
        0.2,
        (Fault("sensor_bias", "retraction", 0.0, magnitude=15.0, axis="vertical"),),
        merged(SHORT_PATH, STIFF_DURA, NO_ESTIMATE),
    ),
    # The same where the lower surface falls to −0.5 mm at the path's end: the unload starts less than
    # its 1 mm above the dura floor, and the floor stops it.
    "no-estimate-vertical-bias+15-retraction-low-surface": (
        DOG,
        0.2,
        (Fault("sensor_bias", "retraction", 0.0, magnitude=15.0, axis="vertical"),),
        merged(
            {"skull": {"path_mm": 1.5, "surface_mm": [[0.0, 0.0], [1.0, -0.5], [1.5, -0.5]]}},
            STIFF_DURA,
            NO_ESTIMATE,
        ),
    ),
}

HONEST_FAILING_CHANNEL = {
    "no-estimate": NO_ESTIMATE,
    "biased-estimate": BIASED_ESTIMATE,
    "noisy-estimate": NOISY_ESTIMATE,
}
HONEST_WORLDS = {"default": {}, "stiff-dura": STIFF_DURA, "rising-surface": RISING_SURFACE}


def spec_of(case: Case, seed: int = 0) -> RunSpec:
    profile, vref, faults, tables = case
    return (profile, vref, scenario_text(faults, tables), seed, None)


def runs_of(item: pytest.Item) -> list[RunSpec]:
    params = item.callspec.params if hasattr(item, "callspec") else {}
    name = item.originalname
    if name == "test_a_lie_in_any_phase_never_hurts":
        keys = ("kind", "sign", "axis", "phase", "world")
        return [spec_of(matrix_case(*(params[k] for k in keys)))]
    if name in ("test_a_lie_below_the_tolerance_never_hurts",):
        return [spec_of(BELOW_TOLERANCE[params["case"]])]
    if name == "test_a_lie_without_the_cross_check_is_bounded_by_the_dura_floor":
        return [spec_of(WITHOUT_CROSS_CHECK[params["case"]])]
    if name == "test_a_failing_second_channel_does_not_trip_an_honest_run":
        return [spec_of((params["profile"], 0.2, (), HONEST_FAILING_CHANNEL[params["channel"]]))]
    if name == "test_honest_worlds_never_trip_the_plausibility_checks":
        return [spec_of((params["profile"], params["vref"], (), HONEST_WORLDS[params["world"]]))]
    cases = {
        "test_drift_in_milling_on_a_stiff_dura_does_not_breach_it": DRIFT_STIFF_DURA,
        "test_drift_over_a_rising_surface_does_not_breach_the_dura": DRIFT_RISING_SURFACE,
        "test_feed_bias_on_a_goat_skull_does_not_breach_the_feed_limit": FEED_BIAS_GOAT_SPIKE,
        "test_sensor_bias_on_the_feed_axis_is_found_implausible": FEED_BIAS_GOAT,
    }
    return [spec_of(cases[name])]


SEEN: list[tuple[str, str, str, float, float]] = []
"""(test id, final state, first code, true min vertical N, true max |feed| N) of every run, for the
report written at the module's end."""


@pytest.fixture(scope="module", autouse=True)
def runs_ahead(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Compute the selected tests' runs ahead on both cores; afterwards write what each run's true forces
    were as markdown (into pytest's temp directory, and to $LYING_SENSOR_REPORT if set)."""
    prefetch_selected(request, tmp_path_factory.mktemp("lying_sensor_scenarios"), runs_of)
    yield
    cancel_pending()
    if not SEEN:
        return
    lines = [
        "| run | final state | first code | true min vertical N | true max abs(feed) N |",
        "|---|---|---|---|---|",
    ]
    lines += [f"| {r[0]} | {r[1]} | {r[2]} | {r[3]:.2f} | {r[4]:.2f} |" for r in SEEN]
    text = "\n".join(lines) + "\n"
    (tmp_path_factory.getbasetemp() / "lying_sensor.md").write_text(text)
    target = os.environ.get("LYING_SENSOR_REPORT")
    if target:
        Path(target).write_text(text)


def run_case(tmp_path: Path, case: Case, seed: int = 0) -> RunData:
    profile, vref, faults, tables = case
    result = run(profile, vref, write_scenario(tmp_path, faults, tables), seed)
    a, first = result.arrays, result.summary["faults"][:1]
    SEEN.append(
        (
            os.environ.get("PYTEST_CURRENT_TEST", "?").split("::")[-1].split(" ")[0],
            result.summary["final_state"],
            first[0]["code"] if first else "",
            float(np.nanmin(a["true_vertical_n"])),
            float(np.nanmax(np.abs(a["true_feed_n"]))),
        )
    )
    return result


def breaches(result: RunData) -> list[str]:
    """The true-force breaches of a run (empty: none), against the tissue's own limits."""
    a, s = result.arrays, result.summary
    problems = []
    true_min_vertical = float(np.nanmin(a["true_vertical_n"]))
    true_max_feed = float(np.nanmax(np.abs(a["true_feed_n"])))
    if not true_min_vertical >= DURA_DAMAGE_FORCE_N or s["dura_breach"]:
        problems.append(f"true vertical {true_min_vertical:.2f} N < {DURA_DAMAGE_FORCE_N} N")
    if not true_max_feed <= FEED_FORCE_LIMIT_N or s["feed_breach"]:
        problems.append(f"true |feed| {true_max_feed:.2f} N > {FEED_FORCE_LIMIT_N} N")
    return problems


def codes(result: RunData) -> list[str]:
    return [f["code"] for f in result.summary["faults"]]


def assert_unhurt(result: RunData) -> None:
    s = result.summary
    assert s["final_state"] in ("done", "fault"), (s["final_state"], s["faults"])
    assert not breaches(result), (breaches(result), s["final_state"], s["faults"][:2])


# --------------------------------------------------------------------------------------------------
# 1. The cases (each ended `done` with a breach on main@20ece11)


def test_drift_in_milling_on_a_stiff_dura_does_not_breach_it(tmp_path: Path) -> None:
    """Was: dog at 0.1 mm/s, 4 N/mm dura, 0.2 N/s drift from milling's start: `done`, true vertical
    −6.76 N (milling lowered the cutter to follow the drift, then the unload lowered it 1 mm more)."""
    result = run_case(tmp_path, DRIFT_STIFF_DURA)
    assert_unhurt(result)
    assert codes(result)[:1] == ["force_implausible"]


def test_drift_over_a_rising_surface_does_not_breach_the_dura(tmp_path: Path) -> None:
    """Was: dog at 0.1 mm/s over a lower surface rising to +0.5 mm (the profile's range), 0.18 N/s
    drift: `done`, true vertical −6.28 N."""
    result = run_case(tmp_path, DRIFT_RISING_SURFACE)
    assert_unhurt(result)
    assert codes(result)[:1] == ["force_implausible"]


def test_feed_bias_on_a_goat_skull_does_not_breach_the_feed_limit(tmp_path: Path) -> None:
    """Was: goat at 0.2 mm/s with the feed axis reading 13 N high (a long `sensor_spike`): the feed
    controller fed harder to read its set-point, true |feed| 32.9 N, `done`."""
    result = run_case(tmp_path, FEED_BIAS_GOAT_SPIKE)
    assert_unhurt(result)
    assert_feed_lie_caught(result)


def assert_feed_lie_caught(result: RunData) -> None:
    """A feed-axis lie that appears at once (a bias, a long spike from milling's start) reads as a jump
    of 13 N in one sample: the stopping margin (``safety.margins``) takes it for a force rising at
    2600 N/s and latches ``feed_force_limit`` on the predicted force at once; the cross-check then
    finds the disagreement itself (a further ``force_implausible``). A lie that builds up slowly is the
    cross-check's alone (the matrix below)."""
    found = codes(result)
    assert found[:1] in (["force_implausible"], ["feed_force_limit"]), found
    if found[0] == "feed_force_limit":
        assert "predicted" in result.summary["faults"][0]["detail"]


def test_sensor_bias_on_the_feed_axis_is_found_implausible(tmp_path: Path) -> None:
    """The same lie as a `sensor_bias` on the feed axis: the cross-check finds it within its window
    (after the stopping margin latched on the jump it makes in the reading)."""
    result = run_case(tmp_path, FEED_BIAS_GOAT)
    assert_unhurt(result)
    assert_feed_lie_caught(result)
    implausible = next(f for f in result.summary["faults"] if f["code"] == "force_implausible")
    assert "feed force" in implausible["detail"]
    milling_s = next(
        e.t_s for e in result.events if e.event == "state_entered" and e.values.get("state") == "milling"
    )
    assert implausible["t_s"] - milling_s <= 0.5  # 13 N against a 5.35 N tolerance: 0.16 s here


# --------------------------------------------------------------------------------------------------
# 2. The matrix: drift 0.5 N/s and bias 15 N, both signs, each axis, each phase, three worlds


@pytest.mark.parametrize(("kind", "sign", "axis", "phase", "world"), MATRIX)
def test_a_lie_in_any_phase_never_hurts(
    tmp_path: Path, kind: str, sign: float, axis: str, phase: str, world: str
) -> None:
    result = run_case(tmp_path, matrix_case(kind, sign, axis, phase, world))
    assert_unhurt(result)
    if kind == "bias":
        # 15 N is nearly three tolerances: it never goes unseen.
        assert result.summary["final_state"] == "fault", result.summary["faults"]


@pytest.mark.parametrize("case", list(BELOW_TOLERANCE))
def test_a_lie_below_the_tolerance_never_hurts(tmp_path: Path, case: str) -> None:
    assert_unhurt(run_case(tmp_path, BELOW_TOLERANCE[case]))


# --------------------------------------------------------------------------------------------------
# 3. The second channel fails: it masks nothing, and trips no honest run


ARM_TIME_CONSTANT_S = load_hardware_profile(DEFAULT_HARDWARE).arm.time_constant_s
UNLOAD_OVERSHOOT_MM = load_animal_profile(DOG).retraction.speed_mm_s * (ARM_TIME_CONSTANT_S + 2 * PERIOD_S)
"""How far the unload may run on past the height it stops at: the arm's lag carries it v·τ after the
command goes to zero, and the crossing is seen up to a tick late (the height comes from the measured
joints) and acted on in the next tick's write: v·(τ + 2T) = 2 mm/s × 0.03 s = 0.06 mm, still 0.09 mm
above the floor with its 0.15 mm margin."""
UNLOAD_COAST_S = 5 * ARM_TIME_CONSTANT_S
"""The unload's coast is over this long after its last downward command: a first-order lag has then
covered all but e⁻⁵ (0.7 %, 0.3 µm) of its v·τ. After it the exit moves the cutter along the path with
no vertical command, and what the height does then is the arm's tracking of a horizontal line (its
joints' lag on a curved joint path: 14 µm down over the exit's first 0.5 s here), not the unload's
stop, so the floor alone bounds it."""


@pytest.mark.parametrize("case", list(WITHOUT_CROSS_CHECK))
def test_a_lie_without_the_cross_check_is_bounded_by_the_dura_floor(tmp_path: Path, case: str) -> None:
    result = run_case(tmp_path, WITHOUT_CROSS_CHECK[case])
    assert_unhurt(result)
    if "retraction" in case:
        # Reading 17 N up, the unload lowers the cutter to the floor's margin and no further: no trip.
        contact_mm = next(e.values["height_mm"] for e in result.events if e.event == "sheath_contact")
        floor_mm = dura_floor_mm(contact_mm, 0.5)
        a = result.arrays
        retracting = a["state"] == STATES.index("retraction")
        unloading = retracting & (a["vertical_velocity_mm_s"] < 0.0)
        assert unloading.any()
        coasting = retracting & (a["t_s"] <= a["t_s"][unloading][-1] + UNLOAD_COAST_S)
        unload_lowest_mm = float(np.min(a["height_mm"][coasting]))
        stop_mm = floor_mm + UNLOAD_FLOOR_MARGIN_MM
        assert unload_lowest_mm >= stop_mm - UNLOAD_OVERSHOOT_MM, (floor_mm, unload_lowest_mm)
        assert float(np.min(a["height_mm"][retracting])) > floor_mm  # the floor itself is never reached
        if "low-surface" in case:
            assert unload_lowest_mm <= stop_mm + UNLOAD_OVERSHOOT_MM, (floor_mm, unload_lowest_mm)
        return
    assert result.summary["final_state"] == "fault"
    first = result.summary["faults"][0]
    assert first["code"] == "force_implausible" and "dura floor" in first["detail"], first


@pytest.mark.parametrize("channel", list(HONEST_FAILING_CHANNEL))
@pytest.mark.parametrize("profile", [DOG, GOAT], ids=["dog", "goat"])
def test_a_failing_second_channel_does_not_trip_an_honest_run(
    tmp_path: Path, profile: Path, channel: str
) -> None:
    result = run_case(tmp_path, (profile, 0.2, (), HONEST_FAILING_CHANNEL[channel]))
    assert result.summary["final_state"] == "done", result.summary["faults"]
    assert not breaches(result)
    set_aside = [e for e in result.events if e.event == "arm_force_estimate_set_aside"]
    # An arm without an estimate has nothing to set aside; a failing one is set aside in free air.
    assert len(set_aside) == (0 if channel == "no-estimate" else 1)


@pytest.mark.parametrize("world", list(HONEST_WORLDS))
@pytest.mark.parametrize("vref", [0.1, 0.2])
@pytest.mark.parametrize("profile", [DOG, GOAT], ids=["dog", "goat"])
def test_honest_worlds_never_trip_the_plausibility_checks(
    tmp_path: Path, profile: Path, vref: float, world: str
) -> None:
    result = run_case(tmp_path, (profile, vref, (), HONEST_WORLDS[world]))
    assert result.summary["final_state"] == "done", result.summary["faults"]
    assert "force_implausible" not in codes(result)
