"""Cost of one control tick on the simulated hardware: measured and printed, never asserted (timings
depend on the machine and on what else runs on it). Each variant runs in chunks; the best chunk is
the machine's cost, the median shows the noise. Run with ``-s`` to see the numbers."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

import numpy as np
import pytest
from simrig import QUIET_CUTTING, make_rig, scenario

from drivers.types import ArmCommand, CutterCommand
from drivers.world import SkullSpec

CHUNKS = 5
TICKS_PER_CHUNK = 4000


def per_tick_us(body: Callable[[], None]) -> tuple[float, float]:
    """(best, median) µs per call of ``body`` over ``CHUNKS`` chunks."""
    chunks = []
    for _ in range(CHUNKS):
        t0 = time.perf_counter()
        for _ in range(TICKS_PER_CHUNK):
            body()
        chunks.append((time.perf_counter() - t0) / TICKS_PER_CHUNK * 1e6)
    return min(chunks), statistics.median(chunks)


def test_tick_cost(capsys: pytest.CaptureFixture[str]) -> None:
    # 3 × 20000 ticks at 200 Hz feed 6 mm at 0.02 mm/s: a 20 mm path keeps the cutter in the bone.
    skull = SkullSpec(path_mm=20, thickness_mm=[(0, 5.5), (20, 7.0)], surface_mm=[(0, 0), (20, 0.5)])
    rig = make_rig(skull=skull, scenario=scenario(cutting=QUIET_CUTTING), start_s_mm=0.3)
    world = rig.world
    world.enter_phase("engagement", 0.0)

    # Get the cutter engaged, at speed and feeding, then replay the mover's last command (the
    # benchmark must not time the test's own resolved-rate mover).
    def tick(t: float) -> None:
        rig.spin()
        rig.move(0.3 + (0.02 * (t - 1.0) if t > 1.0 else 0.0), 0.5, v_s_mm_s=0.02 if t > 1.0 else 0.0)

    rig.run(2.0, tick)
    assert world.truth().sheath_engaged and world.truth().feed_force_n < 0.0
    arm_command = ArmCommand(np.array(world.arm.command_rad_s))
    cutter_command = CutterCommand(enabled=True, spindle_speed_rpm=60_000.0)
    dt_s = rig.dt_s
    arm, sensor, cutter, console = rig.arm, rig.sensor, rig.cutter, rig.console

    def step_only() -> None:
        arm.command_velocity(arm_command)
        world.step(dt_s)

    def with_reads() -> None:
        sensor.read()
        arm.read_state()
        cutter.read_status()
        console.read()
        arm.command_velocity(arm_command)
        world.step(dt_s)

    def full_tick() -> None:
        with_reads()
        cutter.command(cutter_command)
        world.software_faults()
        world.truth()

    results = {
        name: per_tick_us(body)
        for name, body in (("step", step_only), ("reads", with_reads), ("full", full_tick))
    }
    assert world.truth().sheath_engaged  # still cutting at the end: the timed path was the busy one
    with capsys.disabled():
        print(
            "\nsim tick cost, µs per tick (best / median of {} × {} ticks): "
            "world step + arm command {:.1f} / {:.1f}; + one read of every device {:.1f} / {:.1f}; "
            "+ cutter command, software_faults() and truth() {:.1f} / {:.1f}".format(
                CHUNKS, TICKS_PER_CHUNK, *results["step"], *results["reads"], *results["full"]
            )
        )
