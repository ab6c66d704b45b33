"""``CiA402Family``: the CANopen cutter box as a driver family (entry point ``cia402``).

It provides the ``cutter`` role only; the other roles come from other families. Its options are the
hardware profile's ``[cutter]`` section (``drivers.cia402.options``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from drivers.cia402.options import OPTIONS_SOURCE, parse_options
from drivers.errors import DriverConfigError
from drivers.interfaces import Driver
from drivers.registry import DriverFamily, Role
from drivers.world import SimulatedWorld


class CiA402Family(DriverFamily):
    """The cutter role as a CiA 402 profile-velocity drive over CANopen."""

    roles: ClassVar[frozenset[str]] = frozenset({"cutter"})

    def open(self, role: Role, options: Mapping[str, Any]) -> Driver | SimulatedWorld:
        if role != "cutter":
            raise DriverConfigError(OPTIONS_SOURCE, role, "the cia402 family provides only the cutter role")
        parsed = parse_options(options)
        from drivers.cia402.driver import CiA402CutterBox  # canopen is imported only when a profile asks

        return CiA402CutterBox(parsed)
