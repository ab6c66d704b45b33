"""The built artefacts carry what an installed cranifsm needs. Builds the sdist and, from it, the wheel
(as ``.ci/package`` does; about 10-20 s with pip's cache warm; the build backend comes from the package
index, as any ``python -m build`` gets it)."""

from __future__ import annotations

import subprocess
import sys
import tarfile
import zipfile
from email.parser import Parser
from pathlib import Path

import pytest
from pkgrig import REPO

from cranifsm import __version__

pytestmark = pytest.mark.timeout(600)


@pytest.fixture(scope="module")
def dist(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dist")
    egg_info = REPO / "cranifsm.egg-info"
    made_egg_info = not egg_info.exists()
    proc = subprocess.run(
        [sys.executable, "-m", "build", "--outdir", str(out), str(REPO)],
        capture_output=True,
        text=True,
        timeout=540,
        check=False,
    )
    if made_egg_info and egg_info.exists():  # the sdist step's by-product in the tree
        import shutil

        shutil.rmtree(egg_info)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return out


def _profile_files() -> list[str]:
    root = REPO / "profiles"
    return sorted(str(p.relative_to(root)) for p in root.rglob("*.toml"))


def test_the_wheel_carries_every_shipped_profile(dist: Path) -> None:
    (wheel,) = dist.glob(f"cranifsm-{__version__}-py3-none-any.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
    assert {"dog.toml", "goat.toml", "hardware/sim.toml"} <= set(_profile_files())
    for profile in _profile_files():
        assert f"cranifsm/_profiles/{profile}" in names, profile
    assert not any(n.startswith("profiles/") for n in names), "profiles/ is no top-level package"
    for package in ("cranifsm/__init__.py", "drivers/sim/__init__.py", "safety/__init__.py"):
        assert package in names


def test_the_wheel_metadata_is_light_by_default(dist: Path) -> None:
    (wheel,) = dist.glob("cranifsm-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        text = archive.read(f"cranifsm-{__version__}.dist-info/METADATA").decode()
    metadata = Parser().parsestr(text)
    assert metadata["Version"] == __version__
    assert {"plots", "bota", "cia402", "dev"} <= set(metadata.get_all("Provides-Extra"))
    base = [r for r in metadata.get_all("Requires-Dist") if "extra ==" not in r]
    assert not [r for r in base if r.startswith(("matplotlib", "python-can", "pyserial", "pytest"))], base
    assert any(
        r.startswith("matplotlib") and 'extra == "plots"' in r for r in metadata.get_all("Requires-Dist")
    )


def test_the_sdist_holds_the_one_source_of_the_profiles(dist: Path) -> None:
    (sdist,) = dist.glob(f"cranifsm-{__version__}.tar.gz")
    with tarfile.open(sdist) as archive:
        names = {n.split("/", 1)[1] for n in archive.getnames() if "/" in n}
    assert {"setup.py", "pyproject.toml", "README.md", "CHANGELOG.md"} <= names
    for profile in _profile_files():
        assert f"profiles/{profile}" in names, profile
