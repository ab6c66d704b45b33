"""Scenario files (DESIGN.md section 5's contract): every bad value is refused in one line that names
the file, the dotted key and the reason, before anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.errors import DriverConfigError
from drivers.world import DEFAULT_FAULT_MAGNITUDE, Scenario, load_scenario


def _scenario_file(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


def _load(tmp_path: Path, text: str) -> Scenario:
    return load_scenario(_scenario_file(tmp_path, text))


def _refusal(tmp_path: Path, text: str) -> DriverConfigError:
    path = _scenario_file(tmp_path, text)
    with pytest.raises(DriverConfigError) as info:
        load_scenario(path)
    assert "\n" not in str(info.value)
    assert str(info.value).startswith(f"{path}: ")
    return info.value


@pytest.mark.parametrize(
    ("text", "key", "reason"),
    [
        ("[skull]\nthickness_mm = []\n", "skull.thickness_mm", "thickness_mm needs at least one"),
        (
            "[skull]\nthickness_mm = [[2.0, 5.0], [1.0, 6.0]]\n",
            "skull.thickness_mm",
            "thickness_mm positions must be strictly increasing, got [2.0, 1.0]",
        ),
        (
            "[skull]\nthickness_mm = [[1.0, 5.0], [1.0, 6.0]]\n",
            "skull.thickness_mm",
            "strictly increasing",
        ),
        (
            "[skull]\nthickness_mm = [[0.0, 0.0]]\n",
            "skull.thickness_mm.0.1",
            "must be in [0.1, 40] mm (got 0.0)",
        ),
        (
            "[skull]\nthickness_mm = [[0.0, 41.0]]\n",
            "skull.thickness_mm.0.1",
            "must be in [0.1, 40] mm (got 41.0)",
        ),
        ("[skull]\nsurface_mm = []\n", "skull.surface_mm", "surface_mm needs at least one"),
        (
            "[skull]\nsurface_mm = [[0.0, 20.5]]\n",
            "skull.surface_mm.0.1",
            "must be in [-20, 20] mm (got 20.5)",
        ),
        ("[skull]\nsurface_mm = [[0.0, -20.5]]\n", "skull.surface_mm.0.1", "(got -20.5)"),
        (
            "[skull]\nhard_spots = [[2.0, 2.0, 1.5]]\n",
            "skull.hard_spots",
            "hard spot [2.0, 2.0] mm must end after it starts",
        ),
        (
            "[skull]\nhard_spots = [[2.0, 3.0, 0.0]]\n",
            "skull.hard_spots.0.2",
            "must be in [0.05, 20] (got 0.0)",
        ),
        (
            "[sheath]\nstiffness_n_per_mm = [[-0.1, 2.0]]\n",
            "sheath.stiffness_n_per_mm.0.0",
            "must be in [0, 20] mm (got -0.1)",
        ),
        (
            "[sheath]\nstiffness_n_per_mm = [[0.0, 0.0]]\n",
            "sheath.stiffness_n_per_mm.0.1",
            "must be in [0.01, 100] N/mm (got 0.0)",
        ),
        ("[sheath]\nstiffness_n_per_mm = []\n", "sheath.stiffness_n_per_mm", "needs at least one"),
        ("[skull]\nthickness = [[0.0, 5.0]]\n", "skull.thickness", "unknown key"),
        ('[[faults]]\nphase = "milling"\n', "faults.0.kind", "required key is missing"),
        ("[sensor]\nlatency_ticks = 101\n", "sensor.latency_ticks", "must be in [0, 100] ticks (got 101)"),
        (
            '[cutting]\nk_n_per_mm = "hard"\n',
            "cutting.k_n_per_mm",
            "must be a number in [0.5, 60] N/mm (got 'hard')",
        ),
        ('[[faults]]\nkind = "sensor_nan"\nat_s = nan\n', "faults.0.at_s", "must be in [0, 600] s (got nan)"),
    ],
)
def test_a_bad_scenario_is_refused_by_key(tmp_path: Path, text: str, key: str, reason: str) -> None:
    refusal = _refusal(tmp_path, text)
    assert refusal.key == key
    assert reason in refusal.reason


def test_the_top_level_is_named_when_it_is_the_problem(tmp_path: Path) -> None:
    refusal = _refusal(tmp_path, "faults = 3\n")
    assert refusal.key == "faults"
    assert "valid list" in refusal.reason and "(got 3)" in refusal.reason


def test_a_list_input_is_not_echoed(tmp_path: Path) -> None:
    """Only scalar inputs are quoted back: a whole table in the message would not fit on one line."""
    refusal = _refusal(tmp_path, "[skull]\npath_mm = [1.0, 2.0]\n")
    assert refusal.key == "skull.path_mm"
    assert "(got" not in refusal.reason


def test_an_override_table_replaces_the_default_and_a_fault_takes_its_magnitude(tmp_path: Path) -> None:
    scenario = _load(
        tmp_path,
        "[skull]\nthickness_mm = [[0.0, 5.0], [6.0, 6.5]]\n\n"
        '[[faults]]\nkind = "hard_bone"\nmagnitude = 3.5\n\n[[faults]]\nkind = "hard_bone"\n',
    )
    assert scenario.skull.thickness_mm == [(0.0, 5.0), (6.0, 6.5)]
    assert scenario.skull.surface_mm is None  # not set: the profile's default stays
    given, default = scenario.faults
    assert given.effective_magnitude == 3.5
    assert default.effective_magnitude == DEFAULT_FAULT_MAGNITUDE["hard_bone"]


def test_the_limits_themselves_are_allowed(tmp_path: Path) -> None:
    """Thickness [0.1, 40] mm and surface within ±20 mm: both ends are included, as the message says."""
    scenario = _load(
        tmp_path, "[skull]\nthickness_mm = [[0.0, 40.0]]\nsurface_mm = [[0.0, -20.0], [6.0, 20.0]]\n"
    )
    assert scenario.skull.thickness_mm == [(0.0, 40.0)]
    assert scenario.skull.surface_mm == [(0.0, -20.0), (6.0, 20.0)]
