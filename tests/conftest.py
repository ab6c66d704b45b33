"""Shared fixtures: paths of the shipped profiles."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PROFILES = REPO / "profiles"


@pytest.fixture
def dog_profile() -> Path:
    return PROFILES / "dog.toml"


@pytest.fixture
def goat_profile() -> Path:
    return PROFILES / "goat.toml"


@pytest.fixture
def sim_hardware() -> Path:
    return PROFILES / "hardware" / "sim.toml"
