"""An ATI Net F/T box over UDP (RDT), serving a force source, with protocol-level fault injection.

``NetFTEmulator(source)`` binds a UDP socket (127.0.0.1, an ephemeral port by default) and answers the
RDT requests in its own thread: start streaming (to the requesting address, ``sample_count`` records or
forever), stop, and the software bias (later records subtract the counts at the time of the request).
While streaming it sends one record per period of ``rate_hz``, from ``source()``:

- a ``WrenchSample`` (the simulated world's sensor: ``lambda: world.sensor.latest``): its values, its
  ``sequence`` as ``ft_sequence`` (a sample the world did not renew goes out with the same
  ``ft_sequence``, as the box repeats its last F/T sample) and its ``overrange`` as the saturation bit;
- a 6-tuple (N, N·m): a fresh ``ft_sequence`` per record;
- None (no sample yet): nothing is sent.

Faults (``faults``, set from any thread, act on the next record): ``drop_next`` / ``drop_every`` lose
datagrams (the driver sees sequence gaps), ``frozen`` repeats the last record's F/T data and
``ft_sequence`` while ``rdt_sequence`` goes on (a stalled box), ``overrange`` sets the saturation status,
``garbage_next`` sends datagrams that are not records, ``silent`` sends nothing (a box that stopped or
never answers). ``answer=False`` makes a box that ignores every request; ``paced=False`` one whose
records go out when ``send_record()`` is called (the emulated world's clock) instead of on its own.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import threading
import time
from dataclasses import dataclass

from drivers.ati_netft.codec import (
    CMD_SET_SOFTWARE_BIAS,
    CMD_START_STREAMING,
    CMD_STOP,
    DEFAULT_COUNTS_PER_FORCE,
    DEFAULT_COUNTS_PER_TORQUE,
    STATUS_OK,
    STATUS_SATURATION_EMULATED,
    STREAM_FOREVER,
    UINT32_MOD,
    RdtFrameError,
    RdtRecord,
    decode_request,
    encode_record,
    wrench_to_counts,
)
from drivers.force_source import ForceSource, Wrench6, wrench6
from drivers.types import WrenchSample

DEFAULT_EMULATED_RATE_HZ = 1000.0
GARBAGE_DATAGRAM_BYTES = 23
"""A garbage datagram's size: not a record's 36 bytes, so the driver must reject it."""
REQUEST_BUFFER_BYTES = 2048


@dataclass
class RdtFaults:
    """Protocol-level faults; each field is read once per record (plain attributes, any thread)."""

    drop_next: int = 0
    drop_every: int = 0
    frozen: bool = False
    overrange: bool = False
    garbage_next: int = 0
    silent: bool = False


class NetFTEmulator:
    """A Net F/T box on ``host:port`` (see the module). Use as a context manager or start()/close()."""

    def __init__(
        self,
        source: ForceSource,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        rate_hz: float = DEFAULT_EMULATED_RATE_HZ,
        counts_per_force: float = DEFAULT_COUNTS_PER_FORCE,
        counts_per_torque: float = DEFAULT_COUNTS_PER_TORQUE,
        answer: bool = True,
        paced: bool = True,
    ) -> None:
        self._source = source
        self._paced = paced
        self._period_s = 1.0 / rate_hz
        self._cpf = counts_per_force
        self._cpt = counts_per_torque
        self._answer = answer
        self.faults = RdtFaults()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self._sock.setblocking(False)
        self._client: tuple[str, int] | None = None
        self._remaining = 0  # records left to send; -1 forever
        self._bias = (0, 0, 0, 0, 0, 0)
        self._rdt_sequence = 0
        self._ft_sequence = 0
        self._last_record: RdtRecord | None = None
        # Held while one request is applied, one record is sent, and by restart(): a restart never
        # lands between a request being counted and its stream starting, nor inside a send.
        self._state_lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="netft-emulator", daemon=True)
        self.records_sent = 0
        self.datagrams_dropped = 0
        self.requests = 0
        self.bad_requests = 0

    @property
    def address(self) -> tuple[str, int]:
        address: tuple[str, int] = self._sock.getsockname()
        return address

    def start(self) -> NetFTEmulator:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._sock.close()

    def __enter__(self) -> NetFTEmulator:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.close()

    def restart(self) -> int:
        """The box restarts: it stops streaming until asked again. Returns the request count at that
        moment, so that a caller can tell a request sent after the restart from one sent before."""
        with self._state_lock:
            self._remaining = 0
            return self.requests

    def _run(self) -> None:
        next_send_s = time.monotonic()
        while not self._stop.is_set():
            streaming = self._remaining and self._paced
            wait_s = max(0.0, next_send_s - time.monotonic()) if streaming else 0.05
            readable, _, _ = select.select([self._sock], [], [], wait_s)
            if readable:
                self._take_requests()
            if streaming and time.monotonic() >= next_send_s:
                self._send_one()
                next_send_s += self._period_s
                if next_send_s < time.monotonic() - self._period_s:
                    next_send_s = time.monotonic()  # fell behind (a loaded machine): no burst
            elif not self._remaining:
                next_send_s = time.monotonic()

    def send_record(self) -> None:
        """Send the next record now, if streaming (``paced=False``: the caller's clock paces the box,
        e.g. the emulated world's step that made a new sample)."""
        if self._remaining:
            self._send_one()

    def _take_requests(self) -> None:
        while True:
            try:
                data, sender = self._sock.recvfrom(REQUEST_BUFFER_BYTES)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                return
            except OSError:
                return  # closed under us
            with self._state_lock:
                self._apply_request(data, sender)

    def _apply_request(self, data: bytes, sender: tuple[str, int]) -> None:
        self.requests += 1
        if not self._answer:
            return
        try:
            request = decode_request(data)
        except RdtFrameError:
            self.bad_requests += 1
            return
        if request.command == CMD_START_STREAMING:
            self._client = sender[:2]
            self._remaining = -1 if request.sample_count == STREAM_FOREVER else request.sample_count
        elif request.command == CMD_STOP:
            self._remaining = 0
        elif request.command == CMD_SET_SOFTWARE_BIAS and self._last_record is not None:
            last = self._last_record.counts
            self._bias = tuple(b + c for b, c in zip(self._bias, last, strict=True))  # type: ignore[assignment]

    def _record(self) -> RdtRecord | None:
        faults = self.faults
        last = self._last_record
        self._rdt_sequence = (self._rdt_sequence + 1) % UINT32_MOD
        if faults.frozen and last is not None:
            return RdtRecord(self._rdt_sequence, last.ft_sequence, last.status, last.counts)
        value = self._source()
        if value is None:
            return None
        if isinstance(value, WrenchSample):
            wrench: Wrench6 = wrench6(value)
            ft_sequence = value.sequence % UINT32_MOD
            saturated = value.overrange
        else:
            wrench = value
            self._ft_sequence = (self._ft_sequence + 1) % UINT32_MOD
            ft_sequence, saturated = self._ft_sequence, False
        counts, clipped = wrench_to_counts(wrench, self._cpf, self._cpt)
        counts = tuple(c - b for c, b in zip(counts, self._bias, strict=True))  # type: ignore[assignment]
        status = STATUS_SATURATION_EMULATED if (saturated or clipped or faults.overrange) else STATUS_OK
        return RdtRecord(self._rdt_sequence, ft_sequence, status, counts)

    def _send_one(self) -> None:
        # Under the lock and re-checked: the run loop decided to stream before a restart() may have
        # stopped it, and a record sent after the restart would be one the box never sends.
        with self._state_lock:
            if self._remaining:
                self._send_one_locked()

    def _send_one_locked(self) -> None:
        faults = self.faults
        client = self._client
        if client is None or faults.silent:
            return
        if faults.garbage_next > 0:
            faults.garbage_next -= 1
            self._sendto(os.urandom(GARBAGE_DATAGRAM_BYTES), client)
            return
        record = self._record()
        if record is None:
            return
        self._last_record = record
        if self._remaining > 0:
            self._remaining -= 1
        drop = faults.drop_next > 0 or (
            faults.drop_every > 0 and record.rdt_sequence % faults.drop_every == 0
        )
        if faults.drop_next > 0:
            faults.drop_next -= 1
        if drop:
            self.datagrams_dropped += 1
            return
        self._sendto(encode_record(record), client)
        self.records_sent += 1

    def _sendto(self, data: bytes, client: tuple[str, int]) -> None:
        with contextlib.suppress(OSError):
            self._sock.sendto(data, client)
