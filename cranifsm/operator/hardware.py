"""Open a hardware profile's drivers outside a run, and read every device once.

``open_run_hardware`` opens exactly what ``cranifsm.runtime.execute.execute`` opens for a prepared run
(the same driver session, and for simulated hardware the same world: skull, scenario, seed); ``open_devices``
does it from file paths for the scripts that run no procedure (tare check, self-test). The caller
closes the result (``Hardware.close()``), after ``arm.hold()`` and ``cutter.stop()``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, runtime_checkable

from cranifsm.errors import InputError
from cranifsm.operator.checks import Check
from cranifsm.profiles import HardwareProfile, load_animal_profile, load_hardware_profile
from cranifsm.runtime.devices import close_devices, open_devices
from cranifsm.runtime.request import DEFAULT_HARDWARE, PreparedRun, check_clock
from cranifsm.shipped import shipped_path
from cranifsm.vocabulary import State
from drivers.errors import DriverConfigError, DriverError
from drivers.registry import Hardware
from drivers.world import Scenario, SkullSpec, load_scenario

DEFAULT_PROFILE = shipped_path("dog", "animal")
"""The animal profile whose default skull a simulated world gets when no procedure is planned."""


@runtime_checkable
class SoftwareButtons(Protocol):
    """A console whose confirm and abort buttons software can press too (the simulated console does).
    A press is latched until the console's next ``read``, exactly like a press of the real button; the
    methods are safe to call from any thread."""

    def press_confirm(self) -> None: ...

    def press_abort(self) -> None: ...


def open_for(hw_profile: HardwareProfile, skull: SkullSpec, scenario: Scenario, seed: int) -> Hardware:
    """Open every role of ``hw_profile`` as ``execute`` does (``cranifsm.runtime.devices.open_devices``), the
    simulated world, if any, in phase ``idle``. Raises ``DriverError`` subclasses when a device cannot
    be reached (``DriverConfigError`` on bad options)."""
    hardware = open_devices(hw_profile, skull, scenario, seed)
    if hardware.world is not None:
        hardware.world.enter_phase(State.IDLE, 0.0)
    return hardware


def open_run_hardware(prepared: PreparedRun) -> Hardware:
    """The hardware of a prepared run, opened as ``execute`` opens it (used for the pre-run check)."""
    return open_for(prepared.hardware, prepared.skull, prepared.scenario, prepared.request.seed)


@dataclass(frozen=True)
class DeviceRequest:
    """What the no-procedure scripts open: a hardware profile, and for simulated hardware the animal
    profile whose default skull the world gets, an optional scenario and the seed."""

    hardware_path: Path = DEFAULT_HARDWARE
    profile_path: Path = DEFAULT_PROFILE
    scenario_path: Path | None = None
    seed: int = 0
    realtime: bool = True


def load_devices(request: DeviceRequest) -> tuple[HardwareProfile, SkullSpec, Scenario]:
    """Validate a ``DeviceRequest``. Raises ``InputError`` (one line); opens nothing."""
    if request.seed < 0:
        raise InputError("--seed", str(request.seed), "must be a non-negative integer")
    hw_profile = load_hardware_profile(request.hardware_path)
    check_clock(hw_profile, request.hardware_path, request.realtime)
    scenario = Scenario()
    if request.scenario_path is not None:
        if not hw_profile.simulated:
            raise InputError(
                "--scenario", str(request.scenario_path), "scenarios apply to simulated hardware only"
            )
        try:
            scenario = load_scenario(request.scenario_path)
        except DriverConfigError as exc:
            raise InputError(exc.source, exc.key, exc.reason) from None
    profile = load_animal_profile(request.profile_path)
    try:
        skull = SkullSpec.model_validate(profile.skull.world_skull().merged(scenario.skull).model_dump())
    except ValueError as exc:
        raise InputError(str(request.scenario_path), "skull", str(exc).splitlines()[0]) from None
    return hw_profile, skull, scenario


def read_once(hardware: Hardware) -> list[Check]:
    """Read every device once and report: ``arm``, ``force_sensor``, ``cutter``, ``console``. A device
    passes when it answers, reports no fault and (arm, sensor) gives finite values; the console must
    show the e-stop released. Nothing is commanded. Button presses latched in the console are consumed."""
    return [_check_arm(hardware), _check_sensor(hardware), _check_cutter(hardware), _check_console(hardware)]


def _check_arm(hardware: Hardware) -> Check:
    try:
        state = hardware.arm.read_state()
    except DriverError as exc:
        return Check.of("arm", False, f"no answer: {exc}")
    model = hardware.arm.model
    positions = [float(q) for q in state.positions_rad]
    if len(positions) != model.dof:
        return Check.of("arm", False, f"{len(positions)} joint positions for a {model.dof}-joint model")
    if not all(math.isfinite(q) for q in positions):
        return Check.of("arm", False, "non-finite joint position")
    if state.fault:
        return Check.of("arm", False, f"arm reports a fault (code {state.fault_code})")
    outside = [
        i + 1
        for i, (q, joint) in enumerate(zip(positions, model.joints, strict=True))
        if not joint.lower_rad <= q <= joint.upper_rad
    ]
    if outside:
        return Check.of("arm", False, f"joints {outside} outside their limits")
    speed = max(abs(float(v)) for v in state.velocities_rad_s)
    return Check.of("arm", True, f"{model.dof} joints within limits, no fault, max speed {speed:.4f} rad/s")


def _check_sensor(hardware: Hardware) -> Check:
    sensor = hardware.force_sensor
    try:
        sample = sensor.read()
    except DriverError as exc:
        return Check.of("force_sensor", False, f"no answer: {exc}")
    if sample is None:
        return Check.of("force_sensor", False, f"no sample yet (nominal {sensor.rate_hz:.0f} Hz)")
    forces = (sample.fx_n, sample.fy_n, sample.fz_n)
    if not all(math.isfinite(f) for f in (*forces, sample.tx_nm, sample.ty_nm, sample.tz_nm)):
        return Check.of("force_sensor", False, "non-finite sample")
    if sample.overrange:
        return Check.of("force_sensor", False, f"overrange (status 0x{sample.status:04x})")
    text = "  ".join(f"{axis} {f:+.2f} N" for axis, f in zip(("Fx", "Fy", "Fz"), forces, strict=True))
    return Check.of("force_sensor", True, f"{sensor.rate_hz:.0f} Hz, untared {text}")


def _check_cutter(hardware: Hardware) -> Check:
    try:
        status = hardware.cutter.read_status()
    except DriverError as exc:
        return Check.of("cutter", False, f"no answer: {exc}")
    if status.fault:
        return Check.of("cutter", False, f"drive fault (CiA 402 code 0x{status.fault_code:04x})")
    drive = "enabled" if status.enabled else "disabled"
    pedal = "held" if status.pedal_held else "released"
    return Check.of(
        "cutter", True, f"spindle {status.spindle_speed_rpm:.0f} rpm, drive {drive}, pedal {pedal}, no fault"
    )


def _check_console(hardware: Hardware) -> Check:
    try:
        state = hardware.console.read()
    except DriverError as exc:
        return Check.of("console", False, f"no answer: {exc}")
    if state.estop_pressed:
        return Check.of("console", False, "the emergency stop is pressed")
    return Check.of("console", True, "e-stop released")


def close_safely(hardware: Hardware) -> None:
    """Hold the arm, stop the spindle, close every driver (the emergency paths first, as on any exit):
    ``runtime.devices.close_devices``, as a run closes its hardware."""
    close_devices(hardware)
