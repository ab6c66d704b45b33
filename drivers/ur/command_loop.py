"""The UR driver's command loop: carries the newest intent of a one-slot mailbox out through ur-rtde.

``CommandLoop.run()`` is the same code whether it runs on a thread of the driver's process (over any
object with ur-rtde's control methods: the unit tests' stand-in) or as the main loop of the control
process (``drivers.ur.control_process``, over ur-rtde's ``RTDEControlInterface``). It reads the slot,
never writes it (the slot has one writer, the tick), and publishes what it is doing in a ``Status``:

- speedJ for a velocity; a velocity not renewed within ``deadman_s`` is replaced by speedStop (the
  arm stops if the core stops commanding: ``deadman_stops``; the stale intent's sequence number is
  remembered, so the slot stays the tick's alone);
- speedStop on the first hold after motion; later holds (and an idle loop every half watchdog period)
  write the watchdog register, so that the controller's RTDE watchdog stops the program only when the
  loop stops talking;
- every call is published (``call_code``, its start and its bound) while it runs, so the tick can tell
  a stuck call (``URCommandTimeoutError``) without waiting for it.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

LOG = logging.getLogger("drivers.ur")
HOLD = "hold"
"""The intent that holds the arm (otherwise an intent is a tuple of joint speeds, rad/s)."""
CALL_NAMES = ("", "speedJ", "speedStop", "kickWatchdog")
"""``Status.call_code`` -> the ur-rtde call running (0: none)."""
SPEEDJ, SPEEDSTOP, KICK = 1, 2, 3

Intent = tuple[float, ...] | str


@dataclass(frozen=True, slots=True)
class LoopTiming:
    """What the loop needs of the driver's settings (plain floats: it crosses to the control process)."""

    period_s: float
    deadman_s: float
    command_timeout_s: float
    speedj_acceleration_rad_s2: float
    stop_deceleration_rad_s2: float
    watchdog_hz: float
    max_stop_s: float
    """The longest a speedStop can take: the fastest joint's top speed over the deceleration."""


class Slot(Protocol):
    """The mailbox as the loop sees it."""

    def read(self) -> tuple[int, Intent, float]:
        """(sequence number, intent, the tick's clock when it was posted)."""

    def wait(self, timeout_s: float) -> bool:
        """Wait for a post (True) or the timeout (False)."""

    def closing(self) -> bool:
        """The driver is closing: the loop returns."""

    def program_running(self) -> bool:
        """The control script runs (the tick's last read says so)."""


class Status(Protocol):
    """What the loop publishes (attributes; the control process's are in shared memory)."""

    call_code: int
    call_started_s: float
    call_bound_s: float
    deadman_stops: int
    command_failures: int
    command_calls: int
    max_command_call_s: float


@dataclass
class LocalStatus:
    """A ``Status`` for a loop on a thread of the driver's own process."""

    call_code: int = 0
    call_started_s: float = 0.0
    call_bound_s: float = 0.0
    deadman_stops: int = 0
    command_failures: int = 0
    command_calls: int = 0
    max_command_call_s: float = 0.0


class CommandLoop:
    """Runs ``control``'s calls for the intents of ``slot`` until the slot says it is closing."""

    def __init__(
        self,
        control: Any,
        slot: Slot,
        status: Status,
        timing: LoopTiming,
        where: str,
        clock: Callable[[], float],
        *,
        requests: Callable[[], None] | None = None,
    ) -> None:
        self._control = control
        self._slot = slot
        self._status = status
        self._t = timing
        self._where = where
        self._clock = clock
        self._requests = requests

    def run(self) -> None:
        t, slot, control = self._t, self._slot, self._control
        kick_s = 0.5 / t.watchdog_hz
        holding = True
        last_sent: Intent = HOLD
        deadman_seq = -1
        while not slot.closing():
            woke = slot.wait(min(kick_s, t.deadman_s / 2.0))
            if slot.closing():
                break
            if self._requests is not None:
                self._requests()
            seq, intent, intent_s = slot.read()
            if seq == deadman_seq:
                intent = HOLD
            if not slot.program_running() or not connected(control):
                # The script stopped or the link is down (read_state reports it): ur-rtde would refuse
                # every call (printing a line for each), or wait for an answer that cannot come.
                holding = True
                last_sent = HOLD
                continue
            stale = self._clock() - intent_s > t.deadman_s
            if isinstance(intent, tuple) and not stale:
                if intent != last_sent or woke:
                    self._do(
                        SPEEDJ,
                        t.command_timeout_s,
                        control.speedJ,
                        list(intent),
                        t.speedj_acceleration_rad_s2,
                        t.period_s,
                    )
                    last_sent = intent
                holding = False
                continue
            if isinstance(intent, tuple):
                self._status.deadman_stops += 1
                LOG.warning(
                    "%s: no new velocity for %.0f ms: stopping the arm", self._where, t.deadman_s * 1e3
                )
                deadman_seq = seq
            if not holding:
                self._do(
                    SPEEDSTOP,
                    t.command_timeout_s + t.max_stop_s,
                    control.speedStop,
                    t.stop_deceleration_rad_s2,
                )
                holding = True
                last_sent = HOLD
            else:
                self._do(KICK, t.command_timeout_s, control.kickWatchdog)

    def _do(self, code: int, bound_s: float, call: Callable[..., Any], *args: Any) -> None:
        s = self._status
        s.call_bound_s = bound_s
        s.call_started_s = self._clock()
        s.call_code = code
        try:
            ok = call(*args)
        except Exception as exc:  # ur-rtde raises RuntimeError for a lost link
            s.command_failures += 1
            LOG.error("%s: %s failed: %s", self._where, CALL_NAMES[code], exc)
        else:
            if ok is False:
                s.command_failures += 1
        finally:
            elapsed_s = self._clock() - s.call_started_s
            s.call_code = 0
            s.command_calls += 1
            if elapsed_s > s.max_command_call_s:
                s.max_command_call_s = elapsed_s


def shutdown(control: Any, stop_deceleration_rad_s2: float, where: str, receive: Any = None) -> None:
    """Stop the arm, end the control script and disconnect (each step logged if it fails)."""
    steps: list[tuple[str, Callable[[], Any]]] = []
    if connected(control):
        steps += [
            ("speedStop", lambda: control.speedStop(stop_deceleration_rad_s2)),
            ("stopScript", control.stopScript),
        ]
    steps.append(("control disconnect", control.disconnect))
    if receive is not None:
        steps.append(("receive disconnect", receive.disconnect))
    for name, call in steps:
        try:
            call()
        except Exception as exc:
            LOG.warning("%s: %s at close: %s", where, name, exc)


def connected(control: Any) -> bool:
    try:
        return bool(control.isConnected())
    except Exception:
        return False


def finite(values: tuple[float, ...]) -> bool:
    return math.isfinite(sum(values))
