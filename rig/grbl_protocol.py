"""Bytes <-> typed GRBL 1.1 commands and replies, and nothing else.

No I/O and no state beyond a line splitter: ``grbl_link.py`` owns the port and ``grbl.py`` the
state machine. Malformed input raises ``RigProtocolError`` naming what was expected and what
came. Written from the GRBL 1.1h firmware (gnea/grbl: report.c prints every line parsed here).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from .errors import RigProtocolError
from .grbl_codes import alarm_meaning, error_meaning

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
_STARTUP_BLOCK = re.compile(r"^\$N(\d)=(.*)$")
_COORDINATE_SYSTEM = re.compile(r"G0*5[4-9](?![\d.])")  # G55, also inside "G55X0" or "G055"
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


@dataclass(frozen=True)
class StartupBlock:
    """``$N0=G20``, one line of the ``$N`` print-out: a block GRBL runs at every initialisation
    (power-up, reset) unless it starts in alarm."""

    number: int
    line: str


GrblReply = (
    Ok
    | Error
    | Alarm
    | Welcome
    | StatusReport
    | Setting
    | Message
    | Feedback
    | StartupLine
    | StartupBlock
)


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
        match = _STARTUP_BLOCK.match(line)
        if match:
            return StartupBlock(int(match.group(1)), match.group(2))
    match = _STARTUP.match(line)
    if match:
        return StartupLine(match.group(1), match.group(2))
    match = _WELCOME.match(line)
    if match:
        return Welcome(match.group(1))
    raise RigProtocolError(
        f"unrecognised GRBL line {line!r}: expected ok, error:N, ALARM:N, <status>, [MSG:..], "
        "$N=value, $Nn=line or the welcome banner"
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


# --- work coordinates ------------------------------------------------------------------------
# GRBL keeps six work coordinate systems G54..G59 in EEPROM ($# prints them); WCO = the active
# one + G92 + the tool length offset (on Z), and WPos = MPos - WCO (report.c). A reset makes
# the parser state anew (gc_init): G54 active, G92 and the tool length offset zero.

STATEMENT_SYSTEM = "G55"  # the work coordinate system a position statement is stated in
STATEMENT_P = 2  # its G10 P number (P1 = G54 ... P6 = G59)
TOOL_LENGTH_AXIS = "Z"  # GRBL's default TOOL_LENGTH_OFFSET_AXIS


def format_position_statement(values: dict[str, float]) -> str:
    """``G10L20P2X..A..G55``: make the current position read ``values`` in G55 (L20 computes the
    offsets from the current position, P2 stores them in G55's EEPROM slot) and select G55, in
    one block so that no report shows one without the other."""
    if not values:
        raise ValueError("a position statement needs at least one axis value")
    words = "".join(f"{letter.upper()}{format_number(v)}" for letter, v in values.items())
    return f"G10L20P{STATEMENT_P}{words}{STATEMENT_SYSTEM}"


def active_coordinate_system(parser_state: str) -> str:
    """The work coordinate system in ``$G``'s text, e.g. ``G0 G55 G17 ...`` -> ``G55``."""
    match = _COORDINATE_SYSTEM.search(parser_state)
    if not match:
        raise RigProtocolError(
            f"parser state {parser_state!r} names no work coordinate system (expected G54..G59)"
        )
    return "G" + match.group(0).lstrip("G0")


def selects_coordinate_system(block: str) -> bool:
    """Whether a (startup) block selects a work coordinate system (GRBL stores blocks upper-case
    without spaces)."""
    return bool(_COORDINATE_SYSTEM.search(block.upper()))


def parse_parameters(replies: list[GrblReply]) -> dict[str, tuple[float, ...]]:
    """``$#``'s lines -> {"G54": (x, y, ...), ..., "G92": (...), "TLO": (z,), "PRB": (...)}
    (the probe's success flag after its ':' is dropped)."""
    parameters = {}
    for reply in replies:
        if isinstance(reply, Feedback) and (reply.kind[0] == "G" or reply.kind in ("TLO", "PRB")):
            text = reply.text.split(":", 1)[0]
            parameters[reply.kind] = _floats(f"[{reply.kind}:{reply.text}]", text)
    for name in ("G54", "G92", "TLO"):
        if name not in parameters:
            raise RigProtocolError(f"'$#' printed no [{name}:...] line; got {sorted(parameters)}")
    return parameters


def work_offset(
    parameters: dict[str, tuple[float, ...]], system: str, axis_count: int
) -> tuple[float, ...]:
    """WCO of ``system`` as GRBL computes it: its offsets + G92 (+ the tool length offset on Z)."""
    if system not in parameters:
        raise RigProtocolError(f"'$#' printed no [{system}:...] line")
    coordinates, g92 = parameters[system], parameters["G92"]
    if len(coordinates) < axis_count or len(g92) < axis_count:
        raise RigProtocolError(
            f"'$#' has {len(coordinates)} values per system; the rig needs {axis_count} axes"
        )
    offset = [c + g for c, g in zip(coordinates, g92, strict=False)][:axis_count]
    tool = AXIS_LETTERS.index(TOOL_LENGTH_AXIS)
    if tool < len(offset):
        offset[tool] += parameters["TLO"][0]
    return tuple(offset)
