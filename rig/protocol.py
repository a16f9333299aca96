"""Bytes <-> typed commands and replies for GRBL 1.1 and Pelco-D, and nothing else.

No I/O and no state beyond a line splitter: the drivers (``grbl.py``, ``pelco_d.py``) own the
port and the state machine. Malformed input raises ``RigProtocolError`` naming what was
expected and what came.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from .errors import RigProtocolError
from .grbl_codes import alarm_meaning, error_meaning

# ---------------------------------------------------------------------------------------------
# GRBL 1.1
# ---------------------------------------------------------------------------------------------

# Realtime commands: single bytes GRBL acts on at once; they never enter its RX buffer.
STATUS_QUERY = b"?"
FEED_HOLD = b"!"
CYCLE_START = b"~"
SOFT_RESET = b"\x18"
JOG_CANCEL = b"\x85"

RX_BUFFER_BYTES = 128  # GRBL's serial receive buffer on an ATmega328p
LINE_MAX_CHARS = 79  # GRBL's line buffer is 80 bytes including the terminator
AXIS_LETTERS = "XYZABC"  # the order of the values in MPos / WPos / WCO

_WELCOME = re.compile(r"^Grbl(?:HAL)? (\S+) \[.*help.*\]$")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)$")
_SETTING = re.compile(r"^\$(\d+)=(\S+)$")
_STARTUP = re.compile(r"^>(.*):(ok|error:\d+)$")
_STATES = ("Idle", "Run", "Hold", "Jog", "Alarm", "Door", "Check", "Home", "Sleep")


@dataclass(frozen=True)
class Ok:
    """``ok``: the oldest unacknowledged line was parsed and executed (or queued)."""


@dataclass(frozen=True)
class Error:
    """``error:N``: the oldest unacknowledged line was refused and nothing of it was done."""

    code: int
    meaning: str


@dataclass(frozen=True)
class Alarm:
    """``ALARM:N``: the controller stopped and locked out G-code."""

    code: int
    meaning: str


@dataclass(frozen=True)
class Welcome:
    """``Grbl 1.1h ['$' for help]``: the controller (re)initialised, after power-up or reset."""

    version: str


@dataclass(frozen=True)
class StatusReport:
    """``<State|MPos:...|FS:...|...>``, the answer to ``?``.

    Positions are tuples in axis order X, Y, Z, A, ... as reported (mm or degrees; GRBL makes
    no difference). Exactly one of ``machine_position`` / ``work_position`` is present.
    """

    state: str
    substate: int | None
    machine_position: tuple[float, ...] | None = None
    work_position: tuple[float, ...] | None = None
    work_offset: tuple[float, ...] | None = None
    feed_per_min: float | None = None
    spindle_rpm: float | None = None
    pins: frozenset[str] = frozenset()
    planner_blocks_free: int | None = None
    rx_bytes_free: int | None = None
    line_number: int | None = None
    overrides_percent: tuple[int, ...] | None = None


@dataclass(frozen=True)
class Setting:
    """``$N=value``, one line of the ``$$`` settings print-out."""

    number: int
    value: float


@dataclass(frozen=True)
class Message:
    """``[MSG:text]``: an unsolicited feedback message."""

    text: str


@dataclass(frozen=True)
class Feedback:
    """``[KIND:text]``: a queried feedback line (GC, HLP, VER, OPT, G54..G92, TLO, PRB, echo)."""

    kind: str
    text: str


@dataclass(frozen=True)
class StartupLine:
    """``>line:ok``: a stored startup line ran at initialisation (not part of the stream)."""

    line: str
    result: str


GrblReply = Ok | Error | Alarm | Welcome | StatusReport | Setting | Message | Feedback | StartupLine


def parse_grbl_line(line: str) -> GrblReply:
    """Parse one line received from GRBL (without its line terminator)."""
    if line == "ok":
        return Ok()
    if line.startswith("error:"):
        return Error(_int_field(line, line[6:]), error_meaning(_int_field(line, line[6:])))
    if line.startswith("ALARM:"):
        return Alarm(_int_field(line, line[6:]), alarm_meaning(_int_field(line, line[6:])))
    if line.startswith("<"):
        return parse_status_report(line)
    if line.startswith("[") and line.endswith("]") and ":" in line:
        kind, text = line[1:-1].split(":", 1)
        if kind == "MSG":
            return Message(text)
        if kind.isalnum() or kind == "echo":
            return Feedback(kind, text)
    if line.startswith("$"):
        match = _SETTING.match(line)
        if match:
            return Setting(int(match.group(1)), _float_field(line, match.group(2)))
    match = _STARTUP.match(line)
    if match:
        return StartupLine(match.group(1), match.group(2))
    match = _WELCOME.match(line)
    if match:
        return Welcome(match.group(1))
    raise RigProtocolError(
        f"unrecognised GRBL line {line!r}: expected ok, error:N, ALARM:N, <status>, [MSG:..], "
        "$N=value or the welcome banner"
    )


def parse_status_report(line: str) -> StatusReport:
    """Parse ``<Idle|MPos:0.000,0.000,0.000|FS:0,0|Pn:X>`` and its optional fields."""
    if not (line.startswith("<") and line.endswith(">")):
        raise RigProtocolError(f"status report {line!r} is not enclosed in <>")
    fields = line[1:-1].split("|")
    state, _, sub = fields[0].partition(":")
    if state not in _STATES:
        raise RigProtocolError(f"status report {line!r}: state {state!r} is not one of {_STATES}")
    values: dict[str, object] = {"state": state, "substate": _int_field(line, sub) if sub else None}
    for item in fields[1:]:
        name, sep, data = item.partition(":")
        if not sep:
            raise RigProtocolError(f"status report {line!r}: field {item!r} has no ':'")
        if name == "MPos":
            values["machine_position"] = _floats(line, data)
        elif name == "WPos":
            values["work_position"] = _floats(line, data)
        elif name == "WCO":
            values["work_offset"] = _floats(line, data)
        elif name in ("FS", "F"):
            rates = _floats(line, data)
            values["feed_per_min"] = rates[0]
            values["spindle_rpm"] = rates[1] if len(rates) > 1 else None
        elif name == "Pn":
            values["pins"] = frozenset(data)
        elif name == "Bf":
            blocks, rx_bytes = _floats(line, data, count=2)
            values["planner_blocks_free"] = int(blocks)
            values["rx_bytes_free"] = int(rx_bytes)
        elif name == "Ln":
            values["line_number"] = _int_field(line, data)
        elif name == "Ov":
            values["overrides_percent"] = tuple(int(v) for v in _floats(line, data))
        # A: (accessories) and fields of later versions carry nothing the rig needs.
    if ("machine_position" in values) == ("work_position" in values):
        raise RigProtocolError(f"status report {line!r}: expected exactly one of MPos: or WPos:")
    return StatusReport(**values)  # type: ignore[arg-type]


def _int_field(line: str, text: str) -> int:
    if not text.isdigit():
        raise RigProtocolError(f"in GRBL line {line!r}: expected an integer, got {text!r}")
    return int(text)


def _float_field(line: str, text: str) -> float:
    if not _NUMBER.match(text):
        raise RigProtocolError(f"in GRBL line {line!r}: expected a number, got {text!r}")
    return float(text)


def _floats(line: str, text: str, count: int | None = None) -> tuple[float, ...]:
    parts = text.split(",")
    if count is not None and len(parts) != count:
        raise RigProtocolError(f"in GRBL line {line!r}: expected {count} values, got {text!r}")
    return tuple(_float_field(line, part) for part in parts)


class LineSplitter:
    """Cuts the received byte stream into lines; GRBL ends its lines with ``\\r\\n``."""

    def __init__(self) -> None:
        self._pending = bytearray()

    def feed(self, data: bytes) -> list[str]:
        """Add received bytes; return the complete, non-empty lines (undecodable bytes kept
        as U+FFFD so that the parser reports them)."""
        self._pending += data
        lines = []
        while True:
            cut = min(
                (i for i in (self._pending.find(b"\n"), self._pending.find(b"\r")) if i >= 0),
                default=-1,
            )
            if cut < 0:
                break
            raw = bytes(self._pending[:cut])
            del self._pending[: cut + 1]
            if raw:
                lines.append(raw.decode("ascii", errors="replace"))
        return lines

    def clear(self) -> None:
        """Forget a partial line (after a reset the controller starts a new one)."""
        self._pending.clear()


def encode_line(text: str) -> bytes:
    """One command line as GRBL expects it: ASCII, no realtime characters, ``\\n``-terminated."""
    if len(text) > LINE_MAX_CHARS:
        raise ValueError(f"GRBL line {text!r} has {len(text)} characters, at most {LINE_MAX_CHARS}")
    if not text.isascii() or any(c in text for c in "?!~\r\n\x18"):
        raise ValueError(f"GRBL line {text!r} must be ASCII without ? ! ~ or control characters")
    return text.encode("ascii") + b"\n"


def format_number(value: float) -> str:
    """A coordinate as GRBL reads it: fixed point, 3 decimals, no exponent."""
    if not math.isfinite(value):
        raise ValueError(f"expected a finite number, got {value!r}")
    text = f"{value:.3f}"
    return "0.000" if text == "-0.000" else text


def format_jog(targets: dict[str, float], feed_per_min: float) -> str:
    """``$J=`` jog to absolute machine coordinates (G53), in mm (G21); letters are axis letters."""
    if not targets:
        raise ValueError("a jog needs at least one axis target")
    if not (math.isfinite(feed_per_min) and feed_per_min > 0):
        raise ValueError(f"jog feed must be a positive number per minute, got {feed_per_min!r}")
    words = "".join(f"{letter.upper()}{format_number(v)}" for letter, v in targets.items())
    return f"$J=G21G90G53{words}F{feed_per_min:.0f}"


def format_linear_move(targets: dict[str, float], feed_per_min: float) -> str:
    """``G1`` to absolute machine coordinates (G53): one line of a streamed path."""
    if not targets:
        raise ValueError("a move needs at least one axis target")
    if not (math.isfinite(feed_per_min) and feed_per_min > 0):
        raise ValueError(f"feed must be a positive number per minute, got {feed_per_min!r}")
    words = "".join(f"{letter.upper()}{format_number(v)}" for letter, v in targets.items())
    return f"G53G1{words}F{feed_per_min:.0f}"


def format_setting(number: int, value: float) -> str:
    """``$N=value``: write one setting."""
    return f"${int(number)}={format_number(value).rstrip('0').rstrip('.') or '0'}"


# ---------------------------------------------------------------------------------------------
# Pelco-D
# ---------------------------------------------------------------------------------------------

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
