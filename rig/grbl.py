"""``GrblRig``: a rail / turntable rig on a GRBL 1.1 controller, with units and safety.

Safety model. The driver keeps two facts apart: what state GRBL is in (from its status
reports) and whether the position can be trusted. After any fault (timeout, garbage, a lost
port) the position is unconfirmed and the next status report confirms it; it is *lost* - only
``home()`` or ``set_position()`` restores it - after an alarm that halts abruptly, a reset
during motion, a controller that reset itself (power, watchdog, DTR on open), when connecting
finds the controller in alarm, or when the work offsets change behind the driver. Moves are
refused unless the state is ``IDLE`` with the position known, and every target is checked
against the soft limits before anything is sent.

Position statements: a rig without homing switches. GRBL has no command that sets the machine
position: it powers up with MPos = 0 wherever the machine is (main.c clears sys_position), Idle
when homing is disabled ($22=0) and in alarm when enabled (HOMING_INIT_LOCK). So
``set_position(**axes)`` ("the rig is at the mark") is a work coordinate offset, made with
commands GRBL 1.1h documents:

- ``G92.1`` (clear G92: it would not survive a reset), then ``G10L20P2<axes>G55`` in one block:
  L20 stores in G55 the offsets that make the current position read ``axes`` (gcode.c: WCS =
  MPos - G92 - WPos) and G55 selects them. G10 is G-code, refused in alarm (error:9), so an
  alarm is unlocked (``$X``) first: the statement overrides it as homing would.
- The driver then reads ``$#`` and ``$G`` and a status report and checks MPos - WCO = ``axes``.
  Axis value = MPos - WCO from then on, with WCO = G55 + G92 (+ tool length offset on Z): the
  WPos GRBL itself reports with $10=0. Moves stay jogs in machine coordinates (``$J=G53``),
  their targets shifted by the offsets, so they do not depend on the parser's modal state.
- Why G55 and not G54: G55's offsets live in EEPROM, but its *selection* does not. Every reset
  re-initialises the parser with G54 (gc_init), and a power cycle also clears MPos. "G55 in
  effect" is thus the firmware's own proof that the controller has not re-initialised since
  the statement, readable by any later connection (another process, the CLI); a statement in
  G54 would survive the power cycle that made it wrong. The driver reselects G55 after its own
  resets of a stopped machine (0x18 from Idle or a completed hold keeps MPos: mc_reset flags
  ALARM:3 only in motion, motion_control.c). The rig owns G55: nothing else may use it.
- On connecting, G55 active (and no startup block $N selecting a system, which would re-select
  it at boot) means a statement is in effect: its offsets are read from ``$#`` and, for a
  statement this object made, compared with what it recorded. G54 active means none is: with
  $22=0 the position is unknown until ``set_position()``; a homing rig found Idle is trusted
  as before. A reset during motion (ALARM:3), a hard limit (ALARM:1), a controller that reset
  itself or a report whose WCO differs from the statement's locks moves again.
- ``home()`` runs ``$H`` and selects G54 (machine coordinates); ``position_statement`` says
  which of the two the positions rest on, and when; it is logged (``omnipolar.rig.grbl``).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterable, Mapping

from . import grbl_protocol as p
from .controller import (
    AxisLimits,
    Deadline,
    PositionStatement,
    RigState,
    RigStatus,
    axis_unit,
    check_soft_limits,
    checked_targets,
    intersect_limits,
)
from .errors import (
    RigDisconnected,
    RigError,
    RigLimitError,
    RigPositionUnknown,
    RigProtocolError,
    RigTimeout,
)
from .grbl_frame import RigFrame, log, machine_values
from .grbl_link import BUSY_STATES, REMEDY, GrblLink, Pending
from .grbl_settings import controller_limits, default_feed, stopping_time_s

DEFAULT_AXES = {"x": "rail_mm", "a": "turntable_deg"}
_STATE_OF = {
    "Idle": RigState.IDLE,
    "Check": RigState.IDLE,
    "Run": RigState.MOVING,
    "Jog": RigState.MOVING,
    "Hold": RigState.HOLD,
    "Door": RigState.HOLD,
    "Alarm": RigState.ALARM,
    "Home": RigState.HOMING,
    "Sleep": RigState.UNKNOWN,
}


class GrblRig:
    """A rig driven by GRBL 1.1 over a serial port.

    ``port``: anything ``serial.serial_for_url`` opens (``/dev/ttyUSB0``, a pty path,
    ``loop://``). ``axes``: GRBL axis letter -> axis name with its unit suffix, e.g.
    ``{"x": "rail_mm", "a": "turntable_deg"}`` (GRBL moves a rotary axis in degrees; stock
    GRBL 1.1h drives X, Y and Z only, so there the turntable is e.g. ``"y"``: an ``A`` axis
    needs a 4-axis build).
    ``timeout_s``: how long any reply may take. ``limits``: name -> (low, high) soft limits in
    the axis' unit, intersected with the controller's own ($20 soft limits, $13x travel).
    ``feed_per_min``: default feed of moves (axis units per minute along the move); ``None``
    takes the slowest max rate ($11x) of the moving axes. ``status_interval_s``: the period of
    ``?`` polls while moving. ``homing_timeout_s``: bound of the whole homing cycle.
    ``connect_timeout_s``: how long ``connect()`` waits for the first status report (an
    Arduino that resets when the port opens needs about 2 s).
    """

    def __init__(
        self,
        port: str,
        axes: Mapping[str, str] | None = None,
        *,
        timeout_s: float = 2.0,
        limits: AxisLimits | None = None,
        feed_per_min: float | None = None,
        status_interval_s: float = 0.1,
        homing_timeout_s: float = 120.0,
        connect_timeout_s: float = 5.0,
        baudrate: int = 115200,
        rx_buffer_bytes: int = p.RX_BUFFER_BYTES,
    ) -> None:
        axes = dict(DEFAULT_AXES if axes is None else axes)
        if not axes:
            raise ValueError("a GRBL rig needs at least one axis, e.g. {'x': 'rail_mm'}")
        self._letter: dict[str, str] = {}
        for letter, name in axes.items():
            if len(letter) != 1 or letter.upper() not in p.AXIS_LETTERS:
                raise ValueError(
                    f"GRBL axis letter must be one of {p.AXIS_LETTERS}, got {letter!r}"
                )
            axis_unit(name)
            if name in self._letter:
                raise ValueError(f"axis name {name!r} is given to two letters")
            self._letter[name] = letter.upper()
        for name in limits or {}:
            if name not in self._letter:
                raise ValueError(
                    f"limits for unknown axis {name!r}; the axes are {self.axis_names}"
                )
        for name, value in (
            ("timeout_s", timeout_s),
            ("status_interval_s", status_interval_s),
            ("homing_timeout_s", homing_timeout_s),
            ("connect_timeout_s", connect_timeout_s),
        ):
            if not value > 0:
                raise ValueError(f"{name} must be > 0 seconds, got {value!r}")
        self.port = port
        self.timeout_s = float(timeout_s)
        self.status_interval_s = float(status_interval_s)
        self.homing_timeout_s = float(homing_timeout_s)
        self.connect_timeout_s = float(connect_timeout_s)
        self.baudrate = baudrate
        self.feed_per_min = feed_per_min
        self.rx_buffer_bytes = rx_buffer_bytes
        self._user_limits = intersect_limits(limits)
        self._link: GrblLink | None = None
        # Survive reconnects: a lost position stays lost until home() or set_position(), and
        # the statement is re-checked against the controller on every connection.
        self._lost_position_reason: str | None = None
        self._frame = RigFrame(self._letter, port)
        self._settings: dict[int, float] = {}
        self._options = ""

    # --- properties --------------------------------------------------------------------------

    @property
    def axis_names(self) -> list[str]:
        return list(self._letter)

    @property
    def state(self) -> RigState:
        """What the driver can vouch for now (see ``RigState``); never blocks."""
        link = self._link
        if link is None:
            return RigState.DISCONNECTED
        with link.lock:
            return self._state_of(link)

    @property
    def position_known(self) -> bool:
        link = self._link
        if link is None:
            return False
        with link.lock:
            return self._known(link)

    @property
    def position_statement(self) -> PositionStatement | None:
        """How the position was last established (``home`` or ``set_position``, the values,
        when), for a report; ``None`` before any. Check ``position_known`` for whether it is
        still in effect."""
        return self._frame.statement

    @property
    def limits(self) -> dict[str, tuple[float, float]]:
        """The soft limits moves are checked against, in the rig's coordinates: yours
        intersected with the controller's (machine travel, shifted by a statement's offsets)."""
        offsets = self._frame.offsets()
        controller = {
            name: (low - offsets[name], high - offsets[name])
            for name, (low, high) in controller_limits(
                self._settings, self._options, self._letter
            ).items()
        }
        return intersect_limits(self._user_limits, controller)

    @property
    def version(self) -> str | None:
        """GRBL version of the last welcome banner (``None`` if none was seen)."""
        link = self._link
        return link.welcome.version if link and link.welcome else None

    @property
    def link(self) -> GrblLink:
        """The current connection (its counters help diagnosis: protocol_errors, stray_acks)."""
        if self._link is None:
            raise RigDisconnected(f"rig on {self.port!r} is not connected; call connect()")
        return self._link

    # --- connection --------------------------------------------------------------------------

    def connect(self) -> RigState:
        """Open the port and synchronise: poll ``?`` until a status report comes, then read the
        settings (``$$``, ``$I``) and the work coordinates (``$G``, ``$#``, ``$N``). A welcome
        banner while connecting means the open reset the controller (Arduino DTR): its position
        is lost. A controller found in alarm is reset (harmless, it is stopped) and must be
        homed or its position stated. Reconnecting re-synchronises and re-checks the position
        statement the same way."""
        if self._link is not None and self._link.lost is None:
            return self.state
        self.close()
        link = GrblLink(
            self.port,
            baudrate=self.baudrate,
            timeout_s=self.timeout_s,
            status_interval_s=self.status_interval_s,
            rx_buffer_bytes=self.rx_buffer_bytes,
        )
        link.lost_position_reason = self._lost_position_reason
        link.expecting_reset = True  # a banner now is the open resetting the board
        link.open()
        self._link = link
        try:
            self._synchronise(link)
        except BaseException:
            self.close()
            raise
        return self.state

    def _synchronise(self, link: GrblLink) -> None:
        deadline = Deadline(self.connect_timeout_s)
        while True:
            try:
                link.fresh_report(min(0.2, max(0.01, deadline.remaining())))
                break
            except RigTimeout:
                if deadline.expired:
                    raise RigTimeout(
                        f"no GRBL status report from {self.port!r} within "
                        f"{self.connect_timeout_s} s of opening it (expected '<Idle|MPos:...>' "
                        f"in reply to '?' at {self.baudrate} baud)"
                    ) from None
        with link.lock:
            link.expecting_reset = False
            if link.welcome is not None:
                link.lose_position("the controller reset when the port opened")
            in_alarm = link.controller_state == "Alarm"
            if in_alarm:
                # Which alarm it was, and whether it kept the position, no report says.
                link.lose_position("the controller was in alarm when connected")
        if in_alarm:
            # A critical alarm ignores every line but a reset; the machine is stopped.
            self.reset()
        with link.lock:
            settled = link.controller_state in ("Idle", "Alarm", "Check")
        if settled:
            self._load_settings()
            self._ensure_frame(link)
        with link.lock:
            self._lost_position_reason = link.lost_position_reason

    def reconnect(self) -> RigState:
        """Close and connect again (explicit: the driver never reconnects by itself)."""
        self.close()
        return self.connect()

    def close(self) -> None:
        """Close the port and stop the driver's threads (idempotent). Does not stop motion:
        call ``stop()`` first if the rig may be moving."""
        link, self._link = self._link, None
        if link is not None:
            with link.lock:
                self._lost_position_reason = link.lost_position_reason
            link.close()

    def __enter__(self) -> GrblRig:
        self.connect()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # --- queries -----------------------------------------------------------------------------

    def status(self, timeout_s: float | None = None) -> RigStatus:
        """Ask for a fresh status report (``?`` -> ``<...>``) and return a snapshot."""
        link = self.link
        link.fresh_report(timeout_s)
        self._ensure_frame(link)
        with link.lock:
            return self._snapshot(link)

    def position(self, timeout_s: float | None = None) -> dict[str, float]:
        """Axis name -> position (mm / degrees) from a fresh status report; raises
        ``RigPositionUnknown`` when the position cannot be vouched for."""
        link = self.link
        link.fresh_report(timeout_s)
        self._ensure_frame(link)
        with link.lock:
            return self._known_position(link)

    def settings(self) -> dict[int, float]:
        """``$$``: the controller's settings, number -> value."""
        return dict(self._load_settings())

    def set_setting(self, number: int, value: float) -> None:
        """``$N=value``: write one setting (GRBL accepts it only in Idle or Alarm)."""
        self.link.command(p.format_setting(number, value))
        self._settings[int(number)] = float(value)

    def build_info(self) -> tuple[str, str]:
        """``$I``: (version text of ``[VER:]``, compile options of ``[OPT:]``)."""
        replies = self.link.command("$I")
        feedback = {r.kind: r.text for r in replies if isinstance(r, p.Feedback)}
        self._options = feedback.get("OPT", "")
        return feedback.get("VER", ""), self._options

    def parser_state(self) -> str:
        """``$G``: the parser's modal state, e.g. ``G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0``."""
        replies = self.link.command("$G")
        return next((r.text for r in replies if isinstance(r, p.Feedback) and r.kind == "GC"), "")

    # --- homing, position statements, alarms, reset ------------------------------------------

    def home(self, timeout_s: float | None = None) -> dict[str, float]:
        """``$H``: run the homing cycle and wait for it (bounded by ``homing_timeout_s``);
        afterwards the position is known, in machine coordinates (G54 is selected). Raises
        ``RigAlarm`` if homing fails, ``RigProtocolError`` (error:5) without homing ($22=0):
        such a rig is placed with ``set_position()``."""
        link = self.link
        with link.lock:
            needs_reset = link.reset_required
        if needs_reset:
            self.reset()
        if self._load_settings().get(22, 1.0) == 0:
            raise RigProtocolError(
                "homing is disabled on the controller ($22=0): a rig without homing switches "
                "is placed with set_position() (omnipolar rig zero); or enable $22",
                5,
            )
        with link.waiting():
            pending = link.send("$H")
            with link.lock:
                link.controller_state = "Home"
            link.await_ack(pending, timeout_s or self.homing_timeout_s, liveness=False)
            with link.lock:
                link.raise_for_result(pending)
        self._frame.homed(link)
        with link.lock:
            link.lost_position_reason = self._lost_position_reason = None
            link.alarm = None
        position = self.position()
        self._frame.statement = dataclasses.replace(self._frame.statement, values=position)
        log.info("rig on %s homed ($H): %s", self.port, _format(position))
        return position

    def set_position(self, **axes: float) -> dict[str, float]:
        """Say where the rig is, e.g. ``set_position(rail_mm=0.0, turntable_deg=0.0)`` with the
        rig at its marks: the way to a known position for a rig without homing switches (and
        an override for one with them). Every axis must be given. The rig must be stopped; an
        alarm is unlocked first. Sends ``G92.1`` and ``G10L20P2<axes>G55``, then reads the
        offsets back and checks them (see the module's docstring). Returns the position, which
        reads ``axes`` (to GRBL's 0.001). Moves are allowed afterwards; the statement is in
        ``position_statement`` and logged."""
        values = checked_targets(axes, self.axis_names)
        missing = [name for name in self.axis_names if name not in values]
        if missing:
            example = ", ".join(f"{name}=0.0" for name in self.axis_names)
            raise ValueError(
                f"set_position() states the whole position: missing {missing} (e.g. "
                f"set_position({example}))"
            )
        values = {name: float(p.format_number(v)) for name, v in values.items()}
        link = self.link
        report = link.fresh_report()
        if report.state in BUSY_STATES or report.state in ("Sleep", "Check"):
            raise RigError(
                f"set_position() refused: the controller is {report.state}; stop() or "
                "wait_idle() first (the position is stated with the rig at rest)"
            )
        with link.lock:
            needs_reset = link.reset_required
        if needs_reset:
            self.reset()
        if link.fresh_report().state == "Alarm":
            link.command("$X")
        self._frame.state_position(link, values)
        self._lost_position_reason = None
        return self.position()

    def unlock(self) -> RigState:
        """``$X``: clear an alarm lock. If the alarm lost the position it stays lost (state
        ``UNKNOWN``) and moves stay refused until ``home()`` or ``set_position()``."""
        link = self.link
        with link.lock:
            needs_reset = link.reset_required
        if needs_reset:
            self.reset()
        link.command("$X")
        link.fresh_report()
        self._frame.restore(link)
        return self.state

    def reset(self, timeout_s: float | None = None) -> RigState:
        """Realtime soft reset 0x18, then wait for the welcome banner. From Idle or a completed
        hold GRBL keeps its position (and the driver reselects a stated G55); during motion it
        raises ALARM:3 and loses it."""
        link = self.link
        link.soft_reset(timeout_s)
        link.fresh_report(timeout_s)
        self._frame.restore(link)
        return self.state

    # --- motion ------------------------------------------------------------------------------

    def move_to(self, feed_per_min: float | None = None, **targets: float) -> dict[str, float]:
        """Jog (``$J=``, machine coordinates) to absolute targets, e.g.
        ``move_to(rail_mm=250.0, turntable_deg=30.0)``; axes not named stay. Returns the full
        target once GRBL accepted the jog: ``wait_idle()`` waits for the end, ``stop()``
        cancels it and keeps the position. ``RigLimitError`` (nothing sent) for a target
        outside the soft limits, ``RigPositionUnknown`` while the position is unknown."""
        targets = checked_targets(targets, self.axis_names)
        current = self._ready_to_move()
        check_soft_limits(targets, self.limits)
        feed = self._feed_for(targets, feed_per_min)
        line = p.format_jog(self._frame.machine_targets(targets), feed)
        self._start_motion([line], expected_state="Jog")
        return {**current, **targets}

    def move_by(self, feed_per_min: float | None = None, **deltas: float) -> dict[str, float]:
        """Relative move, e.g. ``move_by(turntable_deg=15.0)``; the limits apply to the target."""
        deltas = checked_targets(deltas, self.axis_names)
        current = self._ready_to_move()
        return self.move_to(feed_per_min, **{n: current[n] + d for n, d in deltas.items()})

    def move_through(
        self, waypoints: Iterable[Mapping[str, float]], feed_per_min: float | None = None
    ) -> int:
        """Stream a path of ``G1`` moves (machine coordinates) through the waypoints,
        character-counting into GRBL's RX buffer so that it never overflows. Every waypoint is
        checked against the soft limits before the first line is sent. Returns once all lines
        are acknowledged (the motion may still run: ``wait_idle()``); ``hold()`` and
        ``resume()`` apply to this motion."""
        self._ready_to_move()
        limits = self.limits
        lines = []
        for waypoint in waypoints:
            targets = checked_targets(waypoint, self.axis_names)
            check_soft_limits(targets, limits)
            feed = self._feed_for(targets, feed_per_min)
            lines.append(p.format_linear_move(self._frame.machine_targets(targets), feed))
        if lines:
            self._start_motion(lines, expected_state="Run")
        return len(lines)

    def wait_idle(self, timeout_s: float = 30.0) -> dict[str, float]:
        """Wait, polling ``?`` every ``status_interval_s``, until GRBL reports Idle after the
        last motion command; return the position. ``RigAlarm`` on an alarm or reset,
        ``RigTimeout`` when still moving at the deadline or when reports stop for the rig's
        ``timeout_s``, ``RigDisconnected`` when the port is lost."""
        link = self.link
        with link.lock:
            start_seq = link.seq
            floor = max(link.status_seq, link.motion_ack_seq)

        def idle() -> bool:
            report = link.status
            if report is None or link.status_seq <= floor:
                return False
            if report.state == "Alarm":
                raise link.alarm_error("rig in alarm while waiting for idle")
            return report.state in ("Idle", "Check")

        link.wait_until(idle, timeout_s, since_seq=start_seq, what="idle")
        self._ensure_frame(link)
        with link.lock:
            return self._known_position(link)

    def hold(self) -> None:
        """Realtime feed hold ``!``: decelerate to a stop, resumable with ``resume()``. A jog is
        cancelled by a hold (GRBL flushes it and returns to Idle)."""
        self.link.write_realtime(p.FEED_HOLD)

    def resume(self) -> None:
        """Realtime cycle start ``~``: resume after a feed hold."""
        link = self.link
        link.write_realtime(p.CYCLE_START)
        with link.lock:
            if link.controller_state == "Hold":
                link.controller_state = "Run"

    def jog_cancel(self) -> None:
        """Realtime jog cancel 0x85: decelerate, flush the queued jogs, return to Idle."""
        self.link.write_realtime(p.JOG_CANCEL)

    def stop(self, timeout_s: float | None = None) -> RigState:
        """Stop any motion under control and keep the position: a jog is cancelled (0x85); a
        streamed path is held (``!``) and, once stopped, flushed by a soft reset; a homing
        cycle is reset (its position is then lost). Bounded; returns the final state."""
        link = self.link
        timeout_s = timeout_s or self.timeout_s
        try:
            report = link.fresh_report(timeout_s)
        except RigTimeout:
            # An unresponsive controller may still act on realtime bytes: ask anyway.
            for command in (p.JOG_CANCEL, p.FEED_HOLD):
                link.write_realtime(command)
            raise
        bound = timeout_s + stopping_time_s(
            self._settings, list(self._letter.values()), self.status_interval_s
        )
        if report.state == "Jog":
            link.write_realtime(p.JOG_CANCEL)
            self._wait_for_state(link, ("Idle",), bound, "the jog to stop")
        elif report.state in ("Run", "Hold", "Door"):
            link.write_realtime(p.FEED_HOLD)
            self._wait_for_state(link, ("Idle", "Hold:0"), bound, "the feed hold to complete")
            self.reset(timeout_s)
        elif report.state == "Home":
            self.reset(timeout_s)
        return self.state

    # --- internals: motion -------------------------------------------------------------------

    def _ready_to_move(self) -> dict[str, float]:
        """The trusted current position, or the reason no move may start now."""
        link = self.link
        with link.lock:
            link.raise_if_lost()
            fresh = link.controller_state is not None and link.position_confirmed
        if not fresh:
            try:
                link.fresh_report()  # a report may confirm the position, or tell why not
            except RigTimeout as exc:
                raise RigPositionUnknown(f"move refused: position unknown ({exc})") from exc
        if not self._settings and link.controller_state == "Idle":
            self._load_settings()  # the controller's soft limits and max rates
        self._ensure_frame(link)
        self._frame.restore(link)
        with link.lock:
            state = self._state_of(link)
            if state is RigState.ALARM:
                raise link.alarm_error("move refused: the controller is in alarm")
            position = self._known_position(link, "move refused: ")
            if state is not RigState.IDLE:
                raise RigError(f"move refused: rig is {state.value}; wait_idle() or stop() first")
            return position

    def _start_motion(self, lines: list[str], expected_state: str) -> None:
        link = self.link
        with link.waiting():
            sent: list[Pending] = []
            for line in lines:
                if any(isinstance(q.result, (p.Error, RigError)) for q in sent):
                    break  # a refused line: send nothing more, handled below
                sent.append(link.send(line))
                with link.lock:
                    link.controller_state = expected_state  # so state reads MOVING at once
            try:
                for pending in sent:
                    link.await_ack(pending, self.timeout_s, extend_while_busy=True)
                    with link.lock:
                        link.raise_for_result(pending)
                        link.motion_ack_seq = pending.ack_seq
                        if link.status_seq < pending.ack_seq:
                            # The last report came before the ok: it predates this line.
                            link.controller_state = expected_state
            except (RigProtocolError, RigLimitError):
                # A refused line in a path: the lines after it are queued; stop them.
                with contextlib.suppress(RigError):
                    self.stop()
                raise

    def _wait_for_state(
        self, link: GrblLink, states: tuple[str, ...], timeout_s: float, what: str
    ) -> None:
        with link.lock:
            start_seq, floor = link.seq, link.status_seq

        def reached() -> bool:
            report = link.status
            if report is None or link.status_seq <= floor:
                return False
            name = report.state if report.substate is None else f"{report.state}:{report.substate}"
            return report.state in states or name in states or report.state == "Alarm"

        link.wait_until(reached, timeout_s, since_seq=start_seq, what=what)

    def _feed_for(self, targets: Mapping[str, float], feed_per_min: float | None) -> float:
        feed = feed_per_min or self.feed_per_min
        if feed:
            return float(feed)
        return default_feed(self._settings, [self._letter[n] for n in targets])

    def _load_settings(self) -> dict[int, float]:
        replies = self.link.command("$$")
        settings = {r.number: r.value for r in replies if isinstance(r, p.Setting)}
        if not settings:
            raise RigProtocolError("'$$' returned no settings (expected lines '$N=value')")
        if settings.get(13, 0) != 0:
            raise RigProtocolError("controller reports in inches ($13=1); set $13=0 (mm)")
        self._settings = settings
        self.build_info()
        return settings

    def _ensure_frame(self, link: GrblLink) -> None:
        """Read the work coordinates once per connection, as soon as GRBL can answer ``$#``."""
        with link.lock:
            if self._frame.read_on(link) or link.controller_state not in ("Idle", "Alarm"):
                return
        if not self._settings:
            self._load_settings()
        self._frame.read(link, homing_enabled=self._settings.get(22, 1.0) != 0)

    # --- internals: state and positions ------------------------------------------------------

    def _state_of(self, link: GrblLink) -> RigState:
        if link.lost is not None:
            return RigState.DISCONNECTED
        if link.controller_state is None:
            return RigState.UNKNOWN
        state = _STATE_OF.get(link.controller_state, RigState.UNKNOWN)
        if state is RigState.IDLE and not self._known(link):
            return RigState.UNKNOWN
        return state

    def _known(self, link: GrblLink) -> bool:
        return (
            link.position_confirmed
            and link.lost_position_reason is None
            and link.machine_position is not None
            and self._frame.read_on(link)
        )

    def _unknown_reason(self, link: GrblLink) -> str:
        if link.lost_position_reason or not link.position_confirmed:
            return link.lost_position_reason or link.unconfirmed_reason
        if not self._frame.read_on(link):
            return "the work coordinates are read once the controller is idle"
        return link.unconfirmed_reason

    def _position_dict(self, link: GrblLink) -> dict[str, float]:
        return self._frame.axis_values(machine_values(link, self._letter))

    def _known_position(self, link: GrblLink, prefix: str = "") -> dict[str, float]:
        if not self._known(link):
            raise RigPositionUnknown(
                f"{prefix}position unknown ({self._unknown_reason(link)}); {REMEDY} first"
            )
        return self._position_dict(link)

    def _snapshot(self, link: GrblLink) -> RigStatus:
        report = link.status
        try:
            reported = self._position_dict(link) if link.machine_position else None
        except RigProtocolError:
            reported = None
        known = self._known(link)
        alarm = f"ALARM:{link.alarm.code} ({link.alarm.meaning})" if link.alarm else None
        statement = self._frame.statement
        return RigStatus(
            state=self._state_of(link),
            position=reported if known else None,
            reported_position=reported,
            pins=report.pins if report else frozenset(),
            alarm=alarm,
            detail="" if known else f"position unknown: {self._unknown_reason(link)}; {REMEDY}",
            controller_state=report.state if report else None,
            extra={
                "feed_per_min": report.feed_per_min if report else None,
                "version": self.version,
                "position_statement": statement.as_dict() if statement and known else None,
            },
        )


def _format(values: Mapping[str, float]) -> str:
    return ", ".join(f"{name}={value:.3f}" for name, value in values.items())
