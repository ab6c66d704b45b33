"""A run's request and its validation: every input checked before anything starts (bad input is one
line, exit 2, nothing opened)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cranifsm.control import registry as controllers
from cranifsm.errors import InputError
from cranifsm.extras import check_families
from cranifsm.procedure import ProcedureConfig
from cranifsm.profiles import AnimalProfile, HardwareProfile, load_animal_profile, load_hardware_profile
from cranifsm.shipped import default_hardware
from drivers.errors import DriverConfigError
from drivers.world import Scenario, SkullSpec, load_scenario

REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_HARDWARE = default_hardware()
"""The shipped simulated hardware profile (package data, ``cranifsm.shipped``)."""

MAX_SEED = 2**63 - 1
"""The largest ``--seed``: the recording stores the seed as a signed 64-bit integer (a larger one made
``--record`` fail with exit 1), and JSON and TOML readers keep integers exact up to here."""


@dataclass(frozen=True)
class RunRequest:
    profile_path: Path
    vref_mm_s: float
    controller: str = controllers.DEFAULT_CONTROLLER
    scenario_path: Path | None = None
    seed: int = 0
    hardware_path: Path = DEFAULT_HARDWARE
    realtime: bool = False
    scenario: Scenario | None = None
    """An in-memory scenario (campaigns, tuning); it takes the place of ``scenario_path``."""


@dataclass
class PreparedRun:
    request: RunRequest
    profile: AnimalProfile
    hardware: HardwareProfile
    scenario: Scenario
    skull: SkullSpec
    config: ProcedureConfig
    controller_settings: Any


def prepare(request: RunRequest) -> PreparedRun:
    """Validate every input. Raises ``InputError`` (one line) and starts nothing."""
    if request.controller not in controllers.CONTROLLERS:
        known = ", ".join(controllers.CONTROLLERS)
        raise InputError("--controller", request.controller, f"unknown controller; choose from {known}")
    if not math.isfinite(request.vref_mm_s) or request.vref_mm_s <= 0.0:
        raise InputError("--vref", str(request.vref_mm_s), "must be a positive feed velocity in mm/s")
    if not 0 <= request.seed <= MAX_SEED:
        raise InputError("--seed", str(request.seed), f"must be a non-negative integer up to {MAX_SEED}")
    profile = load_animal_profile(request.profile_path)
    hardware = load_hardware_profile(request.hardware_path)
    check_families(hardware.drivers, request.hardware_path)
    try:
        profile.forces.feed_desired_for(request.vref_mm_s)
    except ValueError as exc:
        raise InputError(str(request.profile_path), "forces.feed_desired_n", str(exc)) from None
    if request.vref_mm_s > profile.limits.feed_velocity_limit_mm_s:
        raise InputError(
            "--vref",
            str(request.vref_mm_s),
            f"exceeds the feed-velocity limit {profile.limits.feed_velocity_limit_mm_s} mm/s",
        )
    scenario = request.scenario or Scenario()
    if request.scenario is None and request.scenario_path is not None:
        try:
            scenario = load_scenario(request.scenario_path)
        except DriverConfigError as exc:
            raise InputError(exc.source, exc.key, exc.reason) from None
    if request.scenario_path is not None and not hardware.simulated:
        raise InputError(
            "--scenario", str(request.scenario_path), "scenarios apply to simulated hardware only"
        )
    check_clock(hardware, request.hardware_path, request.realtime)
    try:
        skull = profile.skull.world_skull().merged(scenario.skull)
        skull = SkullSpec.model_validate(skull.model_dump())
    except ValueError as exc:
        raise InputError(str(request.scenario_path), "skull", str(exc).splitlines()[0]) from None
    config = ProcedureConfig(
        profile=profile,
        vref_mm_s=request.vref_mm_s,
        path_mm=skull.path_mm,
        sensor_resolution_n=hardware.channels.ft_resolution_n,
    )
    section = getattr(profile.controller, request.controller)
    try:
        settings = controllers.validate_settings(request.controller, section)
    except controllers.ControllerUnavailableError as exc:
        raise InputError("--controller", request.controller, str(exc)) from None
    except controllers.ControllerConfigError as exc:
        raise InputError(
            str(request.profile_path), f"controller.{request.controller}.{exc.key}", exc.reason
        ) from None
    threshold = getattr(settings, "feed_force_threshold_n", None)
    if threshold is not None and threshold > profile.limits.feed_force_limit_n:
        raise InputError(
            str(request.profile_path),
            f"controller.{request.controller}.feed_force_threshold_n",
            f"{threshold} N is above limits.feed_force_limit_n ({profile.limits.feed_force_limit_n} N)",
        )
    check_start_ramp(settings, config, hardware, request)
    check_gap_limit(profile, hardware, request.profile_path)
    check_sensor_latency(profile, hardware, request.hardware_path)
    return PreparedRun(request, profile, hardware, scenario, skull, config, settings)


def check_start_ramp(
    settings: Any, config: ProcedureConfig, hardware: HardwareProfile, request: RunRequest
) -> None:
    """A controller that derives its feed set-point's start ramp (the hybrid's MFAC) must get a finite
    one: a ρ at the very bottom of (0, 1] makes the integral rate underflow to 0, no ramp at all.
    Raises ``InputError`` naming the profile's ``controller.<name>.mfac_rho``."""
    start_ramp = getattr(settings, "start_ramp", None)
    if start_ramp is None:
        return
    try:
        start_ramp(config.setpoints, 1.0 / hardware.loop.rate_hz)
    except ValueError as exc:
        raise InputError(
            str(request.profile_path), f"controller.{request.controller}.mfac_rho", f"no start ramp: {exc}"
        ) from None


def check_gap_limit(profile: AnimalProfile, hardware: HardwareProfile, profile_path: Path) -> None:
    """The overrun policy's gap limit (``AnimalProfile.loop_gap_limit_s``) must be longer than the
    hardware's loop period: otherwise every tick is a ``loop_overrun``. It is ``limits.loop_gap_limit_ms``
    when set, else derived from the highest feed set-point; raises ``InputError`` naming that key."""
    gap_s, period_s = profile.loop_gap_limit_s(), 1.0 / hardware.loop.rate_hz
    if gap_s <= period_s:
        key = (
            "forces.feed_desired_n"
            if profile.limits.loop_gap_limit_ms is None
            else "limits.loop_gap_limit_ms"
        )
        raise InputError(
            str(profile_path),
            key,
            f"the gap limit {gap_s * 1000:.2f} ms is not longer than the hardware's loop period "
            f"{period_s * 1000:.2f} ms (every tick would be loop_overrun)",
        )


def check_sensor_latency(profile: AnimalProfile, hardware: HardwareProfile, hardware_path: Path) -> None:
    """The F/T sensor's stated latency must leave room for a staleness bound (``safety.stale``): the
    bound is gap limit − latency − loop period, and it must hold at least one sample period. The
    sensor's rate is only known once its device is open (``pipeline.safety_monitor`` checks the whole
    bound then), but a latency that leaves no positive room is refused here, before anything opens,
    whatever the rate. Raises ``InputError`` naming the hardware profile's ``channels.ft_latency_s``."""
    gap_s, period_s = profile.loop_gap_limit_s(), 1.0 / hardware.loop.rate_hz
    latency_s = hardware.channels.ft_latency_s
    room_s = gap_s - latency_s - period_s
    if room_s <= 0.0:
        raise InputError(
            str(hardware_path),
            "channels.ft_latency_s",
            f"{latency_s * 1000:.1f} ms leaves no staleness bound: the animal profile's gap limit "
            f"{gap_s * 1000:.1f} ms less it and the loop period {period_s * 1000:.1f} ms is "
            f"{room_s * 1000:.1f} ms (safety.stale)",
        )


def check_clock(hardware: HardwareProfile, hardware_path: Path, realtime: bool) -> None:
    """Real devices run on the wall clock only. Raises ``InputError`` for a hardware profile without a
    simulated world unless ``realtime``."""
    if not hardware.simulated and not realtime:
        # The simulated clock ticks as fast as the CPU: real drivers would get commands far faster than
        # their loop rate, and the watchdog's simulated-time timeout would not match the wall clock.
        raise InputError(
            "--hardware",
            str(hardware_path),
            "a hardware profile without a simulated world runs only with --realtime "
            "(the fast clock, --no-realtime, is for simulated hardware only)",
        )
