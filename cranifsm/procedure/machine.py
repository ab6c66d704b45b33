"""The procedure's ``transitions`` model: its public API, the named guards, the entry and exit
callbacks, the fault records, and the helpers the phases share.

Pure logic with time passed in: ``step(inputs)`` takes one tick's inputs (time included) and returns
that tick's command; ``trip(code, detail, t_s)`` carries the safety monitor's decision in (enter
``fault``, or record a further fault); nothing here reads a clock, sleeps or touches a device. Every
state entry and exit goes to the event sink with the tick's time and values. The logic of each state
is in ``phases/``; ``procedure.Procedure`` joins the two.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np
from transitions import Machine
from transitions import State as MachineState

from cranifsm.control import feed_physics
from cranifsm.control.base import ForceSetpoints, MillingController
from cranifsm.motion.frame import PathPosition
from cranifsm.motion.reference import Motion
from cranifsm.motion.trajectory import LinearMove
from cranifsm.procedure.bone_contact import BoneContact
from cranifsm.procedure.engagement_hook import SpinUpMean
from cranifsm.procedure.engagement_settle import SettleFilter
from cranifsm.procedure.insertion_dura import DURA_ZONE_TOP_MM
from cranifsm.procedure.insertion_point import INSERTION_POINT_MM
from cranifsm.procedure.io import SPINDLE_OFF, Command, TickInputs
from cranifsm.procedure.states import COMPLETION_EVENT, FINAL_STATES, STATES, TRANSITIONS, guards_of
from cranifsm.profiles import AnimalProfile
from cranifsm.vocabulary import Awaited, Stage, State
from drivers.types import Role
from safety.plausibility import dura_floor_mm

ARM_AT_REST_RAD_S = 0.005
"""All joints slower than this: the arm is at rest (for taring and arrival)."""

SPINDLE_STOPPED_RPM = 100.0
"""The spindle counts as stopped below this speed."""

UNLOAD_FLOOR_MARGIN_MM = 0.15
"""The unload stops this far above the dura floor (at the profiles' 2 mm/s; faster, ``unload_floor_mm``
scales it): after the stop the arm's lag carries it on by v·(τ + 2T), the crossing seen up to a tick
late and acted on in the next tick's write; with the slowest arm a lab meets (τ 0.05 s, the envelope's
top, not the hardware profile's nominal 0.02 s) 2 mm/s × 0.06 s = 0.12 mm, and the floor must not trip
on an honest unload. Envelope seed 1236 (dog, τ 0.048 s): the 0.1 mm margin sized for τ 0.02 s left
the cutter 0.0005 mm below the floor, ``force_implausible`` in retraction."""
UNLOAD_STOP_S = 0.07
"""v·``UNLOAD_STOP_S`` is the unload's coast after its stop (``insertion_dura.STOP_DELAY_S``'s arm and
loop terms with a margin), so the floor's margin grows with a faster retraction."""

INSERTION_ARRIVAL_TOLERANCE_MM = 0.05
CLEAR_POSE_TOLERANCE_MM = 0.3
PATH_END_MARGIN_MM = 0.0
"""Milling ends when the cutter's path position reaches path_mm plus this."""
BREAKTHROUGH_ZONE_MM = 1.0
"""Milling ends when, within this of the planned end (before or after it), the cutter breaks through
into the end's burr hole, and at the latest this far past the planned end: the real path ends where the
bone does, not where the plan says. The burr hole's registration (up to 0.3 mm per axis) and the arm's
calibration (0.1-0.5 mm at the burr hole, 0.1 m from where it was registered) put the real end up to
about 0.6 mm from the planned one; 1 mm leaves a margin. Stopping at the planned end instead would leave
up to that much bone uncut, into which the retraction's exit then pushes the stopped burr (the stall
spring: 200 N/mm, so 0.15 mm of bone trips the 30 N feed limit)."""
BREAKTHROUGH_CUT_FRACTION = 0.5
"""The burr is known to be cutting once the measured feed force reached this fraction of its set-point
in this milling phase; only then can a drop mean a breakthrough (at the start the force is still
rising)."""
BREAKTHROUGH_AIR_FRACTION = 0.2
"""A breakthrough: the measured feed force has fallen below this fraction of its set-point (1 N at the
dog's 5 N, 40 sensor-noise standard deviations above a burr cutting air, 0 ± 0.02 N; a real hard spot
or a thinner stretch changes the force by tens of percent, never to a fifth)."""

SPINDLE_REQUIRED_STAGES = frozenset(
    {Stage.RAISING, Stage.PROBING, Stage.HOOKING, Stage.BACKING_OFF, Stage.SETTLING}
)
"""Engagement's stages in which the spindle must be at speed (it is once spin-up ends)."""

_MILLING, _ENGAGEMENT, _RETRACTION = State.MILLING, State.ENGAGEMENT, State.RETRACTION
"""The states the per-tick properties compare with, as module constants (an enum class's attribute
costs about three times a global's)."""

EventSink = Callable[[str, float, dict[str, Any]], None]


class Tare(Protocol):
    """The force sensor's software tare as the procedure drives it (``loop.sensing.ForceTare``): begun
    at rest in positioning, ``done`` once it holds, ``rejected`` with the reason it was refused."""

    done: bool
    active: bool
    rejected: str | None
    noise_fz_n: float
    """The vertical force's noise measured over the tare (N, 0 before one holds)."""

    def begin(self, samples: int) -> None: ...


PhaseStep = Callable[["ProcedureModel"], Command]
PhaseEntry = Callable[["ProcedureModel"], None]


FREE_AIR_SETTLE_S = 0.25
"""``in_free_air`` begins this long into the descent: five time constants of the slowest arm (0.05 s,
the envelope's), after which the tool's own inertia from the descent's start (a 0.5 kg tool brought to
2 mm/s within 0.05 s: 0.02 N) has decayed below 1e-4 N and reads as no drift."""
FREE_AIR_MARGIN_MM = 0.1
"""``in_free_air`` ends this far above the highest the dura can be: the next tick's sample, read with
the flag of this one, is at most one period's descent lower (0.01 mm at 2 mm/s and 200 Hz)."""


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
    sensor_resolution_n: float = 0.0
    """The F/T sensor's stated resolution (N; the hardware profile's ``channels.ft_resolution_n``, 0: not
    quantised): milling's contact test allows a reading one step above the drag (``bone_contact``)."""

    @property
    def setpoints(self) -> ForceSetpoints:
        return ForceSetpoints(
            vertical_n=self.profile.forces.vertical_desired_n,
            feed_magnitude_n=self.profile.forces.feed_desired_for(self.vref_mm_s),
            vref_mm_s=self.vref_mm_s,
        )


@dataclass(frozen=True, slots=True)
class FaultRecord:
    """A fault as the safety monitor decided it, in the state it was found in (``fault`` for a further
    fault found while already there)."""

    code: str
    state: str
    t_s: float
    detail: str


class ProcedureModel:
    """The model of the state machine. ``state`` is the current state's name (a ``State``'s text)."""

    state: str
    trigger: Callable[..., bool]  # bound by transitions' Machine
    PHASES: ClassVar[dict[str, PhaseStep]] = {}
    """Per state: its per-tick logic (``procedure.Procedure`` fills it from ``phases``)."""
    ENTRY: ClassVar[dict[str, PhaseEntry]] = {}
    """Per state: its entry action, if it has one."""

    def __init__(
        self,
        config: ProcedureConfig,
        controller: MillingController,
        motion: Motion,
        tare: Tare,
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
        self.bone_contact_s: float | None = None
        """When milling's approach met bone (``phases.milling``; None before, or if it never did)."""
        self.approach_velocity_mm_s = feed_physics.approach_velocity_mm_s(
            self.setpoints.vref_mm_s, feed_physics.ASSUMED_VELOCITY_EXPONENT
        )
        """Milling's approach speed v_a (mm/s, ``control.feed_physics``)."""
        self._approach_from_mm = math.nan
        self._bone_contact = BoneContact()
        self.cut_vertical_fraction = 0.0
        """The milling controller's last k̂ (``MillingOutput.cut_vertical_fraction``)."""
        self.drift_frozen: tuple[float, float] | None = None
        """The F/T drift correction held still while k̂ is identified (``phases.milling``)."""
        self.drift_offset: tuple[float, float] | None = None
        """What the observer took up while it was held (``phases.milling``): left to k̂."""
        self.cut_known_s: float | None = None
        """When the milling controller first reported k̂ (``phases.milling``)."""
        self._cutting_seen_s: float | None = None
        """When the measured feed force last showed the burr cutting (``BREAKTHROUGH_CUT_FRACTION``)."""
        self._t_s = 0.0
        self._in: TickInputs | None = None
        self._state_entered_s = 0.0
        self._stage: str = Stage.NONE
        self._stage_state = ""
        self._stage_entered_s = 0.0
        self._move: LinearMove | None = None
        self._settled_since_s: float | None = None
        self._settle_filter = SettleFilter()
        self._at_rest_since_s: float | None = None
        self._raise_start_height_mm = 0.0
        self._engagement_probed = False
        self._engagement_hooked = False
        self._raise_on_dura = False
        """The raise under way began with the foot on the dura (``engagement_hook``)."""
        self._hook_from_s_mm = math.nan
        self._hook_wall_s_mm = math.nan
        self._engagement_extension_s = 0.0
        """What engagement's probe and hook add to its ``timeout_s`` (their moves and one more raise)."""
        """Where engagement's hook met the bone's edge (NaN: it has not; ``edge_stop``)."""
        self._spin_up_mean = SpinUpMean()
        self._unload_start_height_mm = 0.0
        self.insertion_dura_height_mm = math.nan
        """The cutter height where insertion's descent met the dura (NaN: it has not; then it ends at
        the planned depth). ``cranifsm.procedure.insertion_dura``."""
        self.insertion_slid = False
        self._wall_s_mm = math.nan
        """Where insertion's slide met the hole's wall (NaN: it has not)."""
        """Insertion's slide at depth to the path's planned start has ended (``insertion_point``)."""
        self.contact_height_mm = math.nan
        """The cutter height at engagement's sheath contact (NaN before it): the safety layer's dura
        floor and the retraction's unload bound are measured from it."""
        self._path_completed = False
        self._ack_requested = False
        self._operator_confirmed = False
        self._retracting_after_fault = False
        self._spindle = SPINDLE_OFF
        self.machine = Machine(
            model=self,
            states=[MachineState(name, on_enter=["_on_enter"], on_exit=["_on_exit"]) for name in STATES],
            transitions=TRANSITIONS,
            initial=State.IDLE.value,
            auto_transitions=False,
            queued=True,
            send_event=False,
        )
        self.states_visited.append(State.IDLE.value)
        self._completion: dict[str, tuple[str, tuple[Callable[[], bool], ...]]] = {
            str(state): (event, tuple(getattr(self, guard) for guard in guards_of(event, state)))
            for state, event in COMPLETION_EVENT.items()
        }
        """Per state with a completion event: the event and its shared guards as bound methods, looked
        up once (``step`` runs them every tick)."""

    # ------------------------------------------------------------------ public API
    def step(self, inputs: TickInputs) -> Command:
        """Advance the phase logic by one tick and return the command for it.

        Raises ``ProcedureError`` when the phase finds the procedure cannot go on (the loop reports its
        code into the safety monitor) and ``ControllerError`` when the milling controller raised.
        """
        self._t_s = inputs.t_s
        self._in = inputs
        command = self.PHASES[self.state](self)
        completion = self._completion.get(self.state)  # the state after the phase's own transitions
        if completion is not None:
            event, guards = completion
            for guard in guards:  # in order, stopping at the first that refuses (as ``all`` would)
                if not guard():
                    return command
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
        """Carry in one fault of the safety monitor's verdict: enter ``fault`` with ``code`` (the
        monitor's latched fault), or record it as a further fault if already there. The loop calls
        this only with the monitor's decisions, in its order."""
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
        state = self.state
        return state == _MILLING or (state == _ENGAGEMENT and self._stage in SPINDLE_REQUIRED_STAGES)

    @property
    def unload_floor_mm(self) -> float:
        """The lowest height the retraction's unload may lower the cutter to: ``UNLOAD_FLOOR_MARGIN_MM``
        above the safety layer's dura floor (``safety.plausibility.dura_floor_mm``), so the unload
        stops before the floor trips. −inf before the engagement contact."""
        if not math.isfinite(self.contact_height_mm):
            return -math.inf
        rise = self.profile.skull.surface_range_mm[1]
        margin_mm = max(UNLOAD_FLOOR_MARGIN_MM, self.profile.retraction.speed_mm_s * UNLOAD_STOP_S)
        return dura_floor_mm(self.contact_height_mm, max(0.0, rise)) + margin_mm

    @property
    def safe_retraction(self) -> bool:
        """Retracting after an acknowledged fault (the gate then forbids forward feed and the spindle)."""
        return self.state == _RETRACTION and self._retracting_after_fault

    @property
    def latched_fault(self) -> FaultRecord | None:
        """In ``fault``: the fault that entered it this time (a fault after an acknowledged one is the
        later record, not the run's first); None in every other state. Derived from the records: the
        newest one found outside ``fault`` is the one that entered it (further faults are recorded in
        ``fault``)."""
        if self.state != State.FAULT:
            return None
        for record in reversed(self.faults):
            if record.state != State.FAULT:
                return record
        return None

    @property
    def stage(self) -> str:
        """The current phase's stage (a ``Stage``), as of the last step; ``Stage.NONE`` in a state that
        has none of its own (milling, done, aborted: the last stage belongs to an earlier state)."""
        return self._stage if self._stage_state == self.state else Stage.NONE

    @property
    def awaiting_operator(self) -> Awaited | None:
        """What the procedure waits for from a person, as of the last step, or None (also in
        ``fault``, where the loop takes a confirm as the acknowledgement)."""
        if self.state == State.INSERTION and self._stage == Stage.AWAITING_CONFIRM:
            return Awaited.CONFIRM_ALIGNMENT
        if self.state == State.ENGAGEMENT and self._stage == Stage.SPIN_UP and not self.pedal_held():
            return Awaited.HOLD_PEDAL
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
        return self._distance_to_mm(INSERTION_POINT_MM, self.profile.positioning.approach_height_mm) <= (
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
        """The insertion is over: its descent (``descent_over``) and its slide under the edge at depth
        (``insertion_point``)."""
        return self.insertion_slid and self.descent_over()

    def in_free_air(self) -> bool:
        """The F/T sensor touches nothing, as of the last step: the insertion's descent in the burr
        hole, from ``FREE_AIR_SETTLE_S`` after it began while the foot is more than
        ``FREE_AIR_MARGIN_MM`` above where the dura can be (``insertion_dura.DURA_ZONE_TOP_MM``). Its
        readings are then the sensor's drift since the tare (``control.drift``'s free-air rows)."""
        if self.state != State.INSERTION or self._stage != Stage.DESCENDING:
            return False
        if math.isfinite(self.insertion_dura_height_mm):
            return False
        if self._t_s - self._stage_entered_s < FREE_AIR_SETTLE_S:
            return False
        path = self._path()
        return path is not None and path.height_mm > DURA_ZONE_TOP_MM + FREE_AIR_MARGIN_MM

    def descent_over(self) -> bool:
        """The descent is over: it met the dura (``insertion_dura``), or it is at the planned depth."""
        if math.isfinite(self.insertion_dura_height_mm):
            return True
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
        """A breakthrough within ``BREAKTHROUGH_ZONE_MM`` of the planned end, or that far past it."""
        path = self._path()
        if path is None:
            return False
        if path.s_mm >= self.config.path_mm + PATH_END_MARGIN_MM + BREAKTHROUGH_ZONE_MM:
            return True
        if self._broke_through(path.s_mm):
            self._path_completed = True  # the cutter is in the end's burr hole: the path is milled
            return True
        return False

    def _broke_through(self, s_mm: float) -> bool:
        """Whether the burr, cutting earlier in this milling phase, now cuts air near the path's end."""
        i = self._in
        started = self.milling_started_s
        if i is None or started is None or not math.isfinite(i.feed_force_n):
            return False
        magnitude_n = -i.feed_force_n  # the bone resists the feed: the force is negative while cutting
        setpoint_n = self.setpoints.feed_magnitude_n
        if magnitude_n >= BREAKTHROUGH_CUT_FRACTION * setpoint_n:
            self._cutting_seen_s = self._t_s
        cutting_seen = self._cutting_seen_s is not None and self._cutting_seen_s >= started
        near_end = s_mm >= self.config.path_mm - BREAKTHROUGH_ZONE_MM
        return cutting_seen and near_end and magnitude_n < BREAKTHROUGH_AIR_FRACTION * setpoint_n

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
        return i is not None and i.joints is not None and not i.joints.fault and Role.ARM not in i.read_errors

    # ------------------------------------------------------------------ callbacks
    def _on_enter(self, **_: Any) -> None:
        self._state_entered_s = self._t_s
        self.states_visited.append(self.state)
        self._emit("state_entered", self._t_s, {"state": self.state})
        enter = self.ENTRY.get(self.state)
        if enter is not None:
            enter(self)

    def _on_exit(self, **_: Any) -> None:
        self._emit("state_exited", self._t_s, {"state": self.state})

    def _latch_fault(self, code: str, detail: str, values: dict[str, Any]) -> None:
        self.faults.append(FaultRecord(code=code, state=self.state, t_s=self._t_s, detail=detail))
        self._emit(
            "fault_latched", self._t_s, {"code": code, "state": self.state, "detail": detail, **values}
        )

    def _record_further_fault(self, code: str, detail: str, values: dict[str, Any]) -> None:
        if any(f.code == code for f in self.faults):
            return
        self.faults.append(FaultRecord(code=code, state=self.state, t_s=self._t_s, detail=detail))
        self._emit("fault_further", self._t_s, {"code": code, "detail": detail, **values})

    # ------------------------------------------------------------------ helpers for the phases
    def _path(self) -> PathPosition | None:
        return self._in.path if self._in is not None else None

    def _distance_to_mm(self, s_mm: float, height_mm: float) -> float:
        path = self._path()
        if path is None:
            return math.inf
        return math.sqrt((path.s_mm - s_mm) ** 2 + path.lateral_mm**2 + (path.height_mm - height_mm) ** 2)

    def _set_stage(self, stage: Stage) -> None:
        if stage != self._stage:
            self._stage = stage
            self._stage_state = self.state
            self._stage_entered_s = self._t_s
            self._emit("stage", self._t_s, {"state": self.state, "stage": str(stage)})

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
