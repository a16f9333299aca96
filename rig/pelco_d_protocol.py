"""Bytes <-> typed Pelco-D frames, and nothing else.

No I/O and no state beyond a reply reader: ``pelco_d.py`` owns the port and the state machine.
Frames are 7 bytes (sync 0xFF, address, command 1, command 2, data 1, data 2, checksum); the
head answers a command with a 4-byte general response and a query with a 7-byte frame.
Malformed input raises ``RigProtocolError`` naming what was expected and what came.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .errors import RigProtocolError

PELCO_SYNC = 0xFF
PELCO_FRAME_BYTES = 7  # sync, address, command 1, command 2, data 1, data 2, checksum
PELCO_GENERAL_REPLY_BYTES = 4  # sync, address, alarm information, checksum
PELCO_MAX_SPEED_LEVEL = 0x3F

# command 2 bits of the standard command set
PELCO_RIGHT, PELCO_LEFT, PELCO_UP, PELCO_DOWN = 0x02, 0x04, 0x08, 0x10
# extended commands (command 2, bit 0 set)
PELCO_SET_PRESET, PELCO_CLEAR_PRESET, PELCO_GO_TO_PRESET = 0x03, 0x05, 0x07
PELCO_REMOTE_RESET, PELCO_ALARM_ACK = 0x0F, 0x19
PELCO_SET_PAN, PELCO_SET_TILT = 0x4B, 0x4D
PELCO_QUERY_PAN, PELCO_QUERY_TILT = 0x51, 0x53
PELCO_PAN_REPLY, PELCO_TILT_REPLY = 0x59, 0x5B
PELCO_REPLY_FOR_QUERY = {PELCO_QUERY_PAN: PELCO_PAN_REPLY, PELCO_QUERY_TILT: PELCO_TILT_REPLY}


def pelco_checksum(body: bytes) -> int:
    """Sum of the bytes after the sync byte, modulo 256."""
    return sum(body) & 0xFF


@dataclass(frozen=True)
class PelcoFrame:
    """One 7-byte Pelco-D message (a command to the head, or its extended reply)."""

    address: int
    command1: int
    command2: int
    data1: int = 0
    data2: int = 0

    def __post_init__(self) -> None:
        for name in ("address", "command1", "command2", "data1", "data2"):
            value = getattr(self, name)
            if not 0 <= value <= 0xFF:
                raise ValueError(f"Pelco-D {name} must be a byte 0..255, got {value!r}")

    @property
    def data(self) -> int:
        """data1:data2 as one 16-bit value (positions, in hundredths of a degree)."""
        return self.data1 << 8 | self.data2

    def to_bytes(self) -> bytes:
        body = bytes((self.address, self.command1, self.command2, self.data1, self.data2))
        return bytes((PELCO_SYNC,)) + body + bytes((pelco_checksum(body),))


@dataclass(frozen=True)
class PelcoGeneralReply:
    """The 4-byte acknowledgement of a command: address and alarm information."""

    address: int
    alarms: int


def pelco_stop(address: int) -> PelcoFrame:
    return PelcoFrame(address, 0, 0, 0, 0)


def pelco_pan_tilt(address: int, pan_speed_level: int, tilt_speed_level: int) -> PelcoFrame:
    """Move at speed: positive pan = right, positive tilt = up; levels -63..63, 0 = that axis
    stops."""
    for name, level in (("pan", pan_speed_level), ("tilt", tilt_speed_level)):
        if not -PELCO_MAX_SPEED_LEVEL <= level <= PELCO_MAX_SPEED_LEVEL:
            raise ValueError(f"{name} speed level must be -63..63, got {level!r}")
    command2 = 0
    if pan_speed_level:
        command2 |= PELCO_RIGHT if pan_speed_level > 0 else PELCO_LEFT
    if tilt_speed_level:
        command2 |= PELCO_UP if tilt_speed_level > 0 else PELCO_DOWN
    return PelcoFrame(address, 0, command2, abs(pan_speed_level), abs(tilt_speed_level))


def pelco_extended(address: int, opcode: int, value: int = 0) -> PelcoFrame:
    """An extended command: opcode in command 2, a 16-bit value in data1:data2."""
    if not 0 <= value <= 0xFFFF:
        raise ValueError(f"Pelco-D data must be 0..65535, got {value!r}")
    return PelcoFrame(address, 0, opcode, value >> 8, value & 0xFF)


def pelco_preset(address: int, opcode: int, preset: int) -> PelcoFrame:
    """Set (0x03), clear (0x05) or go to (0x07) preset 1..255."""
    if opcode not in (PELCO_SET_PRESET, PELCO_CLEAR_PRESET, PELCO_GO_TO_PRESET):
        raise ValueError(f"not a preset opcode: 0x{opcode:02X}")
    if not 1 <= preset <= 0xFF:
        raise ValueError(f"preset number must be 1..255, got {preset!r}")
    return PelcoFrame(address, 0, opcode, 0, preset)


def pan_to_hundredths(pan_deg: float) -> int:
    """Pan angle -> 0..35999 hundredths of a degree (wrapped into [0, 360))."""
    if not math.isfinite(pan_deg):
        raise ValueError(f"pan angle must be finite, got {pan_deg!r}")
    return round(pan_deg * 100.0) % 36000


def tilt_to_hundredths(tilt_deg: float) -> int:
    """Tilt angle in [-90, 90] -> hundredths of a degree; below level wraps (-5 -> 35500)."""
    if not (math.isfinite(tilt_deg) and -90.0 <= tilt_deg <= 90.0):
        raise ValueError(f"tilt angle must be in [-90, 90] degrees, got {tilt_deg!r}")
    return round(tilt_deg * 100.0) % 36000


def pan_from_hundredths(value: int) -> float:
    if not 0 <= value < 36000:
        raise RigProtocolError(f"pan position must be 0..35999 hundredths, got {value}")
    return value / 100.0


def tilt_from_hundredths(value: int) -> float:
    if not 0 <= value < 36000:
        raise RigProtocolError(f"tilt position must be 0..35999 hundredths, got {value}")
    return value / 100.0 if value <= 18000 else value / 100.0 - 360.0


def parse_pelco_frame(frame: bytes, address: int) -> PelcoFrame:
    """Check a 7-byte reply (sync, address, checksum) and return it."""
    if len(frame) != PELCO_FRAME_BYTES or frame[0] != PELCO_SYNC:
        raise RigProtocolError(f"Pelco-D reply {frame.hex(' ')}: expected 7 bytes starting 0xFF")
    expected = pelco_checksum(frame[1:6])
    if frame[6] != expected:
        raise RigProtocolError(
            f"Pelco-D reply {frame.hex(' ')}: checksum 0x{frame[6]:02X}, expected 0x{expected:02X}"
        )
    if frame[1] != address:
        raise RigProtocolError(
            f"Pelco-D reply {frame.hex(' ')}: from address {frame[1]}, expected {address}"
        )
    return PelcoFrame(frame[1], frame[2], frame[3], frame[4], frame[5])


def parse_pelco_general_reply(reply: bytes, address: int, sent: bytes) -> PelcoGeneralReply:
    """Check a 4-byte general reply; its checksum is the sent command's plus the alarm byte."""
    if len(reply) != PELCO_GENERAL_REPLY_BYTES or reply[0] != PELCO_SYNC:
        raise RigProtocolError(
            f"Pelco-D general reply {reply.hex(' ')}: expected 4 bytes starting 0xFF"
        )
    expected = (sent[6] + reply[2]) & 0xFF
    if reply[3] != expected:
        raise RigProtocolError(
            f"Pelco-D general reply {reply.hex(' ')}: checksum 0x{reply[3]:02X}, "
            f"expected 0x{expected:02X}"
        )
    if reply[1] != address:
        raise RigProtocolError(
            f"Pelco-D general reply {reply.hex(' ')}: from address {reply[1]}, expected {address}"
        )
    return PelcoGeneralReply(reply[1], reply[2])


@dataclass
class PelcoReplyReader:
    """Finds the expected reply in the received bytes, skipping noise before the sync byte."""

    expected_bytes: int
    noise: bytearray = field(default_factory=bytearray)
    _buffer: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> bytes | None:
        """Add bytes; return the candidate reply once ``expected_bytes`` from a sync byte came."""
        self._buffer += data
        start = self._buffer.find(bytes((PELCO_SYNC,)))
        if start < 0:
            self.noise += self._buffer
            self._buffer.clear()
            return None
        if start:
            self.noise += self._buffer[:start]
            del self._buffer[:start]
        if len(self._buffer) < self.expected_bytes:
            return None
        reply = bytes(self._buffer[: self.expected_bytes])
        del self._buffer[: self.expected_bytes]
        return reply

    @property
    def leftover(self) -> bytes:
        return bytes(self._buffer)
