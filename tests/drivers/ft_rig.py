"""Test helpers for the F/T sensor families: a settable force source, a simulated world to serve, polling."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TypeVar

from drivers.dh import ArmModel, DHJoint
from drivers.sim.world import SimWorld
from drivers.world import Scenario, SkullSpec, WorldSetup

T = TypeVar("T")
Wrench6 = tuple[float, float, float, float, float, float]

WAIT_S = 2.0
"""Generous: the machine is shared; a correct driver passes in milliseconds."""


class SettableSource:
    """A force source whose wrench a test sets (N, N·m)."""

    def __init__(self, wrench: Wrench6 = (1.5, -2.25, 3.0, 0.125, -0.25, 0.5)) -> None:
        self.wrench = wrench

    def __call__(self) -> Wrench6:
        return self.wrench


def wait_for(probe: Callable[[], T | None], timeout_s: float = WAIT_S, poll_s: float = 0.002) -> T:
    """Call ``probe`` until it returns something truthy; AssertionError after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = probe()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout_s} s")
        time.sleep(poll_s)


def small_world(seed: int = 3) -> SimWorld:
    """A simulated world (the sim.toml arm at home, a flat 5.5 mm skull), for its sensor's samples."""
    rows = [
        (0.0, -90.0, 0.360), (0.0, 90.0, 0.0), (0.0, 90.0, 0.420), (0.0, -90.0, 0.0),
        (0.0, -90.0, 0.400), (0.0, 90.0, 0.0), (0.0, 0.0, 0.126),
    ]  # fmt: skip
    joints = tuple(
        DHJoint(a, math.radians(alpha), d, 0.0, math.radians(-170), math.radians(170), math.radians(85))
        for a, alpha, d in rows
    )
    home = tuple(math.radians(x) for x in (0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0))
    model = ArmModel(joints, (0.0, 0.0, 0.150), home)
    skull = SkullSpec(path_mm=6, thickness_mm=[(0, 5.5), (6, 5.5)], surface_mm=[(0, 0), (6, 0)])
    setup = WorldSetup(
        skull=skull,
        scenario=Scenario(),
        entry_point_m=(0.6, 0.0, 0.15),
        feed_direction=(1.0, 0.0, 0.0),
        seed=seed,
        loop_rate_hz=200.0,
    )
    world = SimWorld(setup, model)
    world.step(0.005)
    return world
