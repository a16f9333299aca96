"""The transport: serial_for_url URLs, and a vanished device turning into RigDisconnected."""

from __future__ import annotations

import os
import time
import tty

import pytest

from omnipolar.rig import RigDisconnected
from omnipolar.rig.transport import SerialTransport

READ_BOUND_S = 30.0  # how long a read may wait for bytes; a vanished port must not wait for it


def _read_until(transport: SerialTransport, size: int, timeout_s: float = 1.0) -> bytes:
    data, end = b"", time.monotonic() + timeout_s
    while len(data) < size and time.monotonic() < end:
        data += transport.read()
    return data


def test_loop_url_round_trip():
    transport = SerialTransport("loop://")
    transport.open()
    try:
        transport.write(b"?ok\r\n")
        assert _read_until(transport, 5) == b"?ok\r\n"
        assert transport.read() == b""  # nothing more within one read slice
    finally:
        transport.close()
    assert not transport.is_open


def test_pty_path_and_the_master_vanishing():
    master, slave = os.openpty()
    tty.setraw(slave)
    transport = SerialTransport(os.ttyname(slave))
    transport.open()
    os.close(slave)
    try:
        os.write(master, b"hello")
        assert _read_until(transport, 5) == b"hello"
        transport.write(b"world")
        assert os.read(master, 5) == b"world"
        os.close(master)  # the device disappears
        start = time.monotonic()
        with pytest.raises(RigDisconnected, match="lost while reading"):
            _read_until(transport, 1, timeout_s=READ_BOUND_S)
        assert time.monotonic() - start < READ_BOUND_S / 3  # the port told, not the bound
        with pytest.raises(RigDisconnected, match="lost while writing"):
            transport.write(b"x")
    finally:
        transport.close()


def test_missing_port_and_closed_transport():
    with pytest.raises(RigDisconnected, match="could not open serial port '/dev/ttyNOPE9'"):
        SerialTransport("/dev/ttyNOPE9").open()
    with pytest.raises(RigDisconnected, match="could not open"):
        SerialTransport("nonsense://x").open()
    transport = SerialTransport("loop://")
    with pytest.raises(RigDisconnected, match="not open"):
        transport.write(b"x")
