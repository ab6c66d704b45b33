"""The recording process (``python -m cranifsm.recording.service PATH PERIOD_S PARENT_PID [VIEW]``): reads the
frames of ``recording.process`` on its standard input, writes the MCAP file with the ordinary
``Recorder``, and the log lines and the operator's status view (``operator.status.StatusView``) to its
standard error. ``PATH`` ``-``: no recording, log lines only.

It asks the kernel for ``SIGTERM`` when its parent, the run, dies (Linux ``PR_SET_PDEATHSIG``; elsewhere
it ends at the pipe's end of file). On that signal it stops waiting for data: it handles the frames the
pipe still holds (every log line the run handed over is written) and ends, so a killed run leaves the
chunks written and the log lines it had logged. An end of file without the run's end frame ends it the
same way: the file stays without its summary and footer, as the in-process writer's would (the reader
recovers it). Exit status 0 when the file
was finished whole, 1 when a write failed, 2 for bad arguments.
"""

from __future__ import annotations

import ctypes
import importlib
import os
import pickle
import signal
import sys
import time
from pathlib import Path
from types import FrameType
from typing import Any, BinaryIO, TextIO

import orjson

from cranifsm.logs import LogFormat, Renderer, configure
from cranifsm.recording.process import (
    EVENT,
    EVENT_HEADER,
    FINISH,
    FRAME_HEADER,
    LOG,
    LOG_EVENT,
    LOG_JSON_ENV,
    READY,
    START,
    START_FAILED,
    STATUS,
    TICK,
    TICK_HEADER,
)
from cranifsm.recording.writer import Recorder

PR_SET_PDEATHSIG = 1


def _drain_at_parents_death(stream: BinaryIO, parent_pid: int) -> None:
    """On ``SIGTERM`` (the parent's death, ``PR_SET_PDEATHSIG``), ``stream`` stops blocking: ``serve``
    handles what the pipe still holds and ends at the first read that would wait. Not waiting matters:
    another process may hold the pipe's write end (a child the run started), so its end of file may
    never come."""

    def no_more_waiting(_signum: int, _frame: FrameType | None) -> None:
        os.set_blocking(stream.fileno(), False)

    signal.signal(signal.SIGTERM, no_more_waiting)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        return  # not Linux: the pipe's end of file ends the process
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        no_more_waiting(signal.SIGTERM, None)


def _read_exact(stream: BinaryIO, size: int) -> bytes | None:
    try:
        data = stream.read(size)
    except BlockingIOError:  # after the parent's death: nothing more to handle
        return None
    return data if data is not None and len(data) == size else None


def _write_line(err: TextIO, view: Any, text: str) -> None:
    if view.drawn and err.isatty():
        err.write("\r\x1b[2K")  # the log line above the status line, which the next frame redraws
    err.write(text)
    err.flush()


def _log_event_line(renderer: Renderer, payload: bytes) -> str:
    """A ``LOG_EVENT`` frame's line, rendered as the run's process would have rendered it."""
    try:
        json_lines, colors, method_name, time_ns, event_dict = pickle.loads(payload)
        return renderer.line(LogFormat(json_lines, colors), method_name, time_ns, event_dict) + "\n"
    except Exception as exc:
        return f"cranifsm: a log line could not be rendered: {type(exc).__name__}: {exc}\n"


class _NoRecording:
    """``PATH`` ``-``: the frames of a recording are ignored."""

    failed: str | None = None

    def __getattr__(self, name: str) -> Any:
        return lambda *args: None


class _NoView:
    """No status view was named: its frames are ignored."""

    drawn = 0

    def show(self, payload: bytes) -> None:
        pass

    def end(self) -> None:
        pass


def load_view(name: str, out: TextIO) -> Any:
    """The status view ``MODULE:CLASS`` (``RecorderProcess``'s ``view``), built as ``CLASS(out,
    time.monotonic)``: it has ``show(payload)``, ``end()`` and ``drawn``. By name, as driver families are
    loaded, because the view belongs to a layer above this one (``cranifsm.operator``)."""
    module, _, attr = name.partition(":")
    return getattr(importlib.import_module(module), attr)(out, time.monotonic)


def serve(path: Path | None, period_s: float, stream: BinaryIO, ready: BinaryIO, view: Any = None) -> int:
    """Write the recording (None: none) from the frames on ``stream``; the exit status. ``READY`` is
    written to ``ready`` once the start frame is handled (at once without a recording). ``view`` draws
    the status frames (None: they are ignored)."""
    recorder: Any = Recorder(path, period_s, worker=False) if path is not None else _NoRecording()
    err = sys.stderr
    view = view if view is not None else _NoView()
    renderer = Renderer()
    if path is None:
        _ready(ready)
    while True:
        header = _read_exact(stream, FRAME_HEADER.size)
        if header is None:
            return 0 if recorder.failed is None else 1  # the run died: leave the file as it is
        kind, length = FRAME_HEADER.unpack(header)
        payload = _read_exact(stream, length)
        if payload is None:
            return 0 if recorder.failed is None else 1
        if kind == TICK:
            tick, t_s, publish_ns = TICK_HEADER.unpack_from(payload)
            recorder.add_tick(tick, t_s, publish_ns, payload[TICK_HEADER.size :])
        elif kind == EVENT:
            t_s, publish_ns, size = EVENT_HEADER.unpack_from(payload)
            start = EVENT_HEADER.size
            recorder.add_event(t_s, publish_ns, payload[start : start + size], payload[start + size :])
        elif kind == LOG_EVENT:
            _write_line(err, view, _log_event_line(renderer, payload))
        elif kind == LOG:
            _write_line(err, view, payload.decode())
        elif kind == STATUS:
            view.show(payload)
        elif kind == START:
            begin = orjson.loads(payload)
            try:
                recorder.start(begin["run_start"], begin["metadata"])
            except OSError as exc:  # the file cannot take its header (a full disk, a read-only mount)
                ready.write(START_FAILED + f"{type(exc).__name__}: {exc}".encode())
                ready.flush()
                return 1  # the run refuses to start with this reason (RecordingWriteError)
            _ready(ready)
        elif kind == FINISH:
            view.end()
            recorder.finish(orjson.loads(payload))
            return 0 if recorder.failed is None else 1


def _ready(ready: BinaryIO) -> None:
    ready.write(READY)
    ready.flush()


def main(argv: list[str]) -> int:
    if len(argv) not in (3, 4):
        print("usage: python -m cranifsm.recording.service PATH PERIOD_S PARENT_PID [VIEW]", file=sys.stderr)
        return 2
    # structlog's default output is standard output, which is the ready pipe here: this process's own
    # lines go to standard error, beside the run's.
    configure(json_lines=os.environ.get(LOG_JSON_ENV) == "1", stream=sys.stderr)
    _drain_at_parents_death(sys.stdin.buffer, int(argv[2]))
    path = None if argv[0] == "-" else Path(argv[0])
    view = load_view(argv[3], sys.stderr) if len(argv) == 4 else None
    return serve(path, float(argv[1]), sys.stdin.buffer, sys.stdout.buffer, view)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
