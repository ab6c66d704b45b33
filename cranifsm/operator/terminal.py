"""The operator's terminal: keys without waiting for Enter, one live status line, and lines above it.

Contract:
- Only the thread that owns the ``Terminal`` (the UI thread) writes to it. Other threads hand over
  log lines through ``log_stream()`` (a file-like object whose ``write`` only queues) and keys through
  ``inject()`` (safe from a signal handler); neither ever blocks, so the control loop never waits on
  the terminal.
- On a terminal, entering the context puts the input in cbreak mode (no line buffering, no echo;
  Ctrl-C still raises SIGINT) and leaving it restores the saved mode, on every exit path; ``restore()``
  may be called any number of times (it is also registered with ``atexit``).
- ``status()`` redraws one line in place (cut to the width, so it never wraps); ``message()`` prints
  above it. Without a terminal on the output, the status is printed as a plain line every
  ``PLAIN_STATUS_PERIOD_S`` instead.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import queue
import select
import shutil
import termios
import textwrap
import time
import tty
from typing import Any, TextIO

CLEAR_LINE = "\r\x1b[K"
DEFAULT_SIZE = (100, 24)
PLAIN_STATUS_PERIOD_S = 5.0
READ_CHUNK_BYTES = 1024

KEY_ENTER = "enter"
KEY_SPACE = "space"
KEY_CTRL_C = "ctrl-c"
"""Ctrl-C as a byte (only when the terminal does not turn it into SIGINT)."""
KEY_EOF = "eof"
"""The input closed."""


def decode_keys(data: str) -> list[str]:
    """Key names for typed characters: ``enter``, ``space``, ``ctrl-c``, else the character in lower
    case; escape sequences (arrow keys …) and other control characters are dropped."""
    keys: list[str] = []
    i = 0
    while i < len(data):
        ch = data[i]
        i += 1
        if ch == "\x1b":  # ESC [ params final-byte, or ESC + one character
            if i < len(data) and data[i] == "[":
                i += 1
                while i < len(data) and not ("@" <= data[i] <= "~"):
                    i += 1
            i += 1
        elif ch in "\r\n":
            keys.append(KEY_ENTER)
        elif ch == " ":
            keys.append(KEY_SPACE)
        elif ch == "\x03":
            keys.append(KEY_CTRL_C)
        elif ch.isprintable():
            keys.append(ch.lower())
    return keys


class _LogStream:
    """File-like: complete lines go to the terminal's queue, to be written to ``target`` by the UI
    thread. structlog's ``PrintLogger`` serialises writes per stream, so one message stays whole."""

    def __init__(self, terminal: Terminal, target: TextIO) -> None:
        self._terminal = terminal
        self._target = target
        self._partial = ""

    def write(self, text: str) -> int:
        self._partial += text
        *lines, self._partial = self._partial.split("\n")
        for line in lines:
            self._terminal.post(line, self._target)
        return len(text)

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return True


class Terminal:
    def __init__(self, in_fd: int, out: TextIO) -> None:
        self.in_fd = in_fd
        self.out = out
        self.keys_interactive = os.isatty(in_fd)
        self.interactive = out.isatty()
        self.eof = False
        self._saved: list[Any] | None = None
        self._status = ""
        self._status_drawn = False
        self._plain_status_at = -PLAIN_STATUS_PERIOD_S
        self._lines: queue.SimpleQueue[tuple[str, TextIO]] = queue.SimpleQueue()
        self._injected: queue.SimpleQueue[str] = queue.SimpleQueue()
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_w, False)

    # ------------------------------------------------------------------ life cycle
    def __enter__(self) -> Terminal:
        if self.keys_interactive:
            self._saved = termios.tcgetattr(self.in_fd)
            atexit.register(self.restore)
            tty.setcbreak(self.in_fd, termios.TCSANOW)
        return self

    def __exit__(self, *_: object) -> None:
        self.pump()
        self.end_status()
        self.restore()

    def restore(self) -> None:
        """Put back the terminal mode saved on entry (idempotent)."""
        saved, self._saved = self._saved, None
        if saved is not None:
            with contextlib.suppress(termios.error, OSError):
                termios.tcsetattr(self.in_fd, termios.TCSADRAIN, saved)

    # ------------------------------------------------------------------ input
    def inject(self, key: str) -> None:
        """Hand a key to the UI thread from anywhere, a signal handler included; wakes ``read_keys``."""
        self._injected.put(key)
        with contextlib.suppress(BlockingIOError, OSError):
            os.write(self._wake_w, b"k")

    def read_keys(self, timeout_s: float) -> list[str]:
        """The keys typed (and injected) so far, waiting at most ``timeout_s`` for the first."""
        keys = self._drain_injected()
        if keys:
            return keys
        fds = [self._wake_r] if self.eof else [self.in_fd, self._wake_r]
        ready, _, _ = select.select(fds, [], [], timeout_s)
        if self._wake_r in ready:
            with contextlib.suppress(BlockingIOError, OSError):
                os.read(self._wake_r, READ_CHUNK_BYTES)
        if self.in_fd in ready:
            data = os.read(self.in_fd, READ_CHUNK_BYTES)
            if not data:
                self.eof = True
                keys.append(KEY_EOF)
            else:
                keys.extend(decode_keys(data.decode("utf-8", errors="ignore")))
        return self._drain_injected() + keys

    def _drain_injected(self) -> list[str]:
        keys: list[str] = []
        while True:
            try:
                keys.append(self._injected.get_nowait())
            except queue.Empty:
                return keys

    # ------------------------------------------------------------------ output
    @property
    def width(self) -> int:
        return shutil.get_terminal_size(DEFAULT_SIZE).columns

    def log_stream(self, target: TextIO) -> _LogStream:
        """A stream for the logs (``cranifsm.logs.configure(stream=...)``): its lines reach ``target``
        above the status line, written by the UI thread in ``pump()``."""
        return _LogStream(self, target)

    def post(self, line: str, target: TextIO | None = None) -> None:
        """Queue a line for ``target`` (default: the terminal's output), from any thread."""
        self._lines.put((line, target or self.out))

    def pump(self) -> None:
        """Write every queued line above the status line (UI thread)."""
        while True:
            try:
                line, target = self._lines.get_nowait()
            except queue.Empty:
                return
            self._write_above([line], target)

    def message(self, text: str) -> None:
        """Print ``text`` (wrapped to the width) above the status line."""
        self._write_above(textwrap.wrap(text, max(20, self.width - 1)) or [""], self.out)

    def status(self, text: str) -> None:
        """Show ``text`` as the live status line."""
        self._status = text
        if self.interactive:
            self.out.write(CLEAR_LINE + text)
            self.out.flush()
            self._status_drawn = True
        elif time.monotonic() - self._plain_status_at >= PLAIN_STATUS_PERIOD_S:
            self._plain_status_at = time.monotonic()
            self.out.write(text + "\n")
            self.out.flush()

    def end_status(self) -> None:
        """Leave the status line as it is and move below it (before printing a closing report)."""
        if self._status_drawn:
            self.out.write("\n")
            self.out.flush()
            self._status_drawn = False

    def _write_above(self, lines: list[str], target: TextIO) -> None:
        if self._status_drawn:
            self.out.write(CLEAR_LINE)
            self.out.flush()
        target.write("".join(line + "\n" for line in lines))
        target.flush()
        if self._status_drawn:
            self.out.write(self._status)
            self.out.flush()
