"""The procedure: a ``transitions`` state machine whose model holds the named guards and the logic of
each phase.

Pure logic with time passed in: ``step(inputs)`` takes one tick's inputs (time included) and returns
that tick's command; ``trip(code, detail, t_s)`` enters ``fault``; nothing here reads a clock, sleeps or
touches a device. Every state entry and exit goes to the event sink with the tick's time and values.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from transitions import Machine, State

from cranifsm.control.base import ForceSetpoints, MillingController
from cranifsm.errors import ProcedureError
from cranifsm.motion import Motion
from cranifsm.procedure.states import COMPLETION_EVENT, FINAL_STATES, STATES, TRANSITIONS, guards_of
from cranifsm.profiles import AnimalProfile
from cranifsm.sensing import ForceTare
from cranifsm.tick import SPINDLE_OFF, Command, TickInputs
from cranifsm.trajectory import LinearMove
from drivers.types import CutterCommand
from safety.plausibility import dura_floor_mm

ARM_AT_REST_RAD_S = 0.005
"""All joints slower than this: the arm is at rest (for taring and arrival)."""

SPINDLE_STOPPED_RPM = 100.0
"""The spindle counts as stopped below this speed."""

UNLOAD_FLOOR_MARGIN_MM = 0.1
"""The unload stops this far above the dura floor: the arm's lag carries it on by τ·v = 0.02 s ×
2 mm/s = 0.04 mm after the stop, and the floor must not trip on an honest unload."""

INSERTION_ARRIVAL_TOLERANCE_MM = 0.05
CLEAR_POSE_TOLERANCE_MM = 0.3
PATH_END_MARGIN_MM = 0.0
"""Milling ends when the cutter's path position reaches path_mm plus this."""

AWAIT_CONFIRM_ALIGNMENT = "confirm_alignment"
"""``Procedure.awaiting_operator``: the cutter is at insertion depth and waits for the operator's console
confirm that it is inside the burr hole and aligned (only with ``ProcedureConfig.operator_confirms``)."""
AWAIT_HOLD_PEDAL = "hold_pedal"
"""``Procedure.awaiting_operator``: engagement has enabled the spindle and waits for the supervisor to
hold the pedal (``pedal_released`` trips after ``engagement.pedal_timeout_s``)."""

EventSink = Callable[[str, float, dict[str, Any]], None]


@dataclass(frozen=True)
class ProcedureConfig:
    """One run's plan: the profile, the reference feed velocity and the planned path length (the
    skull's, which the surgeon plans on).

    ``operator_confirms``: the procedure waits at insertion depth for the operator's console confirm
    (guard ``operator_confirmed`` on ``inserted``) before engagement starts the spindle. Off by default,
    so unattended runs (``cranifsm simulate``, campaigns) go straight on.
    """

    profile: AnimalProfile
    vref_mm_s: float
    path_mm: float
    operator_confirms: bool = False

    @property
    def setpoints(self) -> ForceSetpoints:
        return ForceSetpoints(
            vertical_n=self.profile.forces.vertical_desired_n,
            feed_magnitude_n=self.profile.forces.feed_desired_for(self.vref_mm_s),
            vref_mm_s=self.vref_mm_s,
        )


@dataclass(frozen=True, slots=True)
class FaultRecord:
    code: str
    state: str
    t_s: float
    detail: str


class Procedure:
    """The model of the state machine. ``state`` is the current state's name."""

    state: str
    trigger: Callable[..., bool]  # bound by transitions' Machine

    def __init__(
        self,
        config: ProcedureConfig,
        controller: MillingController,
        motion: Motion,
        tare: ForceTare,
        period_s: float,
        emit: EventSink,
    ) -> None:
        self.config = config
        self.profile = config.profile
        self.setpoints = config.setpoints
        self.controller = controller
        self.motion = motion
        self.tare = tare
        self.period_s = period_s
        self._emit = emit
        self.faults: list[FaultRecord] = []
        self.states_visited: list[str] = []
        self.milling_started_s: float | None = None
        self._t_s = 0.0
        self._in: TickInputs | None = None
        self._state_entered_s = 0.0
        self._stage = ""
        self._stage_state = ""
        self._stage_entered_s = 0.0
        self._move: LinearMove | None = None
        self._settled_since_s: float | None = None
        self._at_rest_since_s: float | None = None
        self._raise_start_height_mm = 0.0
        self._unload_start_height_mm = 0.0
        self.contact_height_mm = math.nan
        """The cutter height at engagement's sheath contact (NaN before it): the safety layer's dura
        floor and the retraction's unload bound are measured from it."""
        self._path_completed = False
        self._ack_requested = False
        self._operator_confirmed = False
        self._latched_index: int | None = None
        self._retracting_after_fault = False
        self._spindle = SPINDLE_OFF
        self._guard_cache = {state: guards_of(event, state) for state, event in COMPLETION_EVENT.items()}
        self.machine = Machine(
            model=self,
            states=[State(name, on_enter=["_on_enter"], on_exit=["_on_exit"]) for name in STATES],
            transitions=TRANSITIONS,
            initial="idle",
            auto_transitions=False,
            queued=True,
            send_event=False,
        )
        self.states_visited.append("idle")

    # ------------------------------------------------------------------ public API
    def step(self, inputs: TickInputs) -> Command:
        """Advance the phase logic by one tick and return the command for it.

        Raises ``ProcedureError`` when the phase finds the procedure cannot go on (the caller trips
        the fault with its code) and whatever the milling controller raises (``controller_error``).
        """
        self._t_s = inputs.t_s
        self._in = inputs
        command = self._PHASES[self.state](self)
        event = COMPLETION_EVENT.get(self.state)
        if event is not None and all(getattr(self, g)() for g in self._guard_cache[self.state]):
            self._offer(event)
        return command

    def begin(self, inputs: TickInputs) -> bool:
        """Operator start: leave idle for positioning (guard: hardware ready)."""
        return self.fire("start", inputs)

    def fire(self, event: str, inputs: TickInputs) -> bool:
        """Offer ``event`` with this tick's inputs; True if a transition happened (its guards passed)."""
        self._t_s = inputs.t_s
        self._in = inputs
        return self._offer(event)

    def _offer(self, event: str) -> bool:
        # With queued=True, transitions' trigger() returns True even when a guard refused, so the
        # answer is whether the state changed.
        before = self.state
        if event not in self.machine.get_triggers(before):
            return False  # not an event of this state (an operator pressing the wrong button)
        self.trigger(event)
        return self.state != before

    def trip(self, code: str, detail: str, t_s: float, values: dict[str, Any] | None = None) -> None:
        """Enter ``fault`` with ``code`` (or record a further fault if already there)."""
        self._t_s = t_s
        if self.state in FINAL_STATES:
            # The procedure is over (arm holding, spindle off); a late trip is logged, not latched.
            self._emit("fault_after_end", t_s, {"code": code, "detail": detail, **(values or {})})
            return
        self.trigger("fault_detected", code=code, detail=detail, values=values or {})

    def request_acknowledge(self, t_s: float) -> bool:
        """Operator acknowledgement of the latched fault: leave fault for a safe retraction."""
        self._t_s = t_s
        self._ack_requested = True
        try:
            return self._offer("acknowledge")
        finally:
            self._ack_requested = False

    @property
    def spindle_required(self) -> bool:
        """The spindle must be at speed now: milling, or engagement once it has reached speed."""
        return self.state == "milling" or (
            self.state == "engagement" and self._stage in ("raising", "settling")
        )

    @property
    def unload_floor_mm(self) -> float:
        """The lowest height the retraction's unload may lower the cutter to: ``UNLOAD_FLOOR_MARGIN_MM``
        above the safety layer's dura floor (``safety.plausibility.dura_floor_mm``), so the unload
        stops before the floor trips. −inf before the engagement contact."""
        if not math.isfinite(self.contact_height_mm):
            return -math.inf
        rise = self.profile.skull.surface_range_mm[1]
        return dura_floor_mm(self.contact_height_mm, max(0.0, rise)) + UNLOAD_FLOOR_MARGIN_MM

    @property
    def safe_retraction(self) -> bool:
        """Retracting after an acknowledged fault (the gate then forbids forward feed and the spindle)."""
        return self.state == "retraction" and self._retracting_after_fault

    @property
    def latched_fault(self) -> FaultRecord | None:
        """In ``fault``: the fault that entered it this time (a fault after an acknowledged one is the
        later record, not the run's first); None in every other state."""
        if self.state != "fault" or self._latched_index is None:
            return None
        return self.faults[self._latched_index]

    @property
    def stage(self) -> str:
        """The current phase's stage (``moving``, ``taring``, ``descending``, ``awaiting_confirm``,
        ``spin_up``, ``raising``, ``settling``, ``unload``, ``backtrack``, ``exit``, ``lift``,
        ``holding``), as of the last step; "" in a state that has none of its own (milling, done,
        aborted: the last stage belongs to an earlier state)."""
        return self._stage if self._stage_state == self.state else ""

    @property
    def awaiting_operator(self) -> str | None:
        """What the procedure waits for from a person, as of the last step: ``AWAIT_CONFIRM_ALIGNMENT``,
        ``AWAIT_HOLD_PEDAL``, or None (also in ``fault``, where the loop takes a confirm as the
        acknowledgement)."""
        if self.state == "insertion" and self._stage == "awaiting_confirm":
            return AWAIT_CONFIRM_ALIGNMENT
        if self.state == "engagement" and self._stage == "spin_up" and not self.pedal_held():
            return AWAIT_HOLD_PEDAL
        return None

    # ------------------------------------------------------------------ guards (named, pure)
    def hardware_ready(self) -> bool:
        i = self._in
        return bool(
            i is not None
            and not i.read_errors
            and i.joints is not None
            and not i.joints.fault
            and i.wrench is not None
            and i.cutter is not None
            and not i.cutter.fault
            and i.console is not None
            and not i.console.estop_pressed
        )

    def at_approach_pose(self) -> bool:
        return self._distance_to_mm(0.0, self.profile.positioning.approach_height_mm) <= (
            self.profile.positioning.arrival_tolerance_mm
        )

    def arm_at_rest(self) -> bool:
        i = self._in
        return (
            i is not None
            and i.joints is not None
            and float(np.max(np.abs(i.joints.velocities_rad_s))) < ARM_AT_REST_RAD_S
        )

    def sensor_tared(self) -> bool:
        return self.tare.done

    def operator_confirmed(self) -> bool:
        """The operator confirmed the cutter's insertion and alignment (always, without
        ``operator_confirms``)."""
        return not self.config.operator_confirms or self._operator_confirmed

    def at_insertion_depth(self) -> bool:
        path = self._path()
        target = -self.profile.insertion_below_surface_mm
        return path is not None and abs(path.height_mm - target) <= INSERTION_ARRIVAL_TOLERANCE_MM

    def spindle_at_speed(self) -> bool:
        c = self._in.cutter if self._in else None
        setpoint = self.profile.engagement.spindle_speed_rpm
        return (
            c is not None
            and c.enabled
            and c.spindle_speed_rpm >= self.profile.engagement.at_speed_fraction * setpoint
        )

    def pedal_held(self) -> bool:
        c = self._in.cutter if self._in else None
        return c is not None and c.pedal_held

    def vertical_force_settled(self) -> bool:
        s = self._settled_since_s
        return s is not None and self._t_s - s >= self.profile.engagement.settle_s

    def path_end_reached(self) -> bool:
        path = self._path()
        return path is not None and path.s_mm >= self.config.path_mm + PATH_END_MARGIN_MM

    def at_clear_pose(self) -> bool:
        path = self._path()
        return (
            path is not None
            and path.height_mm >= self.profile.positioning.approach_height_mm - CLEAR_POSE_TOLERANCE_MM
        )

    def spindle_stopped(self) -> bool:
        c = self._in.cutter if self._in else None
        return c is not None and c.spindle_speed_rpm < SPINDLE_STOPPED_RPM

    def path_was_completed(self) -> bool:
        return self._path_completed

    def fault_acknowledged(self) -> bool:
        return self._ack_requested

    def arm_can_move(self) -> bool:
        i = self._in
        return i is not None and i.joints is not None and not i.joints.fault and "arm" not in i.read_errors

    # ------------------------------------------------------------------ callbacks
    def _on_enter(self, **_: Any) -> None:
        self._state_entered_s = self._t_s
        self.states_visited.append(self.state)
        self._emit("state_entered", self._t_s, {"state": self.state})
        enter = self._ENTER.get(self.state)
        if enter is not None:
            enter(self)

    def _on_exit(self, **_: Any) -> None:
        self._emit("state_exited", self._t_s, {"state": self.state})

    def _latch_fault(self, code: str, detail: str, values: dict[str, Any]) -> None:
        record = FaultRecord(code=code, state=self.state, t_s=self._t_s, detail=detail)
        self._latched_index = len(self.faults)
        self.faults.append(record)
        self._emit(
            "fault_latched", self._t_s, {"code": code, "state": self.state, "detail": detail, **values}
        )

    def _record_further_fault(self, code: str, detail: str, values: dict[str, Any]) -> None:
        if any(f.code == code for f in self.faults):
            return
        self.faults.append(FaultRecord(code=code, state=self.state, t_s=self._t_s, detail=detail))
        self._emit("fault_further", self._t_s, {"code": code, "detail": detail, **values})

    # ------------------------------------------------------------------ helpers
    def _path(self) -> Any:
        return self._in.path if self._in is not None else None

    def _distance_to_mm(self, s_mm: float, height_mm: float) -> float:
        path = self._path()
        if path is None:
            return math.inf
        return math.sqrt((path.s_mm - s_mm) ** 2 + path.lateral_mm**2 + (path.height_mm - height_mm) ** 2)

    def _set_stage(self, stage: str) -> None:
        if stage != self._stage:
            self._stage = stage
            self._stage_state = self.state
            self._stage_entered_s = self._t_s
            self._emit("stage", self._t_s, {"state": self.state, "stage": stage})

    def _hold(self) -> Command:
        i = self._in
        if i is not None and i.tool_pose is not None:
            self.motion.reset(i.tool_pose)
        return Command.hold(self._spindle)

    def _velocity(self, feed_mm_s: float, vertical_mm_s: float, lateral_mm_s: float = 0.0) -> Command:
        i = self._in
        if i is None or i.tool_pose is None or i.jacobian is None:
            return Command.hold(self._spindle)
        qd = self.motion.velocity(
            i.tool_pose, i.jacobian, feed_mm_s, lateral_mm_s, vertical_mm_s, self.period_s
        )
        return Command(qd, self._spindle, feed_velocity_mm_s=feed_mm_s, vertical_velocity_mm_s=vertical_mm_s)

    # ------------------------------------------------------------------ phases: entry actions
    def _enter_positioning(self) -> None:
        i = self._in
        assert i is not None and i.tool_pose is not None
        self.motion.reset(i.tool_pose)
        p = self.profile.positioning
        goal = self.motion.frame.to_base(0.0, 0.0, p.approach_height_mm)
        self._move = LinearMove(
            start_m=i.tool_pose[:3, 3].copy(),
            goal_m=goal,
            max_velocity_m_s=p.speed_mm_s / 1000.0,
            max_acceleration_m_s2=p.acceleration_mm_s2 / 1000.0,
        )
        self._at_rest_since_s = None
        self._set_stage("moving")

    def _enter_insertion(self) -> None:
        self._set_stage("descending")

    def _enter_engagement(self) -> None:
        e = self.profile.engagement
        self._spindle = CutterCommand(enabled=True, spindle_speed_rpm=e.spindle_speed_rpm)
        self._settled_since_s = None
        self.controller.reset(self._t_s)
        self._set_stage("spin_up")

    def _enter_milling(self) -> None:
        # No controller reset here: the vertical loop carries on from engagement without a bump.
        self.milling_started_s = self._t_s

    def _enter_retraction(self) -> None:
        self._retracting_after_fault = bool(self.faults)
        self._spindle = SPINDLE_OFF
        path = self._path()
        self._path_completed = self._path_completed or (
            path is not None and path.s_mm >= self.config.path_mm + PATH_END_MARGIN_MM
        )
        self._unload_start_height_mm = path.height_mm if path is not None else 0.0
        if self._in is not None and self._in.tool_pose is not None:
            self.motion.reset(self._in.tool_pose)
        self._set_stage("unload")

    def _enter_fault(self) -> None:
        self._spindle = SPINDLE_OFF
        self._set_stage("holding")

    def _enter_final(self) -> None:
        self._spindle = SPINDLE_OFF

    _ENTER: ClassVar[dict[str, Callable[[Procedure], None]]] = {
        "positioning": _enter_positioning,
        "insertion": _enter_insertion,
        "engagement": _enter_engagement,
        "milling": _enter_milling,
        "retraction": _enter_retraction,
        "fault": _enter_fault,
        "done": _enter_final,
        "aborted": _enter_final,
    }

    # ------------------------------------------------------------------ phases: per-tick logic
    def _step_hold(self) -> Command:
        return self._hold()

    def _step_positioning(self) -> Command:
        i = self._in
        assert i is not None and self._move is not None
        if i.tool_pose is None or i.jacobian is None:
            return Command.hold(self._spindle)
        elapsed = self._t_s - self._state_entered_s
        position, velocity = self._move.sample(elapsed)
        qd = self.motion.track(i.tool_pose, i.jacobian, position, velocity)
        if self.tare.rejected is not None:
            raise ProcedureError("sensor_invalid", self.tare.rejected)
        if elapsed >= self._move.duration_s and self.at_approach_pose() and self.arm_at_rest():
            if self._at_rest_since_s is None:
                self._at_rest_since_s = self._t_s
            if (
                self._t_s - self._at_rest_since_s >= self.profile.positioning.settle_s
                and not self.tare.active
            ) and not self.tare.done:
                self.tare.begin(self.profile.positioning.tare_samples)
                self._set_stage("taring")
        else:
            self._at_rest_since_s = None
        return Command(qd, self._spindle)

    def _step_insertion(self) -> Command:
        i = self._in
        path = self._path()
        limit = self.profile.insertion.contact_limit_n
        if abs(i.vertical_force_n) > limit or abs(i.feed_force_n) > limit:  # type: ignore[union-attr]
            raise ProcedureError(
                "insertion_contact",
                f"unexpected contact while descending: feed {i.feed_force_n:+.2f} N, "  # type: ignore[union-attr]
                f"vertical {i.vertical_force_n:+.2f} N beyond ±{limit} N",  # type: ignore[union-attr]
            )
        if path is None:
            return Command.hold(self._spindle)
        if self.config.operator_confirms and i is not None:
            self._await_confirmation(i)
        target = -self.profile.insertion_below_surface_mm
        remaining = path.height_mm - target
        speed = self.profile.insertion.speed_mm_s
        # Slow down over the last millimetre so the cutter stops at depth rather than overshooting.
        vz = -min(speed, max(0.0, remaining) / self.profile.insertion.slowdown_s) if remaining > 0 else 0.0
        return self._velocity(0.0, vz)

    def _await_confirmation(self, i: TickInputs) -> None:
        """At depth, wait for a console confirm. Only a press seen while already waiting counts (one
        made during the descent was read and dropped by an earlier tick), so the operator confirms what
        they see at depth."""
        if self._operator_confirmed:
            return
        confirm = i.console is not None and i.console.confirm_requested
        if self._stage == "awaiting_confirm" and confirm:
            self._operator_confirmed = True
            self._emit("operator_confirmed", self._t_s, {"state": self.state, "confirms": "alignment"})
        elif self._stage != "awaiting_confirm" and self.at_insertion_depth():
            self._set_stage("awaiting_confirm")

    def _step_engagement(self) -> Command:
        i = self._in
        assert i is not None
        e = self.profile.engagement
        elapsed = self._t_s - self._state_entered_s
        if elapsed > e.timeout_s:
            raise ProcedureError(
                "engagement_failed", f"not engaged within {e.timeout_s} s (stage {self._stage})"
            )
        if self._stage == "spin_up":
            if not self.pedal_held():
                if elapsed > e.pedal_timeout_s:
                    raise ProcedureError("pedal_released", f"pedal not held within {e.pedal_timeout_s} s")
                return self._velocity(0.0, 0.0)
            if self.spindle_at_speed():
                path = self._path()
                self._raise_start_height_mm = path.height_mm if path is not None else 0.0
                self._set_stage("raising")
            elif self._t_s - self._stage_entered_s > e.spindle_timeout_s:
                raise ProcedureError("spindle_fault", f"spindle not at speed within {e.spindle_timeout_s} s")
            return self._velocity(0.0, 0.0)
        if self._stage == "raising":
            if i.vertical_force_n >= e.contact_fraction * self.setpoints.vertical_n:
                path = self._path()
                if path is not None and not math.isfinite(self.contact_height_mm):
                    self.contact_height_mm = path.height_mm
                    self._emit("sheath_contact", self._t_s, {"height_mm": path.height_mm})
                self._set_stage("settling")
            else:
                path = self._path()
                raised = (path.height_mm if path is not None else 0.0) - self._raise_start_height_mm
                if raised > e.max_raise_mm:
                    raise ProcedureError(
                        "engagement_failed",
                        f"no sheath contact after rising {raised:.2f} mm (limit {e.max_raise_mm} mm)",
                    )
                return self._velocity(0.0, e.raise_speed_mm_s)
        # settling: the vertical force controller alone, feed stopped
        vz = self.controller.engage(self._t_s, i.vertical_force_n)
        band = e.settle_band_pct / 100.0 * self.setpoints.vertical_n
        if abs(i.vertical_force_n - self.setpoints.vertical_n) <= band:
            if self._settled_since_s is None:
                self._settled_since_s = self._t_s
        else:
            self._settled_since_s = None
        return self._velocity(0.0, vz)

    def _step_milling(self) -> Command:
        i = self._in
        assert i is not None
        out = self.controller.mill(self._t_s, i.feed_force_n, i.vertical_force_n)
        return self._velocity(out.feed_velocity_mm_s, out.vertical_velocity_mm_s)

    def _step_retraction(self) -> Command:
        i = self._in
        path = self._path()
        r = self.profile.retraction
        if i is None or path is None:
            return Command.hold(self._spindle)
        if self._stage == "unload":
            lowered = self._unload_start_height_mm - path.height_mm
            # Bounded by geometry, whatever the sensor reads: never below the dura floor (with a margin
            # for the arm's lag), so the unload cannot press the sheath onto the dura.
            above_floor = path.height_mm > self.unload_floor_mm
            if i.vertical_force_n <= r.unload_force_n or lowered >= r.max_unload_mm or not above_floor:
                self._set_stage("exit" if self._path_completed else "backtrack")
            else:
                return self._velocity(0.0, -r.speed_mm_s)
        if self._stage == "exit":
            # A completed path ends in a hole (a closed craniotomy path ends at its burr hole): move on
            # into it, clear of the bone's end, before lifting out.
            remaining = self.config.path_mm + r.exit_beyond_path_mm - path.s_mm
            if remaining <= r.arrival_tolerance_mm:
                self._set_stage("lift")
            else:
                return self._velocity(min(r.speed_mm_s, remaining / self.profile.insertion.slowdown_s), 0.0)
        if self._stage == "backtrack":
            remaining = path.s_mm - r.backtrack_to_mm
            if remaining <= r.arrival_tolerance_mm:
                self._set_stage("lift")
            else:
                return self._velocity(-min(r.speed_mm_s, remaining / self.profile.insertion.slowdown_s), 0.0)
        remaining = self.profile.positioning.approach_height_mm - path.height_mm
        if remaining <= 0.0:
            return self._hold()
        return self._velocity(0.0, min(r.speed_mm_s, remaining / self.profile.insertion.slowdown_s))

    _PHASES: ClassVar[dict[str, Callable[[Procedure], Command]]] = {
        "idle": _step_hold,
        "positioning": _step_positioning,
        "insertion": _step_insertion,
        "engagement": _step_engagement,
        "milling": _step_milling,
        "retraction": _step_retraction,
        "done": _step_hold,
        "aborted": _step_hold,
        "fault": _step_hold,
    }
