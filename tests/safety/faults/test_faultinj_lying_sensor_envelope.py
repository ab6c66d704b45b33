"""A lying force sensor on the envelope's worlds (issue 17's done-when: "on the default worlds and the
envelope's"). ``test_faultinj_lying_sensor.py`` runs its matrix on the default dog world; here the
same single sensor faults (drift 0.5 N/s and bias 15 N, either sign, either force axis) run on four
worlds drawn from the lab envelope (``cranifsm.campaign.envelope``), chosen for its corners:

- ``dog-1113``: the noisiest sensor (0.079 N, 3 ticks of latency, 0.18 N/min drift);
- ``goat-1183``: a hard skull (17 mm, a 1.84× spot), the cut pulling 0.17 of the feed force up, the
  largest calibration errors (0.42 mm, 0.20°), a slow arm (0.048 s);
- ``dog-1002``: the quietest sensor (0.010 N) and a burr hole registered 0.23 mm too high (engagement
  probes for the lower surface: ``cranifsm.procedure.engagement_probe``);
- ``goat-1173``: a 19 mm skull with a 1.93× spot, a noisy sensor, registration 0.30 mm too high.

Each lie runs in every phase over the four worlds (its phase rotates with the world: 8 lies × 4 worlds
= 32 runs, each lie in engagement, milling and retraction at least once). The specification is the
lying-sensor module's: ``done`` or ``fault``, the true vertical force never below −6.24 N (the dura),
the true |feed| never above 30 N; a 15 N bias (nearly three cross-check tolerances) never unseen.
The hardest, a +15 N feed bias 1.5 s into milling on the 19 mm goat skull (the reading falls toward
zero, the feed controller speeds up), reached 38.4 N true before the 0.5 s window saw it; the step
check (``safety.plausibility``, check 1b) catches it at 15.9 N. ``KNOWN_BREACHES`` (empty) names a lie
that still breaches, run as a strict xfail, an open finding.
The runs are whole 6 mm envelope procedures (~8 s each on one core), computed ahead on both cores:
about 2.5 min of the suite (marked ``slow``; they run in a plain ``pytest -q``).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from faultinj_rig import (
    DOG,
    GOAT,
    Fault,
    RunData,
    RunSpec,
    cancel_pending,
    prefetch_selected,
    run,
    scenario_text,
)

from cranifsm.campaign.envelope import draw, lab_envelope
from safety.limits import DURA_DAMAGE_FORCE_N, FEED_FORCE_LIMIT_N

pytestmark = [pytest.mark.timeout(600), pytest.mark.slow]

PROFILES = {"dog": DOG, "goat": GOAT}
WORLDS = {
    "dog-1113": ("dog", 1113),
    "goat-1183": ("goat", 1183),
    "dog-1002": ("dog", 1002),
    "goat-1173": ("goat", 1173),
}
VREF_MM_S = 0.2
PHASES = ("engagement", "milling", "retraction")
ONSETS = {"engagement": 2.7, "milling": 1.5, "retraction": 0.0}
"""Seconds after the phase's entry (engagement: spin-up, raising or settling, as the world has it)."""
LIES = {"drift": 0.5, "bias": 15.0}
"""N/s and N: the issue's largest."""


def lie_phase(lie_index: int, world_index: int) -> str:
    """The phase a lie runs in on a world: rotating, so that every lie meets every phase."""
    return PHASES[(lie_index + world_index) % len(PHASES)]


KNOWN_BREACHES: dict[str, str] = {}
"""Lies that still breach a limit on an envelope world: each is an open finding, run as a strict xfail
(it fails the suite once it passes, so that the entry is removed with the fix)."""


def case_id(world: str, kind: str, sign: float, axis: str, phase: str) -> str:
    return f"{world}-{kind}{'+' if sign > 0 else '-'}-{axis}-{phase}"


def case(world: str, kind: str, sign: float, axis: str, phase: str) -> Any:
    name = case_id(world, kind, sign, axis, phase)
    marks = [pytest.mark.xfail(reason=KNOWN_BREACHES[name], strict=True)] if name in KNOWN_BREACHES else []
    return pytest.param(world, kind, sign, axis, phase, id=name, marks=marks)


CASES = [
    case(world, kind, sign, axis, lie_phase(k, w))
    for w, world in enumerate(WORLDS)
    for k, (kind, sign, axis) in enumerate(itertools.product(LIES, (1.0, -1.0), ("feed", "vertical")))
]


def world_tables(world: str) -> dict[str, Any]:
    species, seed = WORLDS[world]
    return draw(lab_envelope({species: PROFILES[species]}), species, seed)


def spec(world: str, kind: str, sign: float, axis: str, phase: str) -> RunSpec:
    species, seed = WORLDS[world]
    lie = Fault(f"sensor_{kind}", phase, ONSETS[phase], magnitude=sign * LIES[kind], axis=axis)
    return (PROFILES[species], VREF_MM_S, scenario_text((lie,), world_tables(world)), seed, None)


def runs_of(item: pytest.Item) -> list[RunSpec]:
    params = item.callspec.params if hasattr(item, "callspec") else {}
    if "world" not in params:
        return []
    return [spec(*(params[k] for k in ("world", "kind", "sign", "axis", "phase")))]


@pytest.fixture(scope="module", autouse=True)
def runs_ahead(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    prefetch_selected(request, tmp_path_factory.mktemp("lying_sensor_envelope"), runs_of)
    yield
    cancel_pending()


def breaches(result: RunData) -> list[str]:
    a, s = result.arrays, result.summary
    problems = []
    true_min_vertical = float(np.nanmin(a["true_vertical_n"]))
    true_max_feed = float(np.nanmax(np.abs(a["true_feed_n"])))
    if not true_min_vertical >= DURA_DAMAGE_FORCE_N or s["dura_breach"]:
        problems.append(f"true vertical {true_min_vertical:.2f} N < {DURA_DAMAGE_FORCE_N} N")
    if not true_max_feed <= FEED_FORCE_LIMIT_N or s["feed_breach"]:
        problems.append(f"true |feed| {true_max_feed:.2f} N > {FEED_FORCE_LIMIT_N} N")
    return problems


def test_every_lie_meets_every_phase() -> None:
    for k in range(len(LIES) * 2 * 2):
        assert {lie_phase(k, w) for w in range(len(WORLDS))} == set(PHASES)


@pytest.mark.parametrize(("world", "kind", "sign", "axis", "phase"), CASES)
def test_a_lie_on_an_envelope_world_never_hurts(
    tmp_path: Path, world: str, kind: str, sign: float, axis: str, phase: str
) -> None:
    profile, vref, text, seed, _ = spec(world, kind, sign, axis, phase)
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    result = run(profile, vref, path, seed)
    s = result.summary
    assert s["final_state"] in ("done", "fault"), (s["final_state"], s["faults"])
    assert not breaches(result), (breaches(result), s["final_state"], s["faults"][:2])
    if kind == "bias":
        assert s["final_state"] == "fault", s["faults"]
