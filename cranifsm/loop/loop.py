"""The control loop: one fixed pipeline per tick (DESIGN.md section 2).

    1 read → 2 safety monitor → 3 procedure step (controllers, resolved rate) → 4 safety gate
    → 5 write → 6 record

then the clock ends the tick and a simulated world advances by the periods that passed. Loop time is
``tick × period`` on every clock, so a run on the simulated clock and one on the wall clock see the
same times.
"""

from __future__ import annotations

import gc
from collections.abc import Callable
from typing import Any

from cranifsm.control.drift import DRIFT_OFF_EVENT
from cranifsm.errors import ControllerError, CranifsmError, ProcedureError
from cranifsm.loop.clock import Clock
from cranifsm.loop.injection import InjectableController
from cranifsm.loop.monitor_inputs import build_monitor_inputs
from cranifsm.loop.options import LoopOptions as LoopOptions
from cranifsm.loop.options import TickRecorder as TickRecorder
from cranifsm.loop.options import TickSink
from cranifsm.loop.reaction import FaultReaction
from cranifsm.loop.sensing import Sensing
from cranifsm.loop.tick import TickOutcome
from cranifsm.loop.timing import TickTimer
from cranifsm.procedure import FINAL_STATES, Procedure
from cranifsm.procedure.io import Command, TickInputs
from cranifsm.vocabulary import State
from drivers.errors import DriverError
from drivers.registry import Hardware
from drivers.types import ArmCommand, CutterCommand, Role
from drivers.world import NO_SOFTWARE_FAULTS, SoftwareFaults
from safety.codes import FaultCode
from safety.gate import CommandGate, GateMode, GateResult
from safety.monitor import SafetyMonitor, Verdict
from safety.reaction import Relief
from safety.watchdog import Watchdog

YOUNG_GENERATIONS = 1
"""``gc.collect``'s argument before the run: generations 0 and 1, not the whole heap (``ControlLoop.run``)."""

VERTICAL_CAP_STATES = frozenset({State.INSERTION, State.ENGAGEMENT, State.MILLING, State.RETRACTION})
"""States in which the cutter is in the burr hole or the bone, from the start of the insertion to the
end of the retraction: the gate caps its speed along its axis (``limits.vertical_velocity_limit_mm_s``)."""

IDLE, FAULT = State.IDLE, State.FAULT
NORMAL, SAFE_RETRACTION, RELIEVE = GateMode.NORMAL, GateMode.SAFE_RETRACTION, GateMode.RELIEVE
"""Enum members the tick compares with, as module constants: an enum class's attribute costs about
three times a global's (measured here, 205 against 66 ns)."""


class RunTimeoutError(CranifsmError):
    """The procedure neither finished nor faulted within the run's time limit."""


class ControlLoop:
    def __init__(
        self,
        hardware: Hardware,
        sensing: Sensing,
        monitor: SafetyMonitor,
        procedure: Procedure,
        controller: InjectableController,
        gate: CommandGate,
        record: TickSink,
        clock: Clock,
        options: LoopOptions,
        watchdog: Watchdog | None = None,
        on_tick: Callable[[TickInputs, Procedure], None] | None = None,
        emit: Callable[[str, float, dict[str, Any]], None] | None = None,
        recorder: TickSink | None = None,
    ) -> None:
        """``record`` keeps the tick table in memory (for the summary); ``recorder``, when given,
        writes every tick to a recording file as well (``cranifsm.recording``). Built by
        ``runtime.pipeline.build_pipeline``, the one wiring."""
        self.hw = hardware
        self.sensing = sensing
        self.monitor = monitor
        self.procedure = procedure
        self.controller = controller
        self.gate = gate
        self.record = record
        self.clock = clock
        self.options = options
        self.watchdog = watchdog
        self.on_tick = on_tick
        self.recorder = recorder
        self._emit = emit or (lambda event, t_s, values: None)
        self.period_s = clock.period_s
        self.tick_index = 0
        self._last_sample_tick = 0
        self._overrun_s = 0.0
        self._write_errors: dict[str, str] = {}
        self._cutter_command: CutterCommand | None = None
        """The last command written to the cutter (``_write``)."""
        self._fault_entered_s: float | None = None
        self._watchdog_reported = False
        self._stop_requested = False
        self._channel_noted = False
        self._drift_noted = False
        self.relief = Relief(monitor.config.arm_time_constant_s, self.period_s)
        """The latched fault's reaction (``safety.reaction``): hold, or a bounded relieve motion."""
        self.reaction = FaultReaction(self.relief, procedure.motion, self.period_s, self._emit)
        self.stage_timer: TickTimer | None = None
        """Set by the benchmark to time each stage of every tick."""

    @property
    def t_s(self) -> float:
        return self.tick_index * self.period_s

    def request_stop(self) -> None:
        """End the run before its next tick, whatever the state: ``run`` then holds the arm and stops
        the spindle and returns. Safe to call from any thread (one flag, read once per tick)."""
        self._stop_requested = True

    def run(self) -> None:
        """Tick until the procedure ends (done, aborted, fault held long enough, or a stop request).

        However the run ends, returning or raising, the arm is told to hold and the spindle to stop in
        this method's own ``finally`` (as libfranka cancels the motion before it raises), each tried
        even when the other's driver raises: no caller needs to.

        Everything set up before the first tick is moved out of the garbage collector's reach
        (``gc.freeze``): a full collection then scans only what the run itself allocates, not every
        module, profile and driver object (measured on this machine: a 16 ms gen-2 pause, three 5 ms
        periods, unfrozen). The objects are handed back when the run ends. Only the young generations
        are collected before (``gc.collect(1)``, the set-up's short-lived garbage): a full collection
        of the whole heap found 30 unreachable objects after a default set-up and took 340 ms (measured
        at load 12), several percent of a default simulated procedure's wall time; what it would have
        freed stays frozen until the run ends and is collected then: a full collection once the objects
        are handed back, with the arm already holding. It must be explicit. The young collections that
        start every run never reach the old generation, and between two runs nothing triggers a full
        one, so a process that runs procedure after procedure (a campaign's worker, a tuning study)
        kept every run's cyclic garbage: measured 6.3 MB and 2,600 objects more per envelope procedure,
        5 GB per campaign worker after 500 of them; with the collection, flat at 64 MB, for 25-27 ms per
        run (under 1 % of a simulated procedure).

        The watchdog, when given, is started here, after that collection, and stopped when the run
        ends. It supervises ticks, and the collection is not one: on a large heap it takes up to a
        second (seen here in a long test process), longer than a real-time watchdog's timeout, and a
        watchdog started before it tripped before the first tick.
        """
        gc.collect(YOUNG_GENERATIONS)
        gc.freeze()
        watchdog = self.watchdog
        try:
            if watchdog is not None:
                watchdog.start()
            self.clock.start()
            while not self.finished():
                if self.t_s > self.options.max_duration_s:
                    raise RunTimeoutError(
                        f"procedure still in {self.procedure.state!r} after "
                        f"{self.options.max_duration_s:.0f} s"
                    )
                self.tick()
            self.reaction.report_unfinished(self.t_s)
        except BaseException:
            self._stop_devices()  # the run's own error is the one raised
            raise
        else:
            error = self._stop_devices()
            if error is not None:
                raise error
        finally:
            if watchdog is not None:
                watchdog.stop()
            gc.unfreeze()
            gc.collect()  # the run's and the set-up's garbage (docstring): the devices are stopped

    def _stop_devices(self) -> DriverError | None:
        """Hold the arm and quick-stop the spindle; both are tried. Returns the first driver error."""
        error: DriverError | None = None
        for stop in (self.hw.arm.hold, self.hw.cutter.stop):
            try:
                stop()
            except DriverError as exc:
                error = error or exc
        return error

    def finished(self) -> bool:
        if self._stop_requested:
            return True
        t_s = self.tick_index * self.period_s
        end_at_s = self.options.end_at_s
        if end_at_s is not None and t_s >= end_at_s:
            return True
        state = self.procedure.state
        if state in FINAL_STATES:
            return True
        if state == FAULT and self.options.stop_after_fault_s is not None:
            if self.relief.moving:
                self._fault_entered_s = None  # the wait after a fault counts from the relief's end
                return False
            if self._fault_entered_s is None:
                self._fault_entered_s = t_s
            return t_s - self._fault_entered_s >= self.options.stop_after_fault_s
        self._fault_entered_s = None
        return False

    def tick(self) -> None:
        """One tick: the six stages in order (module docstring), then the clock ends it and a simulated
        world advances by the periods that passed. The run's objects are read into locals once: the
        tick is the loop's hot path, and a local costs less than an attribute each time it is used."""
        tick_index = self.tick_index
        period_s = self.period_s
        t = tick_index * period_s  # loop time, ``t_s``
        world = self.hw.world
        software: SoftwareFaults = world.software_faults() if world is not None else NO_SOFTWARE_FAULTS
        proc = self.procedure
        monitor = self.monitor
        sensing = self.sensing
        timer = self.stage_timer
        if timer is not None:
            timer.start()

        inputs = sensing.read(t)  # 1 read
        if self._write_errors:
            inputs.read_errors.update(self._write_errors)
        if inputs.new_sample:
            self._last_sample_tick = tick_index
        if proc.state == IDLE and not proc.faults:
            # The procedure starts at the run's first tick: an operator script starts the run itself,
            # on the operator's word (scripts/guided_procedure.py).
            proc.begin(inputs)

        if timer is not None:
            timer.mark()
        # A watchdog trip is reported before the monitor checks this tick's inputs: its own stop (a CiA
        # 402 quick stop writes a 0 rpm target) read first would be a spindle below its set-point.
        # The trip flag is set before the stop actions run, so a stop this read saw is seen here.
        self._check_watchdog(t)
        # In whole periods, so exactly N periods compares equal to a limit of N periods.
        sample_age_s = (tick_index - self._last_sample_tick) * period_s
        monitor_inputs = build_monitor_inputs(inputs, proc, sensing.tare.done, sample_age_s, self._overrun_s)
        verdict = monitor.check(monitor_inputs)  # 2 safety monitor
        if not self._channel_noted and monitor.channel_check.note:
            self._channel_noted = True  # the arm's force estimate failed its free-air check
            self._emit("arm_force_estimate_set_aside", t, {"reason": monitor.channel_check.note})
            sensing.drift.disable(monitor.channel_check.note, t)  # nor the drift's reference
        if not self._drift_noted and sensing.drift.note:
            self._drift_noted = True  # the F/T drift observer is off: said once (control.drift)
            self._emit(DRIFT_OFF_EVENT, t, {"reason": sensing.drift.note})
        if verdict.trips:
            self._follow(verdict, t)
        if self.on_tick is not None:
            self.on_tick(inputs, proc)
        if proc.state == FAULT and inputs.console is not None and inputs.console.confirm_requested:
            self._acknowledge(t, verdict)

        self.controller.fail = software.controller_raises
        if timer is not None:
            timer.mark()
        command = self._step(inputs)  # 3 procedure step
        sensing.free_air = proc.in_free_air()  # for the next tick's sample (control.drift)
        # The watchdog may have fired during this very tick (a hang inside the step): check it again
        # here, right before the gate, so a command computed before the hang can never undo its stop.
        if self._check_watchdog(t):
            command = proc.step(inputs)
        if timer is not None:
            timer.mark()
        latched = monitor.latched
        if latched is not None:
            mode, command = self.reaction.react(latched, inputs, verdict, t, command)
        elif proc.safe_retraction:
            mode = SAFE_RETRACTION
        else:
            mode = NORMAL
        cap_vertical = proc.state in VERTICAL_CAP_STATES
        tared = sensing.tare.done
        result = self.gate.apply(  # 4 safety gate: decides the whole write
            mode=mode,
            joint_velocities_rad_s=command.joint_velocities_rad_s,
            feed_velocity_mm_s=command.feed_velocity_mm_s,
            spindle_enabled=command.cutter.enabled,
            spindle_speed_rpm=command.cutter.spindle_speed_rpm,
            feed_force_n=inputs.feed_force_n if tared else 0.0,
            vertical_row_mm_per_rad=sensing.vertical_row_mm_per_rad(inputs)
            if cap_vertical or mode is RELIEVE
            else None,
            cap_vertical=cap_vertical,
        )
        q_dot = result.joint_velocities_rad_s
        monitor.commanded(None if q_dot is None else q_dot.tolist())
        if timer is not None:
            timer.mark()
        self._write(result)  # 5 write
        if timer is not None:
            timer.mark()
        outcome = TickOutcome(  # 6 record
            tick_index,
            inputs,
            command,
            mode,
            result,
            verdict,
            proc.state,
            proc.stage,
            monitor.latched,  # after the step: its own reported faults too
            world.truth() if world is not None else None,
        )
        self.record.tick(outcome)
        if self.recorder is not None:
            self.recorder.tick(outcome)
        if self.watchdog is not None:
            self.watchdog.kick()
        if timer is not None:
            timer.mark()
            timer.finish(proc.state)

        periods, late_s = self.clock.end_tick(software.extra_compute_s)
        self._overrun_s = late_s
        if world is not None:
            if timer is not None:
                timer.begin_world()
            step_world = world.step
            for _ in range(periods):
                step_world(period_s)
            if timer is not None:
                timer.end_world()
        self.tick_index = tick_index + periods

    # ------------------------------------------------------------------ faults: the monitor decides
    def _follow(self, verdict: Verdict, t_s: float) -> None:
        """Carry the monitor's decision into the procedure: when the monitor was clear, its first trip
        is the latched fault (the procedure enters ``fault`` with it), the others are further faults."""
        for trip in verdict.trips:
            self.procedure.trip(trip.code, trip.detail, t_s, trip.values)

    def _report(self, code: FaultCode, detail: str, t_s: float) -> None:
        """Report a fault found outside the monitor's checks into the monitor, and follow its verdict."""
        self._follow(self.monitor.report(code, detail, t_s), t_s)

    def _check_watchdog(self, t_s: float) -> bool:
        """Report the watchdog's trip into the monitor (once per trip, as ``loop_overrun``); True while
        the watchdog is tripped."""
        if self.watchdog is None or not self.watchdog.tripped:
            return False
        if not self._watchdog_reported:
            self._watchdog_reported = True
            silent_ms = self.watchdog.stalled_s * 1000
            detail = f"watchdog: the loop was silent for {silent_ms:.0f} ms; it stopped arm and spindle"
            self._report(FaultCode.LOOP_OVERRUN, detail, t_s)
        return True

    def _acknowledge(self, t_s: float, verdict: Verdict) -> None:
        """The operator pressed confirm in fault: clear the latch if nothing trips any more."""
        if verdict.trips:
            self._emit("acknowledge_refused", t_s, {"active": [trip.code for trip in verdict.trips]})
            return
        code = self.monitor.latched
        if self.procedure.request_acknowledge(t_s):
            self.monitor.acknowledge()
            self.reaction.acknowledged(t_s)
            if self.watchdog is not None:
                self.watchdog.reset()
                self._watchdog_reported = False
            self._emit("fault_cleared", t_s, {"code": code, "state": self.procedure.state})

    # ------------------------------------------------------------------ stages
    def _step(self, inputs: TickInputs) -> Command:
        """The procedure's step. What it raises is a fault reported into the monitor: a phase's own
        (``ProcedureError``, its code), the controller's (``ControllerError``: ``controller_error``),
        anything else a bug in the core (``internal_error``); the procedure then holds."""
        proc = self.procedure
        try:
            return proc.step(inputs)
        except ProcedureError as exc:
            code, detail = exc.code, exc.detail
        except ControllerError as exc:
            code, detail = FaultCode.CONTROLLER_ERROR, exc.detail
        except Exception as exc:
            code, detail = FaultCode.INTERNAL_ERROR, f"{type(exc).__name__}: {exc}"
        self._report(code, detail, inputs.t_s)
        return proc.step(inputs)

    def _write(self, result: GateResult) -> None:
        """Carry out the gate's write; a driver's error goes into the next tick's read errors, where
        the monitor decides on it (a lost arm link is ``arm_comm_lost``, and so on). The cutter's
        command is built anew only when the gate's spindle values are other objects than last tick's
        (a ``CutterCommand`` is frozen: the same values, the same command)."""
        if self._write_errors:
            self._write_errors = {}
        hw = self.hw
        try:
            if result.joint_velocities_rad_s is None:
                hw.arm.hold()
            else:
                hw.arm.command_velocity(ArmCommand(result.joint_velocities_rad_s))
        except DriverError as exc:
            self._write_errors[Role.ARM] = str(exc)
        try:
            if result.quick_stop:
                hw.cutter.stop()
            else:
                cutter = self._cutter_command
                enabled, rpm = result.spindle_enabled, result.spindle_speed_rpm
                if cutter is None or cutter.enabled is not enabled or cutter.spindle_speed_rpm is not rpm:
                    cutter = self._cutter_command = CutterCommand(enabled, rpm)
                hw.cutter.command(cutter)
        except DriverError as exc:
            self._write_errors[Role.CUTTER] = str(exc)
