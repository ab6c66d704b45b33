"""Shared fixtures: paths of the shipped profiles; every test's log configuration put back after it."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import structlog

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


@pytest.fixture(autouse=True)
def _logging_as_it_was() -> Iterator[None]:
    """A test that runs ``cranifsm.logs.configure`` in-process points the logs at its own captured
    stderr, which closes after it: put the configuration back, or a later test's log line in the same
    worker goes to a closed file (``ValueError: I/O operation on closed file``)."""
    saved = structlog.get_config()
    yield
    structlog.configure(**saved)
