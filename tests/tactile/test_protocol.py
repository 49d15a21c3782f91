"""The tactile link codec: worked values, round trips, resynchronisation, and a fuzzed decoder."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from remodel_tactile.errors import FrameDecodeError

from remodel_tactile import protocol as proto


def test_crc_is_ccitt_false():
    assert proto.crc16(b"123456789") == 0x29B1


def test_frame_layout_byte_for_byte():
    frame = proto.encode_frame(proto.FrameType.POLL, 2, 9, b"")
    body = bytes((0x02, 0x02, 0x09, 0x00))
    assert frame == b"\xa5\x5a" + body + proto.crc16(body).to_bytes(2, "big")
    assert proto.decode_frame(frame) == proto.Frame(0x02, 2, 9, b"")


def test_counts_are_low_byte_first_with_12_bits():
    data = proto.encode_counts([0x123, 0xFFF, 0])
    assert data == bytes((0x23, 0x01, 0xFF, 0x0F, 0, 0))
    assert proto.decode_counts(data, 3).tolist() == [0x123, 0xFFF, 0]
    with pytest.raises(FrameDecodeError, match="top nibble"):
        proto.decode_counts(bytes((0x23, 0x11, 0, 0, 0, 0)), 3)
    with pytest.raises(ValueError):
        proto.encode_counts([4096])


def test_volts_conversion_matches_the_public_driver():
    assert proto.counts_to_volts([4096 // 2])[0] == pytest.approx(1.65)
    assert proto.volts_to_counts([3.3, 5.0, -1.0]).tolist() == [4095, 4095, 0]


def test_sample_and_identify_payloads_round_trip():
    counts = np.arange(25, dtype=np.uint16) * 100
    sample = proto.decode_sample(proto.encode_sample(70000, counts), 25)
    assert sample.sample_index == 70000 & 0xFFFF
    assert np.array_equal(sample.counts, counts)
    fingers = [proto.FingerInfo("F001"), proto.FingerInfo("F002", 4, 6)]
    assert proto.decode_identify_reply(proto.encode_identify_reply(fingers)) == fingers


@pytest.mark.parametrize(
    "data, match",
    [
        (b"\xa5\x5a\x01", "too short"),
        (b"\x00\x5a\x01\xff\x00\x00\x00\x00", "sync"),
        (proto.encode_frame(1, 2, 3, b"xy")[:-1], "length"),
        (proto.encode_frame(1, 2, 3, b"xy")[:-1] + b"\x00", "CRC"),
    ],
)
def test_decode_frame_rejects_bad_frames(data, match):
    with pytest.raises(FrameDecodeError, match=match):
        proto.decode_frame(data)


def test_stream_decoder_survives_garbage_and_a_corrupt_frame():
    first = proto.encode_frame(proto.FrameType.SAMPLE, 0, 1, b"abc")
    second = proto.encode_frame(proto.FrameType.SAMPLE, 1, 2, b"defg")
    corrupt = bytearray(first)
    corrupt[7] ^= 0x10
    stream = b"\x00\x13\xa5" + bytes(corrupt) + b"junk" + second
    decoder = proto.StreamDecoder()
    frames = [f for k in range(len(stream)) for f in decoder.feed(stream[k : k + 1])]  # byte by byte
    assert frames == [proto.Frame(proto.FrameType.SAMPLE, 1, 2, b"defg")]
    assert decoder.bad_frames == 1


def test_device_side_decoder_yields_legacy_polls_outside_frames():
    decoder = proto.StreamDecoder(accept_legacy_poll=True)
    frame = proto.encode_frame(proto.FrameType.IDENTIFY, 0xFF, 3)
    items = decoder.feed(b"a" + frame + b"aa")
    assert items == [
        proto.LEGACY_POLL_EVENT,
        proto.decode_frame(frame),
        proto.LEGACY_POLL_EVENT,
        proto.LEGACY_POLL_EVENT,
    ]


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=300))
def test_fuzz_decode_frame_raises_only_the_documented_error(data):
    with contextlib.suppress(FrameDecodeError):
        proto.decode_frame(data)


@settings(max_examples=400, deadline=None)
@given(st.lists(st.binary(max_size=80), max_size=8))
def test_fuzz_stream_decoder_never_raises_and_only_yields_valid_frames(chunks):
    decoder = proto.StreamDecoder(accept_legacy_poll=True)
    for chunk in chunks:
        for item in decoder.feed(chunk):
            if isinstance(item, proto.Frame):
                assert proto.decode_frame(proto.encode_frame(item.type, item.addr, item.seq, item.payload)) == item


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=60), st.integers(min_value=0, max_value=8))
def test_fuzz_payload_decoders(payload, cells):
    for decode in (lambda: proto.decode_sample(payload, cells), lambda: proto.decode_identify_reply(payload)):
        with contextlib.suppress(FrameDecodeError):
            decode()


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=0, max_size=60), st.integers(min_value=0, max_value=8 * 68 - 1))
def test_a_flipped_bit_never_yields_a_wrong_frame(payload, bit):
    frame = bytearray(proto.encode_frame(proto.FrameType.SAMPLE, 1, 7, payload))
    bit %= 8 * len(frame)
    frame[bit // 8] ^= 1 << (bit % 8)
    frames = proto.StreamDecoder().feed(bytes(frame))
    assert all(f.payload == payload and f.seq == 7 for f in frames), "CRC-16 detects every single-bit error"
    assert not frames


def test_worked_frames_of_the_protocol_document():
    """docs/tactile_protocol.md lists these frames; they must stay exactly so."""
    assert proto.encode_frame(proto.FrameType.IDENTIFY, 0xFF, 0).hex(" ") == "a5 5a 01 ff 00 00 3d 17"
    assert proto.encode_frame(proto.FrameType.POLL, 1, 7).hex(" ") == "a5 5a 02 01 07 00 c7 0f"
    reply = proto.encode_frame(
        proto.FrameType.IDENTIFY_REPLY, 0xFF, 0, proto.encode_identify_reply([proto.FingerInfo("F001")])
    )
    assert reply.hex(" ") == "a5 5a 81 ff 00 08 01 01 46 30 30 31 05 05 d8 58"
