"""The byte pipe to the controller: ``serial.serial_for_url``, so a pty path, ``loop://`` or a
real ``/dev/ttyUSB0`` all work. Translates pyserial's failures into the rig's errors."""

from __future__ import annotations

import threading

import serial

from .errors import RigDisconnected, RigTimeout

try:
    from termios import error as _TermiosError
except ImportError:  # not a POSIX system
    _TermiosError = OSError

# What pyserial lets through when a device vanishes: its own exception, the OS error, a
# termios error from an ioctl, or (after close() in another thread) a torn-down handle.
_PORT_ERRORS = (serial.SerialException, OSError, _TermiosError, TypeError, AttributeError)

# How long one read() may block; the reader loops, so this only bounds how quickly a reader
# notices that it was asked to stop.
READ_SLICE_S = 0.05


class SerialTransport:
    """An open serial port. ``read`` returns what arrived (possibly nothing); ``write`` sends
    everything or raises. A vanished port raises ``RigDisconnected``, never hangs.

    Thread safety: one reader thread and any number of writers (writes are serialised).
    """

    def __init__(self, url: str, *, baudrate: int = 115200, write_timeout_s: float = 2.0) -> None:
        self.url = url
        self.baudrate = baudrate
        self.write_timeout_s = write_timeout_s
        self._serial: serial.SerialBase | None = None
        self._write_lock = threading.Lock()

    def open(self) -> None:
        """Open the port; raises ``RigDisconnected`` naming the URL if it cannot be opened."""
        try:
            self._serial = serial.serial_for_url(
                self.url,
                baudrate=self.baudrate,
                timeout=READ_SLICE_S,
                write_timeout=self.write_timeout_s,
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise RigDisconnected(f"could not open serial port {self.url!r}: {exc}") from exc

    @property
    def is_open(self) -> bool:
        return self._serial is not None and self._serial.is_open

    def _port(self) -> serial.SerialBase:
        if self._serial is None or not self._serial.is_open:
            raise RigDisconnected(f"serial port {self.url!r} is not open")
        return self._serial

    def write(self, data: bytes) -> None:
        """Send all of ``data``; ``RigTimeout`` if the device stops taking bytes."""
        port = self._port()
        with self._write_lock:
            try:
                port.write(data)  # returns once the kernel has the bytes: no tcdrain needed
            except serial.SerialTimeoutException as exc:
                raise RigTimeout(
                    f"writing {len(data)} bytes to {self.url!r} did not finish within "
                    f"{self.write_timeout_s} s"
                ) from exc
            except _PORT_ERRORS as exc:
                raise RigDisconnected(
                    f"serial port {self.url!r} lost while writing: {exc}"
                ) from exc

    def read(self, max_bytes: int = 4096) -> bytes:
        """Whatever arrived within one read slice (``b""`` if nothing did)."""
        port = self._port()
        try:
            waiting = port.in_waiting
            return port.read(max(1, min(waiting, max_bytes)))
        except _PORT_ERRORS as exc:
            raise RigDisconnected(f"serial port {self.url!r} lost while reading: {exc}") from exc

    @property
    def in_waiting(self) -> int:
        """How many received bytes wait to be read."""
        try:
            return self._port().in_waiting
        except _PORT_ERRORS as exc:
            raise RigDisconnected(f"serial port {self.url!r} lost while reading: {exc}") from exc

    def discard_input(self) -> bytes:
        """Drop and return the bytes already received and not yet read."""
        port = self._port()
        try:
            waiting = port.in_waiting
            return port.read(waiting) if waiting else b""
        except _PORT_ERRORS as exc:
            raise RigDisconnected(f"serial port {self.url!r} lost while reading: {exc}") from exc

    def close(self) -> None:
        """Close the port (idempotent); a blocked ``read`` in another thread returns."""
        port, self._serial = self._serial, None
        if port is None:
            return
        try:
            if hasattr(port, "cancel_read"):
                port.cancel_read()
            port.close()
        except _PORT_ERRORS:
            pass  # the device is already gone; nothing left to release
