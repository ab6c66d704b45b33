"""``cranifsm export RECORDING --csv PATH``: the recording's ticks as CSV, one row per tick.

Columns are the tick message's fields (``schemas.TICK_FIELDS``, in order), their unit the name's
suffix (``_n`` N, ``_nm`` N·m, ``_mm`` mm, ``_mm_s`` mm/s, ``_rad`` rad, ``_rad_s`` rad/s, ``_rpm``
rpm, ``_s`` s); a per-joint array is one column per joint, ``q_rad[0]`` … Cells: numbers as their
shortest exact repr, booleans 1/0, an empty cell for null (no value, or NaN), ``trips`` joined by
``;``, ``read_errors`` as ``role: error`` joined by ``; ``. The file is written under a temporary name
and renamed when complete: a failed export leaves nothing.
"""

from __future__ import annotations

import csv
import io
import os
import sys
from pathlib import Path
from typing import Any, TextIO

from cranifsm.recording.reader import load
from cranifsm.recording.schemas import ARRAY_FIELDS, TICK_FIELD_NAMES


def columns(joints: int) -> list[str]:
    """The CSV header for an arm of ``joints`` joints."""
    out: list[str] = []
    for name in TICK_FIELD_NAMES:
        if name in ARRAY_FIELDS:
            out.extend(f"{name}[{j}]" for j in range(joints))
        else:
            out.append(name)
    return out


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if value is True:
        return 1
    if value is False:
        return 0
    if isinstance(value, float):
        return repr(value)
    return value


def row(tick: dict[str, Any], joints: int) -> list[Any]:
    """One tick message as the cells of ``columns(joints)``."""
    out: list[Any] = []
    for name in TICK_FIELD_NAMES:
        value = tick.get(name)
        if name in ARRAY_FIELDS:
            values = list(value) if value is not None else []
            values += [None] * (joints - len(values))
            out.extend(_cell(v) for v in values[:joints])
        elif name == "trips":
            out.append(";".join(value or []))
        elif name == "read_errors":
            out.append("; ".join(f"{role}: {error}" for role, error in (value or {}).items()))
        else:
            out.append(_cell(value))
    return out


def _write(recording_path: Path, out: TextIO) -> int:
    writer = csv.writer(out, lineterminator="\n")
    state: dict[str, int] = {}

    def on_tick(start: dict[str, Any], tick: dict[str, Any]) -> None:
        if "joints" not in state:
            state["joints"] = int(start.get("joints", 0))
            writer.writerow(columns(state["joints"]))
        writer.writerow(row(tick, state["joints"]))

    recording = load(recording_path, on_tick=on_tick)
    if "joints" not in state:  # no tick at all: the header alone
        writer.writerow(columns(int(recording.start.get("joints", 0))))
    return len(recording.record.columns["t_s"])


def export_csv(recording_path: Path, csv_path: str) -> int:
    """Write the CSV of ``recording_path`` to ``csv_path`` (``-``: standard output); returns the number
    of rows. Raises the reader's ``RecordingError`` (nothing is written then)."""
    if csv_path == "-":
        buffer = io.StringIO()  # all or nothing on standard output too
        rows = _write(recording_path, buffer)
        sys.stdout.write(buffer.getvalue())
        return rows
    target = Path(csv_path)
    temporary = target.with_name(f".{target.name}.{os.getpid()}.tmp")
    try:
        with open(temporary, "x", newline="") as out:
            rows = _write(recording_path, out)
        os.replace(temporary, target)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    return rows
