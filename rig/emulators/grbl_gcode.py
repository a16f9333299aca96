"""The emulated GRBL's line pre-parser and G-code interpreter (the subset a rig uses).

Written from the GRBL 1.1 documentation, independently of ``rig/protocol.py``: the emulator
is the driver's peer, so that a misreading of the protocol in one cannot hide in the other.
Errors carry GRBL's numeric codes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

LINE_BUFFER_SIZE = 80  # GRBL's line buffer, terminator included
MM_PER_INCH = 25.4
_NUMBER_AT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)")
_JOG_G_ALLOWED = {20.0, 21.0, 53.0, 90.0, 91.0}
_MOTION = {0.0, 1.0, 2.0, 3.0, 38.2, 38.3, 38.4, 38.5, 80.0}


class GcodeError(Exception):
    """A line GRBL refuses: ``code`` is its ``error:N`` number."""

    def __init__(self, code: int) -> None:
        super().__init__(f"error:{code}")
        self.code = code


def preprocess(raw: bytes) -> str:
    """GRBL's pre-parser: drop whitespace, control characters and comments, upper-case.
    Raises ``GcodeError(11)`` when the line does not fit the line buffer."""
    kept = []
    in_paren = False
    for byte in raw:
        char = chr(byte)
        if in_paren:
            in_paren = char != ")"
        elif char == "(":
            in_paren = True
        elif char == ";":
            break
        elif byte > 0x20 and byte < 0x7F:
            kept.append(char.upper())
    if len(kept) >= LINE_BUFFER_SIZE:
        raise GcodeError(11)
    return "".join(kept)


def parse_words(text: str) -> list[tuple[str, float]]:
    """``G1X10.5F300`` -> [("G", 1.0), ("X", 10.5), ("F", 300.0)]."""
    words = []
    index = 0
    while index < len(text):
        letter = text[index]
        if not "A" <= letter <= "Z":
            raise GcodeError(1)
        match = _NUMBER_AT.match(text, index + 1)
        if not match:
            raise GcodeError(2)
        words.append((letter, float(match.group(0))))
        index = match.end()
    return words


@dataclass
class Modal:
    """The parser's modal state (what ``$G`` prints)."""

    motion: float = 0.0
    inches: bool = False
    incremental: bool = False
    feed_per_min: float = 0.0
    spindle: str = "M5"
    g92_offset: list[float] = field(default_factory=list)


@dataclass
class Block:
    """What one line asks the machine to do (machine coordinates, mm / degrees)."""

    kind: str  # "move", "dwell", "offset", "end", "none"
    target: tuple[float, ...] | None = None
    rapid: bool = False
    feed_per_min: float = 0.0
    dwell_s: float = 0.0


def interpret(
    words: list[tuple[str, float]],
    modal: Modal,
    axes: str,
    position: tuple[float, ...],
    *,
    jog: bool = False,
) -> Block:
    """Turn one block of words into a ``Block``, updating ``modal`` (except for a jog, which
    never changes the parser state)."""
    seen: set[str] = set()
    motion: float | None = None
    non_modal: float | None = None
    machine_coordinates = False
    inches, incremental = modal.inches, modal.incremental
    axis_values: dict[int, float] = {}
    feed: float | None = None
    dwell_p: float | None = None
    program_end = False
    for letter, value in words:
        if letter == "G":
            if jog and value not in _JOG_G_ALLOWED:
                raise GcodeError(16)
            if value in _MOTION:
                if motion is not None:
                    raise GcodeError(21)
                motion = value
            elif value in (4.0, 92.0, 92.1, 10.0, 28.0, 30.0):
                if non_modal is not None:
                    raise GcodeError(21)
                non_modal = value
            elif value == 53.0:
                machine_coordinates = True
            elif value in (20.0, 21.0):
                inches = value == 20.0
            elif value in (90.0, 91.0):
                incremental = value == 91.0
            elif value in (17.0, 18.0, 19.0, 54.0, 94.0, 49.0, 40.0, 61.0):
                pass  # accepted modal words with no effect here
            else:
                raise GcodeError(20)
            continue
        if jog and letter not in axes and letter not in "FN":
            raise GcodeError(16)
        if letter in seen:
            raise GcodeError(25)
        seen.add(letter)
        if letter in axes:
            scale = MM_PER_INCH if inches and letter in "XYZ" else 1.0
            axis_values[axes.index(letter)] = value * scale
        elif letter == "F":
            if value < 0:
                raise GcodeError(4)
            feed = value * (MM_PER_INCH if inches else 1.0)
        elif letter == "P":
            dwell_p = value
        elif letter == "M":
            if value in (2.0, 30.0):
                program_end = True
            elif value in (3.0, 4.0, 5.0):
                modal.spindle = f"M{int(value)}"
            elif value not in (0.0, 1.0, 7.0, 8.0, 9.0):
                raise GcodeError(20)
        elif letter in "NST":
            pass
        else:
            raise GcodeError(20)
    if motion in (2.0, 3.0, 38.2, 38.3, 38.4, 38.5):
        raise GcodeError(20)  # arcs and probing are not emulated

    offset = modal.g92_offset or [0.0] * len(axes)
    if jog:
        if feed is None:
            raise GcodeError(22)
        if not axis_values:
            raise GcodeError(26)
        target = _target(axis_values, position, offset, machine_coordinates, incremental)
        return Block("move", target, rapid=False, feed_per_min=feed)

    modal.inches, modal.incremental = inches, incremental
    if feed is not None:
        modal.feed_per_min = feed
    if motion is not None:
        modal.motion = motion
    if non_modal == 4.0:
        if dwell_p is None:
            raise GcodeError(28)
        if dwell_p < 0:
            raise GcodeError(4)
        return Block("dwell", dwell_s=dwell_p)
    if non_modal == 92.0:
        if not axis_values:
            raise GcodeError(26)
        modal.g92_offset = [
            position[i] - axis_values[i] if i in axis_values else offset[i]
            for i in range(len(axes))
        ]
        return Block("offset")
    if non_modal == 92.1:
        modal.g92_offset = [0.0] * len(axes)
        return Block("offset")
    if non_modal is not None:
        raise GcodeError(20)  # G10 / G28 / G30 are not emulated
    if program_end:
        return Block("end")
    if not axis_values:
        return Block("none")
    if modal.motion == 80.0:
        raise GcodeError(31)
    if machine_coordinates and modal.motion not in (0.0, 1.0):
        raise GcodeError(30)
    if modal.motion == 1.0 and modal.feed_per_min <= 0:
        raise GcodeError(22)
    target = _target(axis_values, position, offset, machine_coordinates, incremental)
    return Block("move", target, rapid=modal.motion == 0.0, feed_per_min=modal.feed_per_min)


def _target(
    axis_values: dict[int, float],
    position: tuple[float, ...],
    offset: list[float],
    machine_coordinates: bool,
    incremental: bool,
) -> tuple[float, ...]:
    target = list(position)
    for index, value in axis_values.items():
        if machine_coordinates:
            target[index] = value  # G53 is absolute machine coordinates, whatever G90/G91 say
        elif incremental:
            target[index] = position[index] + value
        else:
            target[index] = value + offset[index]
    return tuple(target)
