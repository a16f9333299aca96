"""``PelcoDHead``: a Pelco-D pan/tilt head, with units, soft limits and verified replies.

Pelco-D is strictly request / reply, so this driver is synchronous: one transaction at a time
under a lock, each bounded by ``timeout_s``. Every reply's checksum and address are verified
(the 4-byte general response and the 7-byte position replies). The head knows its absolute
position (it calibrates at power-up), so a position query confirms the position after any
fault; ``home()`` makes it recalibrate (remote reset 0x0F). For the same reason it takes no
position statement (``GrblRig.set_position``): there is no position to state, only the
head's own, which a query reads.

Angles: pan in [0, 360) degrees, positive = right; tilt 0 = level, positive = up.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from typing import NoReturn

from . import pelco_d_protocol as p
from .controller import Deadline, RigState, RigStatus, check_soft_limits, checked_targets
from .errors import (
    RigAlarm,
    RigDisconnected,
    RigError,
    RigPositionUnknown,
    RigProtocolError,
    RigTimeout,
)
from .transport import SerialTransport

AXES = ["pan_deg", "tilt_deg"]
_MAX_LEG_DEG = 170.0  # a head takes the short way round: legs under 180 fix the direction
_STOPPED_DEG = 0.005  # two answers this close are one: positions come in hundredths


def _pan_difference(a_deg: float, b_deg: float) -> float:
    """Signed shortest angle from b to a, in (-180, 180]."""
    return (a_deg - b_deg + 180.0) % 360.0 - 180.0


class PelcoDHead:
    """A head at Pelco-D ``address`` on ``port`` (anything ``serial.serial_for_url`` opens).

    ``timeout_s``: bound of each reply. ``tilt_limits_deg``: soft limits of tilt within
    [-90, 90]. ``pan_limits_deg``: optional soft limits within [0, 360) for a head with a cable
    wrap; moves then never cross the forbidden arc. ``acknowledged``: the head sends the 4-byte
    general response to every command (set ``False`` for heads that stay silent).
    ``max_speed_deg_s``: the head's speed at level 63, used to bound continuous moves.
    ``status_interval_s``: period of position queries while waiting. ``tolerance_deg``: how
    close counts as arrived.
    """

    axis_names = AXES

    def __init__(
        self,
        port: str,
        address: int = 1,
        *,
        timeout_s: float = 1.0,
        baudrate: int = 9600,
        tilt_limits_deg: tuple[float, float] = (-90.0, 90.0),
        pan_limits_deg: tuple[float, float] | None = None,
        acknowledged: bool = True,
        max_speed_deg_s: float = 90.0,
        status_interval_s: float = 0.05,
        tolerance_deg: float = 0.05,
        homing_timeout_s: float = 60.0,
    ) -> None:
        if not 1 <= address <= 0xFF:
            raise ValueError(f"Pelco-D address must be 1..255, got {address!r}")
        low, high = tilt_limits_deg
        if not -90.0 <= low <= high <= 90.0:
            raise ValueError(f"tilt_limits_deg must lie within [-90, 90], got {tilt_limits_deg}")
        if pan_limits_deg is not None and not 0.0 <= pan_limits_deg[0] <= pan_limits_deg[1] < 360:
            raise ValueError(f"pan_limits_deg must lie within [0, 360), got {pan_limits_deg}")
        if not timeout_s > 0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s!r}")
        self.port = port
        self.address = address
        self.timeout_s = float(timeout_s)
        self.baudrate = baudrate
        self.acknowledged = acknowledged
        self.max_speed_deg_s = max_speed_deg_s
        self.status_interval_s = status_interval_s
        self.tolerance_deg = tolerance_deg
        self.homing_timeout_s = homing_timeout_s
        self.limits: dict[str, tuple[float, float]] = {"tilt_deg": (float(low), float(high))}
        if pan_limits_deg is not None:
            self.limits["pan_deg"] = (float(pan_limits_deg[0]), float(pan_limits_deg[1]))
        self._lock = threading.RLock()
        self._transport: SerialTransport | None = None
        self._lost: RigDisconnected | None = None
        self._position: dict[str, float | None] = {"pan_deg": None, "tilt_deg": None}
        self._target: dict[str, float] | None = None
        self._moving = False
        self._homing = False
        self._alarms = 0
        self._unknown_reason = "not connected yet"
        self.presets: dict[int, dict[str, float]] = {}
        self.protocol_errors: list[str] = []
        self.noise_bytes = 0

    # --- properties --------------------------------------------------------------------------

    @property
    def state(self) -> RigState:
        with self._lock:
            if self._transport is None or self._lost is not None:
                return RigState.DISCONNECTED
            if self._alarms:
                return RigState.ALARM
            if self._homing:
                return RigState.HOMING
            if None in self._position.values():
                return RigState.UNKNOWN
            return RigState.MOVING if self._moving else RigState.IDLE

    @property
    def position_known(self) -> bool:
        with self._lock:
            return None not in self._position.values()

    @property
    def transport(self) -> SerialTransport:
        """The open port (for diagnosis: ``in_waiting``); ``RigDisconnected`` if none."""
        transport = self._transport
        if transport is None:
            raise RigDisconnected(f"head on {self.port!r} is not connected; call connect()")
        return transport

    # --- connection --------------------------------------------------------------------------

    def connect(self) -> RigState:
        """Open the port and confirm the position with a pan and a tilt query."""
        with self._lock:
            if self._transport is not None and self._lost is None:
                return self.state
            self.close()
            transport = SerialTransport(
                self.port, baudrate=self.baudrate, write_timeout_s=self.timeout_s
            )
            transport.open()
            self._transport, self._lost = transport, None
            self._unconfirm("no position query answered since connecting")
            try:
                self.position()
            except BaseException:
                self.close()
                raise
            return self.state

    def reconnect(self) -> RigState:
        """Close and connect again (explicit: the driver never reconnects by itself)."""
        self.close()
        return self.connect()

    def close(self) -> None:
        with self._lock:
            transport, self._transport = self._transport, None
            self._moving = self._homing = False
        if transport is not None:
            transport.close()

    def __enter__(self) -> PelcoDHead:
        self.connect()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # --- queries -----------------------------------------------------------------------------

    def position(self, timeout_s: float | None = None) -> dict[str, float]:
        """Query pan (0x51 -> 0x59) and tilt (0x53 -> 0x5B); degrees."""
        with self._lock:
            pan = self._query(p.PELCO_QUERY_PAN, timeout_s)
            tilt = self._query(p.PELCO_QUERY_TILT, timeout_s)
            position = {
                "pan_deg": p.pan_from_hundredths(pan),
                "tilt_deg": p.tilt_from_hundredths(tilt),
            }
            self._position = dict(position)
            return position

    def status(self) -> RigStatus:
        """A snapshot after a fresh position query."""
        with self._lock:
            try:
                self.position()
            except (RigTimeout, RigProtocolError) as exc:
                detail = f"position unknown: {exc}"
            else:
                detail = ""
            known = self.position_known
            reported = {k: v for k, v in self._position.items() if v is not None} or None
            alarm = f"alarm bits 0x{self._alarms:02X}" if self._alarms else None
            return RigStatus(
                self.state,
                reported if known else None,
                reported,
                frozenset(),
                alarm,
                detail,
                None,
                {"presets": sorted(self.presets)},
            )

    # --- motion ------------------------------------------------------------------------------

    def move_to(self, **targets: float) -> dict[str, float]:
        """Absolute move (0x4B pan, 0x4D tilt, hundredths of a degree), e.g.
        ``move_to(pan_deg=90.0, tilt_deg=-10.0)``. Limits are checked before anything is sent.
        With pan limits, a move that the head's short way round would take across the
        forbidden arc is made in legs (this call then waits for the intermediate legs)."""
        targets = checked_targets(targets, AXES)
        with self._lock:
            current = self._ready_to_move()
            check_soft_limits({k: v for k, v in targets.items() if k in self.limits}, self.limits)
            if "pan_deg" in targets:
                targets["pan_deg"] %= 360.0
            for leg in self._pan_legs(current["pan_deg"], targets.get("pan_deg")):
                self._send_position({"pan_deg": leg})
                self.wait_idle(self.timeout_s + 180.0 / self.max_speed_deg_s * 2)
            self._send_position(targets)
            return {**current, **targets}

    def move_by(self, **deltas: float) -> dict[str, float]:
        """Relative move, e.g. ``move_by(pan_deg=15.0)``; limits apply to the target."""
        deltas = checked_targets(deltas, AXES)
        with self._lock:
            current = self._ready_to_move()
            return self.move_to(**{k: current[k] + d for k, d in deltas.items()})

    def move_at(
        self, pan_speed_level: int = 0, tilt_speed_level: int = 0, *, duration_s: float
    ) -> dict[str, float]:
        """Move at speed (levels -63..63, positive = right / up) for ``duration_s``, then stop;
        returns the final position. Refused before sending if, at ``max_speed_deg_s`` for level
        63, the move could leave the soft limits."""
        if not 0 < duration_s <= 60.0:
            raise ValueError(f"duration_s must be in (0, 60] seconds, got {duration_s!r}")
        frame = p.pelco_pan_tilt(self.address, pan_speed_level, tilt_speed_level)
        with self._lock:
            current = self._ready_to_move()
            reach = {}
            for name, level in (("pan_deg", pan_speed_level), ("tilt_deg", tilt_speed_level)):
                if level and name in self.limits:
                    # Overestimate (x1.25, plus stopping) so that the check errs on the safe side.
                    speed_deg_s = abs(level) / p.PELCO_MAX_SPEED_LEVEL * self.max_speed_deg_s
                    excursion = 1.25 * speed_deg_s * (duration_s + 0.5)
                    reach[name] = current[name] + math.copysign(excursion, level)
            check_soft_limits(reach, self.limits)
            self._target = None
            try:
                self._command(frame)
                self._moving = True
                end = time.monotonic() + duration_s
                while time.monotonic() < end:
                    time.sleep(min(0.02, max(0.0, end - time.monotonic())))
            finally:
                if self._transport is not None and self._lost is None:
                    self.stop()
            return self.position()

    def stop(self) -> RigState:
        """Stop both axes (all-zero command) and wait until the position is steady."""
        with self._lock:
            self._command(p.pelco_stop(self.address))
            self._target = None
            self._wait_steady(self.timeout_s + 2.0)
            self._moving = False
            return self.state

    def wait_idle(self, timeout_s: float = 30.0) -> dict[str, float]:
        """Poll the position every ``status_interval_s`` until the last target is reached
        (within ``tolerance_deg``) and the head has stopped there (two answers alike), or,
        without a target, until the position is steady. Returns where it stopped."""
        with self._lock:
            if self._target is None:
                self._wait_steady(timeout_s)
            else:
                deadline = Deadline(timeout_s)
                while True:
                    position = self.position()
                    if self._arrived(position, self._target):
                        # Within tolerance while still creeping the last hundredths: wait for
                        # the stop, so that the position returned is where the head rests.
                        self._wait_steady(max(deadline.remaining(), self.timeout_s), _STOPPED_DEG)
                        break
                    if deadline.expired:
                        raise RigTimeout(
                            f"head at {position} after {timeout_s} s, target {self._target}"
                        )
                    time.sleep(min(self.status_interval_s, deadline.remaining()))
            self._moving = False
            self._target = None
            return self.position()

    def home(self) -> dict[str, float]:
        """Remote reset (0x0F): the head recalibrates; wait (bounded by ``homing_timeout_s``)
        until it answers position queries again."""
        with self._lock:
            self._raise_if_lost()
            self._command(p.pelco_extended(self.address, p.PELCO_REMOTE_RESET))
            self._homing = True
            self._unconfirm("recalibrating after a remote reset")
            deadline = Deadline(self.homing_timeout_s)
            try:
                while True:
                    try:
                        position = self.position(timeout_s=min(self.timeout_s, 0.1))
                        break
                    except (RigTimeout, RigProtocolError):
                        if deadline.expired:
                            raise RigTimeout(
                                f"head did not answer within {self.homing_timeout_s} s of a "
                                "remote reset (still calibrating?)"
                            ) from None
            finally:
                self._homing = False
            self._moving = False
            self._target = None
            return position

    # --- presets and alarms ------------------------------------------------------------------

    def set_preset(self, preset: int) -> None:
        """Store the current position as ``preset`` (1..255) in the head."""
        with self._lock:
            position = self._ready_to_move()
            self._command(p.pelco_preset(self.address, p.PELCO_SET_PRESET, preset))
            self.presets[preset] = position

    def clear_preset(self, preset: int) -> None:
        with self._lock:
            self._command(p.pelco_preset(self.address, p.PELCO_CLEAR_PRESET, preset))
            self.presets.pop(preset, None)

    def go_to_preset(self, preset: int) -> None:
        """Move to ``preset``. Its limits were checked when it was set in this session; a
        preset this driver did not set is refused (its position is not known here)."""
        with self._lock:
            self._ready_to_move()
            if preset not in self.presets:
                raise RigPositionUnknown(
                    f"preset {preset} was not set in this session; its position is unknown"
                )
            self._command(p.pelco_preset(self.address, p.PELCO_GO_TO_PRESET, preset))
            self._target = dict(self.presets[preset])
            self._moving = True

    def acknowledge_alarm(self) -> RigState:
        """Acknowledge every active alarm bit (0x19 with alarm number 1..8)."""
        with self._lock:
            for bit in range(8):
                if self._alarms & (1 << bit):
                    self._command(
                        p.pelco_extended(self.address, p.PELCO_ALARM_ACK, bit + 1),
                        raise_alarm=False,
                    )
            return self.state

    # --- internals ---------------------------------------------------------------------------

    def _ready_to_move(self) -> dict[str, float]:
        self._raise_if_lost()
        if self._alarms:
            raise RigAlarm(
                f"move refused: head reports alarm bits 0x{self._alarms:02X}; "
                "acknowledge_alarm() first",
                self._alarms,
            )
        if self._moving:
            raise RigError("move refused: head is moving; wait_idle() or stop() first")
        if not self.position_known:
            try:
                self.position()  # a query reply confirms the position again
            except (RigTimeout, RigProtocolError) as exc:
                raise RigPositionUnknown(
                    f"move refused: position unknown ({self._unknown_reason}): {exc}"
                ) from exc
        return {k: v for k, v in self._position.items() if v is not None}

    def _pan_legs(self, start: float, target: float | None) -> list[float]:
        """Intermediate pan targets so that each leg stays inside the pan limits."""
        if target is None or "pan_deg" not in self.limits:
            return []
        span = target - start  # within the allowed arc the way is the plain difference
        legs = max(1, math.ceil(abs(span) / _MAX_LEG_DEG))
        return [start + span * i / legs for i in range(1, legs)]

    def _send_position(self, targets: dict[str, float]) -> None:
        if "pan_deg" in targets:
            value = p.pan_to_hundredths(targets["pan_deg"])
            self._command(p.pelco_extended(self.address, p.PELCO_SET_PAN, value))
        if "tilt_deg" in targets:
            value = p.tilt_to_hundredths(targets["tilt_deg"])
            self._command(p.pelco_extended(self.address, p.PELCO_SET_TILT, value))
        self._target = {**(self._target or {}), **targets}
        self._moving = True

    def _arrived(
        self, position: dict[str, float], target: dict[str, float], tolerance_deg=None
    ) -> bool:
        tolerance = self.tolerance_deg if tolerance_deg is None else tolerance_deg
        for name, value in target.items():
            error = (
                _pan_difference(position[name], value)
                if name == "pan_deg"
                else position[name] - value
            )
            if abs(error) > tolerance:
                return False
        return True

    def _wait_steady(self, timeout_s: float, tolerance_deg: float | None = None) -> None:
        """Until two answers ``status_interval_s`` apart agree within ``tolerance_deg``
        (default: the arrival tolerance)."""
        deadline = Deadline(timeout_s)
        previous = None
        while True:
            position = self.position()
            if previous is not None and self._arrived(position, previous, tolerance_deg):
                return
            if deadline.expired:
                raise RigTimeout(f"head still moving after {timeout_s} s (at {position})")
            previous = position
            time.sleep(min(self.status_interval_s, deadline.remaining()))

    def _unconfirm(self, reason: str) -> None:
        self._position = {"pan_deg": None, "tilt_deg": None}
        self._unknown_reason = reason

    def _raise_if_lost(self) -> None:
        if self._lost is not None:
            raise RigDisconnected(str(self._lost))
        if self._transport is None:
            raise RigDisconnected(f"head on {self.port!r} is not connected; call connect()")

    def _command(self, frame: p.PelcoFrame, raise_alarm: bool = True) -> None:
        """Send a command; with ``acknowledged``, verify its general response."""
        sent = frame.to_bytes()
        if not self.acknowledged:
            self._exchange(sent, 0)
            return
        raw = self._exchange(sent, p.PELCO_GENERAL_REPLY_BYTES)
        try:
            reply = p.parse_pelco_general_reply(raw, self.address, sent)
        except RigProtocolError as exc:
            self._protocol_error(str(exc))
        self._alarms = reply.alarms
        if reply.alarms and raise_alarm:
            # The head already acted on the command that revealed the alarm: stop it.
            if frame != p.pelco_stop(self.address):
                with contextlib.suppress(RigError):
                    self._exchange(
                        p.pelco_stop(self.address).to_bytes(), p.PELCO_GENERAL_REPLY_BYTES
                    )
            self._moving = False
            self._target = None
            raise RigAlarm(
                f"head reports alarm bits 0x{reply.alarms:02X} in reply to "
                f"{sent.hex(' ')}; head stopped, acknowledge_alarm() to go on",
                reply.alarms,
            )

    def _query(self, opcode: int, timeout_s: float | None = None) -> int:
        sent = p.pelco_extended(self.address, opcode).to_bytes()
        raw = self._exchange(sent, p.PELCO_FRAME_BYTES, timeout_s)
        try:
            reply = p.parse_pelco_frame(raw, self.address)
        except RigProtocolError as exc:
            self._protocol_error(str(exc))
        expected = p.PELCO_REPLY_FOR_QUERY[opcode]
        if reply.command2 != expected:
            self._protocol_error(f"reply opcode 0x{reply.command2:02X}, expected 0x{expected:02X}")
        return reply.data

    def _exchange(self, sent: bytes, reply_bytes: int, timeout_s: float | None = None) -> bytes:
        """Write ``sent`` and read one reply of ``reply_bytes`` from a sync byte, within
        ``timeout_s`` (default: the head's). Unconfirms the position on any failure."""
        timeout_s = timeout_s or self.timeout_s
        self._raise_if_lost()
        transport = self._transport
        assert transport is not None
        try:
            stale = transport.discard_input()
            if stale:
                self.noise_bytes += len(stale)
                self.protocol_errors.append(f"discarded unexpected bytes {stale.hex(' ')}")
            transport.write(sent)
            if not reply_bytes:
                return b""
            reader = p.PelcoReplyReader(reply_bytes)
            deadline = Deadline(timeout_s)
            while True:
                reply = reader.feed(transport.read(reply_bytes))
                if reply is not None:
                    break
                if deadline.expired:
                    raise RigTimeout(
                        f"no {reply_bytes}-byte reply to {sent.hex(' ')} from {self.port!r} "
                        f"within {timeout_s} s (got {reader.leftover.hex(' ') or 'nothing'})"
                    )
            if reader.noise:
                self.noise_bytes += len(reader.noise)
                self.protocol_errors.append(f"skipped noise {bytes(reader.noise).hex(' ')}")
            return reply
        except RigDisconnected as exc:
            self._lost = exc
            self._unconfirm(f"port lost: {exc}")
            raise
        except RigTimeout as exc:
            self._unconfirm(f"no reply: {exc}")
            raise

    def _protocol_error(self, message: str) -> NoReturn:
        self.protocol_errors.append(message)
        self._unconfirm(message)
        raise RigProtocolError(message)
