"""The Net F/T emulator checked against two independent RDT clients: ``pynetft`` (a C++ client with its
own sequence, stall and status supervision) and ``netft`` (a small pure-Python client). What they see
must be what our driver sees: the same values, the same lost datagrams, a frozen F/T sequence as a
stall, an overrange status as a device error."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import pytest
from ft_rig import SettableSource, wait_for

from drivers.ati_netft.emulator import NetFTEmulator

pynetft = pytest.importorskip(
    "pynetft", reason="pynetft (an independent RDT client, in [dev]) is not installed"
)
NetFT = pytest.importorskip("NetFT", reason="netft (an independent RDT client, in [dev]) is not installed")
from pynetft.types import (  # noqa: E402
    Calibration,
    ClientState,
    Config,
    FaultCode,
    ForceUnit,
    RecoveryPolicy,
    TorqueUnit,
)

WRENCH = (4.25, -1.5, 12.0, 0.03, -0.02, 0.001)
CALIBRATION = Calibration(1e6, 1e6, ForceUnit.NEWTON, TorqueUnit.NEWTON_METER)
UNUSED_HTTP_PORT = 1
"""pynetft reads the calibration over HTTP unless overridden; the override keeps it off the network."""


@pytest.fixture
def emulator() -> Iterator[NetFTEmulator]:
    with NetFTEmulator(SettableSource(WRENCH), rate_hz=1000.0) as em:
        yield em


@pytest.fixture
def client(emulator: NetFTEmulator) -> Iterator[object]:
    host, port = emulator.address
    config = Config(
        sensor_host=host,
        rdt_port=port,
        http_port=UNUSED_HTTP_PORT,
        calibration_override=CALIBRATION,
        recovery_policy=RecoveryPolicy.FAIL_STOP,
    )
    c = pynetft.Client(config)
    c.start()
    try:
        assert c.wait_for_first_sample(2.0)
        yield c
    finally:
        c.stop()


def test_pynetft_reads_the_emulated_values(client: object) -> None:
    sample = client.latest_sample()  # type: ignore[attr-defined]
    assert sample.wrench == pytest.approx(WRENCH, abs=1e-6)
    assert sample.status == 0
    health = client.health()  # type: ignore[attr-defined]
    assert health.fault_code == FaultCode.NONE and health.malformed_count == 0


def test_pynetft_counts_the_dropped_datagrams_as_lost(emulator: NetFTEmulator, client: object) -> None:
    emulator.faults.drop_next = 9
    wait_for(lambda: emulator.faults.drop_next == 0)
    wait_for(lambda: client.health().lost_count == 9)  # type: ignore[attr-defined]
    assert client.health().state == ClientState.STREAMING  # type: ignore[attr-defined]


def test_pynetft_sees_the_frozen_sequence_as_a_stall(emulator: NetFTEmulator, client: object) -> None:
    emulator.faults.frozen = True
    health = wait_for(lambda: (h := client.health()).fault_code != FaultCode.NONE and h)  # type: ignore[attr-defined]
    assert health.fault_code == FaultCode.FT_STALL
    assert health.ft_stall_count >= 1


def test_pynetft_sees_the_overrange_status_as_a_serious_device_status(
    emulator: NetFTEmulator, client: object
) -> None:
    emulator.faults.overrange = True
    health = wait_for(lambda: (h := client.health()).fault_code != FaultCode.NONE and h)  # type: ignore[attr-defined]
    assert health.fault_code == FaultCode.SERIOUS_STATUS
    assert health.device_error_count >= 1


def _netft_sensor(emulator: NetFTEmulator) -> object:
    """netft's Sensor always targets port 49152: connect its socket to the emulator's port instead."""
    host, port = emulator.address
    sensor = NetFT.Sensor(host)
    sensor.sock.connect((host, port))
    sensor.sock.settimeout(2.0)
    return sensor


def test_netft_single_measurement_is_in_counts(emulator: NetFTEmulator) -> None:
    sensor = _netft_sensor(emulator)
    try:
        counts = sensor.getMeasurement()  # type: ignore[attr-defined]
        assert counts == [4_250_000, -1_500_000, 12_000_000, 30_000, -20_000, 1_000]
    finally:
        sensor.sock.close()  # type: ignore[attr-defined]


def test_netft_gets_exactly_the_requested_number_of_records(emulator: NetFTEmulator) -> None:
    sensor = _netft_sensor(emulator)
    try:
        sensor.getMeasurements(3)  # type: ignore[attr-defined]
        for _ in range(3):
            assert sensor.receive()[2] == 12_000_000  # type: ignore[attr-defined]
        sensor.sock.settimeout(0.1)  # type: ignore[attr-defined]
        time.sleep(0.02)
        with pytest.raises(socket.timeout):
            sensor.receive()  # type: ignore[attr-defined]
    finally:
        sensor.sock.close()  # type: ignore[attr-defined]
