"""Input files with one numeric key set to an extreme, for the extremes tests.

``base_documents()`` are complete, valid documents of the three kinds of file (every key a model knows
is present, so every ranged key can be replaced); ``write_inputs`` writes them, one key replaced, as
TOML. ``extremes(range)`` are the values a key is fed.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cranifsm.control import registry as controllers
from cranifsm.control.hybrid import PER_SECOND_SPELLINGS
from cranifsm.input_ranges import InputKey
from cranifsm.profiles import Mount
from cranifsm.runtime.request import DEFAULT_HARDWARE, REPO_ROOT
from drivers.bounds import Range

DOG = REPO_ROOT / "profiles" / "dog.toml"

SHORT_PATH_MM = 0.3
"""The scenario's path: short, so that a whole procedure takes about a second of wall time."""

BASE_SCENARIO: dict[str, Any] = {
    "skull": {
        "path_mm": SHORT_PATH_MM,
        "thickness_mm": [[0.0, 5.5]],
        "surface_mm": [[0.0, 0.0]],
        "hard_spots": [[0.1, 0.2, 1.5]],
    },
    "cutting": {},
    "sheath": {"stiffness_n_per_mm": [[0.0, 2.0], [1.5, 5.0]]},
    "sensor": {},
    "arm": {},
    "registration": {"entry_offset_mm": [0.1, 0.1, 0.1]},
    "spindle": {},
    # The fault in positioning, so that its onset falls within a short run.
    "faults": [{"kind": "hard_bone", "phase": "positioning", "at_s": 0.5, "duration_s": 0.5}],
}


def base_documents() -> dict[str, dict[str, Any]]:
    """A valid document per kind of file; every section's defaults written out."""
    profile = tomllib.loads(DOG.read_text())
    for section in ("limits", "engagement", "retraction"):
        profile.setdefault(section, {})
    profile["controller"].setdefault("resolved_rate", {"position_gain_per_s": 20.0})
    for name in controllers.CONTROLLERS:
        defaults = controllers.settings_class(name)().model_dump()
        profile["controller"][name] = {**_lists(defaults), **profile["controller"].get(name, {})}
    hardware = tomllib.loads(DEFAULT_HARDWARE.read_text())
    # The [mount] written out, so that one of its vectors' components can be set (a profile may omit it).
    hardware.setdefault("mount", _lists(Mount().model_dump()))
    return {"scenario": copy.deepcopy(BASE_SCENARIO), "profile": profile, "hardware": hardware}


def _lists(value: Any) -> Any:
    """``value`` with tuples as lists and unset optional keys (None: TOML has no null) left out."""
    if isinstance(value, dict):
        return {k: _lists(v) for k, v in value.items() if v is not None}
    if isinstance(value, list | tuple):
        return [_lists(v) for v in value]
    return value


@dataclass(frozen=True)
class Inputs:
    profile: Path
    hardware: Path
    scenario: Path
    edited: Path
    """The file the key was set in."""


def write_inputs(directory: Path, key: InputKey, value: object) -> Inputs:
    """The three files in ``directory``, ``key`` set to ``value`` in its own."""
    docs = base_documents()
    if key.fault_kind is not None:
        docs["scenario"]["faults"][0]["kind"] = key.fault_kind
    path = key.path
    if len(path) == 4 and path[:2] == ("controller", "hybrid") and path[2] in PER_SECOND_RANGE_DEFAULTS:
        docs[key.file_kind]["controller"]["hybrid"][path[2]] = list(PER_SECOND_RANGE_DEFAULTS[str(path[2])])
    _set(docs[key.file_kind], path, value)
    _drop_other_spelling(docs[key.file_kind], path)
    paths = {kind: directory / f"{kind}.toml" for kind in docs}
    for kind, doc in docs.items():
        paths[kind].write_text(to_toml(doc))
    return Inputs(paths["profile"], paths["hardware"], paths["scenario"], paths[key.file_kind])


def _drop_other_spelling(doc: Any, path: tuple[str | int, ...]) -> None:
    """A per-second controller key set: its per-tick spelling leaves the document (a section gives one
    of each pair, ``cranifsm.control.hybrid.PER_SECOND_SPELLINGS``)."""
    if len(path) < 3 or path[:2] != ("controller", "hybrid"):
        return
    section = doc["controller"]["hybrid"]
    for per_tick, per_second in PER_SECOND_SPELLINGS:
        if path[2] == per_second:
            section.pop(per_tick, None)


PER_SECOND_RANGE_DEFAULTS = {"total_error_rate_range_n_s": [-100.0, 100.0]}
"""The default per-tick range (±0.5 N per 5 ms) in its per-second spelling, for a document that sets one
end of it (the optional key is absent from the defaults)."""


def _set(doc: Any, path: tuple[str | int, ...], value: object) -> None:
    node = doc
    for part in path[:-1]:
        node = node.setdefault(part, {}) if isinstance(part, str) else node[part]
    node[path[-1]] = value


def to_toml(doc: dict[str, Any]) -> str:
    """``doc`` as TOML: each top-level key one line, tables inline."""
    return "".join(f"{_key(k)} = {_value(v)}\n" for k, v in doc.items())


def _key(k: str) -> str:
    return k if k.replace("_", "").isalnum() else json.dumps(k)


def _value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {v!r} as TOML")


TOML_INT_MAX = 2**63 - 1

SPECIAL_VALUES: tuple[object, ...] = (
    0, -1.0, 1e308, -1e308, 1e-300, math.nan, math.inf, -math.inf, True, "1.0", TOML_INT_MAX,
)  # fmt: skip
"""What every key is fed besides its own ends."""


def inside(rng: Range) -> list[float]:
    """The range's own extremes: its ends, or the nearest numbers inside an open end."""
    low = math.nextafter(rng.low, math.inf) if rng.low_open else rng.low
    high = math.nextafter(rng.high, -math.inf) if rng.high_open else rng.high
    if rng.integer:
        return [math.ceil(low), math.floor(high)]
    return [low, high]


def just_outside(rng: Range) -> list[object]:
    """The nearest numbers outside each end (the end itself where it is open), and for an integer
    range the end as a float (a float is no integer)."""
    if rng.integer:
        return [int(rng.low) - 1, int(rng.high) + 1, float(rng.low)]
    low = rng.low if rng.low_open else math.nextafter(rng.low, -math.inf)
    high = rng.high if rng.high_open else math.nextafter(rng.high, math.inf)
    return [low, high]


def accepted(rng: Range, value: object) -> bool:
    """Whether the range takes ``value`` (a number of the right type, inside)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    if rng.integer and not isinstance(value, int):
        return False
    return rng.contains(value)
