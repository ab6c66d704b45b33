"""The release: one version, in ``--version``, the installed metadata, every summary, every recording
and the changelog; the contract's version beside it."""

from __future__ import annotations

import importlib.metadata
import json
import re
from pathlib import Path

import pytest
from pkgrig import REPO, cli

from cranifsm import __version__
from cranifsm.recording.reader import load
from cranifsm.release import CONTRACT_VERSION
from cranifsm.shipped import shipped_profiles

pytestmark = pytest.mark.timeout(300)
SEMVER = re.compile(r"\d+\.\d+\.\d+")
VERSION_KEYS = {"cranifsm_version": __version__, "contract_version": CONTRACT_VERSION}


def test_the_version_is_semantic_and_the_contract_is_major_minor() -> None:
    assert SEMVER.fullmatch(__version__)
    assert re.fullmatch(r"\d+\.\d+", CONTRACT_VERSION)
    assert __version__.split(".")[0] == CONTRACT_VERSION.split(".")[0], "a major version of each"


def test_version_option_prints_the_package_version() -> None:
    proc = cli("--version")
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"cranifsm {__version__}"


def test_the_installed_metadata_has_the_one_version() -> None:
    """pyproject.toml reads the version from cranifsm.__version__; an install made before a version
    change fails here until it is installed again."""
    assert importlib.metadata.version("cranifsm") == __version__


def test_the_changelog_starts_with_this_release() -> None:
    text = (REPO / "CHANGELOG.md").read_text()
    releases = re.findall(r"^## \[(\d+\.\d+\.\d+)\] - \d{4}-\d{2}-\d{2}$", text, flags=re.MULTILINE)
    assert releases and releases[0] == __version__
    assert text.index("## [Unreleased]") < text.index(f"## [{__version__}]")


def test_every_summary_and_recording_carries_the_versions(tmp_path: Path) -> None:
    """A short run (an e-stop during positioning): its summary, its recording's start message and
    metadata, and the summary ``report`` recomputes from the recording."""
    scenario = tmp_path / "estop.toml"
    scenario.write_text('[[faults]]\nkind = "estop"\nphase = "positioning"\nat_s = 0.5\n')
    recording = tmp_path / "run.mcap"
    proc = cli(
        "simulate", "--profile", "dog", "--vref", "0.1", "--scenario", str(scenario),
        "--record", str(recording), "--json", "-",
    )  # fmt: skip
    assert proc.returncode == 3, proc.stderr
    summary = json.loads(proc.stdout)
    assert {k: summary[k] for k in VERSION_KEYS} == VERSION_KEYS
    recorded = load(recording)
    assert recorded.start["versions"]["cranifsm"] == __version__
    assert recorded.start["versions"]["contract_version"] == CONTRACT_VERSION
    assert recorded.metadata["cranifsm.versions"]["contract_version"] == CONTRACT_VERSION
    assert recorded.start["request"]["profile"] == str(shipped_profiles("animal")["dog"].path)
    report = cli("report", str(recording), "--json", "-")
    assert report.returncode == 0, report.stderr
    assert {k: json.loads(report.stdout)[k] for k in VERSION_KEYS} == VERSION_KEYS
