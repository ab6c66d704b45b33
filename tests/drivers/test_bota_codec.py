"""The Bota gen0 codec: the frame layout, CRC-16/X-25, resynchronisation, the set-up lines, and fuzzing
(arbitrary bytes raise only the codec's own errors, and the parser always terminates)."""

from __future__ import annotations

import struct

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.bota.codec import (
    DATA_SIZE,
    FRAME_HEADER,
    FRAME_SIZE,
    BotaFrame,
    BotaFrameError,
    BotaReplyError,
    FrameParser,
    crc16_x25,
    decode_frame,
    encode_command,
    encode_frame,
    parse_reply,
    period_s,
    reply_for,
)

FRAME = BotaFrame(0x0002, (1.5, -2.0, 3.25, 0.125, -0.5, 0.0), 123_456, 31.5)


def test_crc16_x25_check_value() -> None:
    assert crc16_x25(b"123456789") == 0x906E  # the catalogue's check value for CRC-16/X-25
    assert crc16_x25(b"") == 0x0000


def test_a_frame_is_header_34_little_endian_bytes_and_their_crc() -> None:
    data = encode_frame(FRAME)
    assert len(data) == FRAME_SIZE == 37 and data[0] == FRAME_HEADER and DATA_SIZE == 34
    payload = struct.pack("<H6fIf", 0x0002, 1.5, -2.0, 3.25, 0.125, -0.5, 0.0, 123_456, 31.5)
    assert data[1:35] == payload
    assert data[35:] == struct.pack("<H", crc16_x25(payload))
    assert decode_frame(data) == FRAME


def test_a_corrupted_frame_is_a_crc_error() -> None:
    data = bytearray(encode_frame(FRAME))
    data[5] ^= 0x01
    with pytest.raises(BotaFrameError, match="CRC"):
        decode_frame(bytes(data))


def test_the_parser_resynchronises_after_garbage_and_a_bad_frame() -> None:
    good = encode_frame(FRAME)
    bad = bytearray(good)
    bad[-1] ^= 0xFF
    stream = b"\x01\xaa\x02garbage" + bytes(bad) + good + good[:10]
    parser = FrameParser()
    assert parser.feed(stream) == [FRAME]
    assert parser.crc_errors >= 1 and parser.resyncs == 1
    assert parser.feed(good[10:]) == [FRAME]  # the split frame completes on the next feed
    assert parser.frames == 2


def test_the_parser_keeps_at_most_one_partial_frame() -> None:
    parser = FrameParser()
    assert parser.feed(b"\x00" * 10_000) == []
    assert len(parser._buffer) == 0
    assert parser.feed(b"\xaa" * 10_000) == []
    assert len(parser._buffer) < FRAME_SIZE


def test_set_up_lines() -> None:
    assert encode_command("f", 256, 0, 0, 1) == b"f,256,0,0,1\n"
    assert encode_command("C") == b"C\n"
    assert parse_reply(reply_for("C")) == (0, "C", 0)
    assert parse_reply(b"r,1,f,0\r\n") == (1, "f", 0)
    with pytest.raises(BotaReplyError, match="not a set-up reply"):
        parse_reply(b"App Init")


def test_sinc_256_is_200_hz() -> None:
    assert period_s(256) == pytest.approx(0.005)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400))
def test_fuzz_the_parser_never_raises_and_accounts_for_every_byte(data: bytes) -> None:
    parser = FrameParser()
    frames = parser.feed(data)
    kept = len(parser._buffer)
    assert len(frames) * FRAME_SIZE + parser.skipped_bytes + kept == len(data)


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=80))
def test_fuzz_frame_decoding_raises_only_its_own_error(data: bytes) -> None:
    try:
        frame = decode_frame(data)
    except BotaFrameError:
        return
    assert len(data) == FRAME_SIZE and encode_frame(frame)[:35] == data[:35]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=40))
def test_fuzz_reply_parsing_raises_only_its_own_error(data: bytes) -> None:
    try:
        error, letter, code = parse_reply(data)
    except BotaReplyError:
        return
    assert isinstance(error, int) and len(letter) == 1 and isinstance(code, int)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.binary(max_size=60), max_size=20), st.integers(0, 3))
def test_fuzz_frames_survive_interleaved_garbage(chunks: list[bytes], copies: int) -> None:
    """Valid frames between garbage chunks that contain no header are all found."""
    clean = [c.replace(b"\xaa", b"") for c in chunks]
    stream = b"".join(c + encode_frame(FRAME) * copies for c in clean)
    assert FrameParser().feed(stream) == [FRAME] * (copies * len(clean))
