"""The guided procedure's operator hook: the bridge between the control loop and the operator.

``GuidedRun.on_tick`` is ``execute``'s ``on_tick`` hook. It runs on the loop's thread every tick and
only computes: a ``Snapshot`` for the status line, the measured feed velocity, the stop check after a
fault, the first sight of the held pedal. It never touches the terminal and never blocks, except that
on the fast simulated clock it sleeps one period per tick while the procedure waits for a person (so a
waiting operator does not burn minutes of simulated time, or a CPU core, per second).

The operator's actions (``confirm_alignment``, ``abort``, ``acknowledge``, ``quit``) may be called
from any thread; they are queued and carried out by the next ``on_tick``, which logs each as one
structlog event (``operator_*``) with that tick's values (time, state, forces …) and acts only through
the console's buttons (``SoftwareButtons``) or the run's stop (``Run.stop``). A press made in tick k is
read by the
console in tick k + 1, exactly as a press of the real button between two reads:

- confirm and acknowledge press the console's confirm button (the procedure takes it at insertion
  depth; the loop takes it in ``fault`` as the acknowledgement);
- abort presses the console's abort button: the safety monitor trips ``operator_abort``, the gate
  stops the feed and quick-stops the spindle in that tick, and the arm holds;
- quit, in ``fault``, stops the run (``stop_run``, the script's ``Run.stop``) at the first tick it is in
  ``fault``: the loop ends before its next tick, the arm holding and the spindle off (the loop holds
  and stops them again on its way out).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from cranifsm.logs import logger
from cranifsm.operator.hardware import SoftwareButtons
from cranifsm.operator.status import (
    FeedVelocity,
    Limits,
    SafeStopCheck,
    SafeStopReport,
    Snapshot,
    StatusFeed,
)
from cranifsm.procedure import Procedure
from cranifsm.procedure.io import TickInputs
from cranifsm.procedure.machine import SPINDLE_STOPPED_RPM
from cranifsm.runtime.request import PreparedRun, RunRequest, prepare
from cranifsm.vocabulary import State
from drivers.registry import Hardware

OPERATOR_LOGGER = "cranifsm.operator"


def prepare_guided(request: RunRequest) -> PreparedRun:
    """``cranifsm.runtime.request.prepare`` for a guided run: the procedure waits for the operator's
    confirm at insertion depth (``ProcedureConfig.operator_confirms``). Raises ``InputError``; starts
    nothing."""
    prepared = prepare(request)
    prepared.config = replace(prepared.config, operator_confirms=True)
    return prepared


def limits_of(prepared: PreparedRun) -> Limits:
    """What the status line shows the forces against, for one prepared run."""
    setpoints = prepared.config.setpoints
    limits = prepared.profile.limits
    return Limits(
        vertical_setpoint_n=setpoints.vertical_n,
        feed_setpoint_n=-setpoints.feed_magnitude_n,
        vertical_limit_n=limits.vertical_force_limit_n,
        feed_limit_n=limits.feed_force_limit_n,
        path_mm=prepared.config.path_mm,
    )


class NoSoftwareButtonsError(RuntimeError):
    """The console driver cannot be pressed from software (see ``SoftwareButtons``)."""


class GuidedRun:
    def __init__(
        self, limits: Limits, stop_run: Callable[[], None], *, realtime: bool, period_s: float
    ) -> None:
        """``stop_run`` ends the run (``Run.stop``); it is called on the loop's thread."""
        self.limits = limits
        self._stop_run = stop_run
        self.realtime = realtime
        self.period_s = period_s
        self.latest: Snapshot | None = None
        """The newest tick's snapshot (replaced whole each tick: safe to read from another thread)."""
        self.safe_stop: SafeStopReport | None = None
        """The stop check of the newest fault, once complete."""
        self.quit_requested = False
        """The run ends at the first tick it is in ``fault`` (a quit, or ``stop_when_faulted``)."""
        self._log = logger(OPERATOR_LOGGER)
        self._lock = threading.Lock()
        self._buttons: SoftwareButtons | None = None
        self._actions: list[tuple[str, str, dict[str, Any]]] = []
        self._velocity = FeedVelocity()
        self._milled_mm = 0.0
        self._stop_check: SafeStopCheck | None = None
        self._pedal_seen = False
        self.status_feed: StatusFeed | None = None
        """Under ``--realtime``: the status view's feed to the recording process (``StatusFeed``),
        which draws it; the UI thread then draws none."""

    # ------------------------------------------------------------------ loop thread
    def on_tick(self, inputs: TickInputs, proc: Procedure, hw: Hardware) -> None:
        """Called by the loop every tick, after the safety monitor and before the procedure's step."""
        if self._buttons is None:
            self._attach(hw)
        path = inputs.path
        velocity = self._velocity.update(inputs.t_s, path.s_mm if path is not None else None)
        if proc.milling_started_s is not None and path is not None:
            self._milled_mm = min(self.limits.path_mm, max(self._milled_mm, path.s_mm, 0.0))
        cutter = inputs.cutter
        fault = proc.latched_fault
        tared = proc.tare.done
        snapshot = Snapshot(
            t_s=inputs.t_s,
            state=proc.state,
            stage=proc.stage,
            awaiting=proc.awaiting_operator,
            # The sheath's contact as the controller holds it: the reading less the cut's vertical
            # component (k̂·|feed|, cranifsm.control.contact; 0 until identified).
            vertical_n=inputs.vertical_force_n - proc.cut_vertical_fraction * abs(inputs.feed_force_n)
            if tared
            else math.nan,
            feed_n=inputs.feed_force_n if tared else math.nan,
            feed_velocity_mm_s=velocity,
            milled_mm=self._milled_mm,
            pedal_held=cutter is not None and cutter.pedal_held,
            spindle_enabled=cutter is not None and cutter.enabled,
            spindle_rpm=cutter.spindle_speed_rpm if cutter is not None else math.nan,
            fault_code=fault.code if fault is not None else None,
            fault_detail=fault.detail if fault is not None else "",
            fault_state=fault.state if fault is not None else "",
            fault_t_s=fault.t_s if fault is not None else math.nan,
        )
        self.latest = snapshot
        if self.status_feed is not None:
            self.status_feed.offer(snapshot)
        self._carry_out_actions()
        if snapshot.state == State.ENGAGEMENT and snapshot.pedal_held and not self._pedal_seen:
            self._pedal_seen = True
            self._log.info("operator_pedal_held", t_s=round(inputs.t_s, 3), state=snapshot.state)
        if fault is not None:
            self._watch_stop(fault.code, fault.t_s, snapshot, cutter is not None)
        if self.quit_requested and snapshot.state == State.FAULT:
            self._stop_run()
        if not self.realtime and (snapshot.awaiting is not None or snapshot.state == State.FAULT):
            time.sleep(self.period_s)

    def _attach(self, hw: Hardware) -> None:
        console = hw.console
        if not isinstance(console, SoftwareButtons):
            raise NoSoftwareButtonsError(f"{type(console).__name__} has no press_confirm()/press_abort()")
        self._buttons = console

    def _carry_out_actions(self) -> None:
        with self._lock:
            actions, self._actions = self._actions, []
        buttons = self._buttons
        assert buttons is not None
        for event, action, values in actions:
            log = self._log.warning if action in ("abort", "quit") else self._log.info
            log(event, **values, **self._values())
            if action == "confirm":
                buttons.press_confirm()
            elif action == "abort":
                buttons.press_abort()
            elif action == "quit":
                self.quit_requested = True

    def _watch_stop(self, code: str, fault_t_s: float, s: Snapshot, have_cutter: bool) -> None:
        check = self._stop_check
        if check is None or check.fault_t_s != fault_t_s:
            check = self._stop_check = SafeStopCheck(code, fault_t_s, SPINDLE_STOPPED_RPM)
            self.safe_stop = None
        report = check.update(
            s.t_s, s.feed_velocity_mm_s, s.spindle_enabled if have_cutter else None, s.spindle_rpm
        )
        if report is not None:
            self.safe_stop = report
            log = self._log.info if report.confirmed else self._log.error
            log("safe_stop", t_s=round(s.t_s, 3), fault_t_s=round(fault_t_s, 3), **report.values())

    # ------------------------------------------------------------------ operator actions (any thread)
    def _queue(self, event: str, action: str, **values: Any) -> None:
        with self._lock:
            self._actions.append((event, action, values))

    def _values(self) -> dict[str, Any]:
        s = self.latest
        if s is None:
            return {"state": "not started"}
        return {
            "t_s": round(s.t_s, 3),
            "state": s.state,
            "stage": s.stage,
            "vertical_n": round(s.vertical_n, 3),
            "feed_n": round(s.feed_n, 3),
            "feed_velocity_mm_s": round(s.feed_velocity_mm_s, 4),
            "milled_mm": round(s.milled_mm, 3),
        }

    def log_action(self, event: str, **values: Any) -> None:
        """Log an operator action outside the loop (the start, a quit before it), at once."""
        self._log.info(event, **values, **self._values())

    def confirm_alignment(self, key: str) -> None:
        """The cutter is in the burr hole and aligned: press confirm."""
        self._queue("operator_confirm", "confirm", confirms="alignment", key=key)

    def abort(self, source: str, key: str) -> None:
        """Stop safely: press abort (``source``: ``key`` or the signal's name)."""
        self._queue("operator_abort", "abort", source=source, key=key)

    def acknowledge(self, key: str) -> None:
        """Acknowledge the latched fault: press confirm; the loop starts a safe retraction if nothing
        still trips."""
        s = self.latest
        self._queue("operator_acknowledge", "confirm", key=key, code=s.fault_code if s else None)

    def stop_when_faulted(self) -> None:
        """End the run at the first tick it is in ``fault`` (the script's way out when its UI fails,
        after ``abort``); nothing is logged for it."""
        self.quit_requested = True

    def quit(self, source: str, key: str) -> None:
        """End the run held in fault without a retraction (the arm holds, the spindle is off)."""
        s = self.latest
        self._queue("operator_quit", "quit", source=source, key=key, code=s.fault_code if s else None)
