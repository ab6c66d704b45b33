"""Build and run one procedure: validate every input first (nothing starts on bad input), then open
the hardware, wire the tick pipeline and run it to its end."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cranifsm.clock import Clock, SimClock, WallClock
from cranifsm.control import registry as controllers
from cranifsm.errors import InputError
from cranifsm.kinematics import ResolvedRateController, diagonal_gain_1_s
from cranifsm.logs import logger
from cranifsm.loop import ControlLoop, InjectableController, LoopOptions
from cranifsm.motion import Motion
from cranifsm.path_frame import PathFrame
from cranifsm.procedure import Procedure, ProcedureConfig
from cranifsm.profiles import AnimalProfile, HardwareProfile, load_animal_profile, load_hardware_profile
from cranifsm.record import RunRecord
from cranifsm.sensing import ForceTare, Sensing
from cranifsm.stages import StageTimer
from cranifsm.summary import summarize
from cranifsm.tick import TickInputs
from drivers.errors import DriverConfigError
from drivers.registry import DriverSession, Hardware, Role, open_hardware
from drivers.world import Scenario, SkullSpec, WorldSetup, load_scenario
from safety.gate import CommandGate
from safety.monitor import MonitorConfig, SafetyMonitor
from safety.plausibility import ChannelAccuracy
from safety.watchdog import Watchdog

if TYPE_CHECKING:
    from cranifsm.recording.writer import Recorder

REALTIME_WATCHDOG_PERIODS = 20
"""Under the wall clock the watchdog fires after this many periods without a tick (100 ms at 200 Hz)."""

REPO_ROOT = Path(__file__).resolve().parents[1]
DEFAULT_HARDWARE = REPO_ROOT / "profiles" / "hardware" / "sim.toml"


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


@dataclass
class RunResult:
    summary: dict[str, Any]
    record: RunRecord
    procedure: Procedure
    overruns: int = 0
    extras: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    """Wall time from the start of ``execute`` to the summary, s."""


def prepare(request: RunRequest) -> PreparedRun:
    """Validate every input. Raises ``InputError`` (one line) and starts nothing."""
    if request.controller not in controllers.CONTROLLERS:
        known = ", ".join(controllers.CONTROLLERS)
        raise InputError("--controller", request.controller, f"unknown controller; choose from {known}")
    if not math.isfinite(request.vref_mm_s) or request.vref_mm_s <= 0.0:
        raise InputError("--vref", str(request.vref_mm_s), "must be a positive feed velocity in mm/s")
    if request.seed < 0:
        raise InputError("--seed", str(request.seed), "must be a non-negative integer")
    profile = load_animal_profile(request.profile_path)
    hardware = load_hardware_profile(request.hardware_path)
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
    config = ProcedureConfig(profile=profile, vref_mm_s=request.vref_mm_s, path_mm=skull.path_mm)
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
    return PreparedRun(request, profile, hardware, scenario, skull, config, settings)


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


TickHook = Callable[[TickInputs, Procedure, Hardware], None]


def execute(
    prepared: PreparedRun,
    *,
    options: LoopOptions | None = None,
    on_tick: TickHook | None = None,
    stage_timer: StageTimer | None = None,
    tick_starts_s: list[float] | None = None,
    record_path: Path | None = None,
) -> RunResult:
    """Open the hardware, run the procedure to its end, close the hardware, and summarize.

    ``options`` default to an unattended run (start at once, end 1 s after a fault). ``on_tick`` is
    called every tick after the safety monitor, with the tick's inputs, the procedure and the opened
    hardware: an operator's hook (scripts press the console's buttons from it, tests too).
    ``stage_timer`` (the benchmark's) times every stage of every tick; ``tick_starts_s``, given a list,
    collects the wall time each tick starts at under ``--realtime`` (the benchmark's jitter).
    ``record_path``: also write the run's recording there (``cranifsm.recording``: every tick, the
    event log, the profile and scenario), created before the hardware opens and finished even when
    the run raises, with the error in its end message. ``RunResult.wall_s``: wall time from the start
    of this call to the summary.
    """
    started = time.perf_counter()
    recorder: Recorder | None = None
    if record_path is not None:
        from cranifsm.recording.run_info import run_metadata, run_start
        from cranifsm.recording.writer import Recorder

        period_s = 1.0 / prepared.hardware.loop.rate_hz
        recorder = Recorder(record_path, period_s)
        recorder.start(
            run_start(prepared, period_s, prepared.hardware.arm.model().dof), run_metadata(prepared)
        )
    try:
        result = _execute(prepared, options, on_tick, stage_timer, tick_starts_s, recorder, started)
    except BaseException as exc:
        if recorder is not None:
            recorder.finish(
                {
                    "final_state": None,
                    "ticks": recorder.ticks,
                    "overruns": None,
                    "wall_s": time.perf_counter() - started,
                    "error": f"{type(exc).__name__}: {exc}",
                }
            )
        raise
    if recorder is not None:
        t_s = result.record.columns["t_s"]
        recorder.finish(
            {
                "t_s": t_s[-1] if t_s else 0.0,
                "final_state": result.procedure.state,
                "ticks": len(t_s),
                "overruns": result.overruns,
                "wall_s": result.wall_s,
                "error": None,
            }
        )
    return result


def open_devices(hw_profile: HardwareProfile, skull: SkullSpec, scenario: Scenario, seed: int) -> Hardware:
    """Open every role of ``hw_profile``; a simulated world gets ``skull``, ``scenario`` and ``seed``.
    Raises ``DriverError`` subclasses when a device cannot be reached (``DriverConfigError`` on bad
    options)."""
    model = hw_profile.arm.model()
    rate_hz = hw_profile.loop.rate_hz
    world_setup = None
    if hw_profile.simulated:
        world_setup = WorldSetup(
            skull=skull,
            scenario=scenario,
            entry_point_m=hw_profile.setup.entry_point_m,
            feed_direction=hw_profile.setup.feed_direction,
            seed=seed,
            loop_rate_hz=rate_hz,
        )
    session = DriverSession(arm_model=model, loop_rate_hz=rate_hz, world=world_setup, seed=seed)
    roles: dict[Role, tuple[str, Any]] = {
        role: (name, hw_profile.role_options(role)) for role, name in hw_profile.drivers.items()
    }
    return open_hardware(roles, session)


def _execute(
    prepared: PreparedRun,
    options: LoopOptions | None,
    on_tick: TickHook | None,
    stage_timer: StageTimer | None,
    tick_starts_s: list[float] | None,
    recorder: Recorder | None,
    started: float,
) -> RunResult:
    """``execute`` between opening its recording and finishing it; ``started``: its perf_counter."""
    req = prepared.request
    hw_profile = prepared.hardware
    model = hw_profile.arm.model()
    rate_hz = hw_profile.loop.rate_hz
    period_s = 1.0 / rate_hz
    setup = hw_profile.setup
    hardware = open_devices(hw_profile, prepared.skull, prepared.scenario, req.seed)
    log = logger("cranifsm.procedure")
    record = RunRecord()
    world = hardware.world

    procedure: Procedure | None = None

    def emit(event: str, t_s: float, values: dict[str, Any]) -> None:
        record.add_event(event, t_s, values)
        log.info(event, t_s=round(t_s, 3), **values)
        if recorder is not None:
            recorder.event(t_s, event, procedure.state if procedure is not None else "idle", values)
        if event == "state_entered" and world is not None:
            world.enter_phase(values["state"], t_s)

    try:
        frame = PathFrame(setup.entry_point_m, setup.feed_direction)
        limits = prepared.profile.limits
        rr_gains = prepared.profile.controller.resolved_rate
        resolved_rate = ResolvedRateController(
            model,
            diagonal_gain_1_s(rr_gains.position_gain_per_s, rr_gains.orientation_gain_per_s),
            max_velocity_rad_s=np.minimum(model.max_velocity_rad_s, limits.joint_velocity_limit_rad_s),
        )
        tare = ForceTare()
        controller = InjectableController(
            controllers.build(
                req.controller, prepared.controller_settings, prepared.config.setpoints, period_s
            )
        )
        procedure = Procedure(prepared.config, controller, Motion(frame, resolved_rate), tare, period_s, emit)
        monitor = SafetyMonitor(
            MonitorConfig(
                feed_force_limit_n=limits.feed_force_limit_n,
                vertical_force_limit_n=limits.vertical_force_limit_n,
                sensor_period_s=1.0 / hardware.force_sensor.rate_hz,
                loop_period_s=period_s,
                spindle_at_speed_fraction=prepared.profile.engagement.at_speed_fraction,
                vertical_travel_limit_mm=limits.vertical_travel_limit_mm,
                vertical_descent_limit_mm=limits.vertical_descent_limit_mm,
                arm_time_constant_s=hw_profile.arm.time_constant_s,
                channel_accuracy=ChannelAccuracy(
                    sample_period_s=1.0 / hardware.force_sensor.rate_hz,
                    ft_latency_s=1.0 / hardware.force_sensor.rate_hz,
                ),
                surface_rise_mm=max(0.0, prepared.profile.skull.surface_range_mm[1]),
            )
        )
        gate = CommandGate(
            joint_velocity_limit_rad_s=limits.joint_velocity_limit_rad_s,
            feed_velocity_limit_mm_s=limits.feed_velocity_limit_mm_s,
            feed_force_limit_n=limits.feed_force_limit_n,
        )
        clock: Clock = SimClock(period_s)
        if req.realtime:
            clock = WallClock(period_s)
            clock.tick_starts_s = tick_starts_s
        if world is not None:
            world.enter_phase("idle", 0.0)
        options = options or LoopOptions()
        if req.realtime:
            options.watchdog_timeout_s = REALTIME_WATCHDOG_PERIODS * period_s
        watchdog = Watchdog(options.watchdog_timeout_s, (hardware.arm.hold, hardware.cutter.stop))
        sensing = Sensing(hardware, model, frame, tare)
        loop = ControlLoop(
            hardware,
            sensing,
            monitor,
            procedure,
            controller,
            gate,
            record,
            clock,
            options,
            watchdog=watchdog,
            on_tick=(lambda inputs, proc: on_tick(inputs, proc, hardware)) if on_tick is not None else None,
            emit=emit,
            recorder=recorder,
        )
        loop.stage_timer = stage_timer
        loop.run()  # starts and stops the watchdog
    finally:
        hardware.arm.hold()
        hardware.cutter.stop()
        hardware.close()
    summary = summarize(record, procedure, prepared.config.setpoints)
    summary["overruns"] = clock.overruns
    wall_s = time.perf_counter() - started
    return RunResult(summary, record, procedure, overruns=clock.overruns, wall_s=wall_s)
