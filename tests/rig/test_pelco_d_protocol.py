"""The Pelco-D protocol layer alone: frames, checksums, angle encodings, the reply reader."""

from __future__ import annotations

import pytest

from omnipolar.rig import RigProtocolError
from omnipolar.rig import pelco_d_protocol as p


def test_pelco_frame_layout_and_checksum():
    frame = p.pelco_pan_tilt(1, 0x20, -0x10).to_bytes()  # right at 0x20, down at 0x10
    assert frame == bytes((0xFF, 0x01, 0x00, 0x12, 0x20, 0x10, 0x43))
    assert frame[6] == sum(frame[1:6]) & 0xFF
    assert p.pelco_stop(5).to_bytes() == bytes((0xFF, 5, 0, 0, 0, 0, 5))
    assert p.pelco_pan_tilt(1, -63, 63).to_bytes()[3] == p.PELCO_LEFT | p.PELCO_UP
    with pytest.raises(ValueError, match="-63..63"):
        p.pelco_pan_tilt(1, 64, 0)


def test_pelco_extended_and_preset_commands():
    assert p.pelco_extended(1, p.PELCO_SET_PAN, 9000).to_bytes() == bytes(
        (0xFF, 0x01, 0x00, 0x4B, 0x23, 0x28, 0x97)
    )
    assert p.pelco_extended(1, p.PELCO_QUERY_TILT).to_bytes()[3] == 0x53
    assert p.pelco_preset(1, p.PELCO_GO_TO_PRESET, 3).to_bytes()[3:6] == bytes((0x07, 0, 3))
    with pytest.raises(ValueError, match="1..255"):
        p.pelco_preset(1, p.PELCO_SET_PRESET, 0)
    with pytest.raises(ValueError, match="preset opcode"):
        p.pelco_preset(1, p.PELCO_SET_PAN, 1)


@pytest.mark.parametrize(
    "tilt_deg, hundredths", [(0.0, 0), (45.5, 4550), (-5.0, 35500), (-90.0, 27000), (90.0, 9000)]
)
def test_tilt_encoding_round_trips(tilt_deg, hundredths):
    assert p.tilt_to_hundredths(tilt_deg) == hundredths
    assert p.tilt_from_hundredths(hundredths) == pytest.approx(tilt_deg)


def test_pan_encoding_wraps_and_range_is_checked():
    assert p.pan_to_hundredths(370.0) == 1000
    assert p.pan_to_hundredths(-10.0) == 35000
    assert p.pan_from_hundredths(35999) == pytest.approx(359.99)
    with pytest.raises(RigProtocolError, match="0..35999"):
        p.pan_from_hundredths(36000)
    with pytest.raises(ValueError, match=r"\[-90, 90\]"):
        p.tilt_to_hundredths(91.0)


def test_pelco_reply_checksum_and_address_are_verified():
    good = bytes((0xFF, 0x01, 0x00, 0x59, 0x23, 0x28, 0xA5))
    assert p.parse_pelco_frame(good, 1).data == 9000
    with pytest.raises(RigProtocolError, match="checksum 0xA6, expected 0xA5"):
        p.parse_pelco_frame(good[:6] + b"\xa6", 1)
    with pytest.raises(RigProtocolError, match="address 1, expected 2"):
        p.parse_pelco_frame(good, 2)
    with pytest.raises(RigProtocolError, match="7 bytes"):
        p.parse_pelco_frame(good[:6], 1)


def test_pelco_general_reply_checksum_is_command_checksum_plus_alarms():
    sent = p.pelco_stop(1).to_bytes()
    assert p.parse_pelco_general_reply(bytes((0xFF, 1, 0, 1)), 1, sent) == p.PelcoGeneralReply(1, 0)
    assert p.parse_pelco_general_reply(bytes((0xFF, 1, 4, 5)), 1, sent).alarms == 4
    with pytest.raises(RigProtocolError, match="checksum 0x02, expected 0x01"):
        p.parse_pelco_general_reply(bytes((0xFF, 1, 0, 2)), 1, sent)


def test_pelco_reply_reader_skips_noise_before_the_sync_byte():
    reader = p.PelcoReplyReader(4)
    assert reader.feed(b"\x13\x37") is None
    assert reader.feed(b"\xa5\xff\x01") is None
    assert reader.feed(b"\x00\x01\xff") == bytes((0xFF, 1, 0, 1))
    assert bytes(reader.noise) == b"\x13\x37\xa5"
    assert reader.leftover == b"\xff"
