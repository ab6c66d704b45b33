"""``prepare()`` refuses, in one line and before anything starts, inputs that cannot run: a real hardware
profile on the simulated clock, a scenario on real hardware, a negative seed, a feed above the limit."""

from __future__ import annotations

from pathlib import Path

import pytest

from cranifsm.errors import InputError
from cranifsm.runtime.request import DEFAULT_HARDWARE, REPO_ROOT, RunRequest, prepare

DOG = REPO_ROOT / "profiles" / "dog.toml"


def real_hardware_profile(tmp_path: Path) -> Path:
    """The simulated profile without its world: to the core, hardware that is not simulated."""
    text = DEFAULT_HARDWARE.read_text()
    assert 'world = "sim"\n' in text
    path = tmp_path / "real.toml"
    path.write_text(text.replace('world = "sim"\n', ""))
    return path


def test_real_hardware_needs_the_wall_clock(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="only with --realtime"):
        prepare(RunRequest(DOG, 0.1, hardware_path=real_hardware_profile(tmp_path)))


def test_real_hardware_with_the_wall_clock_is_accepted(tmp_path: Path) -> None:
    prepared = prepare(RunRequest(DOG, 0.1, hardware_path=real_hardware_profile(tmp_path), realtime=True))
    assert not prepared.hardware.simulated


def test_a_scenario_on_real_hardware_is_refused(tmp_path: Path) -> None:
    """A scenario injects faults into the simulated world; on real hardware it would silently do nothing."""
    scenario = tmp_path / "s.toml"
    scenario.write_text('[[faults]]\nkind = "hard_bone"\n')
    request = RunRequest(
        DOG, 0.1, hardware_path=real_hardware_profile(tmp_path), realtime=True, scenario_path=scenario
    )
    with pytest.raises(InputError, match="scenarios apply to simulated hardware only") as info:
        prepare(request)
    assert info.value.source == "--scenario"


def test_a_negative_seed_is_refused() -> None:
    with pytest.raises(InputError, match="must be a non-negative integer") as info:
        prepare(RunRequest(DOG, 0.1, seed=-1))
    assert info.value.source == "--seed"


def test_a_vref_above_a_tightened_feed_velocity_limit_is_refused(tmp_path: Path) -> None:
    """0.2 mm/s is in the dog's force table, but this profile caps the feed at 0.15 mm/s."""
    profile = tmp_path / "dog.toml"
    text = DOG.read_text()
    assert "[positioning]" in text
    profile.write_text(
        text.replace("[positioning]", "[limits]\nfeed_velocity_limit_mm_s = 0.15\n\n[positioning]", 1)
    )
    with pytest.raises(InputError, match=r"exceeds the feed-velocity limit 0\.15 mm/s") as info:
        prepare(RunRequest(profile, 0.2))
    assert info.value.source == "--vref"
    assert prepare(RunRequest(profile, 0.1)).request.vref_mm_s == 0.1
