"""Every emulated fault against GrblRig: the driver notices it (by its timeout where nothing
else can tell, at once otherwise), never hangs, never moves on a position it cannot vouch for,
and recovers explicitly. Times are bounds, never speeds: a fault seen by a timeout is seen no
sooner than it and well within ``NO_HANG_S``; one seen at once is seen with the timeout at
``LONG_TIMEOUT_S`` and well before it."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import pytest

from omnipolar.rig import (
    RigAlarm,
    RigDisconnected,
    RigPositionUnknown,
    RigState,
    RigTimeout,
)

NO_HANG_S = 10.0  # far beyond any timeout under test: the wait ended by itself
LONG_TIMEOUT_S = 30.0  # a timeout a fault seen at once must not wait for
SLOW_FEED_PER_MIN = 3000.0  # 50 mm/s: a move of hundreds of mm lasts seconds, so the test
#                             acts while it runs, whatever the load


def _moving(emulator, letter: str = "X", beyond: float = 1.0) -> Callable[[], bool]:
    """The event "the carriage has left its start by ``beyond``", for ``wait_for``."""
    start = emulator.reported_position()[letter]
    return lambda: abs(emulator.reported_position()[letter] - start) > beyond


def test_dropped_ok_times_out_then_the_link_resynchronises(
    idle_rig, grbl_emulator, reply_timeout_s, fault_timeout
):
    grbl_emulator.drop_next_ok()
    start = time.monotonic()
    with fault_timeout(idle_rig), pytest.raises(RigTimeout, match="no reply to '\\$J=.*'ok'"):
        idle_rig.move_to(rail_mm=100.0)
    assert reply_timeout_s <= time.monotonic() - start < NO_HANG_S
    # The jog itself was executed; the next status report confirms where the rig is.
    assert idle_rig.wait_idle(timeout_s=30)["rail_mm"] == 100.0
    assert idle_rig.settings()[110] == 60000.0  # replies pair with lines again ($G resync)
    assert "$G" in grbl_emulator.received_lines
    idle_rig.move_to(rail_mm=50.0)
    assert idle_rig.wait_idle(timeout_s=30)["rail_mm"] == 50.0


def test_late_ok_after_a_timeout_is_not_taken_for_the_next_line(
    idle_rig, grbl_emulator, fault_timeout, wait_for
):
    grbl_emulator.stall()  # the 'ok' comes, but too late
    with fault_timeout(idle_rig), pytest.raises(RigTimeout):
        idle_rig.link.command("G4P0")
    grbl_emulator.end_stall()
    wait_for(lambda: idle_rig.link.stray_acks == 1, what="the late 'ok'")
    version, _ = idle_rig.build_info()  # would get the late 'ok' without a resync
    assert version.startswith("1.1h")
    assert idle_rig.link.stray_acks == 1


def test_garbage_is_reported_and_a_status_report_confirms_again(idle_rig, grbl_emulator, wait_for):
    errors_before = len(idle_rig.link.protocol_errors)
    grbl_emulator.send_garbage()
    wait_for(lambda: len(idle_rig.link.protocol_errors) > errors_before, what="garbage seen")
    # The garbled line unconfirmed the position (until the next report, which a late answer
    # to an earlier poll may already have brought).
    assert idle_rig.link.unconfirmed_reason.startswith("unparseable line from the controller")
    assert "unrecognised GRBL line" in idle_rig.link.protocol_errors[-1]
    idle_rig.move_to(rail_mm=30.0)  # a fresh report confirmed the position first
    assert idle_rig.wait_idle(timeout_s=30)["rail_mm"] == 30.0


def test_garbage_during_a_move_does_not_break_it(idle_rig, grbl_emulator, wait_for):
    idle_rig.move_to(rail_mm=100.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(grbl_emulator), what="the jog under way")
    grbl_emulator.send_garbage()
    assert idle_rig.wait_idle(timeout_s=30)["rail_mm"] == 100.0


def test_garbage_over_the_wire_on_command(idle_rig):
    """OctoPrint-style: the fault is requested over the serial line itself."""
    errors_before = len(idle_rig.link.protocol_errors)
    idle_rig.link.command("$FAULT=garbage")
    assert idle_rig.position() == {"rail_mm": 0.0, "turntable_deg": 0.0}
    assert len(idle_rig.link.protocol_errors) == errors_before + 1


def test_corrupt_status_report_is_not_believed(idle_rig, grbl_emulator):
    idle_rig.move_to(rail_mm=77.0)
    idle_rig.wait_idle(timeout_s=30)
    grbl_emulator.corrupt_next_status()
    # The garbled report is refused, the driver asks again and gets a good one.
    assert idle_rig.position() == {"rail_mm": 77.0, "turntable_deg": 0.0}
    assert any("expected a number" in e for e in idle_rig.link.protocol_errors)


def test_stall_while_idle_times_out_then_resynchronises(
    idle_rig, grbl_emulator, reply_timeout_s, fault_timeout
):
    grbl_emulator.stall()
    start = time.monotonic()
    with fault_timeout(idle_rig), pytest.raises(RigTimeout, match="no status report"):
        idle_rig.status()
    assert reply_timeout_s <= time.monotonic() - start < NO_HANG_S
    assert idle_rig.state is RigState.UNKNOWN
    grbl_emulator.end_stall()
    assert idle_rig.status().state is RigState.IDLE


def test_stall_mid_move_is_detected_within_the_timeout(
    idle_rig, grbl_emulator, reply_timeout_s, fault_timeout, wait_for
):
    idle_rig.move_to(rail_mm=150.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(grbl_emulator), what="the jog under way")
    grbl_emulator.stall()
    start = time.monotonic()
    with fault_timeout(idle_rig):
        with pytest.raises(RigTimeout, match="no status report .* for"):
            idle_rig.wait_idle(timeout_s=LONG_TIMEOUT_S)
        assert reply_timeout_s <= time.monotonic() - start < NO_HANG_S
        assert idle_rig.state is RigState.UNKNOWN
        with pytest.raises(RigPositionUnknown):
            idle_rig.move_to(rail_mm=0.0)  # refused: still no report to confirm anything
    grbl_emulator.end_stall()
    assert idle_rig.wait_idle(timeout_s=30)["rail_mm"] == 150.0  # motion went on meanwhile


def test_reset_by_itself_while_idle_loses_the_position(idle_rig, grbl_emulator, wait_for):
    idle_rig.move_to(rail_mm=120.0)
    idle_rig.wait_idle(timeout_s=30)
    grbl_emulator.reset_by_itself()
    wait_for(lambda: not idle_rig.position_known, what="reset noticed")
    with pytest.raises(RigAlarm, match="in alarm"):
        idle_rig.move_to(rail_mm=10.0)
    assert grbl_emulator.true_position()["X"] == pytest.approx(120.0)
    assert grbl_emulator.reported_position()["X"] == 0.0  # the counter restarted at power-up
    idle_rig.home()
    assert idle_rig.position()["rail_mm"] == 0.0
    assert grbl_emulator.true_position()["X"] == pytest.approx(0.0)


def test_reset_by_itself_without_homing_is_not_confirmed_by_a_report(
    make_grbl_emulator, make_rig, wait_for
):
    """Without homing GRBL comes back Idle: only the banner (and G54 in $G) says it was reset."""
    emulator = make_grbl_emulator(settings={20: 0, 22: 0}, start_position={"X": 0.0})
    rig = make_rig(emulator.port, limits={"rail_mm": (0.0, 400.0)})
    assert rig.connect() is RigState.UNKNOWN  # Idle, but nothing says where the rig is
    rig.set_position(rail_mm=0.0, turntable_deg=0.0)
    rig.move_to(rail_mm=50.0)
    rig.wait_idle(timeout_s=30)
    emulator.reset_by_itself()
    wait_for(lambda: not rig.position_known, what="reset noticed")
    assert rig.status().controller_state == "Idle"  # GRBL itself sees nothing wrong
    assert rig.state is RigState.UNKNOWN
    with pytest.raises(RigPositionUnknown, match="reset itself"):
        rig.move_to(rail_mm=10.0)
    assert emulator.true_position()["X"] == pytest.approx(50.0)
    assert emulator.reported_position()["X"] == 0.0  # what a report would wrongly confirm


def test_banner_on_connect_without_homing_loses_the_position(make_grbl_emulator, make_rig):
    emulator = make_grbl_emulator(settings={20: 0, 22: 0}, reset_on_open=True)
    rig = make_rig(emulator.port, limits={"rail_mm": (0.0, 400.0)})
    rig.connect()
    assert rig.status().controller_state == "Idle"
    assert rig.state is RigState.UNKNOWN
    with pytest.raises(RigPositionUnknown, match="reset when the port opened"):
        rig.move_to(rail_mm=10.0)


def test_reset_by_itself_mid_move_raises_at_once(idle_rig, grbl_emulator, fault_timeout, wait_for):
    idle_rig.move_to(rail_mm=450.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(grbl_emulator), what="the jog under way")
    grbl_emulator.reset_by_itself()
    start = time.monotonic()
    with fault_timeout(idle_rig, LONG_TIMEOUT_S), pytest.raises(RigAlarm, match="reset itself"):
        idle_rig.wait_idle(timeout_s=LONG_TIMEOUT_S)
    assert time.monotonic() - start < NO_HANG_S  # the banner told, not a timeout
    assert not idle_rig.position_known


def test_port_disappearing_mid_move_raises_disconnected(
    idle_rig, grbl_emulator, fault_timeout, wait_for
):
    idle_rig.move_to(rail_mm=450.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(grbl_emulator), what="the jog under way")
    grbl_emulator.disappear()
    start = time.monotonic()
    with fault_timeout(idle_rig, LONG_TIMEOUT_S):
        with pytest.raises(RigDisconnected, match="lost while"):
            idle_rig.wait_idle(timeout_s=LONG_TIMEOUT_S)
    assert time.monotonic() - start < NO_HANG_S  # the port told, not a timeout
    assert idle_rig.state is RigState.DISCONNECTED
    with pytest.raises(RigDisconnected):
        idle_rig.move_to(rail_mm=0.0)


def test_port_disappearing_mid_read_raises_disconnected(idle_rig, grbl_emulator, fault_timeout):
    grbl_emulator.disappear(after_bytes=40)  # in the middle of the '$$' print-out
    start = time.monotonic()
    with fault_timeout(idle_rig, LONG_TIMEOUT_S), pytest.raises(RigDisconnected):
        idle_rig.settings()
    assert time.monotonic() - start < NO_HANG_S


def test_port_disappearing_mid_homing_raises_disconnected(grbl_emulator, make_rig):
    grbl_emulator.settings.update({24: 3000.0, 25: 6000.0})  # slow homing
    rig = make_rig(grbl_emulator.port, timeout_s=LONG_TIMEOUT_S, homing_timeout_s=LONG_TIMEOUT_S)
    rig.connect()
    grbl_emulator.disappear(after_bytes=0)  # closes as the next byte goes out
    start = time.monotonic()
    with pytest.raises(RigDisconnected):
        rig.home()
    assert time.monotonic() - start < NO_HANG_S


def test_reconnect_resynchronises_and_keeps_a_counted_position(
    make_grbl_emulator, make_rig, tmp_path, wait_for
):
    emulator = make_grbl_emulator(link_path=str(tmp_path / "ttyGRBL"))
    rig = make_rig(emulator.port)
    rig.connect()
    rig.home()
    rig.move_to(rail_mm=100.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(emulator), what="the jog under way")
    emulator.disappear()  # the USB cable is pulled mid-move; the controller moves on
    with pytest.raises(RigDisconnected):
        rig.wait_idle(timeout_s=30)
    wait_for(lambda: emulator.machine_state == "Idle", timeout_s=30, what="the jog's end")
    assert os.path.realpath(emulator.reappear()) != ""
    assert rig.reconnect() is RigState.IDLE  # no reset on open: GRBL kept counting
    assert rig.position() == {"rail_mm": 100.0, "turntable_deg": 0.0}


def test_reconnect_to_a_controller_reset_by_the_open_requires_homing(
    make_grbl_emulator, make_rig, wait_for
):
    emulator = make_grbl_emulator(reset_on_open=True)
    rig = make_rig(emulator.port)
    rig.connect()  # the open resets the board: banner, alarm lock
    assert rig.version == "1.1h"
    assert not rig.position_known
    rig.home()
    rig.move_to(rail_mm=60.0)
    rig.wait_idle(timeout_s=30)
    rig.close()
    # The emulator sees an open only after it saw the close (a pty has no DTR line to pulse).
    wait_for(lambda: not emulator.host_connected, what="the port closed")
    assert rig.connect() is RigState.ALARM  # DTR reset again: position lost
    with pytest.raises(RigAlarm):
        rig.move_to(rail_mm=10.0)
    rig.home()
    assert rig.position()["rail_mm"] == 0.0


def test_connect_to_a_missing_port_names_it(tmp_path, make_rig):
    missing = str(tmp_path / "ttyNOPE")
    with pytest.raises(RigDisconnected, match="ttyNOPE"):
        make_rig(missing).connect()


def test_connect_to_a_silent_device_times_out(grbl_emulator, make_rig):
    grbl_emulator.stall()
    connect_timeout_s = 0.5
    rig = make_rig(grbl_emulator.port, connect_timeout_s=connect_timeout_s)
    start = time.monotonic()
    with pytest.raises(RigTimeout, match="no GRBL status report"):
        rig.connect()
    assert connect_timeout_s <= time.monotonic() - start < NO_HANG_S
    assert rig.state is RigState.DISCONNECTED
