"""A Universal Robots arm through ur-rtde: an ``Arm`` whose tick never waits on the controller.

Reading (``read_state``): ur-rtde's ``RTDEReceiveInterface`` keeps the newest RTDE data package in
memory (its own thread reads the socket); the hook copies ``timestamp``, ``actual_q``, ``actual_qd``,
``actual_TCP_force`` and ``safety_mode``/``runtime_state`` from it (a few µs). Its getters go on
returning the last values after the link is lost, so the RTDE ``timestamp`` (the controller's clock,
one step per 2 ms cycle on an e-Series) must advance:

- a read whose timestamp did not change is a stale read (``counters.stale_reads``, by ``Arm``);
- no change for longer than ``stale_timeout_s`` (default 25 RTDE periods, 50 ms: see the family) is a
  lost link: ``URLinkLostError`` from every read until it advances again, ``counters.timeouts`` counting
  each silent period once; a receive interface that reports itself disconnected is one at once.
- ``counters.frames`` counts reads that brought a new package, ``sequence_gaps`` the controller cycles
  skipped between two reads beyond what the read period explains (timestamp steps over one period).

``JointState.t_s`` is the controller's timestamp; ``fault`` is set when ``safety_mode`` is not normal or
reduced (``fault_code`` = the safety mode: 3 protective stop, 7 emergency stop, 8 violation, 9 fault)
or when the control script is not running (``FAULT_PROGRAM_STOPPED``); ``external_force_n`` is
``actual_TCP_force``'s force, base frame, times ``force_sign``.

Commanding: ``speedJ`` returns in ~0.1 ms in steady state, but ur-rtde waits inside it (up to 3 s) when
the script is not ready, reconnects inside it when the link broke, and ``speedStop`` waits until the
arm has stopped. So neither runs in the tick: ``command_velocity`` and ``hold`` post the newest intent
to a single-slot mailbox (the latest wins; a post costs a few µs) and a command loop
(``drivers.ur.command_loop``) carries it out: speedJ, speedStop on the first hold, the watchdog kick,
the deadman (a velocity not renewed within ``deadman_s`` becomes a speedStop: ``deadman_stops``).

Where the loop runs is the command link's choice. ``open_ur`` gives the driver a ``ControlProcess``
(``drivers.ur.control_process``): ur-rtde's control interface in a child process, because ur-rtde can
abort the process it runs in after a killed connection; the child's end is a lost link here
(``URLinkLostError`` from every read and command, ``counters.timeouts`` once) and the controller's RTDE
watchdog stops the arm. A ``control`` object given directly (the unit tests' stand-in) runs the loop on
a thread (``ThreadLink``). Either way:

- a call still running after its bound (``command_timeout_s``; speedStop's plus the time to stop at
  ``stop_deceleration``) makes ``command_velocity`` raise ``URCommandTimeoutError`` (``timeouts``);
- ``hold()`` never raises and never waits: it posts the hold.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.dh import ArmModel
from drivers.interfaces import Arm
from drivers.types import ArmCommand, JointState
from drivers.ur.command_loop import (
    CALL_NAMES,
    HOLD,
    CommandLoop,
    Intent,
    LocalStatus,
    LoopTiming,
    finite,
    shutdown,
)
from drivers.ur.errors import URCommandTimeoutError, URLinkLostError

LOG = logging.getLogger("drivers.ur")
SAFETY_NORMAL = 1
SAFETY_REDUCED = 2
RUNTIME_PLAYING = 2
FAULT_PROGRAM_STOPPED = 1000
"""``fault_code`` when the control script is not running (not a UR safety mode: those are 1-11)."""
CLOSE_TIMEOUT_S = 5.0
"""How long ``close()`` waits for each of ur-rtde's shutdowns on this process's threads (the thread
link's stop and disconnect, the receive interface's disconnect: about 0.5 s each when healthy)."""
_UNFINISHED: list[tuple[threading.Thread, Any]] = []
"""Shutdowns that did not finish in time, with what they hold (see ``_bounded``)."""


@dataclass(frozen=True, slots=True)
class URArmSettings:
    """The driver's timing and motion parameters (the family checks and documents them)."""

    rtde_rate_hz: float
    stale_timeout_s: float
    deadman_s: float
    command_timeout_s: float
    speedj_acceleration_rad_s2: float
    stop_deceleration_rad_s2: float
    watchdog_hz: float
    force_sign: float = 1.0


class URArm(Arm):
    """A UR arm over an opened ``receive`` and ``control`` interface of ur-rtde (see the module)."""

    def __init__(
        self,
        model: ArmModel,
        receive: Any,
        control: Any,
        settings: URArmSettings,
        *,
        where: str = "UR",
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """``control`` is a command link (``ControlProcess``, or anything with its methods) or an
        object with ur-rtde's control methods, which then runs on a ``ThreadLink``. A
        ``ControlProcess`` compares the tick's clock with its own ``time.monotonic``: keep ``clock``."""
        super().__init__()
        self._model = model
        self._receive = receive
        self._s = settings
        self._where = where
        self._clock = clock
        self._period_s = 1.0 / settings.rtde_rate_hz
        self._last_ts = math.nan
        self._last_advance_s = clock()
        self._silent = False
        self._link_ended = False
        self._program_running = True
        self._stuck = False
        self._link: Any = (
            control
            if hasattr(control, "ended")
            else ThreadLink(control, loop_timing(model, settings), where, clock)
        )

    @property
    def model(self) -> ArmModel:
        return self._model

    # ----------------------------------------------------------------------------------------------
    # Reading

    def _read_state(self) -> JointState:
        r = self._receive
        now_s = self._clock()
        self._check_link(now_s)
        if not r.isConnected():
            self._lost(now_s)
            raise URLinkLostError(f"{self._where}: the RTDE receive link is closed")
        ts = float(r.getTimestamp())
        if ts != self._last_ts:
            c = self.counters
            if self._last_ts == self._last_ts:  # not the first read
                skipped = round((ts - self._last_ts) / self._period_s) - 1
                expected = round((now_s - self._last_advance_s) / self._period_s) - 1
                if skipped > expected + 1:
                    c.sequence_gaps += skipped - max(expected, 0)
            c.frames += 1
            self._last_ts = ts
            self._last_advance_s = now_s
            self._silent = False
        elif now_s - self._last_advance_s > self._s.stale_timeout_s:
            self._lost(now_s)
            silent_ms = (now_s - self._last_advance_s) * 1000.0
            raise URLinkLostError(
                f"{self._where}: the RTDE timestamp has not advanced for {silent_ms:.0f} ms "
                f"(limit {self._s.stale_timeout_s * 1000.0:.0f} ms)"
            )
        q = r.getActualQ()
        qd = r.getActualQd()
        force = r.getActualTCPForce()
        safety = int(r.getSafetyMode())
        running = int(r.getRuntimeState()) == RUNTIME_PLAYING
        if running != self._program_running:
            self._program_running = running
            self._link.set_program_running(running)
        if safety not in (SAFETY_NORMAL, SAFETY_REDUCED):
            fault, code = True, safety
        elif not running:
            fault, code = True, FAULT_PROGRAM_STOPPED
        else:
            fault, code = False, 0
        sign = self._s.force_sign
        return JointState(
            t_s=ts,
            positions_rad=np.array(q, dtype=float),
            velocities_rad_s=np.array(qd, dtype=float),
            fault=fault,
            fault_code=code,
            external_force_n=(sign * force[0], sign * force[1], sign * force[2]),
        )

    def _lost(self, now_s: float) -> None:
        if self._link_ended:
            return  # counted once, when the command link ended
        if not self._silent:
            self._silent = True
            self.counters.timeouts += 1

    # ----------------------------------------------------------------------------------------------
    # Commanding (the tick's side: post only)

    def _command_velocity(self, command: ArmCommand) -> None:
        self._check_link(self._clock())
        self._check_stuck()
        values = tuple(float(v) for v in command.joint_velocities_rad_s)
        if len(values) != self._model.dof:
            raise ValueError(f"command has {len(values)} joint velocities for {self._model.dof} joints")
        if not finite(values):
            self._post(HOLD)  # a controller refuses such a command; hold instead
            return
        self._post(values)

    def _hold(self) -> None:
        self._post(HOLD)

    def _post(self, intent: Intent) -> None:
        self._link.post(intent, self._clock())

    def _check_link(self, now_s: float) -> None:
        why = self._link.ended()
        if why is not None:
            if not self._link_ended:
                self._lost(now_s)
                self._link_ended = True
            raise URLinkLostError(f"{self._where}: {why}")

    def _check_stuck(self) -> None:
        status = self._link.status
        code = status.call_code
        if code == 0:
            self._stuck = False
            return
        running_s = self._clock() - status.call_started_s
        bound_s = status.call_bound_s
        if running_s > bound_s:
            if not self._stuck:
                self._stuck = True
                self.counters.timeouts += 1
            raise URCommandTimeoutError(
                f"{self._where}: {CALL_NAMES[code]} has not returned for {running_s * 1000:.0f} ms "
                f"(limit {bound_s * 1000:.0f} ms)"
            )

    # ----------------------------------------------------------------------------------------------
    # The command loop's figures

    @property
    def command_in_progress(self) -> str | None:
        """The ur-rtde call the command loop is in, or None."""
        return CALL_NAMES[self._link.status.call_code] or None

    @property
    def deadman_stops(self) -> int:
        return int(self._link.status.deadman_stops)

    @property
    def command_failures(self) -> int:
        return int(self._link.status.command_failures)

    @property
    def command_calls(self) -> int:
        return int(self._link.status.command_calls)

    @property
    def max_command_call_s(self) -> float:
        return float(self._link.status.max_command_call_s)

    def stop_script(self) -> None:
        """End the control script on the controller (bring-up and tests; the next reads report it)."""
        self._link.stop_script()

    def close(self) -> None:
        """Stop the arm, end the control script and disconnect, each link within its bound
        (``CLOSE_TIMEOUT_S``): the command link first, then the receive interface."""
        self._link.close()
        _bounded("receive disconnect", self._receive.disconnect, self._where)


def loop_timing(model: ArmModel, settings: URArmSettings) -> LoopTiming:
    """The command loop's timing from the driver's settings."""
    return LoopTiming(
        period_s=1.0 / settings.rtde_rate_hz,
        deadman_s=settings.deadman_s,
        command_timeout_s=settings.command_timeout_s,
        speedj_acceleration_rad_s2=settings.speedj_acceleration_rad_s2,
        stop_deceleration_rad_s2=settings.stop_deceleration_rad_s2,
        watchdog_hz=settings.watchdog_hz,
        max_stop_s=float(np.max(model.max_velocity_rad_s)) / settings.stop_deceleration_rad_s2,
    )


class ThreadLink:
    """The command loop on a thread of this process, over a ``control`` object with ur-rtde's control
    methods (the unit tests' stand-in; ``open_ur`` uses ``ControlProcess``)."""

    def __init__(self, control: Any, timing: LoopTiming, where: str, clock: Callable[[], float]) -> None:
        self._control = control
        self._timing = timing
        self._where = where
        self.status = LocalStatus()
        self._seq = 0
        self._post_lock = threading.Lock()
        self._mail: tuple[int, Intent, float] = (0, HOLD, clock())
        self._wake = threading.Event()
        self._closing = False
        self._running = True
        self._loop = CommandLoop(control, self, self.status, timing, where, clock)
        self._thread = threading.Thread(target=self._loop.run, name="ur-command", daemon=True)
        self._thread.start()

    # the loop's Slot
    def read(self) -> tuple[int, Intent, float]:
        return self._mail

    def wait(self, timeout_s: float) -> bool:
        woke = self._wake.wait(timeout_s)
        self._wake.clear()
        return woke

    def closing(self) -> bool:
        return self._closing

    def program_running(self) -> bool:
        return self._running

    # the driver's side
    def post(self, intent: Intent, t_s: float) -> None:
        with self._post_lock:  # the tick and the watchdog may post from two threads
            self._seq += 1
            self._mail = (self._seq, intent, t_s)  # one assignment: the loop sees a whole intent
        self._wake.set()

    def set_program_running(self, running: bool) -> None:
        self._running = running

    def ended(self) -> str | None:
        return None

    def stop_script(self) -> None:
        self._control.stopScript()

    def close(self) -> None:
        self._closing = True
        self._wake.set()
        t = self._timing
        self._thread.join(timeout=t.command_timeout_s + t.max_stop_s + 1.0)
        _bounded(
            "control shutdown",
            lambda: shutdown(self._control, t.stop_deceleration_rad_s2, self._where),
            self._where,
        )


def _bounded(name: str, call: Callable[[], Any], where: str) -> None:
    """Run ``call`` on a thread for at most ``CLOSE_TIMEOUT_S``; if it has not finished, leave it
    running (logged), its objects kept alive so that no garbage collection runs blocking destructors."""

    def run() -> None:
        try:
            call()
        except Exception as exc:
            LOG.warning("%s: %s at close: %s", where, name, exc)

    thread = threading.Thread(target=run, name=f"ur-{name}", daemon=True)
    thread.start()
    thread.join(timeout=CLOSE_TIMEOUT_S)
    if thread.is_alive():
        LOG.error("%s: %s did not finish within %.0f s; left running", where, name, CLOSE_TIMEOUT_S)
        _UNFINISHED.append((thread, call))
