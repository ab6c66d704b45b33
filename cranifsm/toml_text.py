"""Write JSON-like values (dicts, lists, strings, numbers, booleans) as TOML that ``tomllib`` reads back
to the same values: ``cranifsm profiles show`` prints a resolved profile with it.

Only what a profile holds is supported: tables of scalars, arrays and sub-tables, arrays of scalars,
arrays and inline tables. Floats are written with ``repr`` (the shortest text that reads back to the
same float) and strings as basic strings (JSON's escapes are TOML's). ``None`` has no TOML form: a key
whose value is ``None`` is left out (the models' ``None`` means "not set", which leaving it out
restores); ``None`` inside an array is an error.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")
INDENT = "    "


class TomlValueError(ValueError):
    """A value that TOML cannot hold (``None`` in an array, a type that is no TOML type)."""


def dumps(table: Mapping[str, Any], comments: Iterable[str] = ()) -> str:
    """``table`` as a TOML document, headed by ``comments`` (one ``# `` line each)."""
    lines = [f"# {c}" if c else "#" for c in comments]
    _table(lines, (), table)
    return "\n".join(lines).lstrip("\n") + "\n"


def _key(key: str) -> str:
    return key if BARE_KEY.fullmatch(key) else json.dumps(key, ensure_ascii=False)


def _table(lines: list[str], path: tuple[str, ...], table: Mapping[str, Any]) -> None:
    scalars = [(k, v) for k, v in table.items() if not isinstance(v, Mapping) and v is not None]
    tables = [(k, v) for k, v in table.items() if isinstance(v, Mapping)]
    # A header for a table with keys of its own, or an empty one (so that it reads back as {}).
    if path and (scalars or not tables):
        lines.extend(("", f"[{'.'.join(_key(p) for p in path)}]"))
    for key, value in scalars:
        lines.append(f"{_key(key)} = {_value(value, multiline=True)}")
    for key, value in tables:
        _table(lines, (*path, key), value)


def _value(value: Any, multiline: bool = False) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, Mapping):
        items = ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items() if v is not None)
        return f"{{ {items} }}" if items else "{}"
    if isinstance(value, Sequence):
        return _array(value, multiline)
    raise TomlValueError(f"{type(value).__name__} {value!r} has no TOML form")


def _array(values: Sequence[Any], multiline: bool) -> str:
    if any(v is None for v in values):
        raise TomlValueError(f"an array holds None, which TOML cannot: {list(values)!r}")
    items = [_value(v) for v in values]
    nested = any(isinstance(v, Sequence | Mapping) and not isinstance(v, str) for v in values)
    if multiline and nested and items:
        # One row per line (a DH table, a thickness profile): readable, and still one value.
        return "[\n" + "".join(f"{INDENT}{item},\n" for item in items) + "]"
    return f"[{', '.join(items)}]"
