"""A Bota Systems gen0 serial F/T sensor over pyserial: a ``ForceSensor``.

Opening runs the set-up handshake (``C``, ``c``, ``f``, ``R``; see ``drivers.bota.codec``), each command
answered within ``setup_timeout_s`` (the first, ``C``, is repeated while the sensor boots: it reboots
when the port opens), then waits for the first valid frame. So a wrong port fails with
``SensorOpenError``, a wrong baud rate or a silent or garbage-sending peer with ``SensorNoAnswerError``
and a setting the sensor refuses with ``SensorSetupError``, all at open, never in a tick.

A reader thread then waits for bytes, feeds them to the ``FrameParser`` and publishes the newest frame;
``read()`` only takes that sample (a reference, no system call), so the port's read time stays off the
control tick (on a loaded machine a tty read waits for the kernel's buffer-flush worker at times: a
read in the tick measured p99 3.6 ms). A failing port shows as ``SensorLinkError`` on the next read.

CRC failures and runs of garbage count as ``bad_frames``; the frames carry no sequence number, so a gap
is inferred from the timestamp (a step of k periods adds k − 1 to ``sequence_gaps``); a frame whose
timestamp did not advance is a repeat and brings no new sample. Nothing new for ``timeout_s``:
``SensorTimeoutError`` from every read until frames come again. The sample's ``sequence`` counts new
frames; ``t_s`` is the driver's clock when the reader parsed the frame; ``overrange`` is set for the
overrange, invalid or raw status bits, with the raw word in ``status``.
"""

from __future__ import annotations

import contextlib
import os
import re
import select
import threading
import time
from collections.abc import Callable

import serial

from drivers.bota.codec import (
    BAUD_RATES,
    BOOT_BANNER,
    CMD_COMMUNICATION,
    CMD_CONFIG,
    CMD_FILTER,
    CMD_RUN,
    REPLY_OK,
    STATUS_UNRELIABLE,
    BotaFrame,
    FrameParser,
    encode_command,
    period_s,
)
from drivers.errors import (
    SensorLinkError,
    SensorNoAnswerError,
    SensorOpenError,
    SensorSetupError,
    SensorTimeoutError,
)
from drivers.interfaces import ForceSensor
from drivers.types import WrenchSample

TIMESTAMP_MOD = 2**32
CONFIG_RETRY_S = 0.5
"""While the sensor boots, ``C`` is sent again this often until it answers."""
SETUP_POLL_S = 0.01
READ_CHUNK_BYTES = 65536
READER_POLL_S = 0.05
"""The reader thread wakes at least this often to see whether the driver is closing."""
READER_JOIN_S = 1.0
REPLY = re.compile(rb"r,(-?\d+),([A-Za-z]),(-?\d+)")
TEMPERATURE_COMPENSATION_OFF = 0
"""Bota recommends it off (the drift it corrects is smaller than what it adds on a warm sensor)."""
USE_CALIBRATION = 1
BINARY_FORMAT = 0
CHOP_OFF = FAST_OFF = 0
FIR_DISABLED = 1


class BotaSerialSensor(ForceSensor):
    """One gen0 sensor on serial ``port`` (see the module for the contract)."""

    def __init__(
        self,
        port: str,
        *,
        baud_rate: int,
        sinc_length: int,
        timeout_s: float,
        setup_timeout_s: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__()
        self._where = f"Bota sensor on {port}"
        self._period_s = period_s(sinc_length)
        self._timeout_s = timeout_s
        self._clock = clock
        self._parser = FrameParser()
        self._pending = bytearray()
        self._sample: WrenchSample | None = None
        self._last_stamp_us: int | None = None
        self._sequence = 0
        self._last_rx_s = 0.0
        self._silent = False
        try:
            self._port = serial.Serial(port, baudrate=baud_rate, timeout=0, write_timeout=setup_timeout_s)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise SensorOpenError(f"{self._where}: cannot open the port: {exc}") from None
        self._fd = self._port.fileno()
        self._stopping = threading.Event()
        self._reader: threading.Thread | None = None
        self._link_error: str | None = None
        self._returned: WrenchSample | None = None
        try:
            self._set_up(baud_rate, sinc_length, setup_timeout_s)
        except BaseException:
            self._port.close()
            raise
        self._start_reader()

    @property
    def rate_hz(self) -> float:
        return 1.0 / self._period_s

    def _write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except (serial.SerialException, OSError) as exc:
            raise SensorLinkError(f"{self._where}: write failed: {exc}") from None

    def _take(self) -> bytes:
        """Whatever bytes are waiting, in one system call (pyserial opens the port non-blocking; its own
        ``in_waiting`` + ``read`` costs two calls and a select, ~85 µs here against ~40 µs)."""
        try:
            data = os.read(self._fd, READ_CHUNK_BYTES)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as exc:
            raise SensorLinkError(f"{self._where}: read failed: {exc}") from None
        return data  # empty when nothing waits (VMIN = VTIME = 0); a lost device is an OSError (EIO)

    def _command(self, letter: str, fields: tuple[int, ...], timeout_s: float, *, retry: bool) -> None:
        """Send one set-up command and wait for its reply."""
        line = encode_command(letter, *fields)
        deadline_s = time.monotonic() + timeout_s
        sent_s = -1e9
        self._pending.clear()
        while True:
            now_s = time.monotonic()
            if now_s - sent_s > (CONFIG_RETRY_S if retry else timeout_s + 1.0):
                self._write(line)
                sent_s = now_s
            self._pending += self._take()
            for match in REPLY.finditer(bytes(self._pending)):
                error, replied = int(match[1]), match[2].decode()
                if replied != letter:
                    continue
                if error != REPLY_OK:
                    raise SensorSetupError(
                        f"{self._where}: the sensor refused {line.decode().strip()!r} "
                        f"(reply {match[0].decode()!r})"
                    )
                del self._pending[: match.end()]
                return
            if now_s >= deadline_s:
                booted = " (it printed its boot banner)" if BOOT_BANNER in self._pending else ""
                raise SensorNoAnswerError(
                    f"{self._where}: no reply to {line.decode().strip()!r} within {timeout_s:g} s after "
                    f"{len(self._pending)} bytes{booted}: wrong port or baud rate, or not a Bota gen0 sensor"
                )
            if len(self._pending) > READ_CHUNK_BYTES:
                del self._pending[: -READ_CHUNK_BYTES // 2]
            time.sleep(SETUP_POLL_S)

    def _set_up(self, baud_rate: int, sinc_length: int, timeout_s: float) -> None:
        self._command(CMD_CONFIG, (), timeout_s, retry=True)
        comm = (TEMPERATURE_COMPENSATION_OFF, USE_CALIBRATION, BINARY_FORMAT, BAUD_RATES.index(baud_rate))
        self._command(CMD_COMMUNICATION, comm, timeout_s, retry=False)
        self._command(CMD_FILTER, (sinc_length, CHOP_OFF, FAST_OFF, FIR_DISABLED), timeout_s, retry=False)
        self._command(CMD_RUN, (), timeout_s, retry=False)
        leftover = bytes(self._pending)
        self._pending.clear()
        deadline_s = time.monotonic() + timeout_s
        self._ingest(leftover)
        while self._sample is None:
            if time.monotonic() >= deadline_s:
                raise SensorNoAnswerError(
                    f"{self._where}: no valid frame within {timeout_s:g} s of the run command "
                    f"({self.counters.bad_frames} bad frames)"
                )
            time.sleep(SETUP_POLL_S)
            self._ingest(self._take())
        # What came before the first frame is the set-up's text (the reply's line end, a banner), not a
        # bad frame: counting starts with the stream.
        self.counters.bad_frames = 0

    def _ingest(self, data: bytes) -> bool:
        """Parse ``data``; True when a new sample was made."""
        if not data:
            return False
        parser = self._parser
        bad_before = parser.crc_errors + parser.resyncs
        frames = parser.feed(data)
        c = self.counters
        c.bad_frames += parser.crc_errors + parser.resyncs - bad_before
        new = False
        for frame in frames:
            c.frames += 1
            if self._accept(frame):
                new = True
        return new

    def _accept(self, frame: BotaFrame) -> bool:
        last = self._last_stamp_us
        if last is not None:
            step_us = (frame.timestamp_us - last) % TIMESTAMP_MOD
            if step_us == 0 or step_us >= TIMESTAMP_MOD // 2:
                return False  # a repeated (frozen) or older frame
            periods = round(step_us * 1e-6 / self._period_s)
            if periods > 1:
                self.counters.sequence_gaps += periods - 1
        self._last_stamp_us = frame.timestamp_us
        self._sequence += 1
        self._last_rx_s = self._clock()
        fx, fy, fz, tx, ty, tz = frame.wrench
        self._sample = WrenchSample(
            t_s=self._last_rx_s,
            sequence=self._sequence,
            fx_n=fx,
            fy_n=fy,
            fz_n=fz,
            tx_nm=tx,
            ty_nm=ty,
            tz_nm=tz,
            overrange=bool(frame.status & STATUS_UNRELIABLE),
            status=frame.status,
        )
        return True

    def _start_reader(self) -> None:
        self._reader = threading.Thread(target=self._receive, name="bota-reader", daemon=True)
        self._reader.start()

    def _receive(self) -> None:
        """The reader thread: wait for bytes, parse them, publish the newest sample (a reference swap).
        A failing port is kept in ``_link_error`` for the next ``read()`` to raise."""
        while not self._stopping.is_set():
            try:
                ready, _, _ = select.select([self._fd], [], [], READER_POLL_S)
            except (OSError, ValueError) as exc:
                self._link_error = f"{self._where}: waiting for the port failed: {exc}"
                return
            if not ready:
                continue
            try:
                self._ingest(self._take())
            except SensorLinkError as exc:
                self._link_error = str(exc)
                return

    def _read(self) -> WrenchSample | None:
        if self._link_error is not None:
            raise SensorLinkError(self._link_error)
        sample = self._sample
        if sample is not self._returned:
            self._returned = sample
            self._silent = False
            return sample
        now_s = self._clock()
        if now_s - self._last_rx_s > self._timeout_s:
            if not self._silent:
                self._silent = True
                self.counters.timeouts += 1
            raise SensorTimeoutError(
                f"{self._where}: no valid frame for {now_s - self._last_rx_s:.3f} s "
                f"(receive timeout {self._timeout_s:g} s)"
            )
        return sample

    def close(self) -> None:
        """Stop the reader, the stream (back to configuration mode, best effort) and close the port."""
        if not self._port.is_open:
            return
        self._stopping.set()
        if self._reader is not None:
            self._reader.join(timeout=READER_JOIN_S)
        with contextlib.suppress(SensorLinkError, serial.SerialException, OSError):
            self._write(encode_command(CMD_CONFIG))
            self._port.flush()
        self._port.close()
