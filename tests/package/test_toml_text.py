"""The TOML writer of ``profiles show``: what it writes, tomllib reads back to the same values."""

from __future__ import annotations

import tomllib
from typing import Any

import pytest

from cranifsm.toml_text import TomlValueError, dumps

ROUND_TRIPS: list[dict[str, Any]] = [
    {
        "name": 'a "quoted" \\ back\\slash, tab\t, newline\n, unicode 4–7 mm µ',
        "n": 3,
        "on": True,
        "off": False,
    },
    {"f": [0.1, 1e-09, 40000000.0, -0.0, 1.5e300, 5e-324, 2.0]},
    {"rows": [[0.0, -90.0, 0.36], [1.0, 2.0, 3.0]], "empty": [], "mixed_depth": [[[1, 2]], [[3]]]},
    {"inline": [{"a": 1, "b": "x"}, {"c": [1.0, 2.0]}]},
    {"outer": {"x": 1, "inner": {"y": [1, 2]}, "empty": {}}, "after": {"z": "last"}},
    {"only": {"nested": {"deep": {"v": 1.25}}}},
    {"odd key": 1, "dotted.key": 2, "ünï": 3, "t": {"with space": {"k": 1}}},
]


@pytest.mark.parametrize("value", ROUND_TRIPS)
def test_written_toml_reads_back_to_the_same_values(value: dict[str, Any]) -> None:
    assert tomllib.loads(dumps(value)) == value


def test_non_finite_floats_read_back() -> None:
    back = tomllib.loads(dumps({"a": float("inf"), "b": float("-inf"), "c": float("nan")}))
    assert back["a"] == float("inf") and back["b"] == float("-inf") and back["c"] != back["c"]


def test_comments_head_the_document() -> None:
    text = dumps({"a": 1}, ("first line", "", "third"))
    assert text.splitlines()[:3] == ["# first line", "#", "# third"]
    assert tomllib.loads(text) == {"a": 1}


def test_a_none_value_leaves_its_key_out() -> None:
    assert tomllib.loads(dumps({"a": None, "t": {"b": None, "c": 1}})) == {"t": {"c": 1}}


def test_none_in_an_array_is_refused() -> None:
    with pytest.raises(TomlValueError, match="None"):
        dumps({"a": [1.0, None]})


def test_a_type_toml_has_not_is_refused() -> None:
    with pytest.raises(TomlValueError, match="has no TOML form"):
        dumps({"a": object()})


def test_a_table_of_rows_is_one_row_per_line() -> None:
    assert dumps({"dh": [[1, 2], [3, 4]]}) == "dh = [\n    [1, 2],\n    [3, 4],\n]\n"
