"""The one wiring of a run: ``build_pipeline`` turns a prepared run and its opened hardware into the
``ControlLoop`` that runs it. ``execute``, the operator scripts (through ``execute``), the benchmark
and the tests all build their loop here, so a limit wired into the monitor or the gate reaches every
one of them.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cranifsm.control import registry as controllers
from cranifsm.control.base import MillingController, use_position_gain, use_sensor_latency
from cranifsm.control.drift import DriftObserver, DriftSettings
from cranifsm.control.guard import GuardedController
from cranifsm.errors import InputError
from cranifsm.logs import logger
from cranifsm.loop.clock import Clock, SimClock, WallClock
from cranifsm.loop.injection import InjectableController
from cranifsm.loop.loop import ControlLoop, LoopOptions, TickRecorder
from cranifsm.loop.sensing import ForceTare, Sensing
from cranifsm.loop.timing import TickTimer
from cranifsm.motion.frame import PathFrame
from cranifsm.motion.kinematics import ResolvedRateController, diagonal_gain_1_s
from cranifsm.motion.reference import Motion
from cranifsm.procedure import Procedure
from cranifsm.procedure.io import TickInputs
from cranifsm.results.table import RunRecord
from cranifsm.runtime.request import PreparedRun
from cranifsm.vocabulary import State
from drivers.registry import Hardware
from safety.gate import CommandGate
from safety.monitor import MonitorConfig, SafetyMonitor
from safety.plausibility import ChannelAccuracy
from safety.stale import StaleLimitError
from safety.watchdog import Watchdog, realtime_timeout_s

TickHook = Callable[[TickInputs, Procedure, Hardware], None]
WatchdogFactory = Callable[[float, Sequence[Callable[[], None]]], Watchdog]


@dataclass
class PipelineHooks:
    """What a caller may add to a run's pipeline; every field is optional.

    ``on_tick``: called every tick after the safety monitor with the tick's inputs, the procedure and
    the opened hardware (an operator's hook: scripts and tests press the console's buttons from it).
    ``recorder``: also write every tick and event to a recording. ``stage_timer`` (the benchmark's)
    times every stage of every tick; ``tick_starts_s``, given a list, collects the wall time each tick
    starts at under the wall clock. ``wrap_controller`` wraps the milling controller the profile names
    (tests: one that hangs); ``watchdog`` builds the watchdog from its timeout and stop actions (tests:
    one that records its kicks).
    """

    on_tick: TickHook | None = None
    recorder: TickRecorder | None = None
    stage_timer: TickTimer | None = None
    tick_starts_s: list[float] | None = None
    wrap_controller: Callable[[MillingController], MillingController] | None = None
    watchdog: WatchdogFactory | None = None


def monitor_config(prepared: PreparedRun, sensor_rate_hz: float) -> MonitorConfig:
    """The safety monitor's limits for a prepared run: the profile's (never looser than the hard
    limits: ``MonitorConfig`` refuses that) and the hardware's periods and arm lag."""
    limits = prepared.profile.limits
    return MonitorConfig(
        feed_force_limit_n=limits.feed_force_limit_n,
        vertical_force_limit_n=limits.vertical_force_limit_n,
        sensor_period_s=1.0 / sensor_rate_hz,
        loop_period_s=1.0 / prepared.hardware.loop.rate_hz,
        spindle_at_speed_fraction=prepared.profile.engagement.at_speed_fraction,
        vertical_travel_limit_mm=limits.vertical_travel_limit_mm,
        vertical_descent_limit_mm=limits.vertical_descent_limit_mm,
        arm_time_constant_s=prepared.hardware.arm.time_constant_s,
        channel_accuracy=channel_accuracy(prepared, sensor_rate_hz),
        surface_rise_mm=max(0.0, prepared.profile.skull.surface_range_mm[1]),
        loop_gap_limit_s=prepared.profile.loop_gap_limit_s(),
    )


def safety_monitor(prepared: PreparedRun, sensor_rate_hz: float) -> SafetyMonitor:
    """The run's safety monitor. A force sensor too slow for the profile's gap limit (no staleness
    bound of a sensor period fits in it, ``safety.stale``) is bad input in the hardware profile: the
    devices are open but nothing has moved."""
    try:
        return SafetyMonitor(monitor_config(prepared, sensor_rate_hz))
    except StaleLimitError as exc:
        gap_key = (
            "limits.loop_gap_limit_ms" if prepared.profile.limits.loop_gap_limit_ms is not None else None
        )
        gap = f"the animal profile's gap limit, {gap_key or 'forces.feed_desired_n'}"
        request = prepared.request
        if request.scenario_path is not None and "rate_hz" in prepared.scenario.sensor.model_fields_set:
            # The scenario's simulated sensor sets the rate (a test condition on top of the hardware).
            raise InputError(str(request.scenario_path), "sensor.rate_hz", f"{exc} ({gap})") from None
        raise InputError(str(request.hardware_path), "force_sensor", f"{exc} ({gap})") from None


def channel_accuracy(prepared: PreparedRun, sensor_rate_hz: float) -> ChannelAccuracy:
    """The force channels' stated accuracy from the hardware profile's ``[channels]`` (defaults: the
    simulated world's), at the sensor's rate."""
    c = prepared.hardware.channels
    return ChannelAccuracy(
        sample_period_s=1.0 / sensor_rate_hz,
        ft_noise_n=c.ft_noise_n,
        ft_resolution_n=c.ft_resolution_n,
        ft_drift_n_per_min=c.ft_drift_n_per_min,
        ft_latency_s=c.ft_latency_s,
        arm_noise_n=c.arm_noise_n,
        arm_bias_n=c.arm_bias_n,
        arm_latency_s=c.arm_latency_s,
    )


def stated_sensor_latency_s(prepared: PreparedRun) -> float | None:
    """The F/T sensor's latency as the hardware profile states it (``[channels] ft_latency_s`` given in
    the file), for the feed loop's design (``control.hybrid``); None when the profile leaves it to the
    default, or when the run's scenario sets the simulated sensor's latency itself (``[sensor]
    latency_ticks``: every envelope world does), so the statement does not describe the sensor."""
    if "ft_latency_s" not in prepared.hardware.channels.model_fields_set:
        return None
    if "latency_ticks" in prepared.scenario.sensor.model_fields_set:
        return None
    return prepared.hardware.channels.ft_latency_s


def drift_settings(prepared: PreparedRun, sensor_rate_hz: float) -> DriftSettings:
    """The F/T drift observer's settings (``cranifsm.control.drift``) from the hardware profile's
    ``[channels]``: one pair per tick with a new sample, so pairs come at the slower of the loop's and
    the sensor's rates."""
    c = prepared.hardware.channels
    return DriftSettings(
        pair_rate_hz=min(prepared.hardware.loop.rate_hz, sensor_rate_hz),
        arm_noise_n=c.arm_noise_n,
        ft_noise_n=c.ft_noise_n,
        ft_resolution_n=c.ft_resolution_n,
        ft_drift_n_per_min=c.ft_drift_n_per_min,
        ft_latency_s=c.ft_latency_s,
        arm_latency_s=c.arm_latency_s,
    )


def command_gate(prepared: PreparedRun) -> CommandGate:
    """The command gate with the profile's caps."""
    limits = prepared.profile.limits
    return CommandGate(
        joint_velocity_limit_rad_s=limits.joint_velocity_limit_rad_s,
        feed_velocity_limit_mm_s=limits.feed_velocity_limit_mm_s,
        feed_force_limit_n=limits.feed_force_limit_n,
        vertical_velocity_limit_mm_s=limits.vertical_velocity_limit_mm_s,
    )


def build_pipeline(
    prepared: PreparedRun,
    hardware: Hardware,
    hooks: PipelineHooks | None = None,
    options: LoopOptions | None = None,
    record: RunRecord | None = None,
) -> ControlLoop:
    """Wire one run's tick pipeline on opened ``hardware``: sensing, safety monitor, procedure with its
    controller and resolved-rate motion, command gate, clock, watchdog and the run's table. A
    simulated world enters phase ``idle``. ``options`` default to an unattended run (start at once,
    end 1 s after a fault); under ``--realtime`` the watchdog's timeout is
    ``watchdog.realtime_timeout_s`` of the profile's gap limit whatever ``options`` say. ``record``:
    the run's table to fill (a new one by default; it is ``ControlLoop.record``). The returned loop
    is run with ``ControlLoop.run``."""
    hooks = hooks or PipelineHooks()
    req = prepared.request
    hw_profile = prepared.hardware
    model = hw_profile.arm.model()
    period_s = 1.0 / hw_profile.loop.rate_hz
    setup = hw_profile.setup
    log = logger("cranifsm.procedure")
    record = record if record is not None else RunRecord()
    world = hardware.world
    recorder = hooks.recorder
    procedure: Procedure | None = None

    def emit(event: str, t_s: float, values: dict[str, Any]) -> None:
        record.add_event(event, t_s, values)
        log.info(event, t_s=round(t_s, 3), **values)
        if recorder is not None:
            recorder.event(t_s, event, procedure.state if procedure is not None else State.IDLE, values)
        if event == "state_entered" and world is not None:
            world.enter_phase(values["state"], t_s)

    frame = PathFrame(setup.entry_point_m, setup.feed_direction)
    limits = prepared.profile.limits
    rr_gains = prepared.profile.controller.resolved_rate
    resolved_rate = ResolvedRateController(
        model,
        diagonal_gain_1_s(rr_gains.position_gain_per_s, rr_gains.orientation_gain_per_s),
        max_velocity_rad_s=np.minimum(model.max_velocity_rad_s, limits.joint_velocity_limit_rad_s),
    )
    tare = ForceTare()
    milling: MillingController = controllers.build(
        req.controller, prepared.controller_settings, prepared.config.setpoints, period_s
    )
    use_position_gain(milling, rr_gains.position_gain_per_s)  # the feed loop's lag design (control.hybrid)
    use_sensor_latency(milling, stated_sensor_latency_s(prepared))
    if hooks.wrap_controller is not None:
        milling = hooks.wrap_controller(milling)
    controller = InjectableController(milling)
    # Every controller call is guarded: what it raises is ControllerError (controller_error), so any
    # other exception in the step is the core's own bug (internal_error).
    guarded = GuardedController(controller)
    procedure = Procedure(prepared.config, guarded, Motion(frame, resolved_rate), tare, period_s, emit)
    monitor = safety_monitor(prepared, hardware.force_sensor.rate_hz)
    clock: Clock = SimClock(period_s)
    options = dataclasses.replace(options) if options is not None else LoopOptions()
    if req.realtime:
        wall = WallClock(period_s, realtime=prepared.hardware.loop.realtime)
        wall.tick_starts_s = hooks.tick_starts_s
        clock = wall
        options.watchdog_timeout_s = realtime_timeout_s(prepared.profile.loop_gap_limit_s())
    if world is not None:
        world.enter_phase(State.IDLE, 0.0)
    make_watchdog: WatchdogFactory = hooks.watchdog or Watchdog
    watchdog = make_watchdog(options.watchdog_timeout_s, (hardware.arm.hold, hardware.cutter.stop))
    on_tick = hooks.on_tick
    loop = ControlLoop(
        hardware,
        Sensing(
            hardware,
            model,
            frame,
            tare,
            prepared.hardware.mount.sensor_mount(),
            DriftObserver(drift_settings(prepared, hardware.force_sensor.rate_hz)),
        ),
        monitor,
        procedure,
        controller,
        command_gate(prepared),
        record,
        clock,
        options,
        watchdog=watchdog,
        on_tick=(lambda inputs, proc: on_tick(inputs, proc, hardware)) if on_tick is not None else None,
        emit=emit,
        recorder=recorder,
    )
    loop.stage_timer = hooks.stage_timer
    return loop
