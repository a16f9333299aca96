"""The emulated GRBL's line pre-parser and G-code interpreter (the subset a rig uses).

Written from the GRBL 1.1h firmware (gnea/grbl gcode.c, protocol.c), independently of the
driver's ``rig/grbl_protocol.py``: the emulator is the driver's peer, so that a misreading of
the protocol in one cannot hide in the other. The checks run in gcode.c's order, so a bad
block gets the firmware's ``error:N``; arcs, probing, G28/G30, G93 and G43.1 are not emulated
(``error:20``).

Work coordinates as in the firmware: six systems G54..G59 (with G28 and G30) are "EEPROM"
(``Coordinates``, kept across resets); the selected system, G92 and the rest of the parser
state are made anew at every reset. WCO = selected system + G92; WPos = MPos - WCO.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

LINE_BUFFER_SIZE = 80  # GRBL's line buffer, terminator included
MM_PER_INCH = 25.4
COORDINATE_SYSTEMS = 6  # G54..G59 (N_COORDINATE_SYSTEM)
COORDINATE_SLOTS = ("G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30")
_NUMBER_AT = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)")

# Modal groups of gcode.h, by G number (x10 for the decimal ones).
_G_GROUPS = {
    0: "motion",
    10: "motion",
    20: "motion",
    30: "motion",
    800: "motion",
    40: "non_modal",
    100: "non_modal",
    280: "non_modal",
    300: "non_modal",
    530: "non_modal",
    920: "non_modal",
    921: "non_modal",
    170: "plane",
    180: "plane",
    190: "plane",
    900: "distance",
    910: "distance",
    940: "feed_mode",
    200: "units",
    210: "units",
    400: "cutter",
    490: "tool_length",
    540: "coordinates",
    550: "coordinates",
    560: "coordinates",
    570: "coordinates",
    580: "coordinates",
    590: "coordinates",
    610: "control",
}
_AXIS_COMMANDS = {100, 280, 300, 920}  # G10/G28/G30/G92 use the axis words themselves
_MOTION_COMMANDS = {0, 10, 20, 30}
_M_GROUPS_X10 = {0: "stopping", 10: "stopping", 20: "stopping", 300: "stopping"}
_M_GROUPS_X10.update({30: "spindle", 40: "spindle", 50: "spindle", 80: "coolant", 90: "coolant"})
_NOT_NEGATIVE = "FNPTS"
_JOG_GROUPS = {"distance", "units", "non_modal"}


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
        elif byte > 0x20 and byte < 0x7F and char != "/":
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
class Coordinates:
    """The EEPROM's coordinate data: G54..G59, G28, G30, each one value per axis (mm / deg)."""

    axis_count: int
    slots: list[list[float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.slots:
            self.slots = [[0.0] * self.axis_count for _ in COORDINATE_SLOTS]


@dataclass
class Modal:
    """The parser's state (what ``$G`` prints), made anew at every reset (gc_init)."""

    axis_count: int
    motion: float = 0.0
    plane: int = 17
    inches: bool = False
    incremental: bool = False
    inverse_time: bool = False
    coordinate_system: int = 0  # 0..5 = G54..G59
    feed_per_min: float = 0.0
    spindle: str = "M5"
    coolant: str = "M9"
    tool: int = 0
    spindle_speed: float = 0.0
    g92_offset: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not self.g92_offset:
            self.g92_offset = [0.0] * self.axis_count


@dataclass
class Block:
    """What one line asks the machine to do (targets in machine coordinates, mm / degrees).

    ``coordinate_write`` (slot, values), ``coordinate_system`` and ``g92_offset`` change WCO:
    the caller applies them once the planner is empty, as the firmware syncs first
    (FORCE_BUFFER_SYNC_DURING_WCO_CHANGE), then plans ``target`` if there is one.
    """

    target: tuple[float, ...] | None = None
    rapid: bool = False
    feed_per_min: float = 0.0
    dwell_s: float | None = None
    coordinate_write: tuple[int, list[float]] | None = None
    coordinate_system: int | None = None
    g92_offset: list[float] | None = None
    program_end: bool = False

    @property
    def changes_offsets(self) -> bool:
        return (
            self.coordinate_write is not None
            or self.coordinate_system is not None
            or self.g92_offset is not None
        )


def interpret(
    words: list[tuple[str, float]],
    modal: Modal,
    coordinates: Coordinates,
    axes: str,
    position: tuple[float, ...],
    *,
    jog: bool = False,
) -> Block:
    """Check one block as gcode.c does (``GcodeError`` with its code) and turn it into a
    ``Block``; updates ``modal`` except for a jog, which never changes the parser state.
    ``position`` is the parser's position (machine coordinates, after the queued moves)."""
    groups: dict[str, float] = {}
    axis_command: str | None = None  # "non_modal" (G10/28/30/92) or "motion"
    values: dict[str, float] = {}
    axis_values: dict[int, float] = {}
    spindle, coolant, program_end = modal.spindle, modal.coolant, False
    for letter, value in words:
        if letter in "GM":
            number = round(value * 10)
            table = _G_GROUPS if letter == "G" else _M_GROUPS_X10
            if number not in table:
                raise GcodeError(23 if number // 10 * 10 in table else 20)
            group = table[number]
            if letter == "G" and (number in _AXIS_COMMANDS or number in _MOTION_COMMANDS):
                if axis_command is not None:
                    raise GcodeError(24)
                axis_command = "non_modal" if number in _AXIS_COMMANDS else "motion"
            if group in groups:
                raise GcodeError(21)
            groups[group] = number / 10
            if group == "spindle":
                spindle = f"M{number // 10}"
            elif group == "coolant":
                coolant = f"M{number // 10}"
            elif group == "stopping" and number in (20, 300):
                program_end = True
            continue
        if letter not in axes and letter not in "FIJKLNPRST":
            raise GcodeError(20)
        if letter in values:
            raise GcodeError(25)
        if letter in _NOT_NEGATIVE and value < 0:
            raise GcodeError(4)
        if letter == "T" and value > 255:
            raise GcodeError(38)
        values[letter] = value
        if letter in axes:
            axis_values[axes.index(letter)] = value

    # Step 3, in gcode.c's order.
    if axis_values and axis_command is None:
        axis_command = "motion"
    motion = 1.0 if jog else groups.get("motion", modal.motion)
    inches = groups["units"] == 20.0 if "units" in groups else modal.inches
    incremental = groups["distance"] == 91.0 if "distance" in groups else modal.incremental
    scale = MM_PER_INCH if inches else 1.0
    if jog and "F" not in values:
        raise GcodeError(22)
    feed = values["F"] * scale if "F" in values else modal.feed_per_min
    non_modal = groups.get("non_modal")
    dwell_s = None
    if non_modal == 4.0:
        if "P" not in values:
            raise GcodeError(28)
        dwell_s = values.pop("P")
    for index in axis_values:
        if axes[index] in "XYZ":
            axis_values[index] *= scale  # rotary axes are degrees whatever G20/G21 say
    system = int(groups["coordinates"]) - 54 if "coordinates" in groups else None
    selected = modal.coordinate_system if system is None else system
    block_offsets = coordinates.slots[selected]
    g92 = modal.g92_offset
    block = Block(feed_per_min=feed, dwell_s=dwell_s, program_end=program_end)
    if non_modal == 10.0:
        if not axis_values:
            raise GcodeError(26)
        if "P" not in values and "L" not in values:
            raise GcodeError(28)
        slot = math.trunc(values.pop("P", 0.0))
        if slot > COORDINATE_SYSTEMS:
            raise GcodeError(29)
        level = math.trunc(values.pop("L", 0.0))
        if level not in (2, 20) or (level == 2 and "R" in values):
            raise GcodeError(20)
        slot = slot - 1 if slot > 0 else selected  # P0: the active system
        written = list(coordinates.slots[slot])
        for index, value in axis_values.items():
            # L20: WPos = MPos - WCS - G92  ->  WCS = MPos - G92 - WPos (no tool length offset)
            written[index] = position[index] - g92[index] - value if level == 20 else value
        block.coordinate_write = (slot, written)
    elif non_modal == 92.0:
        if not axis_values:
            raise GcodeError(26)
        offset = list(g92)
        for index, value in axis_values.items():
            offset[index] = position[index] - block_offsets[index] - value
        block.g92_offset = offset
    elif non_modal in (28.0, 30.0):
        raise GcodeError(20)  # predefined positions: not emulated
    else:
        if axis_values:
            target = list(position)
            for index, value in axis_values.items():
                if non_modal == 53.0:
                    target[index] = value  # G53: absolute machine coordinates, whatever G90/G91
                elif incremental:
                    target[index] = position[index] + value
                else:
                    target[index] = value + block_offsets[index] + g92[index]
            block.target, block.rapid = tuple(target), motion == 0.0
        if non_modal == 53.0 and motion not in (0.0, 1.0):
            raise GcodeError(30)
    if non_modal == 92.1:
        block.g92_offset = [0.0] * len(axes)
    if motion == 80.0:
        if axis_values:
            raise GcodeError(31)
    elif axis_command == "motion":
        if motion in (2.0, 3.0) or motion >= 38.0:
            raise GcodeError(20)  # arcs and probing: not emulated
        if motion == 1.0 and not feed:
            raise GcodeError(22)
    tool, speed = values.get("T"), values.get("S")
    for letter in ("NF" if jog else "NFST") + axes:
        values.pop(letter, None)
    if values:
        raise GcodeError(36)
    if jog:
        if set(groups) - _JOG_GROUPS or non_modal not in (None, 53.0):
            raise GcodeError(16)
        if block.target is None:
            raise GcodeError(26)  # a jog without axis words
        return block

    modal.inches, modal.incremental, modal.feed_per_min = inches, incremental, feed
    modal.motion = motion
    modal.plane = int(groups.get("plane", modal.plane))
    modal.spindle, modal.coolant = spindle, coolant
    modal.tool = int(modal.tool if tool is None else tool)
    modal.spindle_speed = modal.spindle_speed if speed is None else speed
    if system is not None and system != modal.coordinate_system:
        block.coordinate_system = system
    return block


def end_program(modal: Modal) -> None:
    """M2 / M30: the modal groups the firmware resets at program end (motion G1, G17, G90, G94,
    G54, M5, M9); feed, units and tool stay."""
    modal.motion, modal.plane, modal.incremental, modal.inverse_time = 1.0, 17, False, False
    modal.coordinate_system, modal.spindle, modal.coolant = 0, "M5", "M9"
