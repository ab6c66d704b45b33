"""The PDO codec (pure), the ``[cutter]`` options, and the example hardware profile."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cranifsm.profiles import load_hardware_profile
from drivers.cia402 import objects
from drivers.cia402.family import CiA402Family
from drivers.cia402.options import CiA402Options, parse_options
from drivers.cia402.pdo_codec import PdoFrameError, PdoLayout, PdoMappingError
from drivers.dh import ArmModel
from drivers.errors import DriverConfigError
from drivers.registry import DriverSession

EXAMPLE = Path(__file__).resolve().parents[2] / "profiles" / "hardware" / "examples" / "cia402-cutter.toml"
TYPES = {
    objects.STATUSWORD: 0x06,
    objects.MODES_OF_OPERATION_DISPLAY: 0x02,
    objects.DIGITAL_INPUTS: 0x07,
    objects.VELOCITY_ACTUAL: 0x04,
    objects.ERROR_CODE: 0x06,
}
TPDO1_ENTRIES = [0x60410010, 0x60610008, 0x60FD0020]


def tpdo1() -> PdoLayout:
    return PdoLayout.from_entries(TPDO1_ENTRIES, TYPES, objects.TPDO1_OBJECTS, "TPDO1")


def test_layout_decodes_little_endian_fields_in_mapping_order() -> None:
    frame = struct.pack("<HbI", 0x0637, 3, 1 << 16)
    assert tpdo1().decode(frame) == (0x0637, 3, 1 << 16)
    assert tpdo1().length_bytes == 7


def test_layout_round_trips_and_rejects_out_of_range_values() -> None:
    layout = PdoLayout.from_entries([0x606C0020, 0x603F0010], TYPES, objects.TPDO2_OBJECTS, "TPDO2")
    frame = layout.encode({objects.VELOCITY_ACTUAL: -12345, objects.ERROR_CODE: 0x2310})
    assert layout.decode(frame) == (-12345, 0x2310)
    with pytest.raises(PdoFrameError):
        layout.encode({objects.VELOCITY_ACTUAL: 2**31, objects.ERROR_CODE: 0})


@pytest.mark.parametrize(
    ("entries", "reason"),
    [
        ([0x60410010, 0x60610008], "does not map 0x60FD"),
        ([0x60410008, 0x60610008, 0x60FD0020], "with 8 bits; the object has 16"),
        ([0x60410010, 0x60610008, 0x60FD0020, 0x606C0020], "maps 11 bytes"),
        ([0x60410110, 0x60610008, 0x60FD0020], "cannot carry"),
        ([0x12340010], "cannot carry"),
    ],
)
def test_a_mapping_that_cannot_carry_the_objects_is_named(entries: list[int], reason: str) -> None:
    with pytest.raises(PdoMappingError, match=reason):
        PdoLayout.from_entries(entries, TYPES, objects.TPDO1_OBJECTS, "TPDO1")


@given(st.binary(max_size=16))
def test_fuzz_arbitrary_frames_raise_only_the_codec_error(data: bytes) -> None:
    layout = tpdo1()
    try:
        values = layout.decode(data)
    except PdoFrameError:
        assert len(data) != layout.length_bytes
    else:
        assert len(values) == 3 and len(data) == layout.length_bytes


def test_options_defaults_and_profile_values() -> None:
    parsed = parse_options({"interface": "virtual", "channel": "x", "node_id": 3, "bitrate": None})
    assert parsed.node_id == 3 and parsed.bitrate is None
    assert parsed.heartbeat_timeout_s == pytest.approx(0.1)
    assert parse_options({}) == CiA402Options()
    assert parse_options({"rpdo_deadline_ms": 0}).rpdo_deadline_ms == 0  # 0: not written


@pytest.mark.parametrize(
    ("options", "key", "reason"),
    [
        ({"node_id": 0}, "cutter.node_id", "outside [1, 127]"),
        ({"node_id": 128}, "cutter.node_id", "outside [1, 127]"),
        ({"node_id": "3"}, "cutter.node_id", "must be an integer"),
        ({"bitrate": 115200}, "cutter.bitrate", "not a CiA 301 bit rate"),
        ({"bitrate": True}, "cutter.bitrate", "not a CiA 301 bit rate"),
        ({"heartbeat_timeout_ms": 30.0}, "cutter.heartbeat_timeout_ms", "less than 2 heartbeat periods"),
        ({"heartbeat_timeout_ms": float("nan")}, "cutter.heartbeat_timeout_ms", "must be a number"),
        ({"heartbeat_producer_ms": 0}, "cutter.heartbeat_producer_ms", "outside"),
        ({"pdo_timeout_ms": 0}, "cutter.pdo_timeout_ms", "outside"),
        ({"rpdo_deadline_ms": 5}, "cutter.rpdo_deadline_ms", "one late tick would stop the spindle"),
        ({"rpdo_deadline_ms": -1}, "cutter.rpdo_deadline_ms", "outside"),
        ({"velocity_units_per_rpm": 0}, "cutter.velocity_units_per_rpm", "outside"),
        ({"velocity_units_per_rpm": 1e5}, "cutter.velocity_units_per_rpm", "outside"),
        ({"pedal_bit": 32}, "cutter.pedal_bit", "outside [0, 31]"),
        ({"max_speed_rpm": -1}, "cutter.max_speed_rpm", "outside"),
        ({"interface": ""}, "cutter.interface", "non-empty string"),
        ({"eds": "/nonexistent.eds"}, "cutter.eds", "is not a file"),
        ({"baudrate": 500000}, "cutter.baudrate", "unknown key"),
    ],
)
def test_bad_options_are_one_line_naming_the_key(options: dict[str, object], key: str, reason: str) -> None:
    with pytest.raises(DriverConfigError) as info:
        parse_options(options)
    assert info.value.key == key
    assert reason in info.value.reason
    assert "\n" not in str(info.value)


def test_the_family_provides_only_the_cutter(sim_hardware: Path) -> None:
    model = load_hardware_profile(sim_hardware).arm.model()
    family = CiA402Family(DriverSession(arm_model=model, loop_rate_hz=200.0))
    assert family.roles == {"cutter"}
    with pytest.raises(DriverConfigError, match="only the cutter role"):
        family.open("arm", {})
    with pytest.raises(DriverConfigError, match=r"cutter\.node_id"):
        family.open("cutter", {"node_id": 0})  # options are checked before any bus is opened


def test_the_example_profile_loads_and_its_cutter_options_parse() -> None:
    profile = load_hardware_profile(EXAMPLE)
    assert profile.drivers["cutter"] == "cia402"
    parsed = parse_options(profile.role_options("cutter"))
    assert (parsed.interface, parsed.channel, parsed.bitrate, parsed.node_id) == (
        "socketcan",
        "can0",
        500000,
        1,
    )
    assert isinstance(profile.arm.model(), ArmModel)


def test_the_entry_point_names_the_family() -> None:
    from drivers.registry import available_families, load_family

    if "cia402" not in available_families():
        pytest.skip("the installed package metadata predates the cia402 entry point (pip install -e . again)")
    assert load_family("cia402") is CiA402Family
