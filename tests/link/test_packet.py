"""Message encoding: byte counts from the field table, round trips within resolution, frames."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from acomms_sim.link.packet import (
    POSITION_FIELDS,
    CompactEncoding,
    EncodingError,
    FieldSpec,
    Float64Encoding,
    Packet,
    PositionMessage,
    frame_payload,
    pack_fields,
    unpack_fields,
)


def test_compact_bits_from_bounds_and_resolution():
    # t: 86400/0.01 = 8.64e6 steps -> 24 bits (2^23 = 8.39e6 < 8.64e6 + 1 <= 2^24)
    # x, y: 10000/0.01 = 1e6 steps -> 20 bits (2^19 < 1e6 + 1 <= 2^20)
    # z: 1100/0.01 = 110000 steps -> 17 bits (2^16 < 110001 <= 2^17)
    assert [f.bits for f in POSITION_FIELDS] == [24, 20, 20, 17]
    assert CompactEncoding().size_bytes() == 11  # ceil(81 / 8)
    assert len(CompactEncoding().encode(PositionMessage(1.0, 2.0, 3.0, -4.0))) == 11


def test_float64_is_four_doubles():
    assert Float64Encoding().size_bytes() == 32
    m = PositionMessage(1.5, -2.25, 3.125, -10.0)
    assert Float64Encoding().decode(Float64Encoding().encode(m)) == m


coord = st.floats(-5000, 5000, allow_nan=False)


@given(t=st.floats(0, 86400, allow_nan=False), x=coord, y=coord,
       z=st.floats(-1000, 100, allow_nan=False))
def test_compact_round_trip_within_half_a_resolution(t, x, y, z):
    enc = CompactEncoding()
    m = enc.decode(enc.encode(PositionMessage(t, x, y, z)))
    for f in POSITION_FIELDS:
        assert abs(getattr(m, f.name) - locals()[f.name]) <= f.resolution / 2 + 1e-9


def test_compact_rejects_out_of_bounds_and_nan():
    with pytest.raises(EncodingError, match="'x'"):
        CompactEncoding().encode(PositionMessage(0.0, 6000.0, 0.0, 0.0))
    with pytest.raises(EncodingError):
        CompactEncoding().encode(PositionMessage(0.0, math.nan, 0.0, 0.0))


def test_frame_pads_and_rejects_oversize():
    data = CompactEncoding().encode(PositionMessage(0.0, 0.0, 0.0, 0.0))
    framed = frame_payload(data, 32)
    assert len(framed) == 32 and framed[:11] == data and framed[11:] == bytes(21)
    assert frame_payload(data, None) is data
    with pytest.raises(EncodingError, match="does not fit a 8-byte frame"):
        frame_payload(data, 8)


def test_packet_bytes_on_air():
    p = Packet(0, "auv1", "position", bytes(11), header_bytes=12)
    assert p.bytes_on_air == 23
    with pytest.raises(AttributeError):
        p.src = "auv2"  # type: ignore[misc]


def test_compact_encode_fast_path_is_pack_fields():
    # the own-position message's codes by hand: t 12.34 s / 0.01 = 1234 (24 bits), x
    # (1 + 5000) / 0.01 = 500100, y (-2 + 5000) / 0.01 = 499800 (20 bits each), z
    # (-10 + 1000) / 0.01 = 99000 (17 bits): 81 bits, 7 of padding, 11 bytes
    enc = CompactEncoding()
    word = ((((1234 << 20) | 500100) << 20 | 499800) << 17 | 99000) << 7
    assert enc.encode(PositionMessage(12.34, 1.0, -2.0, -10.0)) == word.to_bytes(11, "big")
    # ints and out-of-bounds values take pack_fields' path: the same bytes, the same error
    ints = PositionMessage(12, 1, -2, -10)  # type: ignore[arg-type]
    assert enc.encode(ints) == pack_fields(enc.fields, ints)
    with pytest.raises(EncodingError, match="field 'x' = 6000.0 is outside"):
        enc.encode(PositionMessage(1.0, 6000.0, 0.0, 0.0))


def test_compact_decode_fast_path_is_unpack_fields():
    # the bytes of the encode test above, decoded by hand: 1234 * 0.01 = 12.34 s, -5000 +
    # 500100 * 0.01 = 1.0, -5000 + 499800 * 0.01 = -2.0, -1000 + 99000 * 0.01 = -10.0 (each
    # minimum + code * resolution, as FieldSpec.value), the padding and any trailing bytes
    # ignored
    enc = CompactEncoding()
    word = ((((1234 << 20) | 500100) << 20 | 499800) << 17 | 99000) << 7
    data = word.to_bytes(11, "big")
    m = enc.decode(data + b"\xff")
    assert (m.t, m.x, m.y, m.z) == (0.0 + 1234 * 0.01, -5000.0 + 500100 * 0.01,
                                    -5000.0 + 499800 * 0.01, -1000.0 + 99000 * 0.01)
    assert m == PositionMessage(**unpack_fields(enc.fields, data))
    assert all(type(v) is float for v in (m.t, m.x, m.y, m.z))
    # every code at its extremes, and a short payload's error, as unpack_fields
    for code in (0, 1, (1 << 81) - 1):
        data = (code << 7).to_bytes(11, "big")
        assert enc.decode(data) == PositionMessage(**unpack_fields(enc.fields, data))
    with pytest.raises(EncodingError, match="needs 11 bytes, got 10"):
        enc.decode(data[:10])
    # four fields of other names are not the position message's: unpack_fields' path
    named = CompactEncoding(fields=tuple(FieldSpec(n, 0.0, 1.0, 0.5) for n in "txyw"))
    with pytest.raises(TypeError, match="'w'"):
        named.decode(b"\x00")
