"""``cranifsm emulate``: serve a hardware profile's devices from one simulated world, over their real
protocols, on the wall clock, until SIGINT or SIGTERM (DESIGN.md section 7, contract).

``cranifsm emulate --hardware PATH [--scenario PATH] [--seed N] [--profile NAME]`` builds the world of
the run that ``simulate`` will make with the same options (the animal profile's skull, merged with the
scenario's; ``--profile`` is an extension, default ``dog``), serves every role of the profile with the
emulator of the family it names (``drivers.emulate.registry``) at the address the role's options give,
and prints one JSON line on stdout when every endpoint listens::

    {"ready": true, "endpoints": [{"role": ..., "protocol": ..., "address": ...}, ...], "scheduling": ...}

(``scheduling``, an extension: the emulator's threads play devices and run at SCHED_FIFO 40 where the
OS permits it, ``drivers.emulate.server.DEVICE_PRIORITY``; the key says what was applied.)

On SIGINT or SIGTERM it stops (exit 0) after one more line (an extension): ``{"stopped": true,
"steps": N, ...}`` with the world's steps and each emulator's counters. Bad input (a profile, a family
with no emulator, an option its emulator refuses): one line on stderr, exit 2, nothing served.
"""

from __future__ import annotations

import argparse
import json
import signal
import threading
from pathlib import Path
from typing import Any

from cranifsm.errors import InputError
from cranifsm.exits import EXIT_DONE

NAME = "emulate"
DEFAULT_ANIMAL = "dog"
STOP_POLL_S = 0.2


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    em = sub.add_parser(
        NAME, help="serve a hardware profile's devices from one simulated world over their real protocols"
    )
    em.add_argument(
        "--hardware", required=True, type=Path, help="hardware profile: a shipped one's name or a TOML file"
    )
    em.add_argument("--scenario", type=Path, help="scenario file (TOML) overriding the world")
    em.add_argument("--seed", type=int, default=0, help="random seed of the world (default 0)")
    em.add_argument(
        "--profile",
        type=Path,
        default=None,
        help=f"animal profile whose default skull the world gets (default: {DEFAULT_ANIMAL})",
    )


def _world_setup(args: argparse.Namespace) -> tuple[Path, Any, Any]:
    """The hardware profile's path, the profile and the world's setup. Raises ``InputError``."""
    from cranifsm.profiles import load_animal_profile, load_hardware_profile
    from cranifsm.runtime.request import MAX_SEED
    from cranifsm.shipped import resolve_profile
    from drivers.errors import DriverConfigError
    from drivers.world import Scenario, SkullSpec, WorldSetup, load_scenario

    if not 0 <= args.seed <= MAX_SEED:
        raise InputError("--seed", str(args.seed), f"must be a non-negative integer up to {MAX_SEED}")
    hardware_path = resolve_profile(args.hardware, "hardware")
    hardware = load_hardware_profile(hardware_path)
    animal = load_animal_profile(resolve_profile(args.profile or DEFAULT_ANIMAL, "animal"))
    scenario = Scenario()
    if args.scenario is not None:
        try:
            scenario = load_scenario(args.scenario)
        except DriverConfigError as exc:
            raise InputError(exc.source, exc.key, exc.reason) from None
    try:
        skull = SkullSpec.model_validate(animal.skull.world_skull().merged(scenario.skull).model_dump())
    except ValueError as exc:
        raise InputError(str(args.scenario), "skull", str(exc).splitlines()[0]) from None
    setup = WorldSetup(
        skull=skull,
        scenario=scenario,
        entry_point_m=hardware.setup.entry_point_m,
        feed_direction=hardware.setup.feed_direction,
        seed=args.seed,
        loop_rate_hz=hardware.loop.rate_hz,
        mount=hardware.mount.sensor_mount(),
    )
    return hardware_path, hardware, setup


def serve(args: argparse.Namespace) -> Any:
    """The started ``EmulatedHardware`` of ``args``. Raises ``InputError`` for bad input."""
    from drivers.emulate.registry import check_emulator, load_server, raise_priority
    from drivers.errors import DriverConfigError, DriverNotFoundError
    from drivers.types import Role

    hardware_path, hardware, setup = _world_setup(args)
    for role, family in hardware.drivers.items():
        try:
            check_emulator(family)
        except DriverNotFoundError as exc:
            raise InputError(str(hardware_path), f"drivers.{role}", str(exc)) from None
    roles = {Role(role): (name, hardware.role_options(role)) for role, name in hardware.drivers.items()}
    args.scheduling = raise_priority()  # before any thread starts: they inherit it
    try:
        emulated = load_server()(setup, hardware.arm.model(), roles)
    except DriverConfigError as exc:
        raise InputError(str(hardware_path), exc.key, exc.reason) from None
    except DriverNotFoundError as exc:  # an emulator whose package is missing (its extra)
        raise InputError(str(hardware_path), "drivers", str(exc)) from None
    return emulated.start()


def run(args: argparse.Namespace) -> int:
    done = threading.Event()
    previous = {s: signal.signal(s, lambda *_: done.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        emulated = serve(args)
        try:
            ready = {
                "ready": True,
                "endpoints": [e.as_dict() for e in emulated.endpoints],
                "scheduling": args.scheduling,
            }
            print(json.dumps(ready), flush=True)
            while not done.wait(STOP_POLL_S):
                pass
        finally:
            emulated.close()
        print(json.dumps({"stopped": True, **emulated.counters()}), flush=True)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return EXIT_DONE
