"""GrblRig against the GRBL 1.1 emulator on a pty: every command, the states, the safety rules."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest

from omnipolar.rig import (
    GrblRig,
    RigAlarm,
    RigLimitError,
    RigPositionUnknown,
    RigProtocolError,
    RigState,
)

POSITION_TOLERANCE = 1e-3  # GRBL reports 3 decimals
SLOW_FEED_PER_MIN = 3000.0  # 50 mm/s: a move of hundreds of mm lasts seconds, so the test
#                             acts while it runs, whatever the load


def _moving(emulator, letter: str = "X", beyond: float = 1.0) -> Callable[[], bool]:
    """The event "the carriage has left its start by ``beyond``", for ``wait_for``."""
    start = emulator.reported_position()[letter]
    return lambda: abs(emulator.reported_position()[letter] - start) > beyond


def test_contract_example_connect_home_move_wait_position(grbl_emulator, make_rig):
    rig = make_rig(grbl_emulator.port)
    assert rig.state is RigState.DISCONNECTED
    assert rig.connect() is RigState.ALARM  # a GRBL with homing enabled powers up locked
    assert rig.home() == {"rail_mm": 0.0, "turntable_deg": 0.0}
    assert rig.state is RigState.IDLE
    start = time.monotonic()
    target = rig.move_to(rail_mm=250.0, turntable_deg=30.0, feed_per_min=2 * SLOW_FEED_PER_MIN)
    assert target == {"rail_mm": 250.0, "turntable_deg": 30.0}
    assert rig.state is RigState.MOVING  # the move lasts seconds
    assert rig.wait_idle(timeout_s=30) == {"rail_mm": 250.0, "turntable_deg": 30.0}
    # A move takes time: 250 mm at 100 mm/s at least 2.5 s (a lower bound: load only adds).
    assert time.monotonic() - start > 2.4
    assert rig.position() == {"rail_mm": 250.0, "turntable_deg": 30.0}
    truth = grbl_emulator.true_position()
    assert truth["X"] == pytest.approx(250.0) and truth["A"] == pytest.approx(30.0)
    assert rig.stop() is RigState.IDLE
    rig.close()
    assert rig.state is RigState.DISCONNECTED


def test_jog_line_is_machine_coordinates_in_mm_with_the_max_rate(idle_rig, grbl_emulator):
    idle_rig.move_to(rail_mm=12.5)
    idle_rig.wait_idle(timeout_s=30)
    assert grbl_emulator.received_lines[-1] == "$J=G21G90G53X12.500F60000"
    idle_rig.move_to(feed_per_min=1234, turntable_deg=5.0)
    assert grbl_emulator.received_lines[-1] == "$J=G21G90G53A5.000F1234"
    idle_rig.wait_idle(timeout_s=30)


def test_move_by_is_relative(idle_rig):
    idle_rig.move_to(rail_mm=100.0, turntable_deg=90.0)
    idle_rig.wait_idle(timeout_s=30)
    assert idle_rig.move_by(rail_mm=-25.0, turntable_deg=15.0) == {
        "rail_mm": 75.0,
        "turntable_deg": 105.0,
    }
    assert idle_rig.wait_idle(timeout_s=30) == {"rail_mm": 75.0, "turntable_deg": 105.0}


def test_status_is_polled_at_a_steady_rate_while_moving(idle_rig, grbl_emulator):
    """At most one poll per interval (load can only make polls later, never more), and some."""
    before = grbl_emulator.status_reports_sent
    start = time.monotonic()
    idle_rig.move_to(rail_mm=400.0)
    idle_rig.wait_idle(timeout_s=30)
    elapsed = time.monotonic() - start
    reports = grbl_emulator.status_reports_sent - before
    most = elapsed / idle_rig.status_interval_s + 3  # + the polls that start the waits
    assert 1 <= reports <= most, (reports, most)


def test_settings_build_info_and_parser_state(idle_rig, grbl_emulator):
    settings = idle_rig.settings()
    assert settings[110] == 60000.0 and settings[133] == 360.0 and settings[22] == 1
    idle_rig.set_setting(110, 30000)
    assert grbl_emulator.settings[110] == 30000.0
    assert idle_rig.settings()[110] == 30000.0
    version, options = idle_rig.build_info()
    assert version.startswith("1.1h") and options.startswith("VZ")
    assert idle_rig.parser_state().startswith("G0 G54 G17 G21 G90 G94")
    assert idle_rig.version == "1.1h"


def test_refused_line_raises_with_code_and_meaning(idle_rig):
    with pytest.raises(RigProtocolError, match="error:28") as info:
        idle_rig.link.command("G4")  # a dwell without its P word
    assert info.value.code == 28 and "missing" in str(info.value)
    with pytest.raises(RigProtocolError, match="error:3"):
        idle_rig.set_setting(99, 1)


def test_soft_limits_from_the_controller_are_refused_before_sending(idle_rig, grbl_emulator):
    assert idle_rig.limits == {"rail_mm": (0.0, 500.0), "turntable_deg": (0.0, 360.0)}
    lines_before = list(grbl_emulator.received_lines)
    for target in ({"rail_mm": 500.001}, {"rail_mm": -1.0}, {"turntable_deg": 361.0}):
        with pytest.raises(RigLimitError, match="outside the soft limits"):
            idle_rig.move_to(**target)
    with pytest.raises(RigLimitError, match=r"rail_mm=600 .* \[0, 500\] mm"):
        idle_rig.move_by(rail_mm=600.0)
    assert grbl_emulator.received_lines == lines_before  # nothing was sent
    assert idle_rig.state is RigState.IDLE


def test_user_limits_narrow_the_controller_limits(grbl_emulator, make_rig):
    rig = make_rig(grbl_emulator.port, limits={"rail_mm": (10.0, 400.0)})
    rig.connect()
    rig.home()
    assert rig.limits["rail_mm"] == (10.0, 400.0)
    with pytest.raises(RigLimitError):
        rig.move_to(rail_mm=450.0)
    with pytest.raises(ValueError, match="unknown axis"):
        make_rig(grbl_emulator.port, limits={"slider_mm": (0.0, 1.0)})


def test_no_known_limits_means_no_move(grbl_emulator, make_rig):
    grbl_emulator.settings[20] = 0  # soft limits disabled on the controller
    rig = make_rig(grbl_emulator.port)
    rig.connect()
    rig.home()
    with pytest.raises(RigLimitError, match="no soft limits known for 'rail_mm'"):
        rig.move_to(rail_mm=10.0)


def test_controller_side_travel_check_maps_to_limit_error(idle_rig, grbl_emulator):
    grbl_emulator.settings[130] = 100.0  # the driver's cached limits are now too wide
    with pytest.raises(RigLimitError, match="error:15"):
        idle_rig.move_to(rail_mm=200.0)
    assert idle_rig.position()["rail_mm"] == 0.0


def test_bad_targets_are_value_errors(idle_rig):
    with pytest.raises(ValueError, match="unknown axis 'pan_deg'"):
        idle_rig.move_to(pan_deg=1.0)
    with pytest.raises(ValueError, match="finite"):
        idle_rig.move_to(rail_mm=float("inf"))
    with pytest.raises(ValueError, match="at least one"):
        idle_rig.move_to()
    with pytest.raises(ValueError, match="must be an identifier ending"):
        GrblRig("loop://", axes={"x": "rail"})
    with pytest.raises(ValueError, match="axis letter"):
        GrblRig("loop://", axes={"q": "rail_mm"})


def test_move_refused_while_moving(idle_rig):
    idle_rig.move_to(rail_mm=450.0, feed_per_min=SLOW_FEED_PER_MIN)
    with pytest.raises(Exception, match="rig is moving"):
        idle_rig.move_to(rail_mm=10.0)
    idle_rig.stop()


def test_stop_cancels_a_jog_and_keeps_the_position(idle_rig, grbl_emulator, wait_for):
    idle_rig.move_to(rail_mm=480.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(grbl_emulator, beyond=10.0), what="the jog under way")
    assert idle_rig.stop() is RigState.IDLE
    position = idle_rig.position()
    assert 10.0 < position["rail_mm"] < 480.0
    assert grbl_emulator.true_position()["X"] == pytest.approx(position["rail_mm"], abs=1e-3)
    assert idle_rig.position_known
    idle_rig.move_to(rail_mm=0.0)  # and the rig takes further moves
    assert idle_rig.wait_idle(timeout_s=30)["rail_mm"] == 0.0


def test_jog_cancel_realtime_command(idle_rig, grbl_emulator, wait_for):
    idle_rig.move_to(rail_mm=480.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(grbl_emulator), what="the jog under way")
    idle_rig.jog_cancel()
    position = idle_rig.wait_idle(timeout_s=30)
    assert 0.0 < position["rail_mm"] < 480.0


def test_feed_hold_on_a_jog_cancels_it(idle_rig, grbl_emulator, wait_for):
    idle_rig.move_to(rail_mm=480.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(grbl_emulator), what="the jog under way")
    idle_rig.hold()
    assert idle_rig.wait_idle(timeout_s=30)["rail_mm"] < 480.0


def test_hold_and_resume_a_streamed_path(idle_rig, grbl_emulator, wait_for):
    path = [{"rail_mm": 40.0 * i, "turntable_deg": 8.0 * i} for i in range(1, 11)]
    idle_rig.move_through(path, feed_per_min=2 * SLOW_FEED_PER_MIN)  # 4 s
    idle_rig.hold()
    wait_for(lambda: grbl_emulator.machine_state == "Hold:0", what="Hold:0")
    assert idle_rig.status().state is RigState.HOLD
    held = grbl_emulator.reported_position()["X"]
    time.sleep(0.1)  # an observation window: load can only lengthen it
    assert grbl_emulator.reported_position()["X"] == held  # stopped while held
    assert held < 400.0
    idle_rig.resume()
    assert idle_rig.wait_idle(timeout_s=30) == {"rail_mm": 400.0, "turntable_deg": 80.0}


def test_stop_during_a_path_holds_then_flushes_keeping_the_position(idle_rig, grbl_emulator):
    path = [{"rail_mm": 40.0 * i} for i in range(1, 11)]
    idle_rig.move_through(path, feed_per_min=SLOW_FEED_PER_MIN)
    assert idle_rig.stop() is RigState.IDLE  # hold, wait for Hold:0, then a soft reset
    position = idle_rig.position()
    assert position["rail_mm"] < 400.0
    assert grbl_emulator.alarms_raised == []  # a reset from a completed hold is no alarm
    assert grbl_emulator.true_position()["X"] == pytest.approx(position["rail_mm"], abs=1e-3)
    time.sleep(0.1)  # an observation window: load can only lengthen it
    assert idle_rig.position() == position  # the flushed path does not go on


def test_reset_while_idle_keeps_a_known_position(idle_rig):
    idle_rig.move_to(rail_mm=42.0)
    idle_rig.wait_idle(timeout_s=30)
    assert idle_rig.reset() is RigState.IDLE
    assert idle_rig.position() == {"rail_mm": 42.0, "turntable_deg": 0.0}


def test_reset_during_motion_is_alarm_3_and_loses_the_position(idle_rig, grbl_emulator, wait_for):
    idle_rig.move_to(rail_mm=480.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(grbl_emulator), what="the jog under way")  # lost steps need a speed
    assert idle_rig.reset() is RigState.ALARM
    assert grbl_emulator.alarms_raised == [3]
    with pytest.raises(RigPositionUnknown, match="ALARM:3"):
        idle_rig.position()
    with pytest.raises(RigAlarm, match="in alarm"):
        idle_rig.move_to(rail_mm=10.0)
    # The abrupt halt lost steps: the truth and the counter differ until homing.
    assert grbl_emulator.true_position()["X"] != pytest.approx(
        grbl_emulator.reported_position()["X"], abs=1e-3
    )
    idle_rig.home()
    assert grbl_emulator.true_position()["X"] == pytest.approx(0.0)
    assert idle_rig.position()["rail_mm"] == 0.0


def test_soft_limit_alarm_2_keeps_the_position_and_unlocks_after_a_reset(idle_rig, grbl_emulator):
    idle_rig.move_to(rail_mm=40.0)
    idle_rig.wait_idle(timeout_s=30)
    with pytest.raises(RigAlarm, match="ALARM:2") as info:
        idle_rig.link.command("G0X900")  # raw G-code past the travel: GRBL's own check
    assert info.value.code == 2
    assert idle_rig.state is RigState.ALARM
    assert "Reset to continue" in idle_rig.link.messages
    with pytest.raises(RigAlarm, match="needs a soft reset"):
        idle_rig.settings()  # lines are refused: GRBL would not read them
    assert idle_rig.unlock() is RigState.IDLE  # reset first, then $X: the position was kept
    assert idle_rig.position() == {"rail_mm": 40.0, "turntable_deg": 0.0}
    assert grbl_emulator.true_position()["X"] == pytest.approx(40.0)


def test_unlock_without_homing_leaves_the_position_unknown(grbl_emulator, make_rig):
    rig = make_rig(grbl_emulator.port)
    rig.connect()
    assert rig.unlock() is RigState.UNKNOWN  # GRBL is Idle, but nothing vouches for 0,0
    assert "Caution: Unlocked" in rig.link.messages
    with pytest.raises(RigPositionUnknown, match="home"):
        rig.move_to(rail_mm=10.0)
    with pytest.raises(RigPositionUnknown):
        rig.position()
    status = rig.status()
    assert status.position is None and status.reported_position == {
        "rail_mm": 0.0,
        "turntable_deg": 0.0,
    }
    rig.home()
    assert rig.state is RigState.IDLE


def test_homing_failure_is_alarm_9(grbl_emulator, make_rig):
    grbl_emulator.break_limit_switch("A")
    rig = make_rig(grbl_emulator.port)
    rig.connect()
    with pytest.raises(RigAlarm, match="ALARM:9") as info:
        rig.home()
    assert info.value.code == 9
    assert not rig.position_known
    assert rig.state is not RigState.IDLE


def test_homing_disabled_is_reported(grbl_emulator, make_rig):
    grbl_emulator.settings.update({20: 0, 22: 0})
    grbl_emulator.reset_by_itself()  # boots unlocked with homing off
    rig = make_rig(grbl_emulator.port, limits={"rail_mm": (0, 10)})
    rig.connect()
    with pytest.raises(RigProtocolError, match=r"homing is disabled .*\$22=0"):
        rig.home()


def test_state_during_homing(grbl_emulator, make_rig, wait_for):
    grbl_emulator.settings.update({24: 3000.0, 25: 6000.0})  # slow homing: ~0.3 s
    rig = make_rig(grbl_emulator.port)
    rig.connect()
    homing = threading.Thread(target=rig.home)
    homing.start()
    wait_for(lambda: grbl_emulator.machine_state == "Home", what="homing")
    wait_for(lambda: rig.state is RigState.HOMING, what="HOMING state")
    homing.join(timeout=5)
    assert not homing.is_alive()
    assert rig.state is RigState.IDLE


def test_limit_switch_shows_in_pins_and_hard_limit_is_alarm_1(idle_rig, grbl_emulator, wait_for):
    idle_rig.move_to(rail_mm=480.0, feed_per_min=SLOW_FEED_PER_MIN)
    wait_for(_moving(grbl_emulator), what="the jog under way")
    grbl_emulator.press_limit_switch("X")
    with pytest.raises(RigAlarm, match="ALARM:1") as info:
        idle_rig.wait_idle(timeout_s=30)
    assert info.value.code == 1
    status = idle_rig.status()
    assert status.state is RigState.ALARM and "X" in status.pins and status.position is None
    assert "Reset to continue" in idle_rig.link.messages
    grbl_emulator.press_limit_switch("X", pressed=False)
    idle_rig.home()  # resets first (a critical alarm needs it), then homes
    assert idle_rig.state is RigState.IDLE and idle_rig.status().pins == frozenset()


def test_work_position_reports_are_converted_to_machine_position(idle_rig, grbl_emulator):
    idle_rig.move_to(rail_mm=100.0)
    idle_rig.wait_idle(timeout_s=30)
    grbl_emulator.settings[10] = 0  # report WPos (+ WCO) instead of MPos
    idle_rig.link.command("G92X0")  # work zero at the current point: WCO = 100
    idle_rig.move_to(rail_mm=150.0)  # jogs stay in machine coordinates (G53)
    assert idle_rig.wait_idle(timeout_s=30) == {"rail_mm": 150.0, "turntable_deg": 0.0}
    report = idle_rig.link.fresh_report()
    assert report.machine_position is None and report.work_position[0] == 50.0
    assert idle_rig.position()["rail_mm"] == 150.0
