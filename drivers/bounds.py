"""Ranges of numeric inputs: one ``Range`` per key, stated with its unit and the physics it follows from.

A ``Range`` is pydantic metadata: ``Annotated[float, SOME_RANGE]`` makes a field accept a number (an
``int`` or a ``float``; never a boolean or a string) inside the range, and nothing else. An integer range
(``integer=True``) accepts an ``int`` only. NaN and infinities fall outside every range. The reason of a
refusal names the range with its unit, e.g. ``must be in (0, 300] mm (got 1e+308)``, and the loaders
report it as ``FILE: KEY: REASON``.

The ranges follow from what a real set-up can have (a real skull, arm, sensor, spindle, computer), with a
margin for fault injection, and are tight enough that no accepted value overflows, hangs or makes a run
unbounded. ``numeric_leaves`` lists every ranged key of a model, so tests and the README's tables are
derived from the models themselves.
"""

from __future__ import annotations

import math
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, Union, get_args, get_origin

from pydantic import BaseModel
from pydantic_core import core_schema


@dataclass(frozen=True, slots=True)
class Range:
    """The closed interval [low, high] (``low_open``/``high_open`` exclude an end), with its unit and why.

    ``note`` is added to the refusal (e.g. that a hard limit may only be tightened)."""

    low: float
    high: float
    unit: str
    why: str
    low_open: bool = False
    high_open: bool = False
    integer: bool = False
    note: str = ""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low <= self.high):
            raise ValueError(f"a range needs finite low <= high, got [{self.low}, {self.high}]")

    @property
    def interval(self) -> str:
        """The range as text with its unit: ``(0, 300] mm``."""
        left = "(" if self.low_open else "["
        right = ")" if self.high_open else "]"
        unit = f" {self.unit}" if self.unit else ""
        return f"{left}{_fmt(self.low)}, {_fmt(self.high)}{right}{unit}"

    def contains(self, value: float) -> bool:
        """True if ``value`` (a number) lies in the range; NaN never does."""
        above_low = value > self.low if self.low_open else value >= self.low
        below_high = value < self.high if self.high_open else value <= self.high
        return bool(above_low and below_high)

    def validate(self, value: object) -> Any:
        """``value`` as a float (an int for an integer range); raises ``ValueError`` naming the range."""
        what = "an integer" if self.integer else "a number"
        suffix = f"; {self.note}" if self.note else ""
        if isinstance(value, bool):
            raise ValueError(f"must be {what} in {self.interval}, not a boolean{suffix}")
        if self.integer and not isinstance(value, int):
            raise ValueError(f"must be {what} in {self.interval}{suffix}")
        if not isinstance(value, int | float):
            raise ValueError(f"must be {what} in {self.interval}{suffix}")
        if not self.contains(value):
            raise ValueError(f"must be in {self.interval}{suffix}")
        return int(value) if self.integer else float(value)

    def __get_pydantic_core_schema__(self, source: Any, handler: Any) -> core_schema.CoreSchema:
        return core_schema.no_info_plain_validator_function(self.validate)


def _fmt(x: float) -> str:
    return f"{x:g}" if abs(x) < 1e6 else f"{x:.6g}"


def check_number(value: object, rng: Range) -> float:
    """``rng.validate`` for code that checks a value outside a pydantic model."""
    result: float = rng.validate(value)
    return result


@dataclass(frozen=True, slots=True)
class Leaf:
    """One ranged key: its path inside the model (field names, list/tuple indices; a list's index is
    that of its first element) and its range."""

    path: tuple[str | int, ...]
    range: Range

    @property
    def key(self) -> str:
        """The dotted key as the loaders report it (``skull.thickness_mm.0.1``)."""
        return ".".join(str(p) for p in self.path)


def numeric_leaves(model: type[BaseModel]) -> list[Leaf]:
    """Every ranged number in ``model``'s fields, nested models, lists and tuples (dicts are opaque)."""
    return [leaf for leaf in _walk_model(model, ()) if isinstance(leaf, Leaf)]


def unranged_numbers(model: type[BaseModel]) -> list[str]:
    """Dotted keys of numbers in ``model`` that carry no ``Range`` (a key added without one)."""
    return [".".join(str(p) for p in leaf) for leaf in _walk_model(model, ()) if isinstance(leaf, tuple)]


Found = Leaf | tuple[str | int, ...]


def _walk_model(model: type[BaseModel], prefix: tuple[str | int, ...]) -> Iterator[Found]:
    for name, info in model.model_fields.items():
        ranges = [m for m in info.metadata if isinstance(m, Range)]
        path = (*prefix, name)
        if ranges:
            yield Leaf(path, ranges[0])
        else:
            yield from _walk_type(info.annotation, path)


def _walk_type(tp: Any, path: tuple[str | int, ...]) -> Iterator[Found]:
    origin = get_origin(tp)
    if origin is typing.Annotated:
        base, *meta = get_args(tp)
        ranges = [m for m in meta if isinstance(m, Range)]
        if ranges:
            yield Leaf(path, ranges[0])
        else:
            yield from _walk_type(base, path)
    elif origin in (Union, types.UnionType):
        for arg in get_args(tp):
            if arg is not type(None):
                yield from _walk_type(arg, path)
    elif origin is list:
        yield from _walk_type(get_args(tp)[0], (*path, 0))
    elif origin is tuple:
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:  # tuple[X, ...]: its first element stands for all
            args = args[:1]
        for i, arg in enumerate(args):
            yield from _walk_type(arg, (*path, i))
    elif isinstance(tp, type) and issubclass(tp, BaseModel):
        yield from _walk_model(tp, path)
    elif tp in (float, int):
        yield path
