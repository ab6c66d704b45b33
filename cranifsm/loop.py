"""The control loop: one fixed pipeline per tick (DESIGN.md section 2).

    1 read → 2 safety monitor → 3 procedure step (controllers, resolved rate) → 4 safety gate
    → 5 write → 6 record

then the clock ends the tick and a simulated world advances by the periods that passed. Loop time is
``tick × period`` on every clock, so a run on the simulated clock and one on the wall clock see the
same times.
"""

from __future__ import annotations

import gc
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from cranifsm.clock import Clock
from cranifsm.control.base import MillingController, MillingOutput
from cranifsm.errors import CranifsmError, ProcedureError
from cranifsm.procedure import FINAL_STATES, Procedure
from cranifsm.record import STATE_INDEX, RunRecord
from cranifsm.sensing import Sensing
from cranifsm.stages import StageTimer
from cranifsm.tick import Command, TickInputs
from drivers.errors import DriverError
from drivers.registry import Hardware
from drivers.types import ArmCommand, CutterCommand
from drivers.world import NO_SOFTWARE_FAULTS, SoftwareFaults
from safety.codes import FaultCode
from safety.gate import CommandGate, GateMode, GateResult
from safety.monitor import MonitorInputs, SafetyMonitor, Verdict
from safety.watchdog import Watchdog

if TYPE_CHECKING:
    from cranifsm.recording.writer import Recorder

NAN = math.nan


class RunTimeoutError(CranifsmError):
    """The procedure neither finished nor faulted within the run's time limit."""


class InjectedControllerError(RuntimeError):
    """Raised by the controller when a scenario injects ``controller_error``."""


class InjectableController:
    """Wraps a milling controller so a simulated ``controller_error`` fault makes it raise."""

    def __init__(self, inner: MillingController) -> None:
        self.inner = inner
        self.name = inner.name
        self.fail = False

    def reset(self, t_s: float) -> None:
        self.inner.reset(t_s)

    def engage(self, t_s: float, vertical_n: float) -> float:
        if self.fail:
            raise InjectedControllerError("injected controller_error")
        return self.inner.engage(t_s, vertical_n)

    def mill(self, t_s: float, feed_n: float, vertical_n: float) -> MillingOutput:
        if self.fail:
            raise InjectedControllerError("injected controller_error")
        return self.inner.mill(t_s, feed_n, vertical_n)


@dataclass
class LoopOptions:
    stop_after_fault_s: float | None = 1.0
    """End the run this long after entering fault (simulate has no operator to acknowledge). Read every
    tick, so an operator script may set it during a run (the guided script sets 0 to end it in fault)."""
    max_duration_s: float = 600.0
    end_at_s: float | None = None
    """End the run at this loop time whatever the state (the benchmark's fixed-length runs)."""
    watchdog_timeout_s: float = 1.0
    """Wall time without a tick after which the watchdog stops arm and spindle by itself. Simulated runs
    use a generous 1 s (the loop runs on no deadline there); real-time runs 20 periods."""


class ControlLoop:
    def __init__(
        self,
        hardware: Hardware,
        sensing: Sensing,
        monitor: SafetyMonitor,
        procedure: Procedure,
        controller: InjectableController,
        gate: CommandGate,
        record: RunRecord,
        clock: Clock,
        options: LoopOptions,
        watchdog: Watchdog | None = None,
        on_tick: Callable[[TickInputs, Procedure], None] | None = None,
        emit: Callable[[str, float, dict[str, Any]], None] | None = None,
        recorder: Recorder | None = None,
    ) -> None:
        """``record`` keeps the tick table in memory (for the summary); ``recorder``, when given,
        writes every tick to a recording file as well (``cranifsm.recording``)."""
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
        self._fault_entered_s: float | None = None
        self._channel_noted = False
        self.stage_timer: StageTimer | None = None
        """Set by the benchmark to time each stage of every tick."""

    @property
    def t_s(self) -> float:
        return self.tick_index * self.period_s

    def run(self) -> None:
        """Tick until the procedure ends (done, aborted, or fault held long enough).

        Everything set up before the first tick is moved out of the garbage collector's reach
        (``gc.freeze``): a full collection then scans only what the run itself allocates, not every
        module, profile and driver object (measured on this machine: a 16 ms gen-2 pause, three 5 ms
        periods, unfrozen). The objects are handed back when the run ends.

        The watchdog, when given, is started here, after that collection, and stopped when the run
        ends. It supervises ticks, and the collection is not one: on a large heap it takes up to a
        second (seen here in a long test process), longer than a real-time watchdog's timeout, and a
        watchdog started before it tripped before the first tick.
        """
        gc.collect()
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
        finally:
            if watchdog is not None:
                watchdog.stop()
            gc.unfreeze()

    def finished(self) -> bool:
        if self.options.end_at_s is not None and self.t_s >= self.options.end_at_s:
            return True
        state = self.procedure.state
        if state in FINAL_STATES:
            return True
        if state == "fault" and self.options.stop_after_fault_s is not None:
            if self._fault_entered_s is None:
                self._fault_entered_s = self.t_s
            return self.t_s - self._fault_entered_s >= self.options.stop_after_fault_s
        self._fault_entered_s = None
        return False

    def tick(self) -> None:
        t = self.t_s
        world = self.hw.world
        software: SoftwareFaults = world.software_faults() if world is not None else NO_SOFTWARE_FAULTS
        proc = self.procedure
        timer = self.stage_timer
        if timer is not None:
            timer.start()

        inputs = self.sensing.read(t)  # 1 read
        inputs.read_errors.update(self._write_errors)
        if inputs.new_sample:
            self._last_sample_tick = self.tick_index
        if proc.state == "idle" and not proc.faults:
            # The procedure starts at the run's first tick: an operator script starts the run itself,
            # on the operator's word (scripts/guided_procedure.py).
            proc.begin(inputs)

        if timer is not None:
            timer.mark()
        verdict = self.monitor.check(self._monitor_inputs(inputs))  # 2 safety monitor
        if self.monitor.channel_check.note and not self._channel_noted:
            self._channel_noted = True  # the arm's force estimate failed its free-air check
            self._emit("arm_force_estimate_set_aside", t, {"reason": self.monitor.channel_check.note})
        self._watchdog_tripped(t)
        for trip in verdict.trips:
            proc.trip(trip.code, trip.detail, t, trip.values)
        if self.on_tick is not None:
            self.on_tick(inputs, proc)
        if proc.state == "fault" and inputs.console is not None and inputs.console.confirm_requested:
            self._acknowledge(t, verdict)

        self.controller.fail = software.controller_raises
        if timer is not None:
            timer.mark()
        command = self._step(inputs)  # 3 procedure step
        # The watchdog may have fired during this very tick (a hang inside the step): check it again
        # here, right before the gate, so a command computed before the hang can never undo its stop.
        if self._watchdog_tripped(t):
            command = proc.step(inputs)
        if timer is not None:
            timer.mark()
        if self.monitor.latched is not None:
            mode = GateMode.LATCHED
        elif proc.safe_retraction:
            mode = GateMode.SAFE_RETRACTION
        else:
            mode = GateMode.NORMAL
        result = self.gate.apply(  # 4 safety gate
            mode=mode,
            joint_velocities_rad_s=command.joint_velocities_rad_s,
            feed_velocity_mm_s=command.feed_velocity_mm_s,
            spindle_enabled=command.cutter.enabled,
            spindle_speed_rpm=command.cutter.spindle_speed_rpm,
            feed_force_n=inputs.feed_force_n if self.sensing.tare.done else 0.0,
        )
        q_dot = result.joint_velocities_rad_s
        self.monitor.commanded(None if q_dot is None else q_dot.tolist())
        if timer is not None:
            timer.mark()
        spindle_on = self._write(result)  # 5 write
        if timer is not None:
            timer.mark()
        self._record(inputs, command, result, spindle_on, mode, verdict)  # 6 record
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
            for _ in range(periods):
                world.step(self.period_s)
            if timer is not None:
                timer.end_world()
        self.tick_index += periods

    def _watchdog_tripped(self, t_s: float) -> bool:
        """Latch ``loop_overrun`` and trip the procedure once the watchdog has fired; True if it has."""
        if self.watchdog is None or not self.watchdog.tripped:
            return False
        if self.monitor.latched is None:
            self.monitor.latch(FaultCode.LOOP_OVERRUN)
        if self.procedure.state != "fault":
            silent_ms = self.watchdog.stalled_s * 1000
            detail = f"watchdog: the loop was silent for {silent_ms:.0f} ms; it stopped arm and spindle"
            self.procedure.trip(FaultCode.LOOP_OVERRUN, detail, t_s)
        return True

    def _acknowledge(self, t_s: float, verdict: Verdict) -> None:
        """The operator pressed confirm in fault: clear the latch if nothing trips any more."""
        if verdict.trips:
            self._emit("acknowledge_refused", t_s, {"active": [trip.code for trip in verdict.trips]})
            return
        code = self.monitor.latched
        if self.procedure.request_acknowledge(t_s):
            self.monitor.acknowledge()
            if self.watchdog is not None:
                self.watchdog.reset()
            self._emit("fault_cleared", t_s, {"code": code, "state": self.procedure.state})

    # ------------------------------------------------------------------ stages
    def _step(self, inputs: TickInputs) -> Command:
        proc = self.procedure
        try:
            return proc.step(inputs)
        except ProcedureError as exc:
            code, detail = exc.code, exc.detail
        except Exception as exc:
            code, detail = FaultCode.CONTROLLER_ERROR.value, f"{type(exc).__name__}: {exc}"
        self.monitor.latch(code)
        proc.trip(code, detail, inputs.t_s)
        return proc.step(inputs)

    def _monitor_inputs(self, i: TickInputs) -> MonitorInputs:
        w = i.wrench
        c = i.cutter
        state = self.procedure.state
        values = () if w is None else (w.fx_n, w.fy_n, w.fz_n, w.tx_nm, w.ty_nm, w.tz_nm)
        j = i.joints
        spindle_required = self.procedure.spindle_required
        return MonitorInputs(
            t_s=i.t_s,
            forces_tared=self.sensing.tare.done,
            feed_force_n=i.feed_force_n,
            vertical_force_n=i.vertical_force_n,
            sample_new=i.new_sample,
            sample_values=values,
            # In whole periods, so exactly N periods compares equal to a limit of N periods.
            sample_age_s=(self.tick_index - self._last_sample_tick) * self.period_s,
            sample_overrange=w is not None and w.overrange,
            arm_comm_ok="arm" not in i.read_errors,
            arm_fault=j is not None and j.fault,
            joint_positions_rad=j.positions_rad.tolist() if j is not None else None,
            joint_velocities_rad_s=j.velocities_rad_s.tolist() if j is not None else None,
            cutter_comm_ok="cutter" not in i.read_errors,
            cutter_fault=c is not None and c.fault,
            spindle_required=spindle_required,
            spindle_speed_rpm=c.spindle_speed_rpm if c is not None else NAN,
            spindle_setpoint_rpm=c.spindle_setpoint_rpm if c is not None else NAN,
            pedal_required=spindle_required,
            pedal_held=c is not None and c.pedal_held,
            console_ok="console" not in i.read_errors,
            estop_pressed=i.console is not None and i.console.estop_pressed,
            abort_requested=i.console is not None and i.console.abort_requested,
            cutter_height_mm=i.path.height_mm if i.path is not None else NAN,
            travel_check_active=state in ("engagement", "milling")
            or (state == "retraction" and self.procedure.stage != "lift"),
            descent_check_active=state == "retraction",
            overrun_s=self._overrun_s,
            arm_feed_force_n=i.arm_feed_force_n,
            arm_vertical_force_n=i.arm_vertical_force_n,
            contact_height_mm=self.procedure.contact_height_mm,
            # Not in a retraction after a fault: a cutter found below the floor must be able to leave
            # (the descent limit, from the retraction's start, still bounds it from below).
            floor_check_active=state in ("engagement", "milling")
            or (state == "retraction" and not self.procedure.safe_retraction),
        )

    def _write(self, result: GateResult) -> bool:
        """Send the gate's result; returns whether the spindle was commanded on."""
        self._write_errors = {}
        spindle_on = result.spindle_enabled and not (result.vetoed or self.monitor.latched is not None)
        try:
            if result.joint_velocities_rad_s is None:
                self.hw.arm.hold()
            else:
                self.hw.arm.command_velocity(ArmCommand(result.joint_velocities_rad_s))
        except DriverError as exc:
            self._write_errors["arm"] = str(exc)
        try:
            if result.vetoed or self.monitor.latched is not None:
                self.hw.cutter.stop()  # quick stop
            else:
                self.hw.cutter.command(CutterCommand(result.spindle_enabled, result.spindle_speed_rpm))
        except DriverError as exc:
            self._write_errors["cutter"] = str(exc)
        return spindle_on

    def _record(
        self,
        i: TickInputs,
        command: Command,
        result: GateResult,
        spindle_on: bool,
        mode: GateMode,
        verdict: Verdict,
    ) -> None:
        world = self.hw.world
        truth = world.truth() if world is not None else None
        path = i.path
        self.record.add_row(
            (
                i.t_s,
                STATE_INDEX[self.procedure.state],
                i.feed_force_n,
                i.vertical_force_n,
                truth.feed_force_n if truth else NAN,
                truth.vertical_force_n if truth else NAN,
                path.s_mm if path else NAN,
                path.height_mm if path else NAN,
                truth.path_position_mm if truth else NAN,
                truth.milled_mm if truth else NAN,
                command.feed_velocity_mm_s,
                command.vertical_velocity_mm_s,
                i.cutter.spindle_speed_rpm if i.cutter else NAN,
                1.0 if self.monitor.latched is not None else 0.0,  # after the step: its own trips too
                1.0 if result.joint_velocities_rad_s is None else 0.0,
                1.0 if spindle_on else 0.0,
            )
        )
        recorder = self.recorder
        if recorder is not None:
            proc = self.procedure
            latched = self.monitor.latched
            recorder.tick(
                self.tick_index,
                i,
                proc.state,
                proc.stage,
                command,
                result,
                spindle_on,
                mode,
                verdict,
                latched,
                truth,
            )
