"""Every numeric input at its extremes ends in a normal run (exit 0 or 3) or in exit 2 with one line
naming the file, the key and the range; never in exit 1, never in a hang (issue 17, point 5).

The keys are listed from the models themselves (``cranifsm.input_ranges``), so a key added later is fed
its extremes too, and a number added without a range fails ``test_every_number_has_a_range``. A value
outside its range must be refused by the command line in one line naming file, key and range; a value
inside must be accepted by ``prepare()`` (or refused in one line by a consistency check) and run. Whole
procedures run for the worst corners of the world (short path, through the command line); the others run
a few hundred ticks.
"""

from __future__ import annotations

import io
import json
import logging
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
from extremes import (
    SPECIAL_VALUES,
    Inputs,
    accepted,
    base_documents,
    inside,
    just_outside,
    to_toml,
    write_inputs,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cranifsm import cli
from cranifsm.control import registry as controllers
from cranifsm.control.baseline import PidSettings
from cranifsm.control.hybrid import HybridSettings
from cranifsm.errors import InputError
from cranifsm.input_ranges import FILE_KINDS, InputKey, input_keys, markdown_tables
from cranifsm.logs import configure
from cranifsm.loop.loop import LoopOptions
from cranifsm.profiles import AnimalProfile, HardwareProfile
from cranifsm.runtime.execute import execute
from cranifsm.runtime.request import MAX_SEED, REPO_ROOT, RunRequest, prepare
from drivers.bounds import Range, unranged_numbers
from drivers.scenario_ranges import FAULT_MAGNITUDE, MAX_RUN_S, fault_magnitude_range
from drivers.sim.family import MAX_SPEED_RPM
from drivers.sim.supervisor import GIVE_UP_S
from drivers.world import DEFAULT_FAULT_MAGNITUDE, FAULT_KINDS, Scenario

KEYS = input_keys()
CUTTER_SPEED = InputKey("hardware", ("cutter", "max_speed_rpm"), MAX_SPEED_RPM)
"""The simulated cutter's own option: a driver family's key, not a model's."""
ALL_KEYS = [*KEYS, CUTTER_SPEED]
VREF_MM_S = 0.2
SHORT_RUN_S = 0.5
"""A short run: 100 ticks at 200 Hz (positioning has begun, faults at 0.5 s have fired)."""


@pytest.fixture(autouse=True)
def _quiet_logs() -> Iterator[None]:
    """In-process runs log nowhere: ``cli.main`` points the logger at the test's captured stderr, which
    is closed once the test ends."""
    configure(level=logging.WARNING, stream=io.StringIO())
    yield
    configure(level=logging.WARNING, stream=io.StringIO())


def _ids(key: InputKey) -> str:
    return f"{key.file_kind}:{key.label}"


def _argv(inputs: Inputs, controller: str | None) -> list[str]:
    argv = ["--quiet", "simulate", "--profile", str(inputs.profile), "--vref", str(VREF_MM_S)]
    argv += ["--scenario", str(inputs.scenario), "--hardware", str(inputs.hardware)]
    return argv + (["--controller", controller] if controller else [])


def _refused_in_one_line(
    capsys: pytest.CaptureFixture[str], inputs: Inputs, key: InputKey, value: object
) -> None:
    code = cli.main(_argv(inputs, key.controller))
    err = capsys.readouterr().err
    assert code == 2, f"{key.key} = {value!r}: exit {code}, stderr {err[-500:]!r}"
    lines = err.splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"cranifsm: error: {inputs.edited}: {key.key}: "), lines[0]
    assert key.range.interval in lines[0], lines[0]


def test_every_number_has_a_range() -> None:
    """A number added to a model without a ``Range`` fails here (the fault magnitude's range depends on
    the kind and is checked by its own validator)."""
    assert unranged_numbers(Scenario) == ["faults.0.magnitude"]
    for model in (AnimalProfile, HardwareProfile, PidSettings, HybridSettings):
        assert unranged_numbers(model) == [], model
    for kind in FILE_KINDS:
        assert [k for k in KEYS if k.file_kind == kind], kind
    assert {k.controller for k in KEYS} >= set(controllers.CONTROLLERS)
    assert {k.fault_kind for k in KEYS} >= set(FAULT_KINDS)


def test_the_defaults_and_the_requested_fault_ranges_are_inside() -> None:
    """The issue's worlds fit: drift faults to 0.5 N/s and bias faults to ±15 N of either sign, and
    every default magnitude is inside its kind's range."""
    for kind, magnitude in DEFAULT_FAULT_MAGNITUDE.items():
        assert fault_magnitude_range(kind).contains(magnitude), kind
    assert {-0.5, 0.5} <= {v for v in (-0.5, 0.5) if FAULT_MAGNITUDE["sensor_drift"].contains(v)}
    assert all(FAULT_MAGNITUDE["sensor_bias"].contains(v) for v in (-15.0, 15.0))
    assert set(FAULT_MAGNITUDE) - set(FAULT_KINDS) <= {"sensor_bias"}  # another branch adds that kind


def test_the_supervisor_gives_up_before_the_loop_would_raise() -> None:
    assert LoopOptions().max_duration_s == MAX_RUN_S
    assert GIVE_UP_S < MAX_RUN_S - 1.0  # the run ends 1 s after the fault


def test_the_input_ranges_doc_lists_every_range() -> None:
    """docs/input-ranges.md holds ``python -m cranifsm.input_ranges``'s output."""
    assert markdown_tables() in (REPO_ROOT / "docs" / "input-ranges.md").read_text()


def test_the_base_documents_run(tmp_path: Path) -> None:
    docs = base_documents()
    paths = {kind: tmp_path / f"{kind}.toml" for kind in docs}
    for kind, doc in docs.items():
        paths[kind].write_text(to_toml(doc))
    for controller in controllers.CONTROLLERS:
        request = RunRequest(
            paths["profile"],
            VREF_MM_S,
            controller=controller,
            scenario_path=paths["scenario"],
            hardware_path=paths["hardware"],
        )
        prepared = prepare(request)
        assert execute(prepared, options=LoopOptions(end_at_s=SHORT_RUN_S)).summary["ticks"] > 0


# ---- outside the range: exit 2, one line -------------------------------------------------------


@pytest.mark.parametrize("key", ALL_KEYS, ids=_ids)
def test_just_outside_and_absurd_values_are_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], key: InputKey
) -> None:
    values = [v for v in (*just_outside(key.range), *SPECIAL_VALUES) if not accepted(key.range, v)]
    assert values
    for value in values:
        _refused_in_one_line(capsys, write_inputs(tmp_path, key, value), key, value)


def _outside(rng: Range) -> st.SearchStrategy[float]:
    below = st.floats(max_value=rng.low, exclude_max=not rng.low_open, allow_nan=False)
    above = st.floats(min_value=rng.high, exclude_min=not rng.high_open, allow_nan=False)
    return st.one_of(below, above)


@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_any_number_outside_its_range_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], data: st.DataObject
) -> None:
    key = data.draw(st.sampled_from([k for k in ALL_KEYS if not k.range.integer]), label="key")
    value = data.draw(_outside(key.range), label="value")
    _refused_in_one_line(capsys, write_inputs(tmp_path, key, value), key, value)


# ---- inside the range: accepted and run --------------------------------------------------------


def _prepare(inputs: Inputs, key: InputKey) -> object | None:
    """``prepare()``'s result, or None when a consistency check refused the value in one line."""
    request = RunRequest(
        inputs.profile,
        VREF_MM_S,
        controller=key.controller or controllers.DEFAULT_CONTROLLER,
        scenario_path=inputs.scenario,
        hardware_path=inputs.hardware,
    )
    try:
        return prepare(request)
    except InputError as exc:
        # In range, but inconsistent with another key of the base document (e.g. an approach height
        # that no longer clears the insertion depth, a feed-velocity limit below --vref): still one
        # line, naming the file or the argument.
        assert "\n" not in str(exc) and exc.source in (str(inputs.edited), "--vref"), str(exc)
        return None


@pytest.mark.parametrize("key", KEYS, ids=_ids)
def test_the_range_ends_are_accepted_or_refused_in_one_line(tmp_path: Path, key: InputKey) -> None:
    for value in inside(key.range):
        _prepare(write_inputs(tmp_path, key, value), key)


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_a_range_end_runs(tmp_path_factory: pytest.TempPathFactory, data: st.DataObject) -> None:
    """A short run at a drawn key's drawn end: no exception (a fault is a normal end)."""
    key = data.draw(st.sampled_from(ALL_KEYS), label="key")
    value = data.draw(st.sampled_from(inside(key.range)), label="value")
    inputs = write_inputs(tmp_path_factory.mktemp("end"), key, value)
    prepared = _prepare(inputs, key)
    if prepared is not None:
        try:
            result = execute(prepared, options=LoopOptions(end_at_s=SHORT_RUN_S))  # type: ignore[arg-type]
        except InputError as exc:
            # A sensor rate is checked against the gap limit once its device is open, before anything
            # moves (``runtime.pipeline.safety_monitor``: a 10 Hz sensor for the dog's 40 ms gap limit):
            # still one line, naming the edited file.
            assert "\n" not in str(exc) and exc.source == str(inputs.edited), str(exc)
            return
        assert result.summary["ticks"] > 0


FULL = os.environ.get("CRANIFSM_EXTREMES_FULL") == "1"
"""Opt-in: a whole procedure at both ends of every key (288 runs, about 30 min on a loaded 2-core VM;
the slowest, aborted by the supervisor at 540 s, take up to 2 min each)."""


@pytest.mark.skipif(not FULL, reason="whole runs at every range end: set CRANIFSM_EXTREMES_FULL=1")
@pytest.mark.timeout(600)
@pytest.mark.parametrize("key", ALL_KEYS, ids=_ids)
def test_every_range_end_runs_a_whole_procedure(tmp_path: Path, key: InputKey) -> None:
    for value in inside(key.range):
        prepared = _prepare(write_inputs(tmp_path, key, value), key)
        if prepared is not None:
            summary = execute(prepared).summary  # type: ignore[arg-type]
            assert summary["final_state"] in ("done", "fault"), (key.key, value)


# ---- whole procedures at the worst corners ------------------------------------------------------

_MILLING_FAULT = {"phase": "milling", "at_s": 0.0}
WORST_WORLDS: dict[str, dict[str, object]] = {
    "hardest bone, stiffest cut": {
        "cutting": {"k_n_per_mm": 60.0, "velocity_exponent": 0.1, "time_constant_s": 0.001},
        "faults": [{"kind": "hard_bone", "magnitude": 20.0, **_MILLING_FAULT}],
    },
    "fastest drift down": {"faults": [{"kind": "sensor_drift", "magnitude": -100.0, **_MILLING_FAULT}]},
    "largest spike": {"faults": [{"kind": "sensor_spike", "magnitude": 1000.0, **_MILLING_FAULT}]},
    "deepest surface step": {"faults": [{"kind": "surface_step", "magnitude": -20.0, **_MILLING_FAULT}]},
    "slowest, laggiest sensor": {"sensor": {"rate_hz": 10.0, "latency_ticks": 100, "noise_n": 10.0}},
    "slowest arm, stiffest dura": {
        "arm": {"time_constant_s": 5.0},
        "sheath": {"dura_stiffness_n_per_mm": 100.0, "stiffness_n_per_mm": [[0.0, 100.0]]},
    },
}


def _scenario(tmp_path: Path, overrides: dict[str, object]) -> Path:
    doc = {"skull": {"path_mm": 0.3}, **overrides}
    path = tmp_path / "scenario.toml"
    path.write_text(to_toml(doc))
    return path


@pytest.mark.parametrize("world", WORST_WORLDS, ids=str)
def test_a_whole_procedure_in_a_worst_world_ends_normally(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], world: str
) -> None:
    scenario = _scenario(tmp_path, WORST_WORLDS[world])
    dog = REPO_ROOT / "profiles" / "dog.toml"
    code = cli.main(
        ["--quiet", "simulate", "--profile", str(dog), "--vref", "0.2", "--scenario", str(scenario)]
    )
    err = capsys.readouterr().err
    if world == "slowest, laggiest sensor":
        # A 10 Hz sensor is too slow for the dog's 40 ms gap limit (safety/stale.py: a 30 ms staleness
        # bound, shorter than its 100 ms period): refused before anything moves, naming the scenario's key.
        assert code == 2, err[-800:]
        assert len(err.strip().splitlines()) == 1 and "sensor.rate_hz" in err and "too slow" in err, err
        return
    assert code in (0, 3), err[-800:]


def _cli(args: list[str], timeout_s: float) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "cranifsm", "simulate", *args],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )


def test_through_the_command_line_the_longest_overrun_ends_and_a_longer_one_is_refused(
    tmp_path: Path,
) -> None:
    """The issue's hang: a ``loop_overrun`` of 1e308 ms never returned. The longest accepted one ends
    (exit 3: the overrun trips the watchdog), a longer one is refused in one line."""
    dog = str(REPO_ROOT / "profiles" / "dog.toml")
    overrun = [{"kind": "loop_overrun", "magnitude": 10_000.0, **_MILLING_FAULT}]
    longest = _scenario(tmp_path, {"faults": overrun})
    done = _cli(["--profile", dog, "--vref", "0.2", "--scenario", str(longest), "--json", "-"], 120.0)
    assert done.returncode == 3, done.stderr[-800:]
    assert json.loads(done.stdout)["faults"][0]["code"] == "loop_overrun"
    absurd = tmp_path / "absurd.toml"
    absurd.write_text('[[faults]]\nkind = "loop_overrun"\nmagnitude = 1e308\n')
    refused = _cli(["--profile", dog, "--vref", "0.2", "--scenario", str(absurd)], 60.0)
    assert refused.returncode == 2
    assert refused.stderr.splitlines() == [
        f"cranifsm: error: {absurd}: faults.0.magnitude: must be in [0, 10000] ms (got 1e+308)"
    ]


def test_a_procedure_longer_than_a_run_is_aborted_by_the_supervisor(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The smallest desired feed force the profile allows (0.5 N) is held only at a crawl (about
    0.006 mm/s in the dog's 5.5 mm bone), so a 4 mm path would mill for about 700 s. The loop's time
    limit (600 s) raised RunTimeoutError (exit 1) while the supervisor's patience was unbounded; now the
    supervisor aborts at 540 s: exit 3, ``operator_abort`` in milling. At the slowest loop rate (50 Hz)
    to keep it short."""
    docs = base_documents()
    docs["profile"]["forces"]["feed_desired_n"] = [[0.1, 0.5], [0.2, 10.0]]
    docs["hardware"]["loop"]["rate_hz"] = 50.0
    docs["scenario"] = {"skull": {"path_mm": 4.0}}
    paths = {kind: tmp_path / f"{kind}.toml" for kind in docs}
    for kind, doc in docs.items():
        paths[kind].write_text(to_toml(doc))
    summary_path = tmp_path / "summary.json"
    inputs = Inputs(paths["profile"], paths["hardware"], paths["scenario"], paths["profile"])
    argv = _argv(inputs, None)
    argv[argv.index("--vref") + 1] = "0.1"
    code = cli.main([*argv, "--json", str(summary_path)])
    assert code == 3, capsys.readouterr().err[-800:]
    summary = json.loads(summary_path.read_text())
    assert [f["code"] for f in summary["faults"]] == ["operator_abort"]
    assert summary["faults"][0]["state"] == "milling"
    assert GIVE_UP_S <= summary["faults"][0]["t_s"] < GIVE_UP_S + 0.1
    assert 0.0 < summary["milled_mm"] < 4.0


@pytest.mark.parametrize("seed", [MAX_SEED + 1, 2**64, -1])
def test_a_seed_beyond_64_bits_is_refused_in_one_line(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, seed: int
) -> None:
    """The recording stores the seed in 64 bits: 2**64 ended a recorded run in exit 1."""
    dog = str(REPO_ROOT / "profiles" / "dog.toml")
    argv = ["--quiet", "simulate", "--profile", dog, "--vref", "0.2", "--seed", str(seed)]
    code = cli.main([*argv, "--record", str(tmp_path / "run.mcap")])
    assert code == 2
    assert capsys.readouterr().err.splitlines() == [
        f"cranifsm: error: --seed: {seed}: must be a non-negative integer up to {MAX_SEED}"
    ]


def test_the_largest_seed_is_recorded(tmp_path: Path) -> None:
    scenario = _scenario(tmp_path, {})
    dog = str(REPO_ROOT / "profiles" / "dog.toml")
    argv = ["--profile", dog, "--vref", "0.2", "--scenario", str(scenario), "--seed", str(MAX_SEED)]
    done = _cli([*argv, "--record", str(tmp_path / "run.mcap")], 120.0)
    assert done.returncode == 0, done.stderr[-800:]
