"""Milling controllers by name (``--controller``). Each controller validates its own profile section
(``[controller.<name>]``), so adding a controller touches no other module's schema."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

from pydantic import BaseModel, ValidationError

from cranifsm.control.base import ForceSetpoints, MillingController
from drivers.world import first_error

CONTROLLERS = ("hybrid", "pid")
DEFAULT_CONTROLLER = "hybrid"


class ControllerConfigError(ValueError):
    """A controller's profile section is invalid: ``key`` is the dotted key inside the section."""

    def __init__(self, key: str, reason: str) -> None:
        self.key = key
        self.reason = reason
        super().__init__(f"{key}: {reason}")


class ControllerUnavailableError(LookupError):
    """The controller is known but not built into this version."""


# name → (module, settings class, controller class): imported only when asked for.
_SPECS: dict[str, tuple[str, str, str]] = {
    "pid": ("cranifsm.control.baseline", "PidSettings", "PidMillingController"),
    "hybrid": ("cranifsm.control.hybrid", "HybridSettings", "HybridController"),
}


def _load(name: str) -> tuple[type[BaseModel], Callable[..., MillingController]]:
    module_name, settings_name, controller_name = _SPECS[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        raise ControllerUnavailableError(f"controller {name!r} is not available in this version") from None
    return getattr(module, settings_name), getattr(module, controller_name)


def settings_class(name: str) -> type[BaseModel]:
    """The model of controller ``name``'s profile section (``[controller.<name>]``)."""
    settings_cls, _ = _load(name)
    return settings_cls


def validate_settings(name: str, section: Mapping[str, Any]) -> BaseModel:
    """The controller's settings from its profile section; raises ``ControllerConfigError``."""
    settings_cls, _ = _load(name)
    try:
        return settings_cls.model_validate(dict(section))
    except ValidationError as exc:
        key, reason = first_error(exc)
        raise ControllerConfigError(key, reason) from None


def build(name: str, settings: BaseModel, setpoints: ForceSetpoints, period_s: float) -> MillingController:
    _, controller_cls = _load(name)
    return controller_cls(settings, setpoints, period_s)
