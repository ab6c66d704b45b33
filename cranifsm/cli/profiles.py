"""``cranifsm profiles [--json PATH|-]`` lists the shipped animal and hardware profiles with their
descriptions; ``cranifsm profiles show NAME|PATH [--kind animal|hardware]`` prints one profile as
resolved, every default filled in (the milling controllers' settings too), as TOML that loads back to
the same values: a lab starts its own profile from it. Both are extensions of DESIGN.md section 5.

Exit status: 0; 2 bad input (an unknown name or a profile that does not validate: one line).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from cranifsm import __version__
from cranifsm.errors import InputError
from cranifsm.exits import EXIT_DONE, OneLineParser
from cranifsm.shipped import OPTIONS, Kind, resolve_profile, shipped_profiles

if TYPE_CHECKING:  # the models load late: the command line starts without pydantic
    from cranifsm.profiles import AnimalProfile, HardwareProfile

COMMAND = "profiles"
NAME = COMMAND
SHOW = "show"
KINDS: tuple[Kind, ...] = ("animal", "hardware")
HARDWARE_TABLE = "drivers"
"""A TOML file with a ``[drivers]`` table is a hardware profile (every hardware profile has one, no
animal profile may: unknown keys are rejected)."""


def add_parser(subparsers: Any) -> None:
    """Add ``profiles`` (and its ``show``) to the command line's subparsers."""
    parser = subparsers.add_parser(
        COMMAND, help="list the shipped animal and hardware profiles; show one as resolved (TOML)"
    )
    parser.add_argument("--json", metavar="PATH", help="write the list as JSON to PATH, or - for stdout")
    sub = parser.add_subparsers(dest="profiles_command", parser_class=OneLineParser)
    show = sub.add_parser(SHOW, help="print a profile as resolved, every default filled in, as TOML")
    show.add_argument("profile", metavar="NAME|PATH", help="a shipped profile's name or a TOML file")
    show.add_argument(
        "--kind",
        choices=KINDS,
        help="animal or hardware (default: a file with a [drivers] table is a hardware profile; a name "
        "is looked up among both)",
    )


def run(args: argparse.Namespace) -> int:
    if args.profiles_command == SHOW:
        if args.json is not None:
            raise InputError("--json", args.json, "lists only: profiles show prints TOML")
        sys.stdout.write(show_text(args.profile, args.kind))
        return EXIT_DONE
    document = listing()
    if args.json is None:
        print(listing_text(document))
        return EXIT_DONE
    text = json.dumps(document, indent=2) + "\n"
    if args.json == "-":
        sys.stdout.write(text)
        return EXIT_DONE
    path = Path(args.json)
    if not path.resolve().parent.is_dir() or path.is_dir():
        raise InputError("--json", args.json, "cannot be written (no such directory, or a directory)")
    path.write_text(text)
    return EXIT_DONE


def listing() -> dict[str, Any]:
    """Every shipped profile, validated, with its description: the ``--json`` document."""
    from cranifsm.profiles import load_animal_profile, load_hardware_profile
    from cranifsm.release import version_keys

    animals = []
    for name, entry in shipped_profiles("animal").items():
        animal = load_animal_profile(entry.path)
        animals.append(
            {
                "name": name,
                "species": animal.species,
                "description": animal.description,
                "path": str(entry.path),
            }
        )
    hardware = []
    for name, entry in shipped_profiles("hardware").items():
        hw = load_hardware_profile(entry.path)
        hardware.append(
            {"name": name, "description": hw.name, "simulated": hw.simulated, "path": str(entry.path)}
        )
    return {**version_keys(), "animal": animals, "hardware": hardware}


def listing_text(document: dict[str, Any]) -> str:
    lines = []
    for kind in KINDS:
        lines.append(f"{kind} profiles ({OPTIONS[kind]} NAME):")
        rows = document[kind]
        width = max((len(r["name"]) for r in rows), default=0)
        for r in rows:
            simulated = " (simulated)" if r.get("simulated") else ""
            lines.append(f"  {r['name']:<{width}}  {r['description']}{simulated}")
    lines.append("Show one as TOML, every default filled in: cranifsm profiles show NAME")
    return "\n".join(lines)


def kind_of(profile: str) -> Kind:
    """The kind of a ``profiles show`` argument without ``--kind``: a file's by its ``[drivers]``
    table, a name's by which shipped profiles hold it. Raises ``InputError`` for neither."""
    path = Path(profile)
    if path.is_file():
        from drivers.world import read_toml  # the loaders' reader: the same one-line syntax errors

        try:
            data = read_toml(path)
        except Exception as exc:  # DriverConfigError: file, key, reason
            raise InputError(str(path), "(file)", str(exc)) from None
        return "hardware" if HARDWARE_TABLE in data else "animal"
    names: dict[Kind, list[str]] = {kind: list(shipped_profiles(kind)) for kind in KINDS}
    for kind in KINDS:
        if profile in names[kind]:
            return kind
    known = "; ".join(f"{kind}: {', '.join(names[kind]) or 'none'}" for kind in KINDS)
    raise InputError(
        f"{COMMAND} {SHOW}", profile, f"no such file, and no shipped profile of that name ({known})"
    )


def resolved(profile: AnimalProfile | HardwareProfile) -> dict[str, Any]:
    """The profile's values with every default filled in, as JSON values. An animal profile's
    ``[controller.<name>]`` sections are raw tables that each controller validates itself; they are
    written as that controller's validated settings, its defaults included."""
    from cranifsm.control import registry
    from cranifsm.profiles import AnimalProfile

    data: dict[str, Any] = profile.model_dump(mode="json")
    if isinstance(profile, AnimalProfile):
        for name in registry.CONTROLLERS:
            section = getattr(profile.controller, name)
            try:
                settings = registry.validate_settings(name, section)
            except registry.ControllerUnavailableError:
                continue  # not built into this version: its section stays as written
            except registry.ControllerConfigError as exc:
                raise InputError(f"{COMMAND} {SHOW}", f"controller.{name}.{exc.key}", exc.reason) from None
            data["controller"][name] = settings.model_dump(mode="json")
    return data


def show_text(profile: str, kind: Kind | None = None) -> str:
    """``profiles show``: the profile's resolved values as TOML, headed by where they came from."""
    from cranifsm.profiles import load_animal_profile, load_hardware_profile
    from cranifsm.toml_text import dumps

    kind = kind or kind_of(profile)
    path = resolve_profile(profile, kind)
    model = load_animal_profile(path) if kind == "animal" else load_hardware_profile(path)
    comments = (
        f"cranifsm {__version__} profiles show {profile}: the {kind} profile {path}",
        f"as resolved, every default filled in. Save it, edit it and pass the file to {OPTIONS[kind]}.",
    )
    return dumps(resolved(model), comments)
