"""A simulated serial device behind a real pseudo-terminal (``os.openpty``).

The host opens the slave path (``port``) with pyserial like any serial port. One thread runs
the device: it notices the host opening and closing the port (POLLHUP on the master), reads
what the host sends, advances the simulation every tick and writes the device's replies.

Faults common to every device: ``stall`` (the device's main loop hangs, for a time or until
``end_stall``: nothing is read or written, motion goes on), ``disappear`` (the pty is closed,
now or after some more bytes, so the host sees its port vanish mid-read) and ``reappear`` (a
new pty, with ``link_path`` pointing at it, like a ``/dev/serial/by-id`` link after
re-plugging).
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import select
import sys
import threading
import time
import traceback
import tty


class PtyDevice:
    """Base class: subclasses implement ``on_bytes``, ``on_tick`` and may override
    ``on_host_open`` / ``on_host_close``. All hooks run on the device thread with ``lock``
    held; the public methods of subclasses take ``lock`` too."""

    tick_s = 0.002  # simulation step while busy
    idle_tick_s = 0.02  # while idle; input still wakes the device at once

    def __init__(self, *, link_path: str | None = None, name: str = "device") -> None:
        self.name = name
        self.link_path = link_path
        self.lock = threading.RLock()
        self._master: int | None = None
        self._slave_path: str | None = None
        self._poller: select.poll | None = None
        self._host_present = False
        self._tx = bytearray()
        self._thread: threading.Thread | None = None
        self._running = False
        self._stall_until = 0.0
        self._disappear_after_bytes: int | None = None
        self.bytes_received = 0
        self.bytes_sent = 0
        self.error: BaseException | None = None  # what stopped the device thread, if anything

    # --- lifetime ----------------------------------------------------------------------------

    @property
    def port(self) -> str:
        """The path to open: ``link_path`` if given, else the pty's slave path."""
        if self.link_path:
            return self.link_path
        if self._slave_path is None:
            raise RuntimeError(f"{self.name} emulator is not started")
        return self._slave_path

    @property
    def slave_path(self) -> str | None:
        return self._slave_path

    @property
    def present(self) -> bool:
        """Whether the pty exists (False after ``disappear``)."""
        return self._master is not None

    @property
    def host_connected(self) -> bool:
        """Whether a host has the port open, as the device thread last saw it: a close and an
        open between two of its polls go unseen (a pty has no DTR line to tell)."""
        return self._host_present

    def start(self) -> PtyDevice:
        with self.lock:
            self._open_pty()
            self._running = True
        self._thread = threading.Thread(target=self._run, daemon=True, name=f"{self.name}-emulator")
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the device thread and remove the pty (idempotent)."""
        with self.lock:
            self._running = False
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        with self.lock:
            self._close_pty()

    def __enter__(self) -> PtyDevice:
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # --- faults common to every device -------------------------------------------------------

    def stall(self, duration_s: float = math.inf) -> None:
        """Hang the device's main loop for ``duration_s`` (default: until ``end_stall()``): no
        reads, no replies; motion runs on."""
        with self.lock:
            self._stall_until = time.monotonic() + duration_s

    def end_stall(self) -> None:
        """The stalled main loop runs again (what arrived meanwhile is read now)."""
        with self.lock:
            self._stall_until = 0.0

    def disappear(self, after_bytes: int | None = None) -> None:
        """Close the pty now, or after sending ``after_bytes`` more bytes (vanishing mid-reply)."""
        with self.lock:
            if after_bytes is None:
                self._close_pty()
            else:
                self._disappear_after_bytes = after_bytes

    def reappear(self) -> str:
        """Open a new pty (and re-point ``link_path``); returns the new port path."""
        with self.lock:
            self._close_pty()
            self._open_pty()
            return self.port

    # --- for subclasses ----------------------------------------------------------------------

    def send(self, data: bytes) -> None:
        """Queue bytes for the host (dropped while no host has the port open, like a UART)."""
        if self._host_present and self._master is not None:
            self._tx += data

    def on_bytes(self, data: bytes, now: float) -> None:
        raise NotImplementedError

    def on_tick(self, now: float) -> None:
        raise NotImplementedError

    def busy(self) -> bool:
        """Whether the simulation needs fine ticks now (override: True while moving)."""
        return True

    def on_host_open(self, now: float) -> None:
        """The host opened the port (override to reset like an Arduino on DTR)."""

    def on_host_close(self, now: float) -> None:
        """The host closed the port."""

    # --- the device thread -------------------------------------------------------------------

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)  # no echo, no line editing: bytes pass as they are
        self._slave_path = os.ttyname(slave)
        os.close(slave)  # so that POLLHUP tells whether a host has the port open
        os.set_blocking(master, False)
        self._master = master
        self._poller = select.poll()
        self._poller.register(master, select.POLLIN | select.POLLHUP | select.POLLERR)
        self._host_present = False
        self._tx.clear()
        self._disappear_after_bytes = None
        if self.link_path:
            temporary = f"{self.link_path}.{os.getpid()}.tmp"
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temporary)
            os.symlink(self._slave_path, temporary)
            os.replace(temporary, self.link_path)

    def _close_pty(self) -> None:
        if self._master is not None:
            with contextlib.suppress(OSError):
                os.close(self._master)
        self._master = None
        self._poller = None
        if self._host_present:
            self._host_present = False
            self.on_host_close(time.monotonic())
        self._tx.clear()
        if self.link_path:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.link_path)

    def _run(self) -> None:
        try:
            self._loop()
        except Exception as exc:
            # A crashed device must look like a vanished one to the host, never like a hang.
            self.error = exc
            traceback.print_exc(file=sys.stderr)
            with self.lock:
                self._close_pty()

    def _loop(self) -> None:
        while True:
            with self.lock:
                if not self._running:
                    return
                poller = self._poller
                stalled = time.monotonic() < self._stall_until
                tick_s = self.tick_s if self.busy() or stalled else self.idle_tick_s
            events = []
            if poller is not None and not stalled:
                try:
                    events = poller.poll(tick_s * 1000.0)
                except OSError:
                    events = []
            hung_up = any(mask & (select.POLLHUP | select.POLLERR) for _, mask in events)
            if poller is None or stalled or hung_up:
                time.sleep(tick_s)
            with self.lock:
                now = time.monotonic()
                stalled = now < self._stall_until  # a stall may have begun during the poll
                if self._master is not None and not stalled:
                    self._update_host(not hung_up, now)
                    if not hung_up and any(mask & select.POLLIN for _, mask in events):
                        self._read(now)
                self.on_tick(now)
                if not stalled:
                    self._flush()

    def _update_host(self, present: bool, now: float) -> None:
        if present and not self._host_present:
            self._host_present = True
            self.on_host_open(now)
        elif not present and self._host_present:
            self._host_present = False
            self._tx.clear()
            self.on_host_close(now)

    def _read(self, now: float) -> None:
        try:
            data = os.read(self._master, 4096)  # type: ignore[arg-type]
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:  # the host closed its side
                self._update_host(False, now)
                return
            raise
        if data:
            self.bytes_received += len(data)
            self.on_bytes(data, now)

    def _flush(self) -> None:
        if not self._tx or self._master is None or not self._host_present:
            return
        chunk = bytes(self._tx)
        if self._disappear_after_bytes is not None:
            chunk = chunk[: self._disappear_after_bytes]
        try:
            written = os.write(self._master, chunk)
        except BlockingIOError:
            return
        except OSError:
            self._update_host(False, time.monotonic())
            return
        del self._tx[:written]
        self.bytes_sent += written
        if self._disappear_after_bytes is not None:
            self._disappear_after_bytes -= written
            if self._disappear_after_bytes <= 0:
                self._close_pty()
