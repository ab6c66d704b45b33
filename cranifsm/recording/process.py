"""``RecorderProcess``: a run's recording written by a separate process, fed through a bounded pipe.

Under ``--realtime`` nothing but the tick may run on the control thread's interpreter: a worker thread
that compresses and writes chunks still takes the GIL back from the loop between its calls, and a log
line written to a full terminal or pipe blocks the thread that writes it. So the loop's process only
encodes each tick's message (``tick_message``, one ``orjson.dumps``) and hands it to a child process
(``python -m cranifsm.recording.service``) in one non-blocking ``os.write``; the child runs the
ordinary ``Recorder`` (chunking, zstd, the MCAP file) and renders and writes the log lines to its
standard error: the loop's process hands over each log event as it was logged (``ship_logs``: its
method, its wall time and its values, pickled in one frame), never a rendered line.

The pipe is the bounded queue (``PIPE_BYTES``, about 2 s of 200 Hz ticks). When it is full the tick's
record is dropped and counted (``dropped_ticks``, in the recording's end message and the run's
summary as ``recording_dropped``; a log event in ``dropped_log_lines``, the summary's ``log_dropped``
and a ``log_dropped`` line once the run is over); the tick never waits. Frames never interleave: a
frame is written whole, or its unwritten rest is kept and written before any later frame
(``_pending``), and while a rest is pending new ticks are dropped.

Crash safety is the recorder's: a chunk is closed at most 0.5 s of wall time after it opened. The
child asks the kernel for a signal when the loop's process dies (``PR_SET_PDEATHSIG``); it then reads
what the pipe still holds without waiting for more, writes those log lines and ends, so a ``kill -9``
of the run loses no log line it had handed over (a frame is one ``os.write`` of at most ``PIPE_BUF``
bytes for every log event but a huge one: in the pipe whole or not at all), and leaves the recording
as the in-process writer would (closed chunks; the open chunk is lost).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pickle
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Final

import orjson
import structlog
from structlog.typing import EventDict, WrappedLogger

from cranifsm.logs import current_format, logger, render, ship
from cranifsm.loop.tick import TickOutcome
from cranifsm.recording.tick_message import tick_message
from cranifsm.recording.writer import encode, event_messages

FRAME_HEADER: Final = struct.Struct("<BI")
"""A frame: its kind (one byte) and its payload's length (bytes); the payload follows."""
TICK_HEADER: Final = struct.Struct("<Qdq")
"""A tick frame's payload starts with the tick's index, its loop time (s) and its publish time (ns)."""
TICK_FRAME_HEADER: Final = struct.Struct("<BIQdq")
"""A tick frame's ``FRAME_HEADER`` and ``TICK_HEADER`` in one, packed at once in the tick (the same
bytes as the two: a struct's ``<`` has no padding)."""
EVENT_HEADER: Final = struct.Struct("<dqI")
"""An event frame's payload: loop time (s), publish time (ns), the length of the event message; then
the event message and the log line."""

START: Final = 1
TICK: Final = 2
EVENT: Final = 3
LOG: Final = 4
FINISH: Final = 5
STATUS: Final = 6
"""The operator's status view (``operator.status.encode_view``): the child draws it on its stderr."""
LOG_EVENT: Final = 7
"""A log event to render (``ship_logs``): pickled
``(json_lines, colors, method_name, time_ns, event_dict)``."""
READY: Final = b"R"
START_FAILED: Final = b"F"
"""Sent instead of ``READY`` when the file cannot take its start, followed by the reason (one line)."""
LOG_JSON_ENV: Final = "CRANIFSM_RECORDING_LOG_JSON"
"""The child's own log lines (a failed write) as JSON lines ("1") or console lines ("0"), as the run's."""
"""What the child writes on its standard output once it is ready for ticks."""

PIPE_BYTES: Final = 1 << 20
"""The pipe's capacity asked for (Linux ``F_SETPIPE_SZ``; the default 64 KiB otherwise). A tick frame
is about 2 kB, so 1 MiB holds about 2.5 s of 200 Hz ticks: far more than the child needs to catch up
after a chunk's compression (milliseconds)."""
F_SETPIPE_SZ: Final = 1031
CHILD_EXIT_TIMEOUT_S: Final = 60.0
"""``finish`` waits this long for the child to write the summary and footer and exit."""


class RecorderProcessError(OSError):
    """The recording process could not be started."""


def frame(kind: int, payload: bytes) -> bytes:
    return FRAME_HEADER.pack(kind, len(payload)) + payload


class RecorderProcess:
    """The ``Recorder``'s interface (``start``, ``tick``, ``event``, ``finish``, ``failed``, ``ticks``),
    with the file written by a child process. ``dropped_ticks``/``dropped_events``: records the full
    pipe did not take. ``ship_logs``: structlog's processor that hands each log line to the child, which
    renders and writes it to its standard error (``dropped_log_lines``: those the full pipe did not take)."""

    def __init__(self, path: Path | None, period_s: float, view: str | None = None) -> None:
        """``path`` None: no recording, the child only writes the log lines. ``view``: the status
        view the child draws the ``status`` frames with (``MODULE:CLASS``, ``service.load_view``)."""
        self.path = path
        self.period_s = period_s
        self.failed: str | None = None
        self.ticks = 0
        self.dropped_ticks = 0
        self.dropped_events = 0
        self.dropped_status = 0
        self.dropped_log_lines = 0
        self._pending = b""
        self._finished = False
        self._log = logger("cranifsm.recording")
        try:
            self._child = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "cranifsm.recording.service",
                    "-" if path is None else str(path),
                    repr(period_s),
                    str(os.getpid()),
                    *([view] if view is not None else []),
                ],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                env=_child_env(),
            )
        except OSError as exc:
            raise RecorderProcessError(f"cannot start the recording process: {exc}") from exc
        assert self._child.stdin is not None
        self._pipe = self._child.stdin
        self._fd = self._pipe.fileno()
        # Not Linux, or above /proc/sys/fs/pipe-max-size: the default capacity.
        with contextlib.suppress(OSError):
            fcntl.fcntl(self._fd, F_SETPIPE_SZ, PIPE_BYTES)
        os.set_blocking(self._fd, False)

    # ------------------------------------------------------------------ the loop's side (never blocks)
    def tick(self, outcome: TickOutcome) -> None:
        """Hand one tick's encoded message to the child, or drop and count it."""
        data = encode(tick_message(outcome))
        header = TICK_FRAME_HEADER.pack(
            TICK, TICK_HEADER.size + len(data), outcome.tick, outcome.inputs.t_s, time.time_ns()
        )
        if self._send(header + data):  # one pack and one copy: the frame of ``frame(TICK, ...)``
            self.ticks += 1
        else:
            self.dropped_ticks += 1

    def event(self, t_s: float, event: str, procedure_state: str, values: dict[str, Any]) -> None:
        message, line = event_messages(t_s, event, procedure_state, values)
        payload = EVENT_HEADER.pack(t_s, time.time_ns(), len(message)) + message + line
        if not self._send(frame(EVENT, payload)):
            self.dropped_events += 1

    def status(self, payload: bytes) -> bool:
        """Hand one status view frame to the child (``operator.status.StatusFeed``'s ``send``); False,
        counted in ``dropped_status``, when the pipe did not take it. Never blocks."""
        if self._send(frame(STATUS, payload)):
            return True
        self.dropped_status += 1
        return False

    def ship_logs(self) -> contextlib.AbstractContextManager[None]:
        """Within the block, log events are handed to the child to render and write
        (``logs.ship``); a full pipe drops the line and counts it in ``dropped_log_lines``."""
        return ship(self._ship_log)

    def _ship_log(self, _logger: WrappedLogger, method_name: str, event_dict: EventDict) -> EventDict:
        """The one processor while logs are shipped: one pickle and one non-blocking write; the line
        is rendered here only when the child could not render it the same (a traceback to format, a
        value that does not pickle)."""
        time_ns = time.time_ns()
        fmt = current_format()
        data: bytes | None = None
        if "exc_info" not in event_dict and "stack_info" not in event_dict:
            try:
                payload = pickle.dumps(
                    (fmt.json_lines, fmt.colors, method_name, time_ns, event_dict), pickle.HIGHEST_PROTOCOL
                )
                data = frame(LOG_EVENT, payload)
            except (pickle.PicklingError, TypeError, AttributeError):
                data = None
        if data is None:
            data = frame(LOG, (render(fmt, method_name, time_ns, event_dict) + "\n").encode())
        if not self._send(data):
            self.dropped_log_lines += 1
        raise structlog.DropEvent

    def _send(self, data: bytes) -> bool:
        """Write one whole frame now, or keep its unwritten rest; False: dropped (the pipe is full, a
        rest is still pending, or the child is gone)."""
        if self.failed is not None:
            return False
        if self._pending and not self._flush_pending():
            return False
        try:
            written = os.write(self._fd, data)
        except BlockingIOError:
            return False
        except OSError as exc:  # the child died: the recording ends, the run goes on
            self._fail(exc)
            return False
        if written < len(data):
            self._pending = data[written:]
        return True

    def _flush_pending(self) -> bool:
        try:
            written = os.write(self._fd, self._pending)
        except BlockingIOError:
            return False
        except OSError as exc:
            self._fail(exc)
            return False
        self._pending = self._pending[written:]
        return not self._pending

    # ------------------------------------------------------------------ before and after the run (blocking)
    def start(self, run_start: dict[str, Any], metadata: dict[str, dict[str, str]]) -> None:
        """Send the run's start and metadata, and wait until the child has written the header, channels
        and metadata: its start-up (imports, a few hundred ms of CPU) is over before the loop starts,
        instead of competing with its first ticks."""
        self._blocking_write(frame(START, orjson.dumps({"run_start": run_start, "metadata": metadata})))
        self.wait_ready()

    def wait_ready(self) -> None:
        """Wait for the child's ready byte (sent once it has handled the start frame, or at once without
        a recording); ``failed`` is set when it exited instead. A start the file could not take
        (``START_FAILED``) sets ``failed`` to the child's reason without a log line: the caller refuses
        the run with it (``runtime.execute``)."""
        assert self._child.stdout is not None
        answer = self._child.stdout.read(1)
        if answer == READY or self.failed is not None:
            return
        if answer == START_FAILED:
            self.failed = self._child.stdout.read().decode(errors="replace").strip()
            return
        self.failed = f"the recording process ended before it was ready (status {self._child.wait()})"
        self._log.error("recording_failed", path=str(self.path), error=self.failed)

    def finish(self, run_end: dict[str, Any]) -> None:
        """Send the run's end (with the dropped counts), close the pipe and wait for the child to write
        the summary and footer. Once only."""
        if self._finished:
            return
        self._finished = True
        end = {**run_end, "dropped_ticks": self.dropped_ticks, "dropped_events": self.dropped_events}
        if self.failed is None:
            self._blocking_write(self._pending + frame(FINISH, encode(end)))
            self._pending = b""
        with contextlib.suppress(OSError):
            self._pipe.close()
        try:
            code = self._child.wait(timeout=CHILD_EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._child.kill()
            code = self._child.wait()
        if code != 0 and self.failed is None:
            self.failed = f"the recording process exited with status {code}"
            self._log.error("recording_failed", path=str(self.path), error=self.failed)
        if self.dropped_ticks or self.dropped_events:
            self._log.warning(
                "recording_dropped", ticks=self.dropped_ticks, events=self.dropped_events, path=str(self.path)
            )
        if self.dropped_log_lines:
            self._log.warning("log_dropped", lines=self.dropped_log_lines)

    def _blocking_write(self, data: bytes) -> None:
        if self.failed is not None:
            return
        os.set_blocking(self._fd, True)
        try:
            self._pipe.write(data)
            self._pipe.flush()
        except OSError as exc:
            self._fail(exc)
        finally:
            if not self._finished:
                os.set_blocking(self._fd, False)

    def _fail(self, exc: BaseException) -> None:
        if self.failed is None:
            self.failed = f"{type(exc).__name__}: {exc}"
            self._log.error("recording_failed", path=str(self.path), error=self.failed)


def _child_env() -> dict[str, str]:
    """The child imports the same ``cranifsm`` as this process (its source tree first on the path) and
    writes its own log lines in this process's format."""
    import cranifsm

    tree = str(Path(cranifsm.__file__).resolve().parent.parent)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, (tree, env.get("PYTHONPATH"))))
    env[LOG_JSON_ENV] = "1" if current_format().json_lines else "0"
    return env
