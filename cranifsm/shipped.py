"""The profiles the package ships, and ``--profile``/``--hardware`` values as a name or a path.

The repository keeps its profiles in the top-level ``profiles/`` folder; the build maps that folder onto
the package ``cranifsm._profiles`` (``setup.py``), so an installed wheel carries them and an editable
install reads the folder itself. They are found here through ``importlib.resources`` only, never
relative to a source tree: what a user of the wheel gets is what the tests and CI run.

Resolution (an extension of the command-line contract, DESIGN.md section 5): a value that names an
existing file is that file, always (a path wins over a name); otherwise a shipped profile's name (its
file name without ``.toml``: ``dog``, ``sim``) is that profile; anything else is bad input whose one
line lists the names there are.
"""

from __future__ import annotations

import importlib.resources
from dataclasses import dataclass
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Literal

from cranifsm.errors import InputError

Kind = Literal["animal", "hardware"]

SHIPPED_PACKAGE = "cranifsm._profiles"
"""The package the build maps ``profiles/`` onto (``setup.py``)."""
HARDWARE_FOLDER = "hardware"
"""Hardware profiles are in this sub-folder of the animal profiles' folder, as in ``profiles/``."""
PROFILE_SUFFIX = ".toml"
DEFAULT_HARDWARE_NAME = "sim"
"""``--hardware``'s default: the simulated world behind every role."""
OPTIONS: dict[Kind, str] = {"animal": "--profile", "hardware": "--hardware"}
"""The option each kind of profile is given with (the source an error names)."""


class ShippedProfilesMissingError(RuntimeError):
    """The installed package has no shipped profiles: a broken build (not the user's input)."""


@dataclass(frozen=True)
class ShippedProfile:
    name: str
    kind: Kind
    path: Path


def _folder(kind: Kind) -> Traversable:
    try:
        root = importlib.resources.files(SHIPPED_PACKAGE)
    except ModuleNotFoundError:
        raise ShippedProfilesMissingError(
            f"the package {SHIPPED_PACKAGE} (the shipped profiles) is not installed: install cranifsm "
            "again with pip (in a checkout: pip install -e .), whose build maps profiles/ onto it"
        ) from None
    return root.joinpath(HARDWARE_FOLDER) if kind == "hardware" else root


def _as_path(resource: Traversable) -> Path:
    """Profiles are read as files (the loaders take paths, recordings name them): pip installs a wheel
    unpacked, so the resource is a file on disk."""
    if not isinstance(resource, Path):
        raise ShippedProfilesMissingError(f"shipped profile {resource.name} is not a file on disk")
    return resource


def shipped_profiles(kind: Kind) -> dict[str, ShippedProfile]:
    """The shipped profiles of ``kind`` by name, sorted by name."""
    folder = _folder(kind)
    found = {
        entry.name.removesuffix(PROFILE_SUFFIX): entry
        for entry in folder.iterdir()
        if entry.is_file() and entry.name.endswith(PROFILE_SUFFIX)
    }
    return {name: ShippedProfile(name, kind, _as_path(found[name])) for name in sorted(found)}


def resolve_profile(name_or_path: str | Path, kind: Kind) -> Path:
    """The file a ``--profile`` (``kind="animal"``) or ``--hardware`` value means: an existing file
    first, else a shipped profile of that name. Raises ``InputError`` (one line that lists the shipped
    names) for neither."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = shipped_profiles(kind)
    if str(name_or_path) in shipped:
        return shipped[str(name_or_path)].path
    names = ", ".join(shipped) or "none"
    reason = "is not a file" if path.exists() else "no such file"
    raise InputError(
        OPTIONS[kind], str(name_or_path), f"{reason}, and no shipped {kind} profile of that name ({names})"
    )


def shipped_path(name: str, kind: Kind, option: str | None = None) -> Path:
    """The shipped profile ``name`` of ``kind`` (a name only, never a path: ``campaign --species``).
    Raises ``InputError`` naming ``option`` (default: the kind's option) and the names there are."""
    shipped = shipped_profiles(kind)
    if name not in shipped:
        names = ", ".join(shipped) or "none"
        raise InputError(
            option or OPTIONS[kind],
            name,
            f"no profile of that name among the shipped {kind} profiles ({names})",
        )
    return shipped[name].path


def default_hardware() -> Path:
    """The shipped simulated hardware profile, ``--hardware``'s default."""
    return shipped_profiles("hardware")[DEFAULT_HARDWARE_NAME].path
