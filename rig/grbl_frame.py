"""``RigFrame``: what a GRBL rig's positions rest on, and the position statements that set it.

Two frames: machine coordinates after a homing cycle (offsets 0), or a position statement's
work offsets (axis value = MPos - WCO of G55). The frame is read from the controller once per
connection (``$G``, ``$#``, ``$N``), re-selected after the driver's own resets and checked
against every reported WCO by the link; ``grbl.py``'s docstring gives the reasons.

Thread safety: called by ``GrblRig`` with or without ``link.lock``, as each method says; the
commands it sends go through the link, which serialises them.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping

from . import grbl_protocol as p
from .controller import PositionStatement
from .errors import RigProtocolError
from .grbl_link import OFFSET_TOLERANCE, GrblLink

log = logging.getLogger("omnipolar.rig.grbl")
NO_STATEMENT = (
    "no position statement in effect: GRBL without homing ($22=0) starts Idle at MPos 0 after "
    "every power-up or reset, wherever the rig is"
)


class RigFrame:
    """The frame of one rig (``letters``: axis name -> GRBL letter); survives reconnects."""

    def __init__(self, letters: Mapping[str, str], port: str) -> None:
        self.letters = dict(letters)
        self.port = port
        self.statement: PositionStatement | None = None
        self.link: GrblLink | None = None  # the connection whose work coordinates were read

    # --- coordinates -------------------------------------------------------------------------

    @property
    def stated(self) -> bool:
        return self.statement is not None and self.statement.method == "set_position"

    def offsets(self) -> dict[str, float]:
        """Axis name -> machine position minus axis value (all 0 unless a position statement)."""
        if self.stated:
            return dict(self.statement.offsets)  # type: ignore[union-attr]
        return {name: 0.0 for name in self.letters}

    def machine_targets(self, targets: Mapping[str, float]) -> dict[str, float]:
        """Axis letter -> machine coordinate of each target (the offsets added)."""
        offsets = self.offsets()
        return {self.letters[n]: v + offsets[n] for n, v in targets.items()}

    def axis_values(self, machine: Mapping[str, float]) -> dict[str, float]:
        """Axis name -> value in the rig's frame, from machine positions (GRBL's 3 decimals)."""
        offsets = self.offsets()
        return {n: round(v - offsets[n], 3) if offsets[n] else v for n, v in machine.items()}

    def read_on(self, link: GrblLink) -> bool:
        return self.link is link

    # --- reading and keeping the frame (call without link.lock) ------------------------------

    def read(self, link: GrblLink, homing_enabled: bool) -> None:
        """Read the work coordinates on a new connection and decide what the positions rest on;
        GRBL must be Idle or in Alarm (``$#`` is refused otherwise)."""
        system = p.active_coordinate_system(_parser_state(link))
        offsets = self._statement_offsets(p.parse_parameters(link.command("$#")))
        blocks = [r.line for r in link.command("$N") if isinstance(r, p.StartupBlock)]
        previous = self.statement
        with link.lock:
            self.link = link
            link.parser_reset = False
            if link.lost_position_reason is not None:
                return
            if system == p.STATEMENT_SYSTEM:
                self._adopt(link, previous, offsets, blocks)
            elif self.stated:
                link.lose_position(
                    f"the position statement is no longer in effect: the controller shows "
                    f"{system}, so it was reset (or its work coordinates were changed) since"
                )
            elif not homing_enabled:
                link.lose_position(NO_STATEMENT)
            elif previous is None:
                self.statement = PositionStatement(
                    "home",
                    None,
                    None,
                    {n: 0.0 for n in self.letters},
                    "found on connecting: Idle with homing enabled ($22=1), so homed (or "
                    "unlocked with $X) before this connection",
                )
                log.info("rig on %s: %s", self.port, self.statement.detail)

    def restore(self, link: GrblLink) -> None:
        """After the driver's own reset of a stopped rig, select G55 again: a reset selects
        G54 (gc_init), while the position and G55's offsets survived."""
        with link.lock:
            needed = (
                link.parser_reset
                and self.stated
                and self.link is link
                and link.lost_position_reason is None
                and link.controller_state == "Idle"
            )
        if needed:
            pending = link.execute(p.STATEMENT_SYSTEM)
            with link.lock:
                link.parser_reset = False
                link.expect_offsets(self._indices(self.offsets()), pending.ack_seq)

    def homed(self, link: GrblLink) -> None:
        """After ``$H``: select G54, the homed frame is machine coordinates."""
        with link.lock:
            link.expect_offsets(None, 0)  # WCO changes now: no statement's to check it against
        link.command("G54")
        with link.lock:
            link.parser_reset = False
            self.link = link
            self.statement = PositionStatement(
                "home", None, time.time(), {n: 0.0 for n in self.letters}, "$H homing cycle"
            )

    def state_position(self, link: GrblLink, values: Mapping[str, float]) -> None:
        """Make the current position read ``values`` (every axis; GRBL must be Idle): G92.1,
        ``G10L20P2<axes>G55``, then ``$G``, ``$#`` and a report must agree. Raises
        ``RigProtocolError`` (the position then lost) if they do not."""
        with link.lock:
            link.expect_offsets(None, 0)  # WCO changes now: checked again once read back
        link.command("G92.1")  # G92 does not survive a reset: the statement must not use it
        pending = link.execute(
            p.format_position_statement({self.letters[n]: v for n, v in values.items()})
        )
        system = p.active_coordinate_system(_parser_state(link))
        offsets = self._statement_offsets(p.parse_parameters(link.command("$#")))
        link.fresh_report()
        with link.lock:
            machine = machine_values(link, self.letters)
            read = {n: round(machine[n] - offsets[n], 3) for n in self.letters}
            wrong = {n: read[n] for n in values if abs(read[n] - values[n]) > 2 * OFFSET_TOLERANCE}
            if system != p.STATEMENT_SYSTEM or wrong:
                link.lose_position("a position statement did not read back")
                raise RigProtocolError(
                    f"after the position statement {dict(values)} ({pending.line}) the "
                    f"controller shows {system} and reads {read} (MPos {machine}, WCO "
                    f"{offsets}); not trusted"
                )
            link.lost_position_reason = None
            link.alarm = None
            link.parser_reset = False
            link.expect_offsets(self._indices(offsets), pending.ack_seq)
            self.link = link
            self.statement = PositionStatement(
                "set_position",
                dict(values),
                time.time(),
                offsets,
                f"G92.1, {pending.line}: WCO {_format(offsets)} in G55 at MPos {_format(machine)}",
            )
        log.info(
            "rig on %s: position stated with set_position(): %s (G55 offsets %s)",
            self.port,
            _format(values),
            _format(offsets),
        )

    # --- internals ---------------------------------------------------------------------------

    def _adopt(
        self,
        link: GrblLink,
        previous: PositionStatement | None,
        offsets: dict[str, float],
        blocks: list[str],
    ) -> None:
        """G55 is in effect on connecting: adopt it, or say why it proves nothing."""
        selecting = [b for b in blocks if p.selects_coordinate_system(b)]
        if selecting:
            link.lose_position(
                f"a startup block selects a work coordinate system ({selecting[0]!r}), so G55 "
                "in effect does not prove that the controller kept its position; clear it "
                "($N0= / $N1=) and state the position again"
            )
            return
        if previous is not None and previous.method == "set_position":
            moved = {
                n: v for n, v in offsets.items() if abs(v - previous.offsets[n]) > OFFSET_TOLERANCE
            }
            if moved:
                link.lose_position(
                    f"the G55 offsets changed since the position statement ({_format(moved)}, "
                    f"stated {_format(previous.offsets)})"
                )
                return
        else:
            previous = PositionStatement(
                "set_position",
                None,
                None,
                offsets,
                f"found on connecting: G55 in effect with WCO {_format(offsets)} (a statement "
                "made before this connection, the controller not reset since)",
            )
            log.info("rig on %s: %s", self.port, previous.detail)
        self.statement = previous
        link.expect_offsets(self._indices(offsets), link.seq)

    def _indices(self, offsets: Mapping[str, float]) -> dict[int, float]:
        return {p.AXIS_LETTERS.index(self.letters[n]): v for n, v in offsets.items()}

    def _statement_offsets(self, parameters: dict[str, tuple[float, ...]]) -> dict[str, float]:
        """Axis name -> WCO of the statement's system, from ``$#``."""
        count = max(p.AXIS_LETTERS.index(letter) for letter in self.letters.values()) + 1
        wco = p.work_offset(parameters, p.STATEMENT_SYSTEM, count)
        return {name: wco[p.AXIS_LETTERS.index(letter)] for name, letter in self.letters.items()}


def machine_values(link: GrblLink, letters: Mapping[str, str]) -> dict[str, float]:
    """Axis name -> the last reported machine position (call with ``link.lock``)."""
    mpos = link.machine_position or ()
    position = {}
    for name, letter in letters.items():
        index = p.AXIS_LETTERS.index(letter)
        if index >= len(mpos):
            raise RigProtocolError(
                f"status report has {len(mpos)} axis values; axis {letter} ({name}) needs "
                f"{index + 1}: is the controller built with that axis?"
            )
        position[name] = mpos[index]
    return position


def _parser_state(link: GrblLink) -> str:
    replies = link.command("$G")
    return next((r.text for r in replies if isinstance(r, p.Feedback) and r.kind == "GC"), "")


def _format(values: Mapping[str, float]) -> str:
    return ", ".join(f"{name}={value:.3f}" for name, value in values.items())
