"""The Bota emulator checked against the vendor's own driver, ``bota_driver`` (``Bota_Binary_gen0`` over a
pty): it must configure and activate the emulated sensor, read its values at the expected 5 ms step,
decode each status bit as the one our codec names, and resynchronise after a CRC burst and garbage.

The emulator runs in a child process (``bota_process``): the binding holds the GIL while it blocks on
the port, which would starve an emulator thread in this process. One vendor session serves the module
(its start-up alone waits 3 s for the sensor's reboot).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import pytest
from bota_process import EmulatorProcess

from drivers.bota.codec import STATUS_INVALID, STATUS_OVERRANGE, STATUS_RAW, STATUS_THROTTLED

bd = pytest.importorskip("bota_driver", reason="bota-driver (the vendor's driver, in [dev]) is not installed")

WRENCH = (4.25, -1.5, 12.0, 0.03, -0.02, 0.001)
FRAMES_TO_SETTLE = 6
"""Frames read after a fault is set before checking (the vendor keeps a few in its buffer)."""


@pytest.fixture(scope="module")
def vendor() -> Iterator[tuple[object, EmulatorProcess]]:
    emulator = EmulatorProcess(WRENCH)
    config = bd.BotaDriverConfig()
    config.product_name = "BFT-SENS-SER-M8"
    config.serial_number = "EMULATED"
    config.communication_interface_name = "Bota_Binary_gen0"
    comm = bd.BotaBinaryCommunicationInterfaceConfig()
    comm.com_port = emulator.port
    comm.baudrate = 460800
    config.binary_communication_interface_params = comm
    gen0 = bd.Gen0SensorOperationConfig()
    gen0.sinc_length = 256
    config.gen0_sensor_operation_params = gen0
    operation = bd.DriverOperationConfig()
    operation.skip_metadata_reading = True  # gen0 serial sensors have no metadata read-out
    operation.runtime_verbosity = False
    config.driver_operation_params = operation
    driver = bd.BotaDriver(config)
    try:
        assert driver.configure()
        assert driver.activate()
        yield driver, emulator
    finally:
        driver.deactivate()
        driver.shutdown()
        emulator.close()


def settle(driver: object) -> object:
    frame = None
    for _ in range(FRAMES_TO_SETTLE):
        frame = driver.read_frame_blocking()  # type: ignore[attr-defined]
    return frame


def test_the_vendor_driver_configures_with_our_command_set(vendor: tuple[object, EmulatorProcess]) -> None:
    driver, emulator = vendor
    assert driver.get_expected_timestep_us() == 5000  # type: ignore[attr-defined]
    commands = emulator.stats()["commands"]
    assert commands[:3] == ["C", "c,0,1,0,4", "f,256,0,0,1"] and "R" in commands


def test_the_vendor_driver_reads_the_emulated_wrench(vendor: tuple[object, EmulatorProcess]) -> None:
    driver, _ = vendor
    frame = settle(driver)
    assert [*frame.force, *frame.torque] == pytest.approx(WRENCH, rel=1e-6)  # type: ignore[attr-defined]
    assert frame.temperature == pytest.approx(31.5)  # type: ignore[attr-defined]
    assert frame.status.val == 0  # type: ignore[attr-defined]


def test_consecutive_frames_are_one_period_apart(vendor: tuple[object, EmulatorProcess]) -> None:
    driver, _ = vendor
    settle(driver)
    stamps = [driver.read_frame_blocking().timestamp for _ in range(5)]  # type: ignore[attr-defined]
    steps = {b - a for a, b in itertools.pairwise(stamps)}
    assert steps <= {0, 5000}  # a repeated frame (read before the next arrived) or one period
    assert 5000 in steps


@pytest.mark.parametrize(
    ("bits", "flag"),
    [
        (STATUS_THROTTLED, "throttled"),
        (STATUS_OVERRANGE, "overrange"),
        (STATUS_INVALID, "invalid"),
        (STATUS_RAW, "raw"),
    ],
)
def test_each_status_bit_means_what_our_codec_says(
    vendor: tuple[object, EmulatorProcess], bits: int, flag: str
) -> None:
    driver, emulator = vendor
    emulator.fault("status_bits", bits)
    try:
        status = settle(driver).status  # type: ignore[attr-defined]
    finally:
        emulator.fault("status_bits", 0)
    assert status.val == bits
    flags = {name: bool(getattr(status, name)) for name in ("throttled", "overrange", "invalid", "raw")}
    assert flags == {name: name == flag for name in flags}


def test_the_vendor_driver_resynchronises_after_a_crc_burst_and_garbage(
    vendor: tuple[object, EmulatorProcess],
) -> None:
    driver, emulator = vendor
    emulator.fault("crc_burst", 5)
    settle(driver)
    emulator.fault("garbage_next", 200)
    frame = settle(driver)
    assert [*frame.force, *frame.torque] == pytest.approx(WRENCH, rel=1e-6)  # type: ignore[attr-defined]
