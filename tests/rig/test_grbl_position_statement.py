"""GrblRig on a rig without homing switches ($22=0): moves refused until the position is stated,
``set_position()`` and what it rests on, and every fault that loses the position locking moves
again until the next statement. Against the GRBL emulator on a pty, including one that resets
when its port opens (an Arduino's DTR) and a 3-axis build like gnea/grbl 1.1h's."""

from __future__ import annotations

import logging
import threading
import time

import pytest

from omnipolar.rig import GrblRig, RigAlarm, RigPositionUnknown, RigProtocolError, RigState

NO_HOMING = {20: 0, 21: 0, 22: 0}  # no switches: no homing, no hard or soft limits in GRBL
LIMITS = {"rail_mm": (-100.0, 400.0), "turntable_deg": (-360.0, 360.0)}
POSITION_TOLERANCE = 1e-3  # GRBL prints 3 decimals; MPos - WCO may differ by one in the last
SLOW_FEED_PER_MIN = 1500.0  # 25 mm/s: a move of hundreds of mm lasts seconds, so the test acts
#                             while it runs, whatever the load


@pytest.fixture
def turntable(make_grbl_emulator):
    """A controller without homing, its carriage at 37 mm / 12 deg, counting from 0."""
    return make_grbl_emulator(settings=NO_HOMING, start_position={"X": 37.0, "A": 12.0})


@pytest.fixture
def rig(turntable, make_rig) -> GrblRig:
    rig = make_rig(turntable.port, limits=LIMITS)
    rig.connect()
    return rig


def _refusal_names_both_remedies(info: pytest.ExceptionInfo) -> None:
    text = str(info.value)
    assert "set_position()" in text and "omnipolar rig zero" in text and "home()" in text, text


def test_moves_are_refused_until_the_position_is_stated(rig, turntable):
    assert rig.state is RigState.UNKNOWN  # GRBL is Idle at MPos 0, wherever the rig is
    with pytest.raises(RigPositionUnknown, match="no position statement") as info:
        rig.move_to(rail_mm=10.0)
    _refusal_names_both_remedies(info)
    with pytest.raises(RigPositionUnknown):
        rig.position()
    with pytest.raises(RigProtocolError, match=r"\$22=0.*set_position\(\)") as error:
        rig.home()
    assert error.value.code == 5
    assert rig.position_statement is None
    assert not any(line.startswith("$J=") for line in turntable.received_lines)


def test_set_position_makes_moves_and_positions_consistent_with_the_statement(
    rig, turntable, caplog
):
    caplog.set_level(logging.INFO, logger="omnipolar.rig")
    before = time.time()
    assert rig.set_position(rail_mm=100.0, turntable_deg=30.0) == {
        "rail_mm": 100.0,
        "turntable_deg": 30.0,
    }
    assert rig.state is RigState.IDLE and rig.position_known
    assert turntable.coordinate_system == "G55"
    assert turntable.received_lines[-4:] == ["G92.1", "G10L20P2X100.000A30.000G55", "$G", "$#"]
    statement = rig.position_statement
    assert statement.method == "set_position"
    assert statement.values == {"rail_mm": 100.0, "turntable_deg": 30.0}
    assert before <= statement.time_unix_s <= time.time()
    assert statement.offsets == {"rail_mm": -100.0, "turntable_deg": -30.0}  # MPos was 0
    assert statement.as_dict()["time_utc"].endswith("+00:00")
    assert "set_position(): rail_mm=100.000, turntable_deg=30.000" in caplog.text
    assert rig.status().extra["position_statement"]["values"] == statement.values

    assert rig.move_to(rail_mm=150.0, turntable_deg=-20.0)["rail_mm"] == 150.0
    assert rig.wait_idle(timeout_s=30) == {"rail_mm": 150.0, "turntable_deg": -20.0}
    truth = turntable.true_position()  # the carriage moved by what the statement implies
    assert truth["X"] == pytest.approx(37.0 + 50.0) and truth["A"] == pytest.approx(12.0 - 50.0)
    assert rig.move_by(rail_mm=-25.0)["rail_mm"] == 125.0
    assert rig.wait_idle(timeout_s=30)["rail_mm"] == 125.0
    assert rig.limits == LIMITS  # the rig's own coordinates: nothing from the controller


def test_statement_needs_every_axis_and_a_rig_at_rest(rig, turntable):
    with pytest.raises(ValueError, match=r"missing \['turntable_deg'\]"):
        rig.set_position(rail_mm=0.0)
    with pytest.raises(ValueError, match="unknown axis"):
        rig.set_position(rail_mm=0.0, turntable_deg=0.0, tilt_deg=0.0)
    rig.set_position(rail_mm=0.0, turntable_deg=0.0)
    rig.move_to(rail_mm=390.0, feed_per_min=SLOW_FEED_PER_MIN)
    with pytest.raises(Exception, match="refused: the controller is Jog"):
        rig.set_position(rail_mm=0.0, turntable_deg=0.0)
    rig.stop()


def test_soft_limits_are_checked_in_the_stated_coordinates(rig, turntable):
    rig.set_position(rail_mm=300.0, turntable_deg=0.0)
    lines = len(turntable.received_lines)
    with pytest.raises(Exception, match=r"rail_mm=401 is outside the soft limits \[-100, 400\]"):
        rig.move_to(rail_mm=401.0)
    assert len(turntable.received_lines) == lines  # nothing sent


def test_reset_during_motion_locks_moves_until_the_next_statement(rig, turntable):
    rig.set_position(rail_mm=0.0, turntable_deg=0.0)
    rig.move_to(rail_mm=390.0, feed_per_min=SLOW_FEED_PER_MIN)
    assert rig.reset() is RigState.ALARM  # ALARM:3: steps may be lost
    assert turntable.alarms_raised == [3]
    with pytest.raises(RigAlarm, match="ALARM:3") as info:
        rig.move_to(rail_mm=0.0)
    assert "set_position()" in str(info.value)
    with pytest.raises(RigPositionUnknown, match="ALARM:3"):
        rig.position()
    stated = rig.set_position(rail_mm=5.0, turntable_deg=0.0)  # unlocks ($X), then states
    assert stated == {"rail_mm": 5.0, "turntable_deg": 0.0}
    rig.move_to(rail_mm=15.0)
    assert rig.wait_idle(timeout_s=30)["rail_mm"] == pytest.approx(15.0, abs=POSITION_TOLERANCE)


def test_hard_limit_locks_moves_until_the_next_statement(make_grbl_emulator, make_rig):
    emulator = make_grbl_emulator(settings={20: 0, 21: 1, 22: 0})  # end switches, no homing
    rig = make_rig(emulator.port, limits=LIMITS)
    rig.connect()
    rig.set_position(rail_mm=0.0, turntable_deg=0.0)
    rig.move_to(rail_mm=390.0, feed_per_min=SLOW_FEED_PER_MIN)
    emulator.press_limit_switch("X")
    with pytest.raises(RigAlarm, match="ALARM:1"):
        rig.wait_idle(timeout_s=30)
    with pytest.raises(RigAlarm, match="ALARM:1"):
        rig.move_to(rail_mm=0.0)
    emulator.press_limit_switch("X", pressed=False)
    rig.set_position(rail_mm=0.0, turntable_deg=0.0)  # reset (critical), $X, statement
    assert rig.state is RigState.IDLE
    rig.move_to(rail_mm=10.0)
    assert rig.wait_idle(timeout_s=30)["rail_mm"] == pytest.approx(10.0, abs=POSITION_TOLERANCE)


def test_a_controller_that_resets_by_itself_locks_moves(rig, turntable, wait_for):
    rig.set_position(rail_mm=50.0, turntable_deg=0.0)
    turntable.reset_by_itself()
    wait_for(lambda: not rig.position_known, what="reset noticed")
    with pytest.raises(RigPositionUnknown, match="reset itself") as info:
        rig.move_to(rail_mm=60.0)
    _refusal_names_both_remedies(info)
    assert turntable.coordinate_system == "G54"  # and the reset took G55 with it


def test_the_drivers_own_reset_of_a_stopped_rig_keeps_the_statement(rig, turntable, wait_for):
    rig.set_position(rail_mm=20.0, turntable_deg=5.0)
    assert rig.reset() is RigState.IDLE  # 0x18 from Idle keeps MPos; the driver reselects G55
    assert turntable.alarms_raised == []
    assert turntable.coordinate_system == "G55"
    assert rig.position() == {"rail_mm": 20.0, "turntable_deg": 5.0}
    path = [{"rail_mm": 20.0 + 10.0 * i} for i in range(1, 20)]
    rig.move_through(path, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(lambda: turntable.reported_position()["X"] > 1.0, what="the path under way")
    assert rig.stop() is RigState.IDLE  # hold, Hold:0, then a reset: still stated
    position = rig.position()
    assert 20.0 < position["rail_mm"] < 210.0
    assert turntable.true_position()["X"] == pytest.approx(
        37.0 + position["rail_mm"] - 20.0, abs=POSITION_TOLERANCE
    )


def test_offsets_changed_behind_the_driver_lock_moves(rig, turntable, wait_for):
    rig.set_position(rail_mm=50.0, turntable_deg=0.0)  # G55 WCO X = -50, G54's is 0
    rig.link.command("G54")  # e.g. another sender, or a program's M2
    rig.status()  # the next report carries the changed WCO
    wait_for(lambda: not rig.position_known, what="changed WCO noticed")
    with pytest.raises(RigPositionUnknown, match="work offset changed behind the driver"):
        rig.move_to(rail_mm=10.0)


def test_a_later_connection_finds_the_statement_in_effect(
    rig, turntable, make_rig, caplog, wait_for
):
    caplog.set_level(logging.INFO, logger="omnipolar.rig")
    rig.set_position(rail_mm=100.0, turntable_deg=10.0)
    rig.move_to(rail_mm=120.0)
    rig.wait_idle(timeout_s=30)
    rig.close()
    later = make_rig(turntable.port, limits=LIMITS)  # another process: the CLI, the service
    assert later.connect() is RigState.IDLE  # no reset on open: G55 still selected
    assert later.position() == {"rail_mm": 120.0, "turntable_deg": 10.0}
    statement = later.position_statement
    assert statement.method == "set_position" and statement.values is None
    assert statement.offsets == {"rail_mm": -100.0, "turntable_deg": -10.0}
    assert "found on connecting: G55 in effect" in caplog.text
    later.close()
    turntable.reset_by_itself()  # a power cycle while nobody listens: MPos 0, G54
    wait_for(lambda: not turntable.booting, what="the emulator booted")  # its banner unheard
    last = make_rig(turntable.port, limits=LIMITS)
    assert last.connect() is RigState.UNKNOWN
    with pytest.raises(RigPositionUnknown, match="no position statement"):
        last.move_to(rail_mm=10.0)


def test_reconnecting_rechecks_the_statement_against_the_controller(rig, turntable, make_raw):
    rig.set_position(rail_mm=0.0, turntable_deg=0.0)
    assert rig.reconnect() is RigState.IDLE  # same offsets, G55 in effect: still stated
    rig.close()
    other = make_raw(turntable.port)  # another sender rewrites G55 meanwhile ...
    assert other.ask("G10L2P2X7")[-1] == "ok"  # (after a report the rig had asked for)
    other.close()
    assert rig.connect() is RigState.UNKNOWN  # ... and the next connection sees it
    with pytest.raises(RigPositionUnknown, match="G55 offsets changed since the position"):
        rig.move_to(rail_mm=1.0)


def test_a_startup_block_selecting_g55_voids_the_proof(rig, turntable, make_rig):
    rig.set_position(rail_mm=0.0, turntable_deg=0.0)
    rig.link.command("$N0=G55")  # would re-select G55 at every power-up
    rig.close()
    later = make_rig(turntable.port, limits=LIMITS)
    assert later.connect() is RigState.UNKNOWN
    with pytest.raises(RigPositionUnknown, match="startup block selects"):
        later.position()


def test_a_controller_that_resets_when_its_port_opens(make_grbl_emulator, make_rig, wait_for):
    """An Arduino's DTR reset: the banner comes ~0.3 s after the open, input before it is lost."""
    emulator = make_grbl_emulator(settings=NO_HOMING, reset_on_open=True, boot_s=0.3)
    rig = make_rig(emulator.port, limits=LIMITS)
    assert rig.connect() is RigState.UNKNOWN
    assert rig.version == "1.1h"  # the banner was seen
    with pytest.raises(RigPositionUnknown, match="reset when the port opened") as info:
        rig.move_to(rail_mm=10.0)
    _refusal_names_both_remedies(info)
    rig.set_position(rail_mm=0.0, turntable_deg=0.0)
    rig.move_to(rail_mm=60.0)
    assert rig.wait_idle(timeout_s=30)["rail_mm"] == 60.0
    rig.close()
    # The emulator sees an open only after it saw the close (a pty has no DTR line to pulse).
    wait_for(lambda: not emulator.host_connected, what="the port closed")
    assert rig.connect() is RigState.UNKNOWN  # the open reset it again: MPos 0, G54
    with pytest.raises(RigPositionUnknown, match="reset when the port opened"):
        rig.move_to(rail_mm=10.0)
    assert rig.set_position(rail_mm=60.0, turntable_deg=0.0)["rail_mm"] == 60.0
    assert emulator.true_position()["X"] == pytest.approx(10.0 + 60.0)  # it never moved


def test_home_after_a_statement_returns_to_machine_coordinates(make_grbl_emulator, make_rig):
    emulator = make_grbl_emulator()  # homing switches
    rig = make_rig(emulator.port)
    rig.connect()
    rig.set_position(rail_mm=200.0, turntable_deg=0.0)  # an override on a rig with switches
    assert rig.limits["rail_mm"] == (200.0, 700.0)  # the machine travel, shifted
    rig.move_to(rail_mm=250.0)
    rig.wait_idle(timeout_s=30)
    assert rig.home() == {"rail_mm": 0.0, "turntable_deg": 0.0}
    assert emulator.coordinate_system == "G54"
    assert rig.position_statement.method == "home"
    assert rig.position_statement.values == {"rail_mm": 0.0, "turntable_deg": 0.0}
    assert rig.limits["rail_mm"] == (0.0, 500.0)


def test_a_three_axis_build_like_gnea_grbl(make_grbl_emulator, make_rig):
    """gnea/grbl 1.1h has X, Y, Z only: the turntable on Y."""
    emulator = make_grbl_emulator(axes="XYZ", settings=NO_HOMING)
    rig = make_rig(emulator.port, limits=LIMITS, axes={"x": "rail_mm", "y": "turntable_deg"})
    rig.connect()
    rig.set_position(rail_mm=0.0, turntable_deg=90.0)
    assert emulator.received_lines[-3] == "G10L20P2X0.000Y90.000G55"
    rig.move_to(turntable_deg=45.0)
    assert rig.wait_idle(timeout_s=30) == {"rail_mm": 0.0, "turntable_deg": 45.0}


def test_position_statement_while_another_thread_polls_status(rig):
    """The statement's commands share the link with status queries (the service's live view)."""
    stop = threading.Event()

    def poll():
        while not stop.is_set():
            rig.status()

    poller = threading.Thread(target=poll)
    poller.start()
    try:
        for value in (0.0, 10.0, 20.0):
            assert rig.set_position(rail_mm=value, turntable_deg=0.0)["rail_mm"] == value
    finally:
        stop.set()
        poller.join(timeout=10)
