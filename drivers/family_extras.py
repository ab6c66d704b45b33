"""A driver family's extra: the packages a family needs beyond the base install.

Convention: a family's extra is named after the family (the ``cia402`` family's packages install with
``pip install 'cranifsm[cia402]'``), declared by the distribution that registers the family's entry point.
``missing`` checks an extra's packages from the installed distributions' metadata, without importing
the family's module (a hardware profile is validated before any driver module loads); ``not_installed``
is the one line for a family whose import failed on a missing module anyway.
"""

from __future__ import annotations

import importlib.metadata
import re
from importlib.metadata import EntryPoint

REQUIREMENT_NAME = re.compile(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)")
"""The distribution name at the start of a ``Requires-Dist`` line (PEP 508)."""


def normalized(extra: str) -> str:
    """An extra's name as installed metadata spells it (PEP 685: runs of ``-``, ``_`` and ``.`` become
    one ``-``, lower case), so that the family ``ati_netft_can`` finds its extra ``ati-netft-can``."""
    return re.sub(r"[-_.]+", "-", extra).lower()


def _extra_marker(extra: str) -> re.Pattern[str]:
    return re.compile(rf"""extra\s*==\s*["']{re.escape(normalized(extra))}["']""")


def _declares(name: str, entry_point: EntryPoint) -> bool:
    return normalized(name) in {normalized(extra) for extra in declared_extras(entry_point)}


def declared_extras(entry_point: EntryPoint) -> list[str]:
    """The extras of the distribution that registered ``entry_point`` (none if it has no metadata)."""
    dist = entry_point.dist
    return (dist.metadata.get_all("Provides-Extra") or []) if dist is not None else []


def install_hint(name: str, entry_point: EntryPoint) -> str:
    """How to install family ``name``'s packages: its extra if declared, else a plain request."""
    dist = entry_point.dist
    if dist is not None and _declares(name, entry_point):
        return f"install the extra: pip install '{dist.name}[{name}]'"
    return "install the package that provides it"


def missing(name: str, entry_point: EntryPoint) -> list[str]:
    """The packages of family ``name``'s extra that are not installed (only presence is checked; a
    requirement's other markers are not evaluated: the extras declare none)."""
    dist = entry_point.dist
    if dist is None or not _declares(name, entry_point):
        return []
    marker = _extra_marker(name)
    absent = []
    for requirement in dist.requires or []:
        requirement_part, _, markers = requirement.partition(";")
        found = REQUIREMENT_NAME.match(requirement_part)
        if found is None or not marker.search(markers):
            continue
        package = found.group(1)
        try:
            importlib.metadata.distribution(package)
        except importlib.metadata.PackageNotFoundError:
            absent.append(package)
    return absent


def missing_message(name: str, entry_point: EntryPoint) -> str | None:
    """One line if family ``name``'s extra is not (fully) installed, else None."""
    absent = missing(name, entry_point)
    if not absent:
        return None
    return (
        f"driver family {name!r} needs {', '.join(absent)}, which is not installed; "
        f"{install_hint(name, entry_point)}"
    )


def not_installed(name: str, entry_point: EntryPoint, exc: ModuleNotFoundError) -> str:
    """One line for a family whose import failed on the missing module ``exc.name``."""
    return (
        f"driver family {name!r} needs the module {exc.name!r}, which is not installed; "
        f"{install_hint(name, entry_point)}"
    )
