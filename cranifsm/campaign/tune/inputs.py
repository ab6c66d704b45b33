"""What a tuning run is given, checked before anything starts: the tuning seeds (never the evaluation
seeds), the profiles, and the values that ship (trial 0)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from cranifsm.campaign.seeds import EVALUATION_FIRST_SEED
from cranifsm.campaign.tune.space import Parameters, search_space
from cranifsm.control import registry
from cranifsm.errors import InputError
from cranifsm.profiles import load_animal_profile
from cranifsm.shipped import shipped_path

TUNING_SPECIES = ("dog", "goat")
TUNING_VREFS_MM_S = (0.1, 0.2)


def check_tuning_seeds(first_seed: int, seeds: int) -> None:
    """Tuning seeds are ``first_seed`` … ``first_seed + seeds − 1``, all ≥ 0 and below the evaluation
    seeds. Raises ``InputError`` naming the option."""
    if seeds < 1:
        raise InputError("--seeds", str(seeds), "must be at least 1")
    if first_seed < 0:
        raise InputError("--first-seed", str(first_seed), "must be at least 0")
    last = first_seed + seeds - 1
    if last >= EVALUATION_FIRST_SEED:
        option, value = ("--first-seed", str(first_seed))
        if first_seed < EVALUATION_FIRST_SEED:
            option, value = ("--seeds", str(seeds))
        raise InputError(
            option,
            value,
            f"tuning seeds {first_seed}..{last} reach the evaluation seeds (from {EVALUATION_FIRST_SEED});"
            f" tuning must use seeds below {EVALUATION_FIRST_SEED} (lower --first-seed or --seeds)",
        )


def tuning_profiles(species: Sequence[str]) -> dict[str, Path]:
    """The shipped animal profile of each species (``cranifsm.shipped``), validated."""
    profiles = {}
    for name in species:
        path = shipped_path(name, "animal", "--species")
        load_animal_profile(path)
        profiles[name] = path
    return profiles


def profile_section(controller: str, path: Path) -> dict[str, Any]:
    return dict(getattr(load_animal_profile(path).controller, controller))


def current_values(controller: str, profiles: Mapping[str, Path]) -> Parameters:
    """The values that ship for the space's parameters: each profile's ``[controller.<name>]`` over the
    settings model's defaults. They must agree between the profiles (one block is tuned for all)."""
    space = search_space(controller)
    values: Parameters | None = None
    first = ""
    for species, path in profiles.items():
        try:
            settings = registry.validate_settings(controller, profile_section(controller, path))
        except registry.ControllerConfigError as exc:
            raise InputError(str(path), f"controller.{controller}.{exc.key}", exc.reason) from None
        mine = {name: float(getattr(settings, name)) for name in space}
        if values is None:
            values, first = mine, species
            continue
        for name in space:
            if mine[name] != values[name]:
                raise InputError(
                    str(path),
                    f"controller.{controller}.{name}",
                    f"{mine[name]} differs from {first}'s {values[name]}; tuning searches one value "
                    "for every species",
                )
    if values is None:
        raise InputError("--species", "", "must name at least one species")
    return values
