"""Conformance of the Bota gen0 serial driver over a real pty pair, against its emulator.

The same class runs against a real sensor: set ``CRANIFSM_BOTA_PORT`` (e.g. ``/dev/ttyUSB0``) and, if not
460800, ``CRANIFSM_BOTA_BAUD``. Tests that need the emulator (known values, injected faults) then skip
with a reason. Bad-peer tests always use local ptys.
"""

from __future__ import annotations

import os
import threading
import tty
from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from ft_rig import SettableSource, small_world, wait_for

from drivers.bota.codec import STATUS_OVERRANGE
from drivers.bota.driver import BotaSerialSensor
from drivers.bota.emulator import BotaEmulator
from drivers.bota.family import open_bota
from drivers.errors import (
    DriverConfigError,
    SensorNoAnswerError,
    SensorOpenError,
    SensorSetupError,
    SensorTimeoutError,
)
from drivers.types import WrenchSample

REAL_PORT = os.environ.get("CRANIFSM_BOTA_PORT")
EMULATOR_ONLY = pytest.mark.skipif(
    REAL_PORT is not None, reason="injects faults or known values: runs against the emulator only"
)
SHORT_SETUP_MS = 300


@dataclass
class Target:
    options: dict[str, object]
    emulator: BotaEmulator | None
    source: SettableSource


@pytest.fixture
def target() -> Iterator[Target]:
    source = SettableSource()
    if REAL_PORT is not None:
        baud = int(os.environ.get("CRANIFSM_BOTA_BAUD", 460800))
        yield Target({"port": REAL_PORT, "baud_rate": baud}, None, source)
        return
    with BotaEmulator(source) as emulator:
        yield Target({"port": emulator.port}, emulator, source)


@pytest.fixture
def sensor(target: Target) -> Iterator[BotaSerialSensor]:
    driver = open_bota(target.options)
    yield driver
    driver.close()


def new_sample(sensor: BotaSerialSensor, after: WrenchSample | None) -> WrenchSample | None:
    sample = sensor.read()
    if sample is None or (after is not None and sample.sequence == after.sequence):
        return None
    return sample


def reads_without_timeout(sensor: BotaSerialSensor) -> WrenchSample | None:
    try:
        return sensor.read()
    except SensorTimeoutError:
        return None


class TestBotaConformance:
    def test_streams_new_samples_at_the_configured_rate(self, sensor: BotaSerialSensor) -> None:
        assert sensor.rate_hz == pytest.approx(200.0)
        first = wait_for(lambda: sensor.read())
        second = wait_for(lambda: new_sample(sensor, first))
        assert second.sequence > first.sequence
        assert sensor.counters.bad_frames == 0

    @EMULATOR_ONLY
    def test_the_handshake_configures_the_sensor(self, target: Target, sensor: BotaSerialSensor) -> None:
        assert target.emulator is not None
        assert target.emulator.commands == ["C", "c,0,1,0,4", "f,256,0,0,1", "R"]
        assert target.emulator.running

    @EMULATOR_ONLY
    def test_values_arrive_as_float32(self, target: Target, sensor: BotaSerialSensor) -> None:
        target.source.wrench = (4.25, -1.5, 12.0, 0.03, -0.02, 0.001)
        sample = wait_for(lambda: (s := sensor.read()) is not None and s.fx_n == 4.25 and s)
        got = (sample.fx_n, sample.fy_n, sample.fz_n, sample.tx_nm, sample.ty_nm, sample.tz_nm)
        assert got == pytest.approx(target.source.wrench, rel=1e-7)
        assert not sample.overrange

    @EMULATOR_ONLY
    def test_a_crc_burst_is_counted_and_its_frames_are_gaps(
        self, target: Target, sensor: BotaSerialSensor
    ) -> None:
        assert target.emulator is not None
        first = wait_for(lambda: sensor.read())
        gaps_before, missed_before = sensor.counters.sequence_gaps, target.emulator.ticks_missed
        target.emulator.faults.crc_burst = 5
        wait_for(lambda: target.emulator.faults.crc_burst == 0)
        last = wait_for(lambda: new_sample(sensor, first))
        wait_for(lambda: new_sample(sensor, last))
        c = sensor.counters
        assert c.bad_frames >= 5  # each corrupted frame; a 0xAA inside one adds a check that fails too
        # From the sensor's timestamps: the 5 corrupted frames, plus any the emulator's process was too
        # late to send (a loaded machine), which its clock skips as a real sensor's would.
        missed = target.emulator.ticks_missed - missed_before
        assert c.sequence_gaps - gaps_before == 5 + missed

    @EMULATOR_ONLY
    def test_garbage_is_skipped_and_the_stream_resynchronises(
        self, target: Target, sensor: BotaSerialSensor
    ) -> None:
        assert target.emulator is not None
        first = wait_for(lambda: sensor.read())
        target.emulator.faults.garbage_next = 200
        wait_for(lambda: target.emulator.faults.garbage_next == 0)
        later = wait_for(lambda: new_sample(sensor, first))
        wait_for(lambda: new_sample(sensor, later))
        assert sensor.counters.bad_frames >= 1
        assert sensor._parser.skipped_bytes >= 200

    @EMULATOR_ONLY
    def test_a_frozen_frame_brings_no_new_sample_then_times_out(
        self, target: Target, sensor: BotaSerialSensor
    ) -> None:
        assert target.emulator is not None
        wait_for(lambda: sensor.read())
        target.emulator.faults.frozen = True
        with pytest.raises(SensorTimeoutError, match=r"no valid frame for .* \(receive timeout 0\.1 s\)"):
            wait_for(lambda: sensor.read() and False, timeout_s=1.0)
        assert sensor.counters.stale_reads >= 1
        target.emulator.faults.frozen = False
        wait_for(lambda: reads_without_timeout(sensor))

    @EMULATOR_ONLY
    def test_overrange_status_sets_the_flag(self, target: Target, sensor: BotaSerialSensor) -> None:
        assert target.emulator is not None
        target.emulator.faults.overrange = True
        sample = wait_for(lambda: (s := sensor.read()) is not None and s.overrange and s)
        assert sample.status & STATUS_OVERRANGE

    @EMULATOR_ONLY
    def test_silence_is_a_timeout_counted_once(self, target: Target, sensor: BotaSerialSensor) -> None:
        assert target.emulator is not None
        wait_for(lambda: sensor.read())
        target.emulator.faults.silent = True
        with pytest.raises(SensorTimeoutError):
            wait_for(lambda: sensor.read() and False, timeout_s=1.0)
        with pytest.raises(SensorTimeoutError):
            sensor.read()
        assert sensor.counters.timeouts == 1
        target.emulator.faults.silent = False
        wait_for(lambda: reads_without_timeout(sensor))

    @EMULATOR_ONLY
    def test_close_returns_the_sensor_to_configuration_mode(self, target: Target) -> None:
        assert target.emulator is not None
        driver = open_bota(target.options)
        driver.close()
        wait_for(lambda: not target.emulator.running)
        assert target.emulator.commands[-1] == "C"

    @EMULATOR_ONLY
    def test_serves_the_simulated_worlds_sensor(self) -> None:
        world = small_world()
        with BotaEmulator(lambda: world.sensor.latest) as emulator:
            driver = open_bota({"port": emulator.port})
            try:
                expected = world.sensor.latest
                assert expected is not None
                sample = wait_for(lambda: driver.read())
                assert sample.fz_n == pytest.approx(expected.fz_n, rel=1e-6)
                assert sample.fx_n == pytest.approx(expected.fx_n, rel=1e-6, abs=1e-6)
            finally:
                driver.close()


class TestBotaBadPeers:
    """Each failure mode: one line, its own exception class, within the set-up timeout, no hang."""

    def test_a_port_that_does_not_exist(self) -> None:
        with pytest.raises(SensorOpenError, match=r"^Bota sensor on /dev/no-such-tty: cannot open the port"):
            open_bota({"port": "/dev/no-such-tty"})

    def test_a_device_that_never_answers(self) -> None:
        with (
            BotaEmulator(SettableSource(), answer=False) as emulator,
            pytest.raises(SensorNoAnswerError) as info,
        ):
            open_bota({"port": emulator.port, "setup_timeout_ms": SHORT_SETUP_MS})
        message = str(info.value)
        assert "no reply to 'C' within 0.3 s" in message and "\n" not in message

    def test_a_peer_that_sends_only_garbage(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        stop = threading.Event()

        def spew() -> None:
            while not stop.is_set():
                try:
                    os.write(master, os.urandom(64).replace(b"r", b"x"))
                except OSError:
                    return
                stop.wait(0.005)

        thread = threading.Thread(target=spew)
        thread.start()
        try:
            with pytest.raises(SensorNoAnswerError, match=r"no reply to 'C' within 0\.3 s after \d+ bytes"):
                open_bota({"port": os.ttyname(slave), "setup_timeout_ms": SHORT_SETUP_MS})
        finally:
            stop.set()
            thread.join()
            os.close(master)
            os.close(slave)

    def test_a_wrong_baud_rate(self) -> None:
        with (
            BotaEmulator(SettableSource(), baud_rate=115200) as emulator,
            pytest.raises(SensorNoAnswerError, match="wrong port or baud rate"),
        ):
            open_bota({"port": emulator.port, "baud_rate": 460800, "setup_timeout_ms": SHORT_SETUP_MS})

    def test_a_setting_the_sensor_refuses(self) -> None:
        with BotaEmulator(SettableSource()) as emulator:
            emulator.faults.refuse = {"f"}
            with pytest.raises(SensorSetupError, match=r"refused 'f,256,0,0,1' \(reply 'r,1,f,0'\)"):
                open_bota({"port": emulator.port, "setup_timeout_ms": SHORT_SETUP_MS})

    @pytest.mark.parametrize(
        ("options", "message"),
        [
            ({}, r"force_sensor\.port: is required"),
            ({"port": "/dev/ttyUSB0", "baud_rate": 1234}, r"force_sensor\.baud_rate: must be one of 9600,"),
            (
                {"port": "/dev/ttyUSB0", "sinc_length": 600},
                r"force_sensor\.sinc_length: must be within \[51, 512\]",
            ),
            ({"port": "/dev/ttyUSB0", "host": "x"}, r"force_sensor\.host: unknown key"),
            ({"port": 5}, r"force_sensor\.port: must be a non-empty string"),
        ],
    )
    def test_bad_options_are_one_line_config_errors(self, options: dict[str, object], message: str) -> None:
        with pytest.raises(DriverConfigError, match=message) as info:
            open_bota(options)
        assert "\n" not in str(info.value)
