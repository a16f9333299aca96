"""An emulated Pelco-D pan/tilt head on a pseudo-terminal, written from the Pelco-D protocol
descriptions (not from the driver: the two are peers).

Frames are 7 bytes: sync 0xFF, address, command 1, command 2, data 1, data 2, checksum (sum
of bytes 2..6 mod 256); frames with a bad checksum or another address are ignored. It moves
at speed (standard command bits right/left/up/down, speeds 0..0x3F, 0x40/0xFF turbo), stops,
goes to absolute positions (0x4B pan, 0x4D tilt, hundredths of a degree), answers position
queries (0x51 -> 0x59, 0x53 -> 0x5B), keeps presets (0x03 set, 0x05 clear, 0x07 go to),
resets (0x0F) and acknowledges alarms (0x19). Every other command gets the 4-byte general
response: sync, address, alarm bits, checksum (the command's checksum plus the alarm byte).
After power-up or a reset it calibrates (finds its index and goes to 0/0) and answers
nothing meanwhile. Tilt is 0 at level, positive up; below level wraps (-5 deg -> 35500).

Faults on command: ``drop_next_reply``, ``corrupt_next_checksum``, ``send_garbage``,
``reset_by_itself``, ``set_alarm``, and from ``PtyDevice`` ``stall``, ``disappear``,
``reappear``.
"""

from __future__ import annotations

from .motion import Axis1D
from .pty_device import PtyDevice

SYNC = 0xFF
MAX_SPEED_CODE = 0x3F
TURBO_CODES = (0x40, 0xFF)
GARBAGE = bytes((0x13, 0x37, 0xA5, 0x5A, 0x00, 0x42))


class PelcoDEmulator(PtyDevice):
    """A head at ``address``. Speeds in deg/s (``max_speed_deg_s`` at speed 0x3F), limits in
    degrees (``tilt_range_deg`` are the mechanical end stops)."""

    def __init__(
        self,
        address: int = 1,
        *,
        max_speed_deg_s: float = 90.0,
        turbo_speed_deg_s: float | None = None,
        accel_deg_s2: float = 720.0,
        positioning_speed_deg_s: float | None = None,
        tilt_range_deg: tuple[float, float] = (-90.0, 90.0),
        start_pan_deg: float = 0.0,
        start_tilt_deg: float = 0.0,
        calibration_s: float = 0.1,
        general_response: bool = True,
        link_path: str | None = None,
    ) -> None:
        super().__init__(link_path=link_path, name="pelco-d")
        self.address = address
        self.max_speed_deg_s = max_speed_deg_s
        self.turbo_speed_deg_s = turbo_speed_deg_s or 1.5 * max_speed_deg_s
        self.positioning_speed_deg_s = positioning_speed_deg_s or max_speed_deg_s
        self.tilt_range_deg = tilt_range_deg
        self.calibration_s = calibration_s
        self.general_response = general_response
        fastest = max(self.turbo_speed_deg_s, self.positioning_speed_deg_s)
        self.pan = Axis1D(start_pan_deg % 360.0, fastest, accel_deg_s2, wrap=360.0)
        self.tilt = Axis1D(
            start_tilt_deg, fastest, accel_deg_s2, low=tilt_range_deg[0], high=tilt_range_deg[1]
        )
        self.presets: dict[int, tuple[float, float]] = {}
        self.alarms = 0
        self.frames_received: list[bytes] = []
        self.bad_frames = 0
        self._rx = bytearray()
        self._calibrating = False
        self._calibration_done_at = 0.0
        self._drop_replies = 0
        self._corrupt_next = False
        self._last_tick: float | None = None

    # --- what a simulated camera and the tests read ------------------------------------------

    def true_position(self) -> dict[str, float]:
        """Where the head points: pan in [0, 360), tilt in the tilt range (degrees)."""
        with self.lock:
            return {"pan_deg": self.pan.position, "tilt_deg": self.tilt.position}

    @property
    def calibrating(self) -> bool:
        with self.lock:
            return self._calibrating

    @property
    def moving(self) -> bool:
        with self.lock:
            return self.pan.moving or self.tilt.moving

    # --- faults ------------------------------------------------------------------------------

    def drop_next_reply(self, count: int = 1) -> None:
        """Act on the next ``count`` commands but send no reply to them."""
        with self.lock:
            self._drop_replies += count

    def corrupt_next_checksum(self) -> None:
        """Send the next reply with a wrong checksum."""
        with self.lock:
            self._corrupt_next = True

    def send_garbage(self, data: bytes = GARBAGE) -> None:
        """Put line noise on the wire before the next reply."""
        with self.lock:
            self.send(data)

    def reset_by_itself(self) -> None:
        """Power glitch: recalibrate (answer nothing until done), forgetting any motion."""
        with self.lock:
            self._start_calibration(self._last_tick or 0.0)

    def set_alarm(self, bits: int) -> None:
        """Set alarm input bits (reported in every general response until acknowledged)."""
        with self.lock:
            self.alarms |= bits & 0xFF

    # --- PtyDevice hooks ---------------------------------------------------------------------

    def busy(self) -> bool:
        return self._calibrating or self.pan.moving or self.tilt.moving

    def on_bytes(self, data: bytes, now: float) -> None:
        self._rx += data
        while len(self._rx) >= 7:
            if self._rx[0] != SYNC:
                del self._rx[0]
                continue
            frame = bytes(self._rx[:7])
            if sum(frame[1:6]) & 0xFF != frame[6]:
                self.bad_frames += 1
                del self._rx[0]  # resynchronise on the next sync byte
                continue
            del self._rx[:7]
            self.frames_received.append(frame)
            if frame[1] == self.address and not self._calibrating:
                self._handle(frame, now)

    def on_tick(self, now: float) -> None:
        dt = 0.0 if self._last_tick is None else max(0.0, now - self._last_tick)
        self._last_tick = now
        self.pan.advance(dt)
        self.tilt.advance(dt)
        if (
            self._calibrating
            and now >= self._calibration_done_at
            and not (self.pan.moving or self.tilt.moving)
        ):
            self._calibrating = False

    # --- commands ----------------------------------------------------------------------------

    def _handle(self, frame: bytes, now: float) -> None:
        command2, data1, data2 = frame[3], frame[4], frame[5]
        value = data1 << 8 | data2
        if not command2 & 0x01:
            self._move_at_speed(command2, data1, data2)
        elif command2 == 0x51:
            self._reply_extended(0x59, round(self.pan.position * 100.0) % 36000)
            return
        elif command2 == 0x53:
            self._reply_extended(0x5B, round(self.tilt.position * 100.0) % 36000)
            return
        elif command2 == 0x4B and value < 36000:
            self.pan.set_position(value / 100.0, self.positioning_speed_deg_s)
        elif command2 == 0x4D and value < 36000:
            tilt = value / 100.0 if value <= 18000 else value / 100.0 - 360.0
            if self.tilt_range_deg[0] <= tilt <= self.tilt_range_deg[1]:
                self.tilt.set_position(tilt, self.positioning_speed_deg_s)
        elif command2 == 0x03 and data2:
            self.presets[data2] = (self.pan.position, self.tilt.position)
        elif command2 == 0x05:
            self.presets.pop(data2, None)
        elif command2 == 0x07 and data2 in self.presets:
            pan, tilt = self.presets[data2]
            self.pan.set_position(pan, self.positioning_speed_deg_s)
            self.tilt.set_position(tilt, self.positioning_speed_deg_s)
        elif command2 == 0x19 and 1 <= data2 <= 8:
            self.alarms &= ~(1 << (data2 - 1))
        self._reply_general(frame[6])
        if command2 == 0x0F:
            self._start_calibration(now)

    def _move_at_speed(self, command2: int, pan_code: int, tilt_code: int) -> None:
        pan_speed = self._speed(pan_code)
        tilt_speed = self._speed(tilt_code)
        right, left = bool(command2 & 0x02), bool(command2 & 0x04)
        up, down = bool(command2 & 0x08), bool(command2 & 0x10)
        self.pan.set_velocity(
            pan_speed if right and not left else -pan_speed if left and not right else 0.0
        )
        self.tilt.set_velocity(
            tilt_speed if up and not down else -tilt_speed if down and not up else 0.0
        )

    def _speed(self, code: int) -> float:
        if code in TURBO_CODES:
            return self.turbo_speed_deg_s
        return min(code, MAX_SPEED_CODE) / MAX_SPEED_CODE * self.max_speed_deg_s

    def _start_calibration(self, now: float) -> None:
        self._calibrating = True
        self._calibration_done_at = now + self.calibration_s
        self.pan.set_position(0.0)
        self.tilt.set_position(0.0)
        self._rx.clear()

    # --- replies -----------------------------------------------------------------------------

    def _reply_general(self, command_checksum: int) -> None:
        if self.general_response:
            self._reply(
                bytes((SYNC, self.address, self.alarms, (command_checksum + self.alarms) & 0xFF))
            )

    def _reply_extended(self, opcode: int, value: int) -> None:
        body = bytes((self.address, 0x00, opcode, value >> 8, value & 0xFF))
        self._reply(bytes((SYNC,)) + body + bytes((sum(body) & 0xFF,)))

    def _reply(self, frame: bytes) -> None:
        if self._drop_replies:
            self._drop_replies -= 1
            return
        if self._corrupt_next:
            self._corrupt_next = False
            frame = frame[:-1] + bytes(((frame[-1] + 0x5A) & 0xFF,))
        self.send(frame)
