"""Each built-in driver family that needs packages beyond the base install has an extra of its own name,
so that ``drivers.registry`` can name what is missing before any driver module loads."""

from __future__ import annotations

import importlib.metadata
import tomllib
from pathlib import Path

import pytest

from drivers import family_extras
from drivers.registry import BUILTIN_FAMILIES, family_entry_point

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"

FAMILIES_WITHOUT_EXTRA = {"sim", "ati_netft", "sim_net"}
"""The standard library (sockets, threads) is all these families need."""


def _extras() -> dict[str, list[str]]:
    data = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))
    extras: dict[str, list[str]] = data["project"]["optional-dependencies"]
    return extras


def test_extra_names_are_normalized_as_metadata_spells_them() -> None:
    assert family_extras.normalized("ati_netft_can") == "ati-netft-can"
    assert family_extras.normalized("Bota__Serial") == "bota-serial"


@pytest.mark.parametrize("family", sorted(set(BUILTIN_FAMILIES) - FAMILIES_WITHOUT_EXTRA))
def test_family_has_an_extra_of_its_own_name(family: str) -> None:
    assert family in _extras(), f"pyproject declares no extra {family!r} for the family of that name"


def test_dev_extra_installs_every_family_extra() -> None:
    dev = " ".join(_extras()["dev"])
    for family in sorted(set(BUILTIN_FAMILIES) - FAMILIES_WITHOUT_EXTRA - {"franka"}):
        assert family in dev, f"[dev] does not include the {family!r} extra"


def test_missing_package_of_a_family_extra_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    entry_point = family_entry_point("ur_rtde")
    if family_extras.normalized("ur_rtde") not in family_extras.declared_extras(entry_point):
        pytest.skip("the installed metadata predates the ur_rtde extra: reinstall with pip install -e .")
    real = importlib.metadata.distribution

    def without_ur_rtde(name: str) -> importlib.metadata.Distribution:
        if name == "ur-rtde":
            raise importlib.metadata.PackageNotFoundError(name)
        return real(name)

    monkeypatch.setattr(importlib.metadata, "distribution", without_ur_rtde)
    message = family_extras.missing_message("ur_rtde", entry_point)
    assert message is not None
    assert "ur-rtde" in message and "[ur_rtde]" in message
