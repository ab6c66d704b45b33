"""The ATI Net F/T force/torque sensor over UDP (RDT): a ``ForceSensor``.

Opening sends the start-streaming request and waits (up to ``start_timeout_s``) for the first valid
record, so a wrong address or port, a box that is off or a peer that speaks another protocol fails at
open with ``SensorNoAnswerError``, never in a tick. Each ``read()`` then drains the socket without
blocking and keeps the newest record:

- a datagram from another address than the box's is ignored (``foreign_frames``);
- one that is not a 36-byte record is a ``bad_frames``;
- ``rdt_sequence`` numbers datagrams: a jump of n > 1 adds n − 1 to ``sequence_gaps`` (lost datagrams);
  one that does not advance is a duplicate and ignored;
- a new sample is a record whose ``ft_sequence`` advanced; a record with the same ``ft_sequence`` (the
  box's F/T sampling stalled, the emulator's "frozen sequence") brings no new sample, so the read is
  stale and the safety monitor's staleness check trips;
- nothing valid for ``timeout_s``: ``SensorTimeoutError`` from every read until records come again
  (``timeouts`` counts silent periods), and the start request is sent again once per timeout, in case
  the box restarted.

The sample's ``sequence`` is the unwrapped ``ft_sequence``; ``t_s`` is the driver's clock (by default
``time.monotonic``) when the datagram was read; ``overrange`` is the status word's saturation bit, and a
status with the error bit set but no saturation is reported as ``overrange`` too (values unreliable),
with the raw word in ``status``.
"""

from __future__ import annotations

import contextlib
import select
import socket
import time
from collections.abc import Callable

from drivers.ati_netft.codec import (
    CMD_START_STREAMING,
    CMD_STOP,
    RdtFrameError,
    RdtRecord,
    counts_to_wrench,
    decode_record,
    encode_request,
    sequence_step,
    status_invalid,
    status_overrange,
)
from drivers.errors import SensorLinkError, SensorNoAnswerError, SensorTimeoutError
from drivers.interfaces import ForceSensor
from drivers.types import WrenchSample

RECEIVE_BUFFER_BYTES = 2048
"""Larger than any RDT datagram, so an oversized garbage datagram is read whole (and counted bad)."""
MAX_DATAGRAMS_PER_READ = 4096
"""A read drains at most this many datagrams (a 7 kHz stream read at 50 Hz leaves 140): a flood
cannot keep one read busy for long."""
BACKWARDS = 2**31
"""A sequence step this large or larger went backwards (the box restarted or a reordered datagram)."""


class NetFTSensor(ForceSensor):
    """One Net F/T box at ``host:port`` (an IPv4 address; the family resolves names; see the module)."""

    def __init__(
        self,
        host: str,
        port: int,
        *,
        rate_hz: float,
        counts_per_force: float,
        counts_per_torque: float,
        timeout_s: float,
        start_timeout_s: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__()
        self._rate_hz = rate_hz
        self._cpf = counts_per_force
        self._cpt = counts_per_torque
        self._timeout_s = timeout_s
        self._clock = clock
        self._where = f"ATI Net F/T at {host}:{port}"
        try:
            infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
        except (OSError, UnicodeError) as exc:
            raise SensorNoAnswerError(f"{self._where}: cannot resolve the host ({exc})") from None
        self._peer: tuple[str, int] = infos[0][4][:2]  # type: ignore[assignment]
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._last: RdtRecord | None = None
        self._ft_sequence = 0  # unwrapped
        self._sample: WrenchSample | None = None
        self._last_rx_s = 0.0
        self._last_request_s = 0.0
        self._silent = False
        try:
            self._sock.bind(("0.0.0.0", 0))
            self._start(start_timeout_s)
        except BaseException:
            self._sock.close()
            raise

    @property
    def rate_hz(self) -> float:
        return self._rate_hz

    @property
    def local_address(self) -> tuple[str, int]:
        """The driver's own UDP address (tests send foreign datagrams to it)."""
        address: tuple[str, int] = self._sock.getsockname()
        return address

    def _send(self, command: int) -> None:
        try:
            self._sock.sendto(encode_request(command), self._peer)
        except OSError as exc:
            raise SensorLinkError(f"{self._where}: cannot send the request: {exc}") from None
        self._last_request_s = self._clock()

    def _start(self, start_timeout_s: float) -> None:
        """Ask for the stream and wait for its first valid record."""
        self._send(CMD_START_STREAMING)
        deadline_s = time.monotonic() + start_timeout_s
        while self._sample is None:
            remaining_s = deadline_s - time.monotonic()
            if remaining_s <= 0.0:
                c = self.counters
                seen = (
                    f"; received {c.bad_frames} datagrams that are not RDT records"
                    f" and {c.foreign_frames} from other senders"
                    if c.bad_frames or c.foreign_frames
                    else ""
                )
                raise SensorNoAnswerError(
                    f"{self._where}: no RDT record within {start_timeout_s:g} s of the start request{seen}"
                )
            select.select([self._sock], [], [], remaining_s)
            self._drain()

    def _drain(self) -> bool:
        """Read every waiting datagram; True when a valid record from the box arrived."""
        got = False
        c = self.counters
        for _ in range(MAX_DATAGRAMS_PER_READ):
            try:
                data, sender = self._sock.recvfrom(RECEIVE_BUFFER_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:
                continue  # an ICMP port-unreachable for an earlier request: the silence shows it
            except OSError as exc:
                raise SensorLinkError(f"{self._where}: receive failed: {exc}") from None
            if sender[:2] != self._peer:
                c.foreign_frames += 1
                continue
            try:
                record = decode_record(data)
            except RdtFrameError:
                c.bad_frames += 1
                continue
            if self._accept(record):
                got = True
        return got

    def _accept(self, record: RdtRecord) -> bool:
        """Take one record: count gaps, build a sample when the F/T data advanced."""
        c = self.counters
        last = self._last
        if last is not None:
            step = sequence_step(last.rdt_sequence, record.rdt_sequence)
            if step == 0 or step >= BACKWARDS:
                return False  # a duplicate or a late (reordered) datagram: nothing new
            c.sequence_gaps += step - 1
        c.frames += 1
        self._last = record
        self._last_rx_s = self._clock()
        if last is not None:
            ft_step = sequence_step(last.ft_sequence, record.ft_sequence)
            if ft_step == 0 or ft_step >= BACKWARDS:
                return True  # the link is alive but the F/T data did not advance
            self._ft_sequence += ft_step
        else:
            self._ft_sequence = record.ft_sequence
        fx, fy, fz, tx, ty, tz = counts_to_wrench(record.counts, self._cpf, self._cpt)
        status = record.status
        self._sample = WrenchSample(
            t_s=self._last_rx_s,
            sequence=self._ft_sequence,
            fx_n=fx,
            fy_n=fy,
            fz_n=fz,
            tx_nm=tx,
            ty_nm=ty,
            tz_nm=tz,
            overrange=status_overrange(status) or status_invalid(status),
            status=status,
        )
        return True

    def _read(self) -> WrenchSample | None:
        if self._drain():
            self._silent = False
            return self._sample
        now_s = self._clock()
        if now_s - self._last_rx_s > self._timeout_s:
            if not self._silent:
                self._silent = True
                self.counters.timeouts += 1
            if now_s - self._last_request_s > self._timeout_s:
                with contextlib.suppress(SensorLinkError):
                    self._send(CMD_START_STREAMING)
            raise SensorTimeoutError(
                f"{self._where}: no RDT record for {now_s - self._last_rx_s:.3f} s "
                f"(receive timeout {self._timeout_s:g} s)"
            )
        return self._sample

    def close(self) -> None:
        """Stop the stream (best effort) and close the socket."""
        if self._sock.fileno() < 0:
            return
        with contextlib.suppress(SensorLinkError):
            self._send(CMD_STOP)
        self._sock.close()
