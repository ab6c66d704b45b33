"""Animal and hardware profile validation: the shipped files load, bad ones fail with one clear line."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from cranifsm.errors import InputError
from cranifsm.profiles import load_animal_profile, load_hardware_profile
from safety import limits


def _variant(tmp_path: Path, source: Path, old: str, new: str) -> Path:
    return _edited(tmp_path, source, [(old, new)])


def _edited(tmp_path: Path, source: Path, edits: list[tuple[str, str]]) -> Path:
    """``source`` with each (old, new) replaced once, in order, written under ``tmp_path``."""
    text = source.read_text()
    for old, new in edits:
        assert old in text, f"fixture text {old!r} not in {source}"
        text = text.replace(old, new, 1)
    path = tmp_path / source.name
    path.write_text(text)
    return path


def _error(path: Path) -> InputError:
    with pytest.raises(InputError) as info:
        load_animal_profile(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: ")
    return info.value


def test_shipped_profiles_load(dog_profile: Path, goat_profile: Path) -> None:
    dog = load_animal_profile(dog_profile)
    goat = load_animal_profile(goat_profile)
    assert dog.forces.vertical_desired_n == 2.0 and goat.forces.vertical_desired_n == 2.0
    assert dog.forces.feed_desired_for(0.1) == 5.0 and dog.forces.feed_desired_for(0.2) == 10.0
    assert goat.forces.feed_desired_for(0.1) == 10.0 and goat.forces.feed_desired_for(0.2) == 15.0
    assert dog.skull.thickness_range_mm == (4.0, 7.0) and goat.skull.thickness_range_mm == (6.0, 20.0)
    # The default skull keeps a hard spot of at least 1.5x and a lower surface uneven by at least 0.3 mm.
    for p in (dog, goat):
        assert max(f for _, _, f in p.skull.hard_spots) >= 1.5
        heights = [z for _, z in p.skull.surface_mm]
        assert max(heights) - min(heights) >= 0.3


def test_feed_desired_interpolates_and_refuses_outside(dog_profile: Path) -> None:
    dog = load_animal_profile(dog_profile)
    assert dog.forces.feed_desired_for(0.15) == pytest.approx(7.5)
    with pytest.raises(ValueError, match="outside"):
        dog.forces.feed_desired_for(0.3)


def test_unknown_key_is_rejected(tmp_path: Path, dog_profile: Path) -> None:
    path = _variant(tmp_path, dog_profile, "[forces]\n", "[forces]\nvertical_desired_newtons = 2.0\n")
    err = _error(path)
    assert err.key == "forces.vertical_desired_newtons" and err.reason == "unknown key"


def test_non_numeric_force_is_rejected(tmp_path: Path, dog_profile: Path) -> None:
    path = _variant(tmp_path, dog_profile, "vertical_desired_n = 2.0", 'vertical_desired_n = "two"')
    err = _error(path)
    assert err.key == "forces.vertical_desired_n"
    assert "number" in err.reason and "'two'" in err.reason


def test_feed_limit_above_hard_limit_is_rejected(tmp_path: Path, dog_profile: Path) -> None:
    path = _variant(
        tmp_path, dog_profile, "[positioning]", "[limits]\nfeed_force_limit_n = 35.0\n\n[positioning]"
    )
    err = _error(path)
    assert err.key == "limits.feed_force_limit_n"
    assert "loosens" in err.reason and str(limits.FEED_FORCE_LIMIT_N) in err.reason


def test_vertical_limit_looser_than_hard_limit_is_rejected(tmp_path: Path, dog_profile: Path) -> None:
    path = _variant(
        tmp_path, dog_profile, "[positioning]", "[limits]\nvertical_force_limit_n = -8.0\n\n[positioning]"
    )
    assert _error(path).key == "limits.vertical_force_limit_n"


def test_limits_equal_to_the_hard_limits_are_accepted(tmp_path: Path, dog_profile: Path) -> None:
    """Equal is not looser: a profile may restate the safety layer's own limits."""
    path = _variant(
        tmp_path,
        dog_profile,
        "[positioning]",
        f"[limits]\nfeed_force_limit_n = {limits.FEED_FORCE_LIMIT_N}\n"
        f"vertical_force_limit_n = {limits.VERTICAL_FORCE_LIMIT_N}\n\n[positioning]",
    )
    profile = load_animal_profile(path)
    assert profile.limits.feed_force_limit_n == limits.FEED_FORCE_LIMIT_N
    assert profile.limits.vertical_force_limit_n == limits.VERTICAL_FORCE_LIMIT_N


def test_a_desired_feed_force_not_below_a_tightened_limit_is_rejected(
    tmp_path: Path, dog_profile: Path
) -> None:
    """The dog's 10 N at 0.2 mm/s against a profile that caps the feed force at 8 N, and at exactly 10 N."""
    for limit_n in (8.0, 10.0):
        path = _variant(
            tmp_path,
            dog_profile,
            "[positioning]",
            f"[limits]\nfeed_force_limit_n = {limit_n}\n\n[positioning]",
        )
        err = _error(path)
        assert err.key == "forces.feed_desired_n"
        assert err.reason == "desired feed force 10.0 N is not below limits.feed_force_limit_n"


def test_tighter_limits_are_accepted(tmp_path: Path, dog_profile: Path) -> None:
    path = _variant(
        tmp_path,
        dog_profile,
        "[positioning]",
        "[limits]\nfeed_force_limit_n = 20.0\nvertical_force_limit_n = -4.0\n\n[positioning]",
    )
    profile = load_animal_profile(path)
    assert profile.limits.feed_force_limit_n == 20.0 and profile.limits.vertical_force_limit_n == -4.0


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("vertical_desired_n = 2.0", "vertical_desired_n = -2.0", "forces.vertical_desired_n"),
        ("thickness_range_mm = [4.0, 7.0]", "thickness_range_mm = [5.0, 5.2]", "skull.thickness_mm"),
        # A reversed range is reported as the range's own fault, not as every thickness outside it.
        ("thickness_range_mm = [4.0, 7.0]", "thickness_range_mm = [7.0, 4.0]", "skull.thickness_range_mm"),
        ("path_mm = 6.0", "path_mm = 0.0", "skull.path_mm"),
        ("depth_mm = 12.3", "depth_mm = 14.0", "insertion.depth_mm"),
        ("approach_height_mm = 12.0", "approach_height_mm = 5.0", "positioning.approach_height_mm"),
        (
            "feed_desired_n = [[0.1, 5.0], [0.2, 10.0]]",
            "feed_desired_n = [[0.2, 5.0], [0.1, 10.0]]",
            "forces.feed_desired_n",
        ),
        (
            "feed_desired_n = [[0.1, 5.0], [0.2, 10.0]]",
            "feed_desired_n = [[0.1, 31.0]]",
            "forces.feed_desired_n.0.1",
        ),
        ("feed_desired_n = [[0.1, 5.0], [0.2, 10.0]]", "feed_desired_n = []", "forces.feed_desired_n"),
        (
            "feed_desired_n = [[0.1, 5.0], [0.2, 10.0]]",
            "feed_desired_n = [[0.1, 5.0], [0.1, 10.0]]",
            "forces.feed_desired_n",
        ),
        (
            "feed_desired_n = [[0.1, 5.0], [0.2, 10.0]]",
            "feed_desired_n = [[0.1, 5.0], [0.2, 30.0]]",
            "forces.feed_desired_n.1.1",
        ),
        # A reference velocity above the safety layer's feed-velocity cap (0.5 mm/s) could never be run.
        (
            "feed_desired_n = [[0.1, 5.0], [0.2, 10.0]]",
            "feed_desired_n = [[0.1, 5.0], [0.6, 10.0]]",
            "forces.feed_desired_n.1.0",
        ),
    ],
)
def test_out_of_range_values_are_rejected(
    tmp_path: Path, dog_profile: Path, old: str, new: str, key: str
) -> None:
    assert _error(_variant(tmp_path, dog_profile, old, new)).key == key


def test_missing_file_and_bad_toml(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        load_animal_profile(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("species = \n")
    with pytest.raises(InputError, match=re.escape(f"{bad}: (syntax)")):
        load_animal_profile(bad)


def test_hardware_profile_loads_7dof(sim_hardware: Path) -> None:
    hw = load_hardware_profile(sim_hardware)
    model = hw.arm.model()
    assert model.dof == 7 and hw.simulated and hw.loop.rate_hz == 200.0


def test_a_six_joint_arm_is_enough(tmp_path: Path, sim_hardware: Path) -> None:
    last_joint = "    [0.0,   0.0, 0.126, 0.0, -175.0, 175.0, 135.0],\n"
    home = (
        "home_deg = [0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]",
        "home_deg = [0.0, 30.0, 0.0, -90.0, 0.0, 60.0]",
    )
    path = _edited(tmp_path, sim_hardware, [(last_joint, ""), home])
    assert load_hardware_profile(path).arm.model().dof == 6


def test_hardware_profile_home_outside_limits(tmp_path: Path, sim_hardware: Path) -> None:
    path = _variant(tmp_path, sim_hardware, "home_deg = [0.0, 30.0,", "home_deg = [0.0, 130.0,")
    with pytest.raises(InputError, match=re.escape("joint 2: home 130.0° is outside its limits")):
        load_hardware_profile(path)


_LAST_TWO_JOINTS = (
    "    [0.0,  90.0, 0.000, 0.0, -120.0, 120.0, 135.0],\n"
    "    [0.0,   0.0, 0.126, 0.0, -175.0, 175.0, 135.0],\n"
)


@pytest.mark.parametrize(
    ("edits", "message"),
    [
        (
            [("feed_direction = [1.0, 0.0, 0.0]", "feed_direction = [1.0, 0.0, 0.1]")],
            "setup.feed_direction: must be a non-zero horizontal vector (z = 0)",
        ),
        (
            [("feed_direction = [1.0, 0.0, 0.0]", "feed_direction = [0.0, 0.0, 0.0]")],
            "setup.feed_direction: must be a non-zero horizontal vector (z = 0)",
        ),
        (
            [
                (_LAST_TWO_JOINTS, ""),
                (
                    "home_deg = [0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]",
                    "home_deg = [0.0, 30.0, 0.0, -90.0, 0.0]",
                ),
            ],
            "arm: dh has 5 joints; a 6-DOF tool pose needs at least 6",
        ),
        (
            [
                (
                    "home_deg = [0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]",
                    "home_deg = [0.0, 30.0, 0.0, -90.0, 0.0, 60.0]",
                )
            ],
            "arm: home_deg has 6 values for 7 joints",
        ),
        (
            [
                (
                    "[0.0,  90.0, 0.000, 0.0, -120.0, 120.0, 85.0]",
                    "[0.0,  90.0, 0.000, 0.0, 120.0, -120.0, 85.0]",
                )
            ],
            "arm: joint 2: lower limit 120.0° is not below upper limit -120.0°",
        ),
        (
            [('console = "sim"\n', "")],
            "drivers: names no driver for console",
        ),
    ],
)
def test_hardware_profile_inconsistencies_are_rejected(
    tmp_path: Path, sim_hardware: Path, edits: list[tuple[str, str]], message: str
) -> None:
    path = _edited(tmp_path, sim_hardware, edits)
    with pytest.raises(InputError) as info:
        load_hardware_profile(path)
    assert str(info.value) == f"{path}: {message}"
