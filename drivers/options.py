"""Checked reading of a driver family's options (one role's table of a hardware profile).

Every problem is a ``DriverConfigError`` naming the key as ``role.key`` and what is wrong, so the
command line can print it as one line and exit 2 before anything starts.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from drivers.errors import DriverConfigError

OPTIONS_SOURCE = "hardware profile"
"""``DriverConfigError.source`` for bad options (a family is not told the file's name)."""


def check_keys(role: str, options: Mapping[str, Any], known: Iterable[str]) -> None:
    """Raise for the first key that is not in ``known``."""
    allowed = frozenset(known)
    for key in options:
        if key not in allowed:
            raise DriverConfigError(
                OPTIONS_SOURCE, f"{role}.{key}", f"unknown key (known: {', '.join(sorted(allowed))})"
            )


def number(
    role: str,
    options: Mapping[str, Any],
    key: str,
    default: float,
    low: float,
    high: float,
    *,
    integer: bool = False,
) -> float:
    """``options[key]`` (or ``default``), a finite number in [low, high]; an integer when asked."""
    value = options.get(key, default)
    kind = "an integer" if integer else "a number"
    ok_type = isinstance(value, int) if integer else isinstance(value, int | float)
    if isinstance(value, bool) or not ok_type or not math.isfinite(value):
        raise DriverConfigError(OPTIONS_SOURCE, f"{role}.{key}", f"must be {kind} (got {value!r})")
    if not low <= value <= high:
        raise DriverConfigError(
            OPTIONS_SOURCE, f"{role}.{key}", f"must be within [{low:g}, {high:g}] (got {value!r})"
        )
    return float(value)


def text(role: str, options: Mapping[str, Any], key: str, default: str | None = None) -> str:
    """``options[key]`` (or ``default``), a non-empty string; required when there is no default."""
    value = options.get(key, default)
    if value is None:
        raise DriverConfigError(OPTIONS_SOURCE, f"{role}.{key}", "is required")
    if not isinstance(value, str) or not value.strip():
        raise DriverConfigError(
            OPTIONS_SOURCE, f"{role}.{key}", f"must be a non-empty string (got {value!r})"
        )
    return value
