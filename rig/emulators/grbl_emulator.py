"""An emulated GRBL 1.1h controller on a pseudo-terminal, written from the firmware (gnea/grbl:
main.c, protocol.c, system.c, gcode.c, report.c), not from the driver: the two are peers.

What it does like GRBL: the welcome banner at power-up and after a soft reset; ``ok`` /
``error:N`` per line; ``ALARM:N`` with the alarm lock; status reports on ``?`` (see
``grbl_reports``: WCO and Ov cadences); realtime ``!`` ``~`` 0x18 0x85; ``$J=`` jogs, ``$H``
homing on limit switches (``grbl_homing``), ``$X``, ``$$``, ``$N=value``, ``$G``, ``$I``,
``$#``, ``$N``; work coordinates G54..G59 kept in "EEPROM" across resets, G10 L2/L20, G92
(``grbl_gcode``); a 128-byte RX buffer that drops what does not fit (counted in
``rx_overflow_bytes`` so a test can fail on it) and a 15-block planner; moves that take time
with speed and acceleration; soft limits (error:15 for jogs, ALARM:2 for G-code) and hard
limits (ALARM:1). Power-up as main.c: the step counter at 0, Alarm if homing is enabled
($22=1, HOMING_INIT_LOCK), else Idle. The machine has a true, physical position
(``true_position``) apart from its step counter (``reported_position``): an abrupt halt or a
power loss makes them differ until the next homing, as on a real machine.

Faults, on command from Python or over the wire as ``$FAULT=name[:arg]`` (in the manner of
OctoPrint's virtual printer): ``drop_next_ok``, ``send_garbage``, ``corrupt_next_status``,
``reset_by_itself``, ``press_limit_switch``, ``break_limit_switch``, and from ``PtyDevice``
``stall``, ``disappear``, ``reappear``.
"""

from __future__ import annotations

import collections
import math
import re
from dataclasses import dataclass

from . import grbl_reports as reports
from .grbl_gcode import (
    Block,
    Coordinates,
    GcodeError,
    Modal,
    end_program,
    interpret,
    parse_words,
    preprocess,
)
from .grbl_homing import HomingCycle, closed_switches
from .motion import VectorMove
from .pty_device import PtyDevice

RX_BUFFER_BYTES = 128
PLANNER_BLOCKS = 15
_REPORT_ORDER = "XYZABC"
_SETTING_LINE = re.compile(r"^\$(\d+)=(.*)$")
_STARTUP_LINE = re.compile(r"^\$N(\d+)=(.*)$")
STARTUP_LINES = 2  # N_STARTUP_LINE
GARBAGE = b"\x9c#Gr\xfbl<Id\x00le|MP\xff\r\n"


def default_settings(axes: str) -> dict[int, float]:
    """GRBL's defaults for the general settings; per-axis ones for a rail (X, mm) and a
    turntable (A, degrees) homing towards their low ends."""
    settings: dict[int, float] = {
        0: 10,
        1: 25,
        2: 0,
        3: 0,
        4: 0,
        5: 0,
        6: 0,
        10: 1,
        11: 0.010,
        12: 0.002,
        13: 0,
        20: 1,
        21: 1,
        22: 1,
        23: 0,
        24: 100.0,
        25: 1000.0,
        26: 25,
        27: 1.0,
        30: 1000,
        31: 0,
        32: 0,
    }
    for index, letter in enumerate(axes):
        rotary = letter in "ABC"
        settings[100 + index] = 100.0 if rotary else 80.0
        settings[110 + index] = 3600.0 if rotary else 3000.0
        settings[120 + index] = 180.0 if rotary else 100.0
        settings[130 + index] = 360.0 if rotary else 500.0
        settings[23] = int(settings[23]) | (1 << index)  # home towards negative: travel [0, max]
    return settings


@dataclass
class _Planned:
    target: tuple[float, ...]
    speed: float  # units/s along the move
    accel: float  # units/s^2 along the move
    jog: bool


class GrblEmulator(PtyDevice):
    """GRBL 1.1 with ``axes`` (e.g. ``"XYZA"``: a 4-axis build; positions are reported in this
    order). ``settings`` override ``default_settings``. ``start_position``: letter -> true
    position at power-up (the step counter starts at 0 regardless). ``force_origin``: built
    with HOMING_FORCE_SET_ORIGIN (home = 0; [OPT:] shows 'Z'). ``reset_on_open``: reset when
    the host opens the port, like an Arduino Uno on DTR; ``boot_s``: time until the banner,
    during which input is lost. ``coordinates`` (G54..G59, G28, G30) and ``startup_lines``
    ($N0, $N1) are the EEPROM: they survive resets and power cycles."""

    def __init__(
        self,
        axes: str = "XYZA",
        *,
        settings: dict[int, float] | None = None,
        start_position: dict[str, float] | None = None,
        force_origin: bool = True,
        reset_on_open: bool = False,
        boot_s: float = 0.05,
        link_path: str | None = None,
        version: str = "1.1h",
    ) -> None:
        super().__init__(link_path=link_path, name="grbl")
        axes = axes.upper()
        if (
            not axes
            or any(a not in _REPORT_ORDER for a in axes)
            or axes != "".join(sorted(axes, key=_REPORT_ORDER.index))
        ):
            raise ValueError(f"axes must be letters of {_REPORT_ORDER} in that order, got {axes!r}")
        self.axes = axes
        self.settings = {**default_settings(axes), **(settings or {})}
        self.force_origin = force_origin
        self.reset_on_open = reset_on_open
        self.boot_s = boot_s
        self.version = version
        self.coordinates = Coordinates(len(axes))
        self.startup_lines = [""] * STARTUP_LINES
        start = start_position or {}
        self._physical = [float(start.get(a, 10.0)) for a in axes]
        self._counter = [0.0] * len(axes)
        self.rx = bytearray()
        self.rx_overflow_bytes = 0
        self.max_rx_fill_bytes = 0
        self.received_lines: list[str] = []
        self.status_reports_sent = 0
        self.alarms_raised: list[int] = []
        self._planner: collections.deque[_Planned] = collections.deque()
        self._move: VectorMove | None = None
        self._blocked: Block | None = None  # a move waiting for room in the planner
        self._blocked_jog = False
        self._synced: Block | None = None  # a block waiting for the planner to empty
        self._dwell_until: float | None = None
        self._homing: HomingCycle | None = None
        self._holding = False
        self._jog_cancelling = False
        self._soft_limit_stopping = False
        self._critical = False
        self._report_requested = False
        self._counters = reports.ReportCounters()
        self._pressed: set[str] = set()
        self._closed_switches: set[str] = set()
        self._broken_switches: set[str] = set()
        self._drop_oks = 0
        self._corrupt_next_status = False
        self._last_tick: float | None = None
        self._booting_until: float | None = None
        self.state = "Idle"
        self._hold_complete = False
        self._power_on(0.0, announce=False)

    # --- what a simulated camera and the tests read ------------------------------------------

    def true_position(self) -> dict[str, float]:
        """Letter -> where the axis physically is (mm / degrees), whatever the counter says."""
        with self.lock:
            return dict(zip(self.axes, self._physical, strict=True))

    def reported_position(self) -> dict[str, float]:
        """Letter -> the step counter, what GRBL reports as MPos."""
        with self.lock:
            return dict(zip(self.axes, self._counter, strict=True))

    def work_offset(self) -> dict[str, float]:
        """Letter -> WCO: the selected work coordinate system + G92 (WPos = MPos - WCO)."""
        with self.lock:
            return dict(zip(self.axes, self._work_offset(), strict=True))

    @property
    def coordinate_system(self) -> str:
        """The selected work coordinate system, ``G54`` .. ``G59``."""
        with self.lock:
            return f"G{54 + self.modal.coordinate_system}"

    @property
    def booting(self) -> bool:
        """Between a power-up or DTR reset and the banner (input is lost meanwhile)."""
        with self.lock:
            return self._booting_until is not None

    @property
    def machine_state(self) -> str:
        """GRBL's state as a status report would show it, e.g. ``Idle``, ``Hold:0``."""
        with self.lock:
            return self._state_text()

    # --- faults ------------------------------------------------------------------------------

    def drop_next_ok(self, count: int = 1) -> None:
        """Execute the next ``count`` lines but never send their ``ok``."""
        with self.lock:
            self._drop_oks += count

    def send_garbage(self, data: bytes = GARBAGE) -> None:
        """Send bytes that are no GRBL message (line noise, a glitching USB adapter)."""
        with self.lock:
            self.send(data)

    def corrupt_next_status(self) -> None:
        """Garble a digit of the next status report."""
        with self.lock:
            self._corrupt_next_status = True

    def reset_by_itself(self) -> None:
        """Power glitch / watchdog: halt at once, lose the step counter, reboot with a banner."""
        with self.lock:
            self._power_on(self._now())

    def press_limit_switch(self, letter: str, pressed: bool = True) -> None:
        """Hold a limit switch closed (shows in ``Pn:``; with $21 hard limits: ALARM:1)."""
        with self.lock:
            letter = letter.upper()
            if pressed:
                self._pressed.add(letter)
                self._check_hard_limits()
            else:
                self._pressed.discard(letter)

    def break_limit_switch(self, letter: str) -> None:
        """A switch that never closes: homing that axis fails with ALARM:9."""
        with self.lock:
            self._broken_switches.add(letter.upper())

    # --- PtyDevice hooks ---------------------------------------------------------------------

    def busy(self) -> bool:
        return bool(
            self._move
            or self._planner
            or self._homing
            or self._dwell_until is not None
            or self._booting_until is not None
            or self._blocked
            or self._synced
        )

    def on_host_open(self, now: float) -> None:
        if self.reset_on_open:
            self._power_on(now)

    def on_bytes(self, data: bytes, now: float) -> None:
        for byte in data:
            if self._booting_until is not None:
                continue  # the bootloader hears nothing of it
            if byte == 0x3F:  # '?'
                self._report_requested = True
            elif byte == 0x21:  # '!'
                self._feed_hold()
            elif byte == 0x7E:  # '~'
                self._cycle_start()
            elif byte == 0x18:
                self._soft_reset(now)
            elif byte == 0x85:
                self._cancel_jog()
            elif byte >= 0x80:
                pass  # overrides and other extended realtime commands: not emulated
            elif len(self.rx) >= RX_BUFFER_BYTES:
                self.rx_overflow_bytes += 1  # GRBL's serial ISR drops it silently
            else:
                self.rx.append(byte)
                self.max_rx_fill_bytes = max(self.max_rx_fill_bytes, len(self.rx))
        self._send_report_if_requested()

    def on_tick(self, now: float) -> None:
        dt = 0.0 if self._last_tick is None else max(0.0, now - self._last_tick)
        self._last_tick = now
        if self._booting_until is not None:
            if now < self._booting_until:
                return
            self._booting_until = None
            self._initialise()
        self._advance_motion(dt)
        self._advance_homing(now)
        self._process_lines(now)
        self._send_report_if_requested()

    # --- power, reset, alarms ----------------------------------------------------------------

    def _now(self) -> float:
        return self._last_tick or 0.0

    def _power_on(self, now: float, announce: bool = True) -> None:
        """main(): the step counter cleared, Alarm if homing is enabled (HOMING_INIT_LOCK)."""
        self._halt_abruptly()
        self._counter = [0.0] * len(self.axes)
        self.state = "Alarm" if self.settings[22] else "Idle"
        self._clear_buffers()
        self._reset_parser()
        if announce:
            self._booting_until = now + self.boot_s

    def _reset_parser(self) -> None:
        """gc_init and the cleared system struct: a fresh parser state (G54, no G92) and the
        report counters at zero, so the next report carries WCO."""
        self.modal = Modal(len(self.axes))
        self._counters = reports.ReportCounters()

    def _initialise(self) -> None:
        """The banner, then protocol_main_loop's checks: limits (CHECK_LIMITS_AT_INIT), the
        alarm lock message, or the startup lines when not in alarm."""
        self.send(f"\r\nGrbl {self.version} ['$' for help]\r\n".encode())
        if self.settings[21] and self._pins() & set(self.axes):
            self.state = "Alarm"
            self._line("[MSG:Check Limits]")
        if self.state == "Alarm":
            self._line("[MSG:'$H'|'$X' to unlock]")
        else:
            self._run_startup_lines()

    def _run_startup_lines(self) -> None:
        for line in self.startup_lines:
            if line:
                try:
                    self._gcode(line, self._now(), startup=True)
                    result = "ok"
                except GcodeError as exc:
                    result = f"error:{exc.code}"
                self._line(f">{line}:{result}")

    def _soft_reset(self, now: float) -> None:
        moving = (
            self.state in ("Run", "Jog", "Home")
            or (self.state == "Hold" and not self._hold_complete)
            or (self._move is not None and self._move.velocity > 0)
        )
        if moving:
            code = 6 if self.state == "Home" else 3
            self._halt_abruptly()
            self._raise_alarm(code)
        self._clear_buffers()
        self._reset_parser()
        if self.state != "Alarm":
            self.state = "Idle"
        self._initialise()

    def _clear_buffers(self) -> None:
        self.rx.clear()
        self._planner.clear()
        self._move = None
        self._blocked = None
        self._synced = None
        self._dwell_until = None
        self._homing = None
        self._holding = self._jog_cancelling = self._soft_limit_stopping = False
        self._hold_complete = False
        self._critical = False
        self._report_requested = False

    def _halt_abruptly(self) -> None:
        """Stop dead: the step counter stops, the carriage coasts on a little (lost steps)."""
        move = self._move
        if move is not None and move.velocity > 0 and move.length > 0:
            coast = move.velocity * 0.01
            for i, d in enumerate(move.delta):
                self._physical[i] += coast * d / move.length
        self._planner.clear()
        self._move = None

    def _raise_alarm(self, code: int, critical: bool = False) -> None:
        self.state = "Alarm"
        self.alarms_raised.append(code)
        self._line(f"ALARM:{code}")
        if critical:
            self._critical = True
            self._line("[MSG:Reset to continue]")

    def _check_hard_limits(self) -> None:
        """GRBL's hard limit is a pin-change interrupt, ignored in Alarm and while homing."""
        pins = self._pins() & set(self.axes)
        closed, self._closed_switches = pins - self._closed_switches, pins
        if closed and self.settings[21] and self.state not in ("Alarm", "Home"):
            self._halt_abruptly()
            self._clear_buffers()
            self._raise_alarm(1, critical=True)

    # --- realtime commands -------------------------------------------------------------------

    def _feed_hold(self) -> None:
        if self.state == "Run":
            self.state, self._holding, self._hold_complete = "Hold", True, False
        elif self.state == "Jog":
            self._cancel_jog()
        elif self.state == "Idle":
            self.state, self._holding, self._hold_complete = "Hold", True, True

    def _cycle_start(self) -> None:
        if self.state == "Hold" and self._hold_complete:
            self._holding = False
            self.state = "Run" if (self._move or self._planner) else "Idle"

    def _cancel_jog(self) -> None:
        if self.state == "Jog":
            self._jog_cancelling = True

    # --- lines -------------------------------------------------------------------------------

    def _line(self, text: str) -> None:
        self.send(text.encode("ascii") + b"\r\n")

    def _ok(self) -> None:
        if self._drop_oks:
            self._drop_oks -= 1
        else:
            self._line("ok")

    def _process_lines(self, now: float) -> None:
        while True:
            if self._critical or self._homing or self._booting_until is not None:
                return
            if self._synced is not None:
                if self._move or self._planner:
                    return  # protocol_buffer_synchronize: wait for the planner to empty
                block, self._synced = self._synced, None
                if not self._execute_block(block, now):
                    return
            if self._blocked is not None:
                if not self._plan(self._blocked, self._blocked_jog):
                    return
                self._blocked = None
                self._ok()
            ends = [i for i in (self.rx.find(b"\n"), self.rx.find(b"\r")) if i >= 0]
            if not ends:
                return
            raw = bytes(self.rx[: min(ends)])
            del self.rx[: min(ends) + 1]
            self.received_lines.append(raw.decode("ascii", errors="replace"))
            try:
                self._execute(raw, now)
            except GcodeError as exc:
                self._line(f"error:{exc.code}")

    def _execute(self, raw: bytes, now: float) -> None:
        text = preprocess(raw)
        if not text:
            self._ok()
        elif text.startswith("$FAULT="):
            self._ok()
            self._wire_fault(text[7:])
        elif text.startswith("$"):
            self._system_command(text, now)
        elif self.state in ("Alarm", "Jog"):
            raise GcodeError(9)
        else:
            self._gcode(text, now)

    def _system_command(self, text: str, now: float) -> None:
        if text == "$":
            self._line(reports.HELP)
        elif text.startswith("$J="):
            self._jog(text[3:])
            return
        elif text[1] in "$GXC":
            if len(text) != 2:
                raise GcodeError(3)
            if text == "$$":
                if self.state in ("Run", "Hold"):
                    raise GcodeError(8)
                for line in reports.settings_lines(self.settings):
                    self._line(line)
            elif text == "$G":
                self._line(reports.parser_state_line(self.modal))
            elif text == "$X":
                if self.state == "Alarm":
                    self._line("[MSG:Caution: Unlocked]")
                    self.state = "Idle"
            else:
                raise GcodeError(3)  # check mode is not emulated
        else:
            if self.state not in ("Idle", "Alarm"):
                raise GcodeError(8)
            if text == "$H":
                self._start_homing(now)
                return  # 'ok' when the cycle ends
            if text == "$I":
                info = reports.build_info_lines(
                    self.version, self.force_origin, PLANNER_BLOCKS, RX_BUFFER_BYTES
                )
                for line in info:
                    self._line(line)
            elif text == "$#":
                for line in reports.parameter_lines(self.coordinates, self.modal):
                    self._line(line)
            elif text == "$N":
                for number, line in enumerate(self.startup_lines):
                    self._line(f"$N{number}={line}")
            elif text.startswith("$N"):
                self._store_startup_line(text, now)
            else:
                self._write_setting(text)
        self._ok()

    def _store_startup_line(self, text: str, now: float) -> None:
        """``$Nx=block``: only when Idle; the block must parse (it is executed to check it)."""
        match = _STARTUP_LINE.match(text)
        if not match:
            raise GcodeError(3)
        if self.state != "Idle":
            raise GcodeError(8)
        number, line = int(match.group(1)), match.group(2)
        if number >= STARTUP_LINES:
            raise GcodeError(3)
        if line:
            self._gcode(line, now, startup=True)
        self.startup_lines[number] = line

    def _write_setting(self, text: str) -> None:
        match = _SETTING_LINE.match(text)
        if not match:
            raise GcodeError(3)
        number = int(match.group(1))
        try:
            value = float(match.group(2))
        except ValueError:
            raise GcodeError(2) from None
        if number not in self.settings:
            raise GcodeError(3)
        if value < 0:
            raise GcodeError(4)
        if number == 20 and value and not self.settings[22]:
            raise GcodeError(10)
        if number == 22 and not value:
            self.settings[20] = 0  # settings.c: disabling homing disables soft limits
        integer = number in reports.INTEGER_SETTINGS
        self.settings[number] = int(value) if integer else value

    def _jog(self, body: str) -> None:
        if self.state not in ("Idle", "Jog"):
            raise GcodeError(8)
        block = interpret(
            parse_words(body),
            self.modal,
            self.coordinates,
            self.axes,
            self._parser_position(),
            jog=True,
        )
        assert block.target is not None
        if self.settings[20] and not self._within_travel(block.target):
            raise GcodeError(15)
        if self._plan(block, jog=True):
            self._ok()
        else:
            self._blocked, self._blocked_jog = block, True

    def _gcode(self, text: str, now: float, startup: bool = False) -> None:
        block = interpret(
            parse_words(text), self.modal, self.coordinates, self.axes, self._parser_position()
        )
        if startup:
            self._apply_offsets(block)  # at initialisation nothing moves: no sync needed
            return
        if block.changes_offsets or block.dwell_s is not None or block.program_end:
            self._synced = block  # executed (and acknowledged) once the planner is empty
            return
        self._execute_block(block, now)

    def _execute_block(self, block: Block, now: float) -> bool:
        """Carry out a checked block; False while it still waits (a dwell, a full planner)."""
        if block.dwell_s is not None:
            if self._dwell_until is None:
                self._dwell_until = now + block.dwell_s
            if now < self._dwell_until:
                self._synced = block
                return False
            self._dwell_until = None
            self._ok()
            return True
        self._apply_offsets(block)
        if block.program_end:
            end_program(self.modal)
            self._counters.wco = 0
            self._line("[MSG:Pgm End]")
        if block.target is not None:
            if self.settings[20] and not self._within_travel(block.target):
                self._soft_limit_violation()
                return True
            if not self._plan(block, jog=False):
                self._blocked, self._blocked_jog = block, False
                return False
        self._ok()
        return True

    def _apply_offsets(self, block: Block) -> None:
        """G10 / G5x / G92 take effect; a change of WCO makes the next report carry it."""
        if block.coordinate_system is not None:
            self.modal.coordinate_system = block.coordinate_system
            self._counters.wco = 0
        if block.coordinate_write is not None:
            slot, values = block.coordinate_write
            self.coordinates.slots[slot] = list(values)
            if slot == self.modal.coordinate_system:
                self._counters.wco = 0
        if block.g92_offset is not None:
            self.modal.g92_offset = list(block.g92_offset)
            self._counters.wco = 0

    def _soft_limit_violation(self) -> None:
        if self._move is not None or self._planner:
            self._soft_limit_stopping = True  # stop under control first, then the alarm
            self._holding = True
            self.state, self._hold_complete = "Hold", False
        else:
            self._raise_alarm(2, critical=True)

    def _wire_fault(self, spec: str) -> None:
        name, _, argument = spec.partition(":")
        name = name.lower()
        if name == "drop_ok":
            self._drop_oks += int(argument or 1)
        elif name == "garbage":
            self.send(GARBAGE)
        elif name == "corrupt_status":
            self._corrupt_next_status = True
        elif name == "reset":
            self._power_on(self._now())
        elif name == "stall":
            self.stall(float(argument or 1.0))
        elif name == "disappear":
            self.disappear(after_bytes=0)
        elif name == "hard_limit":
            self.press_limit_switch(argument or self.axes[0])

    # --- planning and motion -----------------------------------------------------------------

    def _parser_position(self) -> tuple[float, ...]:
        if self._planner:
            return self._planner[-1].target
        if self._move is not None:
            return self._move.target
        return tuple(self._counter)

    def _work_offset(self) -> list[float]:
        system = self.coordinates.slots[self.modal.coordinate_system]
        return [s + g for s, g in zip(system, self.modal.g92_offset, strict=True)]

    def _plan(self, block: Block, jog: bool) -> bool:
        """Queue a move; False when the planner is full (the line then waits)."""
        if len(self._planner) + (1 if self._move else 0) >= PLANNER_BLOCKS:
            return False
        assert block.target is not None
        start = self._parser_position()
        delta = [t - s for s, t in zip(start, block.target, strict=True)]
        length = math.sqrt(sum(d * d for d in delta))
        if length < 1e-9:
            return True  # GRBL drops zero-length moves
        speed_cap, accel = math.inf, math.inf
        for index, d in enumerate(delta):
            if d:
                share = abs(d) / length
                speed_cap = min(speed_cap, self.settings[110 + index] / 60.0 / share)
                accel = min(accel, self.settings[120 + index] / share)
        speed = speed_cap if block.rapid else min(speed_cap, block.feed_per_min / 60.0)
        self._planner.append(_Planned(tuple(block.target), speed, accel, jog))
        if self.state == "Idle":
            self.state = "Jog" if jog else "Run"
        return True

    def _advance_motion(self, dt: float) -> None:
        holding = self._holding or self._jog_cancelling
        while True:
            if self._move is None:
                if not self._planner or holding:
                    break
                block = self._planner.popleft()
                self._move = VectorMove(
                    tuple(self._counter), block.target, block.speed, block.accel
                )
            before = self._move.position
            leftover = self._move.advance(dt, holding)
            after = self._move.position
            for i in range(len(self.axes)):
                step = after[i] - before[i]
                self._counter[i] += step
                self._physical[i] += step
            if self._move.done:
                self._counter = list(self._move.target)
                self._move = None
                dt = leftover
                if dt <= 0 or holding:
                    break
            else:
                break
        self._check_hard_limits()
        stopped = self._move is None or self._move.velocity == 0.0
        if holding and stopped:
            if self._jog_cancelling or self._soft_limit_stopping:
                self._planner.clear()
                self._move = None
                self._jog_cancelling = False
                self._holding = False
                if self._soft_limit_stopping:
                    self._soft_limit_stopping = False
                    self._raise_alarm(2, critical=True)
                    return
                self.state = "Idle"
            elif self.state == "Hold":
                self._hold_complete = True
        if self._move is None and not self._planner and self.state in ("Run", "Jog"):
            self.state = "Idle"

    def _within_travel(self, target: tuple[float, ...]) -> bool:
        for index, value in enumerate(target):
            low, high = self._travel(index)
            if not low - 1e-6 <= value <= high + 1e-6:
                return False
        return True

    def _travel(self, index: int) -> tuple[float, float]:
        travel = self.settings[130 + index]
        if self.force_origin and int(self.settings[23]) & (1 << index):
            return 0.0, travel
        return -travel, 0.0

    def _pins(self) -> set[str]:
        return set(self._pressed) | closed_switches(
            self.settings, self.axes, self._physical, self.force_origin, self._broken_switches
        )

    # --- homing ------------------------------------------------------------------------------

    def _start_homing(self, now: float) -> None:
        if not self.settings[22]:
            raise GcodeError(5)
        self.state = "Home"
        self._homing = HomingCycle.plan(
            self.settings,
            self.axes,
            self._physical,
            self.force_origin,
            self._broken_switches,
            now,
        )

    def _advance_homing(self, now: float) -> None:
        homing = self._homing
        if homing is None:
            return
        positions, done = homing.positions(now)
        for index, position in enumerate(positions):
            step = position - self._physical[index]
            self._physical[index] += step
            self._counter[index] += step
        if homing.failed(now):
            self._homing = None
            self._raise_alarm(9)
            self._line("ok")  # GRBL still acknowledges the $H line, then re-initialises
            self._clear_buffers()
            self._reset_parser()
            self._initialise()
            return
        if not done:
            return
        self._homing = None
        for index in range(len(self.axes)):
            self._physical[index] = homing.end_positions[index]
            self._counter[index] = homing.end_positions[index]  # counter = truth again
        self.state = "Idle"
        self._run_startup_lines()  # system.c: the startup lines run after a successful $H
        self._ok()

    # --- reports -----------------------------------------------------------------------------

    def _state_text(self) -> str:
        if self.state == "Hold":
            return f"Hold:{0 if self._hold_complete else 1}"
        return self.state

    def _send_report_if_requested(self) -> None:
        if not self._report_requested or self._booting_until is not None:
            return
        self._report_requested = False
        used = len(self._planner) + (1 if self._move else 0)
        accessories = {"M3": "S", "M4": "C"}.get(self.modal.spindle, "")
        accessories += "F" if self.modal.coolant == "M8" else ""
        machine = reports.Machine(
            state_text=self._state_text(),
            state=self.state,
            machine_position=list(self._counter),
            work_offset=self._work_offset(),
            report_mask=int(self.settings[10]),
            speed_per_min=self._move.velocity * 60.0 if self._move else 0.0,
            pins="".join(sorted(self._pins())),
            planner_blocks_free=PLANNER_BLOCKS - used,
            rx_bytes_free=RX_BUFFER_BYTES - len(self.rx),
            accessories=accessories,
        )
        report = reports.status_report(machine, self._counters)
        if self._corrupt_next_status:
            self._corrupt_next_status = False
            report = report.replace(".", ".#", 1)
        self.status_reports_sent += 1
        self._line(report)
