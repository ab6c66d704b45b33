"""A Bota emulator in a child process, for peers that hold the GIL.

``bota_driver`` (a pybind11 binding) keeps the GIL while it blocks in the serial port's read (up to 1 s
per call), so an emulator thread in the same process starves: its replies and frames arrive only when
the binding returns. In its own process the emulator runs as a real sensor does.
"""

from __future__ import annotations

import multiprocessing
from multiprocessing.connection import Connection
from typing import Any

from drivers.bota.emulator import BotaEmulator

Wrench6 = tuple[float, float, float, float, float, float]
REPLY_TIMEOUT_S = 5.0


def _serve(conn: Connection, wrench: Wrench6) -> None:
    emulator = BotaEmulator(lambda: wrench).start()
    conn.send(emulator.port)
    try:
        while True:
            message = conn.recv()
            if message is None:
                break
            name, value = message
            if name == "stats":
                conn.send({"frames_sent": emulator.frames_sent, "commands": list(emulator.commands)})
                continue
            setattr(emulator.faults, name, value)
            conn.send(True)
    finally:
        emulator.close()


class EmulatorProcess:
    """``port`` is the pty the child serves; ``fault(name, value)`` sets one of its ``BotaFaults``."""

    def __init__(self, wrench: Wrench6) -> None:
        context = multiprocessing.get_context("fork")
        self._conn, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child, wrench), daemon=True)
        self._process.start()
        if not self._conn.poll(REPLY_TIMEOUT_S):
            raise RuntimeError("the emulator process did not start")
        self.port: str = self._conn.recv()

    def _ask(self, message: Any) -> Any:
        self._conn.send(message)
        if not self._conn.poll(REPLY_TIMEOUT_S):
            raise RuntimeError("the emulator process did not answer")
        return self._conn.recv()

    def fault(self, name: str, value: object) -> None:
        self._ask((name, value))

    def stats(self) -> dict[str, Any]:
        result: dict[str, Any] = self._ask(("stats", None))
        return result

    def close(self) -> None:
        self._conn.send(None)
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.kill()
