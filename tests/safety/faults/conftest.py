"""The fault-injection tests' marker: ``slow`` marks a module of whole simulated procedures that runs
for minutes; it still runs in a plain ``pytest -q`` (``-m "not slow"`` leaves it out)."""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "slow: whole simulated procedures for minutes (run by default)")
