"""Conformance of the ATI Net F/T driver over real UDP, against its emulator on 127.0.0.1.

The same class runs against a real box: set ``CRANIFSM_NETFT_HOST`` (and ``CRANIFSM_NETFT_PORT`` if not
49152, ``CRANIFSM_NETFT_CPF`` / ``_CPT`` for its calibration counts). Tests that need the emulator (known
values, injected faults) then skip with a reason; the others read the box. Bad-peer tests always use
local sockets.
"""

from __future__ import annotations

import os
import socket
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from ft_rig import SettableSource, small_world, wait_for

from drivers.ati_netft.codec import RDT_PORT, STATUS_SATURATION, RdtRecord, encode_record
from drivers.ati_netft.driver import NetFTSensor
from drivers.ati_netft.emulator import NetFTEmulator
from drivers.ati_netft.family import NetFTFamily, open_netft
from drivers.errors import DriverConfigError, SensorNoAnswerError, SensorTimeoutError
from drivers.registry import DriverSession
from drivers.types import WrenchSample

REAL_HOST = os.environ.get("CRANIFSM_NETFT_HOST")
EMULATOR_ONLY = pytest.mark.skipif(
    REAL_HOST is not None, reason="injects faults or known values: runs against the emulator only"
)
RATE_HZ = 1000.0
TIMEOUT_MS = 100


@dataclass
class Target:
    options: dict[str, object]
    emulator: NetFTEmulator | None
    source: SettableSource


@pytest.fixture
def target() -> Iterator[Target]:
    source = SettableSource()
    if REAL_HOST is not None:
        options: dict[str, object] = {
            "host": REAL_HOST,
            "port": int(os.environ.get("CRANIFSM_NETFT_PORT", RDT_PORT)),
            "counts_per_force": float(os.environ.get("CRANIFSM_NETFT_CPF", 1e6)),
            "counts_per_torque": float(os.environ.get("CRANIFSM_NETFT_CPT", 1e6)),
        }
        yield Target(options, None, source)
        return
    with NetFTEmulator(source, rate_hz=RATE_HZ) as emulator:
        host, port = emulator.address
        yield Target(
            {"host": host, "port": port, "rate_hz": RATE_HZ, "timeout_ms": TIMEOUT_MS}, emulator, source
        )


@pytest.fixture
def sensor(target: Target) -> Iterator[NetFTSensor]:
    driver = open_netft(target.options)
    yield driver
    driver.close()


def new_sample(sensor: NetFTSensor, after: WrenchSample | None) -> WrenchSample | None:
    sample = sensor.read()
    if sample is None or (after is not None and sample.sequence == after.sequence):
        return None
    return sample


class TestNetFTConformance:
    def test_streams_new_samples_with_growing_sequence(self, sensor: NetFTSensor) -> None:
        first = wait_for(lambda: sensor.read())
        second = wait_for(lambda: new_sample(sensor, first))
        assert second.sequence > first.sequence
        assert sensor.counters.frames >= 2
        assert sensor.counters.bad_frames == 0 and sensor.counters.foreign_frames == 0

    @EMULATOR_ONLY
    def test_values_arrive_in_newtons_within_one_count(self, target: Target, sensor: NetFTSensor) -> None:
        target.source.wrench = (4.25, -1.5, 12.0, 0.03, -0.02, 0.001)
        sample = wait_for(lambda: (s := sensor.read()) is not None and s.fx_n == 4.25 and s)
        got = (sample.fx_n, sample.fy_n, sample.fz_n, sample.tx_nm, sample.ty_nm, sample.tz_nm)
        assert got == pytest.approx(target.source.wrench, abs=1e-6)
        assert not sample.overrange and sample.status == 0

    @EMULATOR_ONLY
    def test_dropped_datagrams_are_sequence_gaps(self, target: Target, sensor: NetFTSensor) -> None:
        assert target.emulator is not None
        wait_for(lambda: sensor.read())
        target.emulator.faults.drop_next = 7
        wait_for(lambda: target.emulator.faults.drop_next == 0 and target.emulator.records_sent > 0)
        last = sensor.read()
        wait_for(lambda: new_sample(sensor, last))
        assert sensor.counters.sequence_gaps == target.emulator.datagrams_dropped == 7

    @EMULATOR_ONLY
    def test_a_frozen_sequence_brings_no_new_sample(self, target: Target, sensor: NetFTSensor) -> None:
        assert target.emulator is not None
        wait_for(lambda: sensor.read())
        target.emulator.faults.frozen = True
        before = wait_for(lambda: sensor.read())  # may still be one from before the freeze
        sent = target.emulator.records_sent
        wait_for(lambda: target.emulator.records_sent > sent + 5)
        frozen = sensor.read()
        sent = target.emulator.records_sent
        wait_for(lambda: target.emulator.records_sent > sent + 5)
        stale_before = sensor.counters.stale_reads
        assert sensor.read() is frozen  # records keep coming, the F/T data does not advance
        assert sensor.counters.stale_reads == stale_before + 1
        assert frozen is not None and frozen.sequence >= before.sequence
        target.emulator.faults.frozen = False
        wait_for(lambda: new_sample(sensor, frozen))

    @EMULATOR_ONLY
    def test_overrange_status_sets_the_flag(self, target: Target, sensor: NetFTSensor) -> None:
        assert target.emulator is not None
        target.emulator.faults.overrange = True
        sample = wait_for(lambda: (s := sensor.read()) is not None and s.overrange and s)
        assert sample.status & STATUS_SATURATION

    @EMULATOR_ONLY
    def test_silence_is_a_timeout_and_the_stream_is_restarted(
        self, target: Target, sensor: NetFTSensor
    ) -> None:
        assert target.emulator is not None
        wait_for(lambda: sensor.read())
        target.emulator.faults.silent = True
        with pytest.raises(SensorTimeoutError, match=r"no RDT record for .* \(receive timeout 0\.1 s\)"):
            wait_for(lambda: sensor.read() and False, timeout_s=1.0)
        assert sensor.counters.timeouts == 1
        # The box restarts (it streams only when asked again). The request count is read with the
        # restart, atomically: the driver's own restart request may be in flight at this moment.
        requests = target.emulator.restart()
        target.emulator.faults.silent = False
        wait_for(lambda: _reads_without_timeout(sensor))
        assert target.emulator.requests > requests

    @EMULATOR_ONLY
    def test_garbage_datagrams_are_bad_frames_and_the_stream_goes_on(
        self, target: Target, sensor: NetFTSensor
    ) -> None:
        assert target.emulator is not None
        first = wait_for(lambda: sensor.read())
        target.emulator.faults.garbage_next = 5
        wait_for(lambda: target.emulator.faults.garbage_next == 0)
        wait_for(lambda: new_sample(sensor, first))
        wait_for(lambda: sensor.read() and sensor.counters.bad_frames == 5)

    def test_datagrams_from_another_sender_are_ignored(self, target: Target, sensor: NetFTSensor) -> None:
        wait_for(lambda: sensor.read())
        _host, port = sensor.local_address
        intruder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            fake = encode_record(RdtRecord(1, 10**9, 0, (99_000_000,) * 6))
            for _ in range(3):
                intruder.sendto(fake, ("127.0.0.1", port))
            wait_for(lambda: sensor.read() and sensor.counters.foreign_frames == 3)
        finally:
            intruder.close()
        sample = sensor.read()
        assert sample is not None and sample.fx_n != 99.0

    @EMULATOR_ONLY
    def test_close_stops_the_stream(self, target: Target) -> None:
        assert target.emulator is not None
        driver = open_netft(target.options)
        wait_for(lambda: target.emulator._remaining != 0)
        driver.close()
        wait_for(lambda: target.emulator._remaining == 0)

    @EMULATOR_ONLY
    def test_serves_the_simulated_worlds_sensor(self) -> None:
        world = small_world()
        with NetFTEmulator(lambda: world.sensor.latest, rate_hz=RATE_HZ) as emulator:
            host, port = emulator.address
            driver = open_netft({"host": host, "port": port, "rate_hz": RATE_HZ})
            try:
                expected = world.sensor.latest
                assert expected is not None
                sample = wait_for(lambda: driver.read())
                assert sample.sequence == expected.sequence  # the world's numbering, over the wire
                assert sample.fz_n == pytest.approx(expected.fz_n, abs=1e-6)
                world.step(0.005)
                renewed = wait_for(lambda: new_sample(driver, sample))
                assert renewed.sequence == sample.sequence + 1
            finally:
                driver.close()


def _reads_without_timeout(sensor: NetFTSensor) -> bool:
    try:
        return sensor.read() is not None
    except SensorTimeoutError:
        return False


def _free_udp_port() -> int:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port: int = probe.getsockname()[1]
    probe.close()
    return port


class TestNetFTBadPeers:
    """Each failure mode: one line, its own exception class, within the start timeout, no hang."""

    def test_a_port_where_nothing_listens(self) -> None:
        port = _free_udp_port()
        with pytest.raises(SensorNoAnswerError) as info:
            open_netft({"host": "127.0.0.1", "port": port, "start_timeout_ms": 200})
        assert str(info.value) == (
            f"ATI Net F/T at 127.0.0.1:{port}: no RDT record within 0.2 s of the start request"
        )

    def test_a_box_that_never_answers(self) -> None:
        with NetFTEmulator(SettableSource(), answer=False) as emulator:
            host, port = emulator.address
            with pytest.raises(SensorNoAnswerError, match=r"no RDT record within 0\.2 s"):
                open_netft({"host": host, "port": port, "start_timeout_ms": 200})
            assert emulator.requests >= 1

    def test_a_peer_that_answers_garbage(self) -> None:
        peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        peer.bind(("127.0.0.1", 0))
        peer.settimeout(2.0)
        port = peer.getsockname()[1]
        import threading

        def answer_garbage() -> None:
            try:
                _, client = peer.recvfrom(64)
                for _ in range(4):
                    peer.sendto(b"HTTP/1.1 400 Bad Request\r\n", client)
            except OSError:
                pass

        thread = threading.Thread(target=answer_garbage)
        thread.start()
        try:
            with pytest.raises(SensorNoAnswerError, match="received 4 datagrams that are not RDT records"):
                open_netft({"host": "127.0.0.1", "port": port, "start_timeout_ms": 300})
        finally:
            thread.join()
            peer.close()

    def test_a_host_name_that_does_not_resolve(self) -> None:
        with pytest.raises(DriverConfigError, match=r"^hardware profile: force_sensor\.host: cannot resolve"):
            open_netft({"host": "no-such-netft.invalid"})

    @pytest.mark.parametrize(
        ("options", "message"),
        [
            ({}, r"force_sensor\.host: is required"),
            ({"host": "127.0.0.1", "port": 0}, r"force_sensor\.port: must be within \[1, 65535\]"),
            ({"host": "127.0.0.1", "port": "49152"}, r"force_sensor\.port: must be an integer"),
            (
                {"host": "127.0.0.1", "counts_per_force": -1},
                r"force_sensor\.counts_per_force: must be within",
            ),
            (
                {"host": "127.0.0.1", "timeout_ms": float("nan")},
                r"force_sensor\.timeout_ms: must be a number",
            ),
            ({"host": "127.0.0.1", "baud_rate": 9600}, r"force_sensor\.baud_rate: unknown key"),
        ],
    )
    def test_bad_options_are_one_line_config_errors(self, options: dict[str, object], message: str) -> None:
        with pytest.raises(DriverConfigError, match=message) as info:
            open_netft(options)
        assert "\n" not in str(info.value)

    def test_the_family_provides_only_the_force_sensor(self) -> None:
        family = NetFTFamily(DriverSession(arm_model=small_world().arm_model, loop_rate_hz=200.0))
        with pytest.raises(DriverConfigError, match="provides force_sensor only"):
            family.open("arm", {})
