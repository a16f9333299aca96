"""Fixtures for the rig tests: emulators on real pseudo-terminals and drivers connected to them.

No mocks: every test talks pyserial over a pty to an emulator. Emulated motion is fast
(~1 m/s, 600 deg/s) so that a move takes 0.1-0.5 s; a test that must act while something
moves slows that motion down and waits for it to start. Every wait is bounded, and a watchdog
dumps the stacks and exits if one test ever hangs. No test asserts a speed: the drivers'
timeouts are generous (load on the machine never fakes a fault) except within
``fault_timeout``, around a fault the driver can only see by a timeout.
"""

from __future__ import annotations

import contextlib
import faulthandler
import time
from collections.abc import Callable, Iterator

import pytest
import serial

from omnipolar.rig import GrblRig, PelcoDHead
from omnipolar.rig.emulators import GrblEmulator, PelcoDEmulator

# ~1000 mm/s and 600 deg/s, accelerations reached in ~50 ms, homing in tens of ms.
FAST_GRBL_SETTINGS = {
    24: 30000.0,
    25: 60000.0,
    26: 0,
    110: 60000.0,
    111: 60000.0,
    112: 60000.0,
    113: 36000.0,
    120: 20000.0,
    121: 20000.0,
    122: 20000.0,
    123: 20000.0,
}
REPLY_TIMEOUT_S = 5.0  # the drivers' reply bound: no reply takes this long, whatever the load
FAULT_TIMEOUT_S = 0.3  # within fault_timeout: a fault seen only by a timeout is seen this soon
CONNECT_TIMEOUT_S = 10.0
POLL_S = 0.02
TEST_WATCHDOG_S = 60.0  # a hung test is a failure, not a stuck CI job


@pytest.fixture(autouse=True)
def watchdog() -> Iterator[None]:
    faulthandler.dump_traceback_later(TEST_WATCHDOG_S, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


def _wait_for(condition: Callable[[], bool], timeout_s: float = 20.0, what: str = "condition"):
    """Poll ``condition`` until true; fail the test after ``timeout_s``."""
    end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > end:
            pytest.fail(f"{what} not reached within {timeout_s} s")
        time.sleep(0.005)


@pytest.fixture
def wait_for() -> Callable[..., None]:
    return _wait_for


@pytest.fixture
def reply_timeout_s() -> float:
    """The short timeout ``fault_timeout`` sets."""
    return FAULT_TIMEOUT_S


@contextlib.contextmanager
def _timeout(device, timeout_s: float) -> Iterator[None]:
    """Within: ``device`` (a GrblRig or PelcoDHead) times replies out after ``timeout_s``."""
    saved = device.timeout_s
    link = device.link if isinstance(device, GrblRig) else None
    device.timeout_s = timeout_s
    if link is not None:
        link.timeout_s = timeout_s
    try:
        yield
    finally:
        device.timeout_s = saved
        if link is not None:
            link.timeout_s = saved


@pytest.fixture
def fault_timeout() -> Callable[..., contextlib.AbstractContextManager]:
    """``with fault_timeout(rig): ...``: the driver's reply timeout is ``FAULT_TIMEOUT_S`` (or
    the given one) inside, generous again after it."""

    def make(device, timeout_s: float = FAULT_TIMEOUT_S):
        return _timeout(device, timeout_s)

    return make


@pytest.fixture
def grbl_emulator() -> Iterator[GrblEmulator]:
    emulator = GrblEmulator(settings=FAST_GRBL_SETTINGS, start_position={"X": 20.0, "A": 15.0})
    emulator.start()
    yield emulator
    emulator.close()


def _make_rig(port: str, **options) -> GrblRig:
    options = {
        "timeout_s": REPLY_TIMEOUT_S,
        "status_interval_s": POLL_S,
        "connect_timeout_s": CONNECT_TIMEOUT_S,
        "homing_timeout_s": 10.0,
        "axes": {"x": "rail_mm", "a": "turntable_deg"},
        **options,
    }
    return GrblRig(port, **options)


@pytest.fixture
def make_rig() -> Iterator[Callable[..., GrblRig]]:
    """``make_rig(port, **options)``: a (not yet connected) GrblRig closed after the test."""
    made: list[GrblRig] = []

    def make(port: str, **options) -> GrblRig:
        made.append(_make_rig(port, **options))
        return made[-1]

    yield make
    for rig in made:
        rig.close()


@pytest.fixture
def make_grbl_emulator() -> Iterator[Callable[..., GrblEmulator]]:
    """``make_grbl_emulator(**options)``: a started GrblEmulator closed after the test."""
    made: list[GrblEmulator] = []

    def make(**options) -> GrblEmulator:
        options["settings"] = {**FAST_GRBL_SETTINGS, **options.get("settings", {})}
        made.append(GrblEmulator(**options).start())
        return made[-1]

    yield make
    for emulator in made:
        emulator.close()


@pytest.fixture
def idle_rig(grbl_emulator: GrblEmulator) -> Iterator[GrblRig]:
    """Connected and homed: IDLE at rail 0 mm, turntable 0 deg."""
    rig = _make_rig(grbl_emulator.port)
    rig.connect()
    rig.home()
    yield rig
    rig.close()


class RawPort:
    """A bare pyserial port with bounded reads of whole lines."""

    def __init__(self, path: str) -> None:
        self.serial = serial.Serial(path, 115200, timeout=0.02)
        self.buffer = b""

    def send(self, data: bytes) -> None:
        self.serial.write(data)

    def lines_until(self, last: str, timeout_s: float = 2.0) -> list[str]:
        """Lines received up to and including one equal to (or starting with) ``last``."""
        end = time.monotonic() + timeout_s
        lines: list[str] = []
        while time.monotonic() < end:
            self.buffer += self.serial.read(256)
            while b"\r\n" in self.buffer:
                raw, self.buffer = self.buffer.split(b"\r\n", 1)
                if raw:
                    lines.append(raw.decode("ascii", errors="replace"))
                    if lines[-1].startswith(last):
                        return lines
        pytest.fail(f"no line starting {last!r} within {timeout_s} s; got {lines}")

    def ask(self, line: str, last: str = "ok") -> list[str]:
        self.send(line.encode() + b"\n")
        return self.lines_until(last)

    def status(self) -> str:
        self.send(b"?")
        return self.lines_until("<")[-1]

    def wait_for_state(self, state: str, timeout_s: float = 10.0) -> str:
        """Poll ``?`` until a report starts ``<state``; return it (bounded, then fail)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            report = self.status()
            if report.startswith(f"<{state}"):
                return report
            time.sleep(0.01)
        pytest.fail(f"no <{state}...> report within {timeout_s} s; last {report}")

    def close(self) -> None:
        self.serial.close()


@pytest.fixture
def make_raw() -> Iterator[Callable[[str], RawPort]]:
    """``make_raw(path)``: a ``RawPort`` on ``path``, closed after the test."""
    made: list[RawPort] = []

    def make(path: str) -> RawPort:
        made.append(RawPort(path))
        return made[-1]

    yield make
    for port in made:
        port.close()


@pytest.fixture
def raw(grbl_emulator, make_raw) -> RawPort:
    """A ``RawPort`` on the ``grbl_emulator``."""
    return make_raw(grbl_emulator.port)


@pytest.fixture
def pelco_emulator() -> Iterator[PelcoDEmulator]:
    emulator = PelcoDEmulator(
        max_speed_deg_s=360.0, accel_deg_s2=3600.0, calibration_s=0.05, start_pan_deg=10.0
    )
    emulator.start()
    yield emulator
    emulator.close()


def _make_head(port: str, **options) -> PelcoDHead:
    options = {
        "timeout_s": REPLY_TIMEOUT_S,
        "status_interval_s": POLL_S,
        "max_speed_deg_s": 360.0,
        "homing_timeout_s": 10.0,
        **options,
    }
    return PelcoDHead(port, 1, **options)


@pytest.fixture
def make_head() -> Iterator[Callable[..., PelcoDHead]]:
    """``make_head(port, **options)``: a (not yet connected) PelcoDHead closed after the test."""
    made: list[PelcoDHead] = []

    def make(port: str, **options) -> PelcoDHead:
        made.append(_make_head(port, **options))
        return made[-1]

    yield make
    for head in made:
        head.close()


@pytest.fixture
def head(pelco_emulator: PelcoDEmulator) -> Iterator[PelcoDHead]:
    """Connected to the emulated head (pan 10 deg, tilt 0 deg)."""
    head = _make_head(pelco_emulator.port)
    head.connect()
    yield head
    head.close()
