"""ur-rtde's control interface in a process of its own, so that its abort ends only that process.

ur-rtde 1.6.5 aborts the process it runs in (``terminate called without an active exception``, from
its control interface's reconnect thread) in about one of six runs after a killed connection. In the
control process that abort ends the command loop only: the driver (the control process's parent, where
the tick, the receive interface and the run's summary live) sees the process gone and reports a lost
link (``URLinkLostError``, the safety layer's ``arm_comm_lost``), and its ``hold()``/``stop()`` stay
final. The arm itself is then stopped by the controller: the control script's RTDE watchdog
(``setWatchdog``, ``watchdog_hz``: the script stops when its command register goes unwritten for one
watchdog period) and speedj's own timeout (each speedJ is good for one RTDE period unless renewed).

The parent and the child share (``multiprocessing`` "spawn": the parent has threads, which ``fork``
would copy half-locked):

- the **slot** (shared memory, one writer: the tick): the newest intent, its sequence number and the
  tick's clock when it was posted (``time.monotonic``: one clock for every process of the machine), the
  script's running state from the tick's last read, and the closing and stop-script requests. The
  writer bumps the sequence number to odd before it writes and to even after (a seqlock), so the reader
  never takes half of two intents and the writer never waits for the reader.
- the **wake-up** (a socketpair, non-blocking at the tick's end): one byte per post; a full socket
  means the loop is behind and will read the newest intent anyway, so the byte is dropped. End of file
  at the child's end means the parent is gone: the loop stops the arm and ends.
- the **status** (shared memory, one writer: the loop): the call running and since when, the counters.
- the **set-up answer** (a pipe, once): ready, or one line of what went wrong.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import math
import multiprocessing
import os
import select
import signal
import socket
import threading
import time
from multiprocessing.connection import Connection
from typing import Any

from drivers.ur.command_loop import HOLD, CommandLoop, Intent, LoopTiming, shutdown
from drivers.ur.errors import URSetupError

LOG = logging.getLogger("drivers.ur")
SETUP_TIMEOUT_S = 30.0
"""How long the control process may take to construct ur-rtde's control interface (it connects,
uploads the control script and waits for it to start: about 1 s on a healthy controller, ur-rtde's own
waits add up to a few seconds) and to set the watchdog; after that the open fails."""
CLOSE_TIMEOUT_S = 5.0
"""How long ``close()`` waits for the control process to stop the arm and disconnect (about 1 s when
healthy; ur-rtde's disconnects wait 0.5 s each); after that the process is killed."""
KILL_TIMEOUT_S = 2.0
SEQLOCK_TRIES = 1000
# The slot's layout (doubles).
_SEQ, _KIND, _INTENT_S, _CLOSING, _RUNNING, _STOP_SCRIPT, _SPEEDS = range(7)
# The status's layout (doubles).
_STATUS_FIELDS = (
    "call_code",
    "call_started_s",
    "call_bound_s",
    "deadman_stops",
    "command_failures",
    "command_calls",
    "max_command_call_s",
)
_INT_FIELDS = frozenset({"call_code", "deadman_stops", "command_failures", "command_calls"})


class SharedStatus:
    """The loop's ``Status`` over a shared array (attributes read and written by name)."""

    __slots__ = ("_a",)

    def __init__(self, array: Any) -> None:
        object.__setattr__(self, "_a", array)

    def __getattr__(self, name: str) -> Any:
        try:
            value = self._a[_STATUS_FIELDS.index(name)]
        except ValueError:
            raise AttributeError(name) from None
        return int(value) if name in _INT_FIELDS else float(value)

    def __setattr__(self, name: str, value: Any) -> None:
        self._a[_STATUS_FIELDS.index(name)] = float(value)


class _ChildSlot:
    """The slot as the control process reads it (see the module)."""

    def __init__(self, array: Any, dof: int, wake: socket.socket) -> None:
        self._a = array
        self._dof = dof
        self._wake = wake
        self._parent_gone = False
        self._stop_requests = 0.0

    def read(self) -> tuple[int, Intent, float]:
        a = self._a
        for _ in range(SEQLOCK_TRIES):
            seq = a[_SEQ]
            if int(seq) % 2 == 0:
                kind, intent_s = a[_KIND], a[_INTENT_S]
                speeds = tuple(a[_SPEEDS : _SPEEDS + self._dof])
                if a[_SEQ] == seq:
                    return int(seq), (speeds if kind else HOLD), intent_s
            time.sleep(0)
        return int(a[_SEQ]), HOLD, -math.inf  # a writer that never finishes: hold

    def wait(self, timeout_s: float) -> bool:
        try:
            readable, _, _ = select.select([self._wake], [], [], timeout_s)
            if not readable:
                return False
            data = self._wake.recv(4096)
        except OSError:
            data = b""
        if not data:
            self._parent_gone = True
        return bool(data)

    def closing(self) -> bool:
        return self._parent_gone or bool(self._a[_CLOSING])

    def program_running(self) -> bool:
        return bool(self._a[_RUNNING])

    def stop_script_requested(self) -> bool:
        requests = self._a[_STOP_SCRIPT]
        if requests != self._stop_requests:
            self._stop_requests = requests
            return True
        return False


def _child_main(
    host: str,
    rate_hz: float,
    timing: LoopTiming,
    dof: int,
    slot_array: Any,
    status_array: Any,
    wake: socket.socket,
    answer: Connection,
    where: str,
) -> None:
    """The control process: construct ur-rtde's control interface, answer, run the loop, shut down."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles ^C and closes this process
    rtde_control = importlib.import_module("rtde_control")
    try:
        control = rtde_control.RTDEControlInterface(host, rate_hz)
    except (RuntimeError, ValueError) as exc:
        answer.send(("error", f"{where}: ur-rtde's control interface: {_one_line(exc)}"))
        return
    if not control.setWatchdog(timing.watchdog_hz):
        answer.send(("error", f"{where}: the control script did not accept the RTDE watchdog"))
        control.disconnect()
        return
    answer.send(("ready", ""))
    slot = _ChildSlot(slot_array, dof, wake)

    def requests() -> None:
        if slot.stop_script_requested():
            try:
                control.stopScript()
            except Exception as exc:
                LOG.warning("%s: stopScript: %s", where, exc)

    loop = CommandLoop(
        control, slot, SharedStatus(status_array), timing, where, time.monotonic, requests=requests
    )
    loop.run()
    shutdown(control, timing.stop_deceleration_rad_s2, where)
    # ur-rtde's destructors join threads that may still be reconnecting: leave without them.
    os._exit(0)


class ControlProcess:
    """The driver's side of the control process: ``post`` (never blocks), ``status``, ``ended``."""

    def __init__(self, host: str, rate_hz: float, timing: LoopTiming, dof: int, where: str) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._where = where
        self._dof = dof
        self._post_lock = threading.Lock()
        self._slot = ctx.RawArray("d", _SPEEDS + dof)
        self._slot[_RUNNING] = 1.0
        self._status_array = ctx.RawArray("d", len(_STATUS_FIELDS))
        self.status = SharedStatus(self._status_array)
        self._wake, child_wake = socket.socketpair()
        self._wake.setblocking(False)
        answer_r, answer_w = ctx.Pipe(duplex=False)
        self._process = ctx.Process(
            target=_child_main,
            args=(host, rate_hz, timing, dof, self._slot, self._status_array, child_wake, answer_w, where),
            name="ur-control",
            daemon=True,
        )
        self._process.start()
        child_wake.close()
        answer_w.close()
        try:
            self._await_setup(answer_r)
        except BaseException:
            self._kill()
            self._wake.close()
            raise
        finally:
            answer_r.close()

    def _await_setup(self, answer: Connection) -> None:
        if not answer.poll(SETUP_TIMEOUT_S):
            raise URSetupError(
                f"{self._where}: ur-rtde's control interface did not set up within {SETUP_TIMEOUT_S:.0f} s"
            )
        try:
            kind, text = answer.recv()
        except EOFError:
            self._process.join(KILL_TIMEOUT_S)
            raise URSetupError(
                f"{self._where}: ur-rtde's control interface ended its process at set-up "
                f"({_exit_text(self._process.exitcode)})"
            ) from None
        if kind != "ready":
            raise URSetupError(text)

    # The tick's side -------------------------------------------------------------------------------

    def post(self, intent: Intent, t_s: float) -> None:
        """Write the slot (the tick's ``command_velocity``/``hold`` and the watchdog's ``hold`` may post
        from two threads: a lock held for the few writes keeps the seqlock's one writer)."""
        a = self._slot
        with self._post_lock:
            seq = a[_SEQ]
            a[_SEQ] = seq + 1.0
            if isinstance(intent, tuple):
                a[_SPEEDS : _SPEEDS + self._dof] = intent
                a[_KIND] = 1.0
            else:
                a[_KIND] = 0.0
            a[_INTENT_S] = t_s
            a[_SEQ] = seq + 2.0
        with contextlib.suppress(OSError):  # full (the loop is behind) or the process is gone
            self._wake.send(b"\0")

    def set_program_running(self, running: bool) -> None:
        self._slot[_RUNNING] = 1.0 if running else 0.0

    def ended(self) -> str | None:
        """None while the control process runs, else one phrase saying how it ended."""
        code = self._process.exitcode
        if code is None:
            return None
        return f"the control process (ur-rtde's control interface) ended ({_exit_text(code)})"

    def stop_script(self) -> None:
        """Ask the control process to end the control script (bring-up and tests)."""
        self._slot[_STOP_SCRIPT] += 1.0
        with contextlib.suppress(OSError):
            self._wake.send(b"\0")

    def close(self) -> None:
        """Stop the arm, end the script and disconnect, within ``CLOSE_TIMEOUT_S``; then kill."""
        self._slot[_CLOSING] = 1.0
        with contextlib.suppress(OSError):
            self._wake.send(b"\0")
        self._process.join(CLOSE_TIMEOUT_S)
        if self._process.exitcode is None:
            LOG.error(
                "%s: the control process did not end within %.0f s; killed", self._where, CLOSE_TIMEOUT_S
            )
        self._kill()
        self._wake.close()

    def _kill(self) -> None:
        p = self._process
        if p.exitcode is None:
            p.kill()
            p.join(KILL_TIMEOUT_S)


def _exit_text(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"signal {signal.Signals(-code).name}"
        except ValueError:
            return f"signal {-code}"
    return f"exit code {code}"


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__
