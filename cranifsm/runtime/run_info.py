"""What a recording says about its run before the first tick: the ``/cranifsm/run`` start message and
the MCAP metadata records (request, versions, the profiles and the scenario as used)."""

from __future__ import annotations

import dataclasses
import datetime
import importlib.metadata
import platform
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cranifsm import __version__
from cranifsm.recording import schemas
from cranifsm.release import CONTRACT_VERSION, CONTRACT_VERSION_KEY
from safety.limits import DURA_DAMAGE_FORCE_N

if TYPE_CHECKING:
    from cranifsm.runtime.request import PreparedRun

VERSIONED_PACKAGES = ("numpy", "mcap", "orjson", "transitions", "pydantic")


def versions() -> dict[str, str]:
    """cranifsm's, Python's and the main libraries' versions."""
    out = {"cranifsm": __version__, "python": platform.python_version()}
    out[CONTRACT_VERSION_KEY] = CONTRACT_VERSION  # the JSON contracts' version (cranifsm.release)
    for package in VERSIONED_PACKAGES:
        try:
            out[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            out[package] = "not installed"
    return out


def request_dict(prepared: PreparedRun) -> dict[str, Any]:
    """The run's request as JSON values (paths as text; an in-memory scenario as ``"(in memory)"``)."""
    req = prepared.request
    return {
        "profile": str(req.profile_path),
        "vref_mm_s": req.vref_mm_s,
        "controller": req.controller,
        "scenario": str(req.scenario_path) if req.scenario_path is not None else None,
        "scenario_in_memory": req.scenario is not None,
        "seed": req.seed,
        "hardware": str(req.hardware_path),
        "realtime": req.realtime,
    }


def run_start(prepared: PreparedRun, period_s: float, joints: int) -> dict[str, Any]:
    """The fields of the ``/cranifsm/run`` start message (``kind`` and ``format_version`` are added by
    the writer)."""
    return {
        "request": request_dict(prepared),
        "species": prepared.profile.species,
        "versions": versions(),
        "period_s": period_s,
        "joints": joints,
        "setpoints": dataclasses.asdict(prepared.config.setpoints),
        "limits": prepared.profile.limits.model_dump(),
        "dura_damage_n": DURA_DAMAGE_FORCE_N,
        "started_utc": datetime.datetime.now(datetime.UTC).isoformat(),
    }


def _text(path: Path | None) -> str:
    if path is None:
        return ""
    try:
        return path.read_text()
    except OSError as exc:
        return f"(not readable: {exc})"


def run_metadata(prepared: PreparedRun) -> dict[str, dict[str, str]]:
    """MCAP metadata records: name → string map. Each file is kept both as its text and as the
    validated values the run used (JSON, defaults filled in)."""
    req = prepared.request
    return {
        schemas.METADATA_RUN: {k: str(v) for k, v in request_dict(prepared).items()},
        schemas.METADATA_VERSIONS: versions(),
        schemas.METADATA_PROFILE: {
            "path": str(req.profile_path),
            "toml": _text(req.profile_path),
            "resolved_json": prepared.profile.model_dump_json(),
        },
        schemas.METADATA_HARDWARE: {
            "path": str(req.hardware_path),
            "toml": _text(req.hardware_path),
            "resolved_json": prepared.hardware.model_dump_json(),
        },
        schemas.METADATA_SCENARIO: {
            "path": str(req.scenario_path) if req.scenario_path is not None else "",
            "toml": _text(req.scenario_path),
            "resolved_json": prepared.scenario.model_dump_json(),
            "skull_json": prepared.skull.model_dump_json(),
        },
    }
