"""A process on a real pseudo-terminal, for driving the operator scripts as a person would.

``pty.fork()`` makes the child a session leader whose controlling terminal is the pty's slave, with
stdin, stdout and stderr on it: the script sees a real terminal (cbreak mode, window size), and a
Ctrl-C byte written to the master becomes SIGINT from the terminal's line discipline, as at a keyboard.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pty
import re
import select
import struct
import termios
import time
from collections.abc import Callable, Sequence

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
ROWS, COLUMNS = 50, 160
TREE = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
"""The source tree these tests belong to."""


def tree_env() -> dict[str, str]:
    """This environment with the tree first on ``PYTHONPATH``: a script started as a file (its own
    directory first on ``sys.path``) imports this tree's ``cranifsm``, not whichever one is installed.
    Without ``COLUMNS`` and ``LINES`` (pytest-xdist's workers set them to 80 × 24), so that a script on
    the pty reads the pty's own size, as on a person's terminal."""
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES")}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (TREE, env.get("PYTHONPATH")) if p)
    return env


class PtyProcess:
    def __init__(self, argv: Sequence[str], env: dict[str, str] | None = None) -> None:
        pid, fd = pty.fork()
        if pid == 0:  # the child
            try:
                os.execve(argv[0], list(argv), env if env is not None else tree_env())
            finally:
                os._exit(127)
        self.pid = pid
        self.fd = fd
        fcntl.ioctl(fd, termios.TIOCSWINSZ, struct.pack("HHHH", ROWS, COLUMNS, 0, 0))
        self.raw = ""
        self._pos = 0
        self.status: int | None = None

    @property
    def text(self) -> str:
        """What the terminal shows, scrolled: a carriage return starts its line over (the status line
        redrawn in place), ANSI escapes dropped."""
        lines = self.raw.replace("\r\n", "\n").split("\n")
        return "\n".join(ANSI.sub("", line.split("\r")[-1]) for line in lines)

    @property
    def frames(self) -> list[str]:
        """Every line and every redraw of the status line, ANSI escapes dropped."""
        return [ANSI.sub("", part) for part in re.split(r"[\r\n]+", self.raw) if part.strip()]

    def wait_until(self, done: Callable[[], bool], timeout_s: float, what: str) -> None:
        """Keep reading the output (so the child never blocks on a full terminal) until ``done()``."""
        deadline = time.monotonic() + timeout_s
        while not done():
            if time.monotonic() > deadline:
                raise AssertionError(f"{what}: not within {timeout_s} s; output:\n{self.text[-4000:]}")
            if not self._read(0.02):
                if done():
                    return
                raise AssertionError(f"{what}: the process ended first; output:\n{self.text[-4000:]}")

    def _read(self, timeout_s: float) -> bool:
        ready, _, _ = select.select([self.fd], [], [], timeout_s)
        if not ready:
            return True
        try:
            data = os.read(self.fd, 65536)
        except OSError:  # EIO: the child closed the terminal
            return False
        if not data:
            return False
        self.raw += data.decode("utf-8", errors="replace")
        return True

    def expect(self, pattern: str, timeout_s: float) -> re.Match[str]:
        """Wait until ``pattern`` (a regex) appears after the previous match; AssertionError with the
        output on timeout or end of output."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout_s
        while True:
            match = regex.search(self.text, self._pos)
            if match is not None:
                self._pos = match.end()
                return match
            remaining = deadline - time.monotonic()
            if remaining <= 0 or not self._read(min(remaining, 0.05)):
                match = regex.search(self.text, self._pos)
                if match is not None:
                    self._pos = match.end()
                    return match
                raise AssertionError(f"{pattern!r} not seen; output so far:\n{self.text[-4000:]}")

    def send(self, data: bytes) -> None:
        os.write(self.fd, data)

    def wait(self, timeout_s: float) -> int:
        """Read to the end and return the exit status (killing the child on timeout)."""
        deadline = time.monotonic() + timeout_s
        while self.status is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.status = os.waitstatus_to_exitcode(status)
                break
            if time.monotonic() > deadline:
                self.kill()
                raise AssertionError(f"still running after {timeout_s} s; output:\n{self.text[-4000:]}")
            self._read(0.05)
        while self._read(0.05):  # whatever is still buffered
            if not select.select([self.fd], [], [], 0)[0]:
                break
        return self.status

    def kill(self) -> None:
        with contextlib.suppress(ProcessLookupError, ChildProcessError):
            os.kill(self.pid, 9)
            os.waitpid(self.pid, 0)

    def close(self) -> None:
        if self.status is None:
            self.kill()
        with contextlib.suppress(OSError):
            os.close(self.fd)
