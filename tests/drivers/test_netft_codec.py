"""The RDT codec: the byte layout, counts ⇄ values, sequence arithmetic, and fuzzing (arbitrary bytes
raise only RdtFrameError)."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.ati_netft.codec import (
    CMD_SET_SOFTWARE_BIAS,
    CMD_START_STREAMING,
    RECORD_SIZE,
    REQUEST_SIZE,
    STATUS_SATURATION,
    RdtFrameError,
    RdtRecord,
    counts_to_wrench,
    decode_record,
    decode_request,
    encode_record,
    encode_request,
    sequence_step,
    status_invalid,
    status_overrange,
    wrench_to_counts,
)
from drivers.errors import SensorFrameError


def test_the_start_request_is_the_documented_eight_bytes() -> None:
    assert encode_request(CMD_START_STREAMING, 0) == bytes.fromhex("1234 0002 00000000")
    assert encode_request(CMD_SET_SOFTWARE_BIAS) == bytes.fromhex("1234 0042 00000000")
    assert REQUEST_SIZE == 8


def test_a_record_is_big_endian_three_uint32_and_six_int32() -> None:
    record = RdtRecord(7, 9, 0x80020000, (1_000_000, -2_000_000, 3, -4, 5, -6))
    data = encode_record(record)
    assert len(data) == RECORD_SIZE == 36
    assert data == struct.pack(">III6i", 7, 9, 0x80020000, 1_000_000, -2_000_000, 3, -4, 5, -6)
    assert decode_record(data) == record


def test_counts_to_values_use_separate_force_and_torque_scales() -> None:
    assert counts_to_wrench((1_000_000, 0, -500_000, 2_000, 0, 0), 1e6, 1e3) == (
        1.0,
        0.0,
        -0.5,
        2.0,
        0.0,
        0.0,
    )


def test_values_to_counts_clamp_and_report_saturation() -> None:
    counts, clipped = wrench_to_counts((1.0, -2.0, 0.5, 0.1, 0.0, 0.0), 1e6, 1e6)
    assert counts == (1_000_000, -2_000_000, 500_000, 100_000, 0, 0) and not clipped
    counts, clipped = wrench_to_counts((1e4, 0.0, 0.0, 0.0, 0.0, float("nan")), 1e6, 1e6)
    assert counts[0] == 2**31 - 1 and counts[5] == 0 and clipped


def test_any_status_bit_is_invalid_and_the_saturation_bit_is_overrange() -> None:
    assert not status_invalid(0) and not status_overrange(0)
    assert status_invalid(1) and not status_overrange(1)
    assert status_overrange(STATUS_SATURATION) and status_invalid(STATUS_SATURATION)


def test_sequence_steps_wrap_at_two_to_the_32() -> None:
    assert sequence_step(5, 6) == 1
    assert sequence_step(2**32 - 1, 1) == 2
    assert sequence_step(5, 5) == 0
    assert sequence_step(6, 5) >= 2**31  # backwards


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"\x00" * 35, "RDT record of 35 bytes"),
        (b"\x00" * 37, "RDT record of 37 bytes"),
        (b"", "RDT record of 0 bytes"),
    ],
)
def test_a_record_of_the_wrong_length_is_a_frame_error(data: bytes, message: str) -> None:
    with pytest.raises(RdtFrameError, match=message):
        decode_record(data)


def test_a_request_with_a_wrong_header_or_command_is_a_frame_error() -> None:
    with pytest.raises(RdtFrameError, match="header 0x4321"):
        decode_request(bytes.fromhex("4321 0002 00000000"))
    with pytest.raises(RdtFrameError, match="unknown RDT command 0x0007"):
        decode_request(bytes.fromhex("1234 0007 00000000"))


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=200))
def test_fuzz_record_decoding_raises_only_its_own_error(data: bytes) -> None:
    try:
        record = decode_record(data)
    except RdtFrameError:
        assert len(data) != RECORD_SIZE
        return
    assert encode_record(record) == data  # every 36-byte datagram is a record, and round-trips


@settings(max_examples=500, deadline=None)
@given(st.binary(max_size=40))
def test_fuzz_request_decoding_raises_only_its_own_error(data: bytes) -> None:
    try:
        request = decode_request(data)
    except SensorFrameError as exc:
        assert isinstance(exc, RdtFrameError)
        return
    assert encode_request(request.command, request.sample_count) == data
