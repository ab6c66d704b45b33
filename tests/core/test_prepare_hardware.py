"""``prepare()`` refuses a real hardware profile on the simulated clock."""

from __future__ import annotations

from pathlib import Path

import pytest

from cranifsm.errors import InputError
from cranifsm.run import DEFAULT_HARDWARE, REPO_ROOT, RunRequest, prepare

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
