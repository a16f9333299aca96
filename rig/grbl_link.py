"""``GrblLink``: a reliable conversation with GRBL 1.1 over one serial port.

It pairs every ``ok`` / ``error:N`` with the line it answers, streams by character counting
so GRBL's 128-byte RX buffer never overflows, polls ``?`` at a steady rate while someone
waits, and turns alarms, unexpected resets and a lost port into fault events that every
waiter sees. It tracks whether the machine position can be trusted; what to do about it is
``GrblRig``'s business.

Threads: a reader parses everything GRBL sends; a poller sends ``?``. All state is guarded by
``lock``; ``changed`` is notified after every received line.
"""

from __future__ import annotations

import collections
import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from . import grbl_protocol as p
from .errors import (
    RigAlarm,
    RigDisconnected,
    RigError,
    RigLimitError,
    RigProtocolError,
    RigTimeout,
)
from .grbl_codes import ALARMS_LOSING_POSITION, ALARMS_NEEDING_RESET, alarm_meaning
from .transport import SerialTransport

BUSY_STATES = ("Run", "Jog", "Hold", "Home", "Door")
REMEDY = "home() (switches) or set_position() (omnipolar rig zero)"  # the ways to a position
# GRBL prints offsets to 3 decimals and keeps them as 32-bit floats: two readings of one
# offset agree within this.
OFFSET_TOLERANCE = 0.0015


@dataclass
class Pending:
    """A line sent and not yet acknowledged; its bytes occupy GRBL's RX buffer until then."""

    line: str
    nbytes: int
    sent_at: float
    is_sync: bool = False
    sync_seen: bool = False
    lines: list[p.GrblReply] = field(default_factory=list)
    result: p.Ok | p.Error | RigError | None = None
    ack_seq: int = 0


class GrblLink:
    """One open connection. Create, ``open()``, use, ``close()``; a lost link stays lost."""

    def __init__(
        self,
        port: str,
        *,
        baudrate: int,
        timeout_s: float,
        status_interval_s: float,
        rx_buffer_bytes: int,
    ) -> None:
        self.port = port
        self.timeout_s = timeout_s
        self.status_interval_s = status_interval_s
        # One byte of margin below the buffer size, as GRBL's own streaming script keeps.
        self.rx_budget_bytes = rx_buffer_bytes - 1
        self.lock = threading.RLock()
        self.changed = threading.Condition(self.lock)
        self._transport = SerialTransport(port, baudrate=baudrate, write_timeout_s=timeout_s)
        self._send_lock = threading.Lock()  # keeps the pending queue in the order of the wire
        self._stop = threading.Event()
        self._poll_now = threading.Event()
        self._threads: list[threading.Thread] = []
        self._splitter = p.LineSplitter()
        self._pending: collections.deque[Pending] = collections.deque()
        self._waiters = 0

        self.seq = 0  # lines received (and faults); orders every event
        self.last_rx_at = time.monotonic()
        self.last_busy_at = 0.0  # last report showing motion: a motion ack may wait for it
        self.motion_ack_seq = 0  # the ack of the last motion line: later reports tell its end
        self.status: p.StatusReport | None = None
        self.status_seq = 0
        self.welcome: p.Welcome | None = None
        self.welcome_seq = 0
        self.controller_state: str | None = None  # GRBL's state; None when not confirmed
        self.machine_position: tuple[float, ...] | None = None
        self.work_offset: tuple[float, ...] | None = None
        self.position_confirmed = False
        self.lost_position_reason: str | None = None  # set: only a new statement restores it
        self.unconfirmed_reason = "no status report yet"
        self.alarm: p.Alarm | None = None
        self.reset_required = False
        self.expecting_reset = False
        self.resync_needed = False
        self.lost: RigDisconnected | None = None
        self.faults: collections.deque[tuple[int, RigError]] = collections.deque(maxlen=32)
        self.protocol_errors: collections.deque[str] = collections.deque(maxlen=100)
        self.messages: collections.deque[str] = collections.deque(maxlen=100)
        self.stray_acks = 0
        self.garbled_seq = 0  # seq of the last unparseable line
        self.last_query_at = 0.0  # when '?' was last sent
        self.last_report_at = 0.0  # when a status report last came
        # The parser state GRBL makes anew at every reset (gc_init): G54 active, no G92.
        self.parser_reset = False  # a banner came since the driver last set the parser up
        # Axis index -> the WCO a position statement set; a report's WCO must agree once the
        # ack of seq ``offsets_since_seq`` has come.
        self.expected_offsets: dict[int, float] | None = None
        self.offsets_since_seq = 0

    # --- lifetime ----------------------------------------------------------------------------

    def open(self) -> None:
        """Open the port and start the reader and poller; ``RigDisconnected`` if it cannot."""
        self._transport.open()
        self._threads = [
            threading.Thread(target=self._read_loop, daemon=True, name=f"grbl-reader {self.port}"),
            threading.Thread(target=self._poll_loop, daemon=True, name=f"grbl-poller {self.port}"),
        ]
        for thread in self._threads:
            thread.start()

    def close(self) -> None:
        with self.lock:
            self._stop.set()
            if self.lost is None:
                self.lost = RigDisconnected(f"rig on {self.port!r} was closed")
                self._fail_all(self.lost)
            self.changed.notify_all()
        self._transport.close()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=2.0)

    # --- sending -----------------------------------------------------------------------------

    def write_realtime(self, command: bytes) -> None:
        """Send a realtime byte (``?``, ``!``, ``~``, 0x18, 0x85): it bypasses GRBL's RX buffer."""
        self.raise_if_lost()
        if command == p.STATUS_QUERY:
            with self.lock:
                self.last_query_at = time.monotonic()  # before the write: replies are fast
        try:
            self._transport.write(command)
        except RigDisconnected as exc:
            self._on_lost(exc)
            raise

    def command(self, line: str, timeout_s: float | None = None) -> list[p.GrblReply]:
        """Send one line, wait for its ``ok``; return the lines that came with it. ``error:N``
        raises (15 -> ``RigLimitError``, 9 -> ``RigAlarm``, others ``RigProtocolError``)."""
        return self.execute(line, timeout_s).lines

    def execute(self, line: str, timeout_s: float | None = None) -> Pending:
        """``command``, returning the acknowledged ``Pending`` (its lines and ``ack_seq``)."""
        with self.waiting():
            pending = self.send(line)
            self.await_ack(pending, timeout_s or self.timeout_s)
            self.raise_for_result(pending)
        return pending

    def send(self, line: str, is_sync: bool = False) -> Pending:
        """Queue one line, waiting until its bytes fit GRBL's RX buffer (character counting)."""
        data = p.encode_line(line)
        with self.lock:
            resync = self.resync_needed and not is_sync
        if resync:
            self._resync()
        with self._send_lock:
            with self.lock:
                self.raise_if_lost()
                if self.reset_required:
                    raise self.alarm_error(f"{line!r} refused: the controller needs a soft reset")
                while sum(q.nbytes for q in self._pending) + len(data) > self.rx_budget_bytes:
                    self._raise_if_overdue(self._pending[0], self.timeout_s, True, True)
                    self.changed.wait(0.05)
                    self.raise_if_lost()
                pending = Pending(line, len(data), time.monotonic(), is_sync=is_sync)
                self._pending.append(pending)
            try:
                self._transport.write(data)
            except RigError as exc:
                with self.lock:
                    if pending in self._pending:
                        self._pending.remove(pending)
                if isinstance(exc, RigDisconnected):
                    self._on_lost(exc)
                raise
        return pending

    def await_ack(
        self,
        pending: Pending,
        timeout_s: float,
        liveness: bool = True,
        extend_while_busy: bool = False,
    ) -> None:
        """Wait for ``pending``'s reply (see ``_raise_if_overdue`` for the bound)."""
        with self.lock:
            while pending.result is None:
                self._raise_if_overdue(pending, timeout_s, liveness, extend_while_busy)
                self.changed.wait(0.05)

    def raise_for_result(self, pending: Pending) -> None:
        result = pending.result
        if isinstance(result, RigError):
            raise copy_error(result)
        if isinstance(result, p.Error):
            message = f"controller refused {pending.line!r}: error:{result.code} ({result.meaning})"
            if result.code == 15:
                raise RigLimitError(message)
            if result.code == 9:
                raise RigAlarm(message, self.alarm.code if self.alarm else None)
            raise RigProtocolError(message, result.code)

    def fresh_report(self, timeout_s: float | None = None) -> p.StatusReport:
        """Send ``?`` and wait for the next status report; ask again if a garbled line came
        meanwhile (it may have been the report)."""
        timeout_s = timeout_s or self.timeout_s
        with self.lock:
            # A report still owed to an earlier '?' would be taken for ours: let it come first
            # (bounded by that query's own timeout), so that ours is answered by a new one.
            owed_until = self.last_query_at + timeout_s
            if self.last_query_at > self.last_report_at and owed_until > time.monotonic():
                owed_seq, garbled_seq = self.status_seq, self.garbled_seq
                self.changed.wait_for(  # ends with the report, or a garbled line (it may be it)
                    lambda: (
                        self.status_seq > owed_seq or self.garbled_seq > garbled_seq or self.lost
                    ),
                    timeout=owed_until - time.monotonic(),
                )
            before = self.status_seq
        end = time.monotonic() + timeout_s
        while True:
            with self.lock:
                garbled_before = self.garbled_seq
            self.write_realtime(p.STATUS_QUERY)
            with self.lock:
                got = self.changed.wait_for(
                    lambda g=garbled_before: (
                        self.status_seq > before or self.lost is not None or self.garbled_seq > g
                    ),
                    timeout=max(0.0, end - time.monotonic()),
                )
                self.raise_if_lost()
                if self.status_seq > before or not got or time.monotonic() >= end:
                    break
        with self.lock:
            if self.status_seq <= before:
                self.mark_unconfirmed("no reply to a status query")
                raise RigTimeout(
                    f"no status report from {self.port!r} within {timeout_s} s "
                    "(expected '<State|MPos:...>' in reply to '?')"
                )
            assert self.status is not None
            return self.status

    def soft_reset(self, timeout_s: float | None = None) -> None:
        """Send 0x18 and wait for the welcome banner."""
        timeout_s = timeout_s or self.timeout_s
        with self.lock:
            self.raise_if_lost()
            self.expecting_reset = True
            before = self.welcome_seq
        self.write_realtime(p.SOFT_RESET)
        with self.lock:
            arrived = self.changed.wait_for(
                lambda: self.welcome_seq > before or self.lost, timeout=timeout_s
            )
            self.raise_if_lost()
            if not arrived:
                self.expecting_reset = False
                self.mark_unconfirmed("no banner after a soft reset")
                raise RigTimeout(
                    f"no welcome banner (\"Grbl 1.1x ['$' for help]\") within {timeout_s} s of a "
                    "soft reset"
                )

    def wait_until(
        self, ready: Callable[[], bool], timeout_s: float, *, since_seq: int, what: str
    ) -> None:
        """Wait (polling) until ``ready()`` holds; raise a fault that happened after
        ``since_seq``, ``RigTimeout`` when GRBL stays silent for ``timeout_s`` of the link or
        when ``timeout_s`` passes."""
        start = time.monotonic()
        end = start + timeout_s
        with self.waiting(), self.lock:
            while True:
                self.raise_fault_since(since_seq)
                if ready():
                    return
                now = time.monotonic()
                if now - max(self.last_rx_at, start) > self.timeout_s + self.status_interval_s:
                    self.mark_unconfirmed("status reports stopped")
                    raise RigTimeout(
                        f"no status report from {self.port!r} for {self.timeout_s} s while "
                        f"waiting for {what} (expected '<...>' every {self.status_interval_s} s);"
                        " state and position now unknown"
                    )
                if now >= end:
                    state = self.status.state if self.status else "unknown"
                    raise RigTimeout(f"waited {timeout_s} s for {what}; GRBL is still {state}")
                self.changed.wait(min(0.05, max(0.001, end - now)))

    @contextlib.contextmanager
    def waiting(self) -> Iterator[None]:
        """While inside, the poller keeps status reports coming (liveness and progress)."""
        with self.lock:
            self._waiters += 1
        self._poll_now.set()
        try:
            yield
        finally:
            with self.lock:
                self._waiters -= 1

    def _raise_if_overdue(
        self, pending: Pending, timeout_s: float, liveness: bool, extend_while_busy: bool
    ) -> None:
        """An ack is overdue ``timeout_s`` after it was sent - for a motion line, after GRBL
        last reported motion, since a full planner legitimately delays it - or as soon as GRBL
        stays silent for ``timeout_s`` while it is being polled."""
        now = time.monotonic()
        since = max(pending.sent_at, self.last_busy_at) if extend_while_busy else pending.sent_at
        silent = (
            liveness
            and now - max(self.last_rx_at, pending.sent_at)
            > self.timeout_s + self.status_interval_s
        )
        if now - since <= timeout_s and not silent:
            return
        if pending in self._pending:
            self._pending.remove(pending)
        self.resync_needed = True
        self.mark_unconfirmed(f"no reply to {pending.line!r}")
        raise RigTimeout(
            f"no reply to {pending.line!r} from {self.port!r} within {timeout_s} s "
            "(expected 'ok' or 'error:N'); state and position now unknown"
        )

    def _resync(self) -> None:
        """After a lost ``ok`` the pairing of replies to lines is uncertain: send ``$G`` and
        treat every ``ok`` before its ``[GC:]`` line as a late reply to an abandoned line."""
        with self.waiting():
            pending = self.send("$G", is_sync=True)
            self.await_ack(pending, self.timeout_s)
            self.raise_for_result(pending)
            with self.lock:
                self.resync_needed = False

    # --- state -------------------------------------------------------------------------------

    def mark_unconfirmed(self, reason: str) -> None:
        """State and position are unknown until the next status report."""
        self.controller_state = None
        self.position_confirmed = False
        self.unconfirmed_reason = reason

    def lose_position(self, reason: str) -> None:
        """The position is lost until the rig is homed or its position stated again."""
        self.position_confirmed = False
        self.lost_position_reason = reason
        self.expected_offsets = None

    def expect_offsets(self, offsets: dict[int, float] | None, since_seq: int) -> None:
        """Check every later report's WCO against ``offsets`` (``None``: stop checking)."""
        self.expected_offsets = offsets
        self.offsets_since_seq = since_seq

    def alarm_error(self, prefix: str) -> RigAlarm:
        """The alarm, its meaning and the way out, for a refusal or a failed wait."""
        remedy = f"{REMEDY} first" if self.lost_position_reason else f"unlock() or {REMEDY} first"
        if self.alarm:
            return RigAlarm(
                f"{prefix}: ALARM:{self.alarm.code} ({self.alarm.meaning}); {remedy}",
                self.alarm.code,
            )
        reason = f" ({self.lost_position_reason})" if self.lost_position_reason else ""
        return RigAlarm(f"{prefix}: controller in Alarm state{reason}; {remedy}")

    def raise_if_lost(self) -> None:
        if self.lost is not None:
            raise copy_error(self.lost)

    def raise_fault_since(self, seq: int) -> None:
        self.raise_if_lost()
        for fault_seq, error in self.faults:
            if fault_seq > seq:
                raise copy_error(error)

    def _fail_all(self, error: RigError) -> None:
        while self._pending:
            self._pending.popleft().result = error

    # --- reader and poller threads -----------------------------------------------------------

    def _poll_loop(self) -> None:
        next_poll = time.monotonic()
        while not self._stop.is_set():
            with self.lock:
                wanted = self.lost is None and (
                    self._waiters > 0 or self.controller_state in BUSY_STATES
                )
            if wanted and time.monotonic() >= next_poll:
                with self.lock:
                    # One query at a time: GRBL answers '?'s that came together with one
                    # report, so with several unanswered nobody could tell which report is
                    # fresh (fresh_report waits for the one owed, then asks). A query whose
                    # report is overdue counts as lost.
                    now = time.monotonic()
                    owed = self.last_query_at > self.last_report_at
                    ask = not owed or now - self.last_query_at > self.timeout_s
                    if ask:
                        self.last_query_at = now
                try:
                    if ask:
                        self._transport.write(p.STATUS_QUERY)
                except (RigDisconnected, RigTimeout):
                    pass  # the reader reports a lost port; a stuck write shows as silence
                # Steady rate: the next poll is due one interval after the last one was due.
                next_poll = max(next_poll + self.status_interval_s, time.monotonic())
            self._poll_now.wait(max(0.0, next_poll - time.monotonic()) if wanted else 0.05)
            if self._poll_now.is_set():
                self._poll_now.clear()
                next_poll = time.monotonic()

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                data = self._transport.read()
            except RigDisconnected as exc:
                if not self._stop.is_set():
                    self._on_lost(exc)
                return
            if data:
                with self.lock:
                    for line in self._splitter.feed(data):
                        try:
                            self._on_line(line)
                        except Exception as exc:  # a reader that dies would turn into a hang
                            self.protocol_errors.append(f"internal error on {line!r}: {exc!r}")
                            self.mark_unconfirmed(f"internal error on {line!r}")
                    self.changed.notify_all()

    def _on_lost(self, error: RigDisconnected) -> None:
        with self.lock:
            if self.lost is not None:
                return
            self.lost = error
            self.seq += 1
            self.faults.append((self.seq, error))
            self._fail_all(error)
            self.mark_unconfirmed(f"port lost: {error}")
            self.changed.notify_all()

    def _on_line(self, line: str) -> None:
        self.seq += 1
        self.last_rx_at = time.monotonic()
        try:
            reply = p.parse_grbl_line(line)
        except RigProtocolError as exc:
            # Garbage: whatever it was, it might have been a report we needed.
            self.protocol_errors.append(str(exc))
            self.garbled_seq = self.seq
            self.last_report_at = self.last_rx_at  # if it was the report owed, none is now
            self.mark_unconfirmed(f"unparseable line from the controller: {line!r}")
            return
        if isinstance(reply, (p.Ok, p.Error)):
            self._on_ack(reply)
        elif isinstance(reply, p.StatusReport):
            self._on_status(reply)
        elif isinstance(reply, p.Alarm):
            self._on_alarm(reply)
        elif isinstance(reply, p.Welcome):
            self._on_welcome(reply)
        else:
            if isinstance(reply, p.Message):
                self.messages.append(reply.text)
                if reply.text == "Reset to continue":
                    self.reset_required = True
            if self._pending:
                head = self._pending[0]
                head.lines.append(reply)
                if head.is_sync and isinstance(reply, p.Feedback) and reply.kind == "GC":
                    head.sync_seen = True

    def _on_ack(self, reply: p.Ok | p.Error) -> None:
        if not self._pending or (self._pending[0].is_sync and not self._pending[0].sync_seen):
            self.stray_acks += 1  # the late reply to a line abandoned after a timeout
            return
        pending = self._pending.popleft()
        pending.ack_seq = self.seq
        pending.result = reply

    def _on_status(self, report: p.StatusReport) -> None:
        if report.work_offset is not None:
            self.work_offset = report.work_offset
        mpos = report.machine_position
        offset = self.work_offset
        if (
            mpos is None
            and report.work_position is not None
            and offset is not None
            and len(offset) == len(report.work_position)
        ):
            mpos = tuple(w + o for w, o in zip(report.work_position, offset, strict=True))
        self.status = report
        self.status_seq = self.seq
        self.last_report_at = time.monotonic()
        self.controller_state = report.state
        if report.state in BUSY_STATES:
            self.last_busy_at = time.monotonic()
        if report.state != "Alarm":
            self.alarm = None
            self.reset_required = False
        if mpos is not None and report.state != "Home":  # homing moves the origin
            self.machine_position = mpos
            self.position_confirmed = True
        if report.work_offset is not None:
            self._check_offsets(report.work_offset)

    def _check_offsets(self, reported: tuple[float, ...]) -> None:
        expected = self.expected_offsets
        if expected is None or self.parser_reset or self.status_seq <= self.offsets_since_seq:
            return
        for index, value in expected.items():
            if index >= len(reported) or abs(reported[index] - value) > OFFSET_TOLERANCE:
                shown = reported[index] if index < len(reported) else "none"
                self.lose_position(
                    f"the work offset changed behind the driver (WCO {p.AXIS_LETTERS[index]}="
                    f"{shown}, the position statement set {value:.3f})"
                )
                return

    def _on_alarm(self, reply: p.Alarm) -> None:
        self.alarm = reply
        self.controller_state = "Alarm"
        if reply.code in ALARMS_LOSING_POSITION:
            self.lose_position(f"ALARM:{reply.code} ({alarm_meaning(reply.code)})")
        if reply.code in ALARMS_NEEDING_RESET:
            self.reset_required = True
        error = RigAlarm(f"controller alarm ALARM:{reply.code}: {reply.meaning}", reply.code)
        self.faults.append((self.seq, error))
        self._fail_all(error)

    def _on_welcome(self, reply: p.Welcome) -> None:
        self.welcome = reply
        self.welcome_seq = self.seq
        self.parser_reset = True
        # A reset drops a status request not yet answered (protocol.c leaves on EXEC_RESET
        # before EXEC_STATUS_REPORT, then main.c clears the flags): no report is owed.
        self.last_report_at = self.last_rx_at
        self.reset_required = False
        self.resync_needed = False  # a reset empties GRBL's buffers: nothing is in flight
        if self.expecting_reset:
            self.expecting_reset = False
            self._fail_all(RigError("command aborted by a soft reset"))
            self.mark_unconfirmed("soft reset")
        else:
            error = RigAlarm(
                f"controller reset itself (welcome banner 'Grbl {reply.version}' without a "
                f"reset request): position lost, {REMEDY} required"
            )
            self.faults.append((self.seq, error))
            self._fail_all(error)
            self.mark_unconfirmed("the controller reset itself")
            self.lose_position("the controller reset itself")


def copy_error(error: RigError) -> RigError:
    """A fresh exception of the same kind: one stored error may be raised in several threads."""
    if isinstance(error, (RigAlarm, RigProtocolError)):
        return type(error)(str(error), error.code)
    return type(error)(str(error))
