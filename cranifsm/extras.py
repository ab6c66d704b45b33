"""Optional features and the extras that install them (``pip install 'cranifsm[EXTRA]'``).

The base install runs the simulated procedure; a feature that needs more names its extra when the
package is missing, in one line, before anything starts. That is bad input (exit status 2, DESIGN.md
section 5): the user asked for a feature this install does not have, and can fix it by installing the
extra or by leaving the option out; nothing was started, so nothing is lost. (Device families do the
same through ``drivers.registry``: a family's extra is named after the family.)
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cranifsm.errors import InputError

DISTRIBUTION = "cranifsm"


@dataclass(frozen=True)
class Extra:
    name: str
    """The extra's name in ``pyproject.toml``."""
    module: str
    """The module whose presence means the extra is installed."""

    @property
    def install(self) -> str:
        return f"pip install '{DISTRIBUTION}[{self.name}]'"


PLOTS = Extra("plots", "matplotlib")
"""``--plot`` of ``simulate``, ``report`` and ``campaign``."""


class MissingExtraError(InputError):
    """An option needs an extra that is not installed (one line: option, module, the pip command)."""

    def __init__(self, option: str, extra: Extra) -> None:
        super().__init__(option, extra.module, f"not installed; install the extra: {extra.install}")
        self.extra = extra


def installed(module: str) -> bool:
    """Whether ``module`` can be imported, without importing it (a module set to None in
    ``sys.modules`` counts as missing, as ``import`` treats it)."""
    if module in sys.modules:
        return sys.modules[module] is not None
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require(extra: Extra, option: str) -> None:
    """Raise ``MissingExtraError`` for ``option`` unless ``extra`` is installed."""
    if not installed(extra.module):
        raise MissingExtraError(option, extra)


def check_families(drivers: Mapping[Any, str], hardware_path: Path) -> None:
    """Check every driver family a hardware profile names (``[drivers]``: role → family), without
    importing it, so that an unknown family or one whose extra is missing is bad input, in one line,
    before anything starts."""
    from drivers.errors import DriverNotFoundError  # late: the command line starts without the registry
    from drivers.registry import check_installed

    for role, family in drivers.items():
        try:
            check_installed(family)
        except DriverNotFoundError as exc:  # DriverUnavailableError too: the line names the extra
            raise InputError(str(hardware_path), f"drivers.{role}", str(exc)) from None
