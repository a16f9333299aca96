"""PelcoDHead against the Pelco-D emulator on a pty: commands, verified replies, faults.

Times are bounds, never speeds (see test_grbl_faults.py); a test that acts while the head
moves uses a slow head and waits for it to move."""

from __future__ import annotations

import threading
import time

import pytest

from omnipolar.rig import (
    RigAlarm,
    RigDisconnected,
    RigLimitError,
    RigPositionUnknown,
    RigProtocolError,
    RigState,
    RigTimeout,
)
from omnipolar.rig.emulators import PelcoDEmulator

NO_HANG_S = 10.0  # far beyond any timeout under test: the wait ended by itself
LONG_TIMEOUT_S = 30.0  # a timeout a fault seen at once must not wait for
SLOW_DEG_S = 30.0  # a slow head: a leg of 100+ degrees lasts seconds, whatever the load


@pytest.fixture
def slow_emulator():
    """A head at 30 deg/s starting at pan 10 deg, tilt 0."""
    emulator = PelcoDEmulator(
        max_speed_deg_s=SLOW_DEG_S, accel_deg_s2=360.0, calibration_s=0.05, start_pan_deg=10.0
    )
    emulator.start()
    yield emulator
    emulator.close()


@pytest.fixture
def slow_head(slow_emulator, make_head):
    head = make_head(slow_emulator.port, max_speed_deg_s=SLOW_DEG_S)
    head.connect()
    return head


def _travelled_down_deg(start_deg: float, pan_deg: float) -> float:
    """How far the head has turned from ``start_deg`` towards decreasing pan (through 0)."""
    return (start_deg - pan_deg) % 360.0


def _sample_pan(emulator, stop: threading.Event, samples: list[float]) -> None:
    while not stop.is_set():
        samples.append(emulator.true_position()["pan_deg"])
        time.sleep(0.002)


def test_connect_confirms_the_position_by_query(head, pelco_emulator):
    assert head.state is RigState.IDLE
    assert head.position() == {"pan_deg": 10.0, "tilt_deg": 0.0}
    queries = [f[3] for f in pelco_emulator.frames_received]
    assert 0x51 in queries and 0x53 in queries


def test_absolute_move_in_hundredths_of_a_degree(head, pelco_emulator):
    assert head.move_to(pan_deg=90.0, tilt_deg=-10.0) == {"pan_deg": 90.0, "tilt_deg": -10.0}
    assert head.state is RigState.MOVING
    assert head.wait_idle(timeout_s=30) == {"pan_deg": 90.0, "tilt_deg": -10.0}
    assert head.state is RigState.IDLE
    commands = {f[3]: f[4] << 8 | f[5] for f in pelco_emulator.frames_received}
    assert commands[0x4B] == 9000 and commands[0x4D] == 35000  # -10 deg wraps to 350.00
    assert pelco_emulator.true_position() == pytest.approx({"pan_deg": 90.0, "tilt_deg": -10.0})


def test_move_by_and_pan_wraps_the_short_way(head, pelco_emulator):
    head.move_to(pan_deg=350.0)
    head.wait_idle(timeout_s=30)
    stop, samples = threading.Event(), []
    sampler = threading.Thread(target=_sample_pan, args=(pelco_emulator, stop, samples))
    sampler.start()
    try:
        assert head.move_by(pan_deg=30.0)["pan_deg"] == pytest.approx(20.0)
        assert head.wait_idle(timeout_s=30)["pan_deg"] == pytest.approx(20.0)
    finally:
        stop.set()
        sampler.join()
    assert all(a >= 349.0 or a <= 21.0 for a in samples)  # through 0, not round by 180


def test_pan_limits_keep_moves_off_the_forbidden_arc(pelco_emulator, make_head):
    head = make_head(pelco_emulator.port, pan_limits_deg=(0.0, 300.0))
    head.connect()
    stop, samples = threading.Event(), []
    sampler = threading.Thread(target=_sample_pan, args=(pelco_emulator, stop, samples))
    sampler.start()
    try:
        head.move_to(pan_deg=290.0)  # the short way from 10 would cross 300..360
        assert head.wait_idle(timeout_s=30)["pan_deg"] == pytest.approx(290.0)
    finally:
        stop.set()
        sampler.join()
    assert max(samples) <= 290.0 + 1e-6 and min(samples) >= 10.0 - 1e-6
    with pytest.raises(RigLimitError, match=r"pan_deg=310 .* \[0, 300\]"):
        head.move_to(pan_deg=310.0)


def test_tilt_soft_limits_are_refused_before_sending(pelco_emulator, make_head):
    head = make_head(pelco_emulator.port, tilt_limits_deg=(-30.0, 45.0))
    head.connect()
    frames_before = len(pelco_emulator.frames_received)
    with pytest.raises(RigLimitError, match="tilt_deg=50"):
        head.move_to(tilt_deg=50.0)
    with pytest.raises(RigLimitError, match="tilt_deg=-31"):
        head.move_by(tilt_deg=-31.0)
    # Only position queries went out (to know where "by" starts), no motion command.
    assert {f[3] for f in pelco_emulator.frames_received[frames_before:]} <= {0x51, 0x53}
    with pytest.raises(ValueError, match=r"\[-90, 90\]"):
        make_head(pelco_emulator.port, tilt_limits_deg=(-100.0, 0.0))


def test_move_at_speed_is_bounded_and_stops(head, pelco_emulator):
    start = time.monotonic()
    position = head.move_at(pan_speed_level=32, duration_s=0.2)
    assert 0.2 <= time.monotonic() - start < NO_HANG_S
    speed_deg_s = 32 / 63 * pelco_emulator.max_speed_deg_s
    # At least the 0.2 s at speed (less the acceleration); how much more depends on the load.
    assert 0.5 * speed_deg_s * 0.2 < position["pan_deg"] - 10.0 < 180.0
    assert not pelco_emulator.moving
    assert head.state is RigState.IDLE
    frames = pelco_emulator.frames_received
    moves = [i for i, f in enumerate(frames) if f[3] == 0x02 and f[4] == 32]  # right at 32
    stops = [i for i, f in enumerate(frames) if f[2:6] == bytes(4)]
    assert moves and stops and stops[-1] > moves[-1]


def test_move_at_that_could_leave_the_tilt_limits_is_refused(head, pelco_emulator):
    frames_before = len(pelco_emulator.frames_received)
    with pytest.raises(RigLimitError, match="tilt_deg"):
        head.move_at(tilt_speed_level=63, duration_s=1.0)
    assert all(f[3] in (0x51, 0x53) for f in pelco_emulator.frames_received[frames_before:])


def test_stop_during_a_move_leaves_the_head_steady(slow_head, slow_emulator, wait_for):
    slow_head.move_to(pan_deg=170.0)
    wait_for(lambda: slow_emulator.true_position()["pan_deg"] > 11.0, what="the head turning")
    assert slow_head.stop() is RigState.IDLE
    first = slow_head.position()
    time.sleep(0.1)  # an observation window: load can only lengthen it
    assert slow_head.position() == first
    assert 10.0 < first["pan_deg"] < 170.0
    assert slow_emulator.true_position()["pan_deg"] == pytest.approx(first["pan_deg"], abs=0.01)


def test_presets_set_go_and_clear(head, pelco_emulator):
    head.move_to(pan_deg=45.0, tilt_deg=20.0)
    head.wait_idle(timeout_s=30)
    head.set_preset(7)
    assert pelco_emulator.presets[7] == pytest.approx((45.0, 20.0))
    head.move_to(pan_deg=200.0, tilt_deg=-20.0)
    head.wait_idle(timeout_s=30)
    head.go_to_preset(7)
    assert head.wait_idle(timeout_s=30) == pytest.approx({"pan_deg": 45.0, "tilt_deg": 20.0})
    head.clear_preset(7)
    assert 7 not in pelco_emulator.presets
    with pytest.raises(RigPositionUnknown, match="preset 7"):
        head.go_to_preset(7)


def test_home_recalibrates_by_remote_reset(head, pelco_emulator):
    head.move_to(pan_deg=120.0, tilt_deg=30.0)
    head.wait_idle(timeout_s=30)
    assert head.home() == {"pan_deg": 0.0, "tilt_deg": 0.0}
    assert head.state is RigState.IDLE
    assert any(f[3] == 0x0F for f in pelco_emulator.frames_received)


@pytest.mark.parametrize("operation", ["query", "command"])
def test_corrupt_checksum_of_a_reply_is_refused(head, pelco_emulator, operation):
    pelco_emulator.corrupt_next_checksum()
    with pytest.raises(RigProtocolError, match="checksum 0x.., expected 0x"):
        if operation == "query":
            head.position()
        else:
            head.set_preset(1)
    assert head.state is RigState.UNKNOWN
    assert head.position() == {"pan_deg": 10.0, "tilt_deg": 0.0}  # a good reply confirms
    assert head.state is RigState.IDLE


def test_every_reply_is_checked_even_with_noise(head, pelco_emulator, wait_for):
    pelco_emulator.send_garbage()  # no sync byte in it: skipped, counted
    assert head.position() == {"pan_deg": 10.0, "tilt_deg": 0.0}
    assert head.noise_bytes == 6
    pelco_emulator.send_garbage(bytes((0xFF, 0x01, 0x00, 0x59, 0x00)))  # a false sync byte
    wait_for(lambda: head.transport.in_waiting >= 5, what="the noise at the host")
    head.move_to(pan_deg=20.0)  # the stale bytes are discarded before the command goes out
    assert head.wait_idle(timeout_s=30)["pan_deg"] == pytest.approx(20.0)
    assert head.noise_bytes == 11


def test_noise_arriving_with_a_reply_cannot_pass_as_one(head, pelco_emulator):
    pelco_emulator.drop_next_reply()  # the head says nothing, then noise arrives "as reply"
    timer = threading.Timer(
        0.05, pelco_emulator.send_garbage, args=(bytes((0xFF, 0x01, 0x00, 0x59, 0x12, 0x34, 0x00)),)
    )
    timer.start()
    with pytest.raises(RigProtocolError, match="checksum"):
        head.position()
    timer.join()
    assert not head.position_known


def test_dropped_reply_times_out(head, pelco_emulator, reply_timeout_s, fault_timeout):
    pelco_emulator.drop_next_reply()
    start = time.monotonic()
    with fault_timeout(head), pytest.raises(RigTimeout, match="no 7-byte reply"):
        head.position()
    assert reply_timeout_s <= time.monotonic() - start < NO_HANG_S
    assert head.state is RigState.UNKNOWN
    head.move_to(pan_deg=15.0)  # a query confirms the position before the move
    assert head.wait_idle(timeout_s=30)["pan_deg"] == pytest.approx(15.0)


def test_stall_times_out_then_recovers(
    head, pelco_emulator, reply_timeout_s, fault_timeout, wait_for
):
    pelco_emulator.stall()
    start = time.monotonic()
    with fault_timeout(head):
        with pytest.raises(RigTimeout):
            head.move_to(pan_deg=50.0)
        assert reply_timeout_s <= time.monotonic() - start < NO_HANG_S
        assert head.state is RigState.UNKNOWN
        with pytest.raises(RigPositionUnknown, match="move refused: position unknown"):
            head.move_to(pan_deg=60.0)  # the confirming query goes unanswered: nothing is sent
    pelco_emulator.end_stall()

    # The command was in the head's input all along: it runs once the head wakes up. A
    # timed-out command may have executed; the driver does not guess, it asks.
    def at_50() -> bool:
        return abs(pelco_emulator.true_position()["pan_deg"] - 50.0) < 1e-6

    wait_for(at_50, what="the stale command carried out")
    assert head.position()["pan_deg"] == pytest.approx(50.0)
    assert head.state is RigState.IDLE


def test_reset_by_itself_mid_move_is_noticed_and_the_position_reconfirmed(
    make_head, fault_timeout, wait_for
):
    # A slow head that calibrates for seconds: the reset lands mid-move, and stays unanswered
    # for longer than the driver waits.
    emulator = PelcoDEmulator(max_speed_deg_s=SLOW_DEG_S, calibration_s=2.0, start_pan_deg=10.0)
    emulator.start()
    try:
        head = make_head(emulator.port, max_speed_deg_s=SLOW_DEG_S)
        head.connect()
        head.move_to(pan_deg=300.0)
        wait_for(
            lambda: _travelled_down_deg(10.0, emulator.true_position()["pan_deg"]) > 1.0,
            what="the head turning",
        )
        emulator.reset_by_itself()
        with fault_timeout(head), pytest.raises(RigTimeout):
            head.wait_idle(timeout_s=LONG_TIMEOUT_S)  # the head answers nothing meanwhile
        assert not head.position_known
        wait_for(lambda: not emulator.calibrating, what="calibration over")
        assert head.position() == {"pan_deg": 0.0, "tilt_deg": 0.0}
    finally:
        emulator.close()


def test_alarm_in_a_reply_stops_the_head_and_locks_moves(slow_head, slow_emulator, wait_for):
    # From 10 deg the short way to 200 deg is down through 0: a leg of 170 deg, ~6 s here.
    leg_deg = 170.0
    slow_head.move_to(pan_deg=200.0)
    wait_for(lambda: slow_emulator.moving, what="the head moving")
    slow_emulator.set_alarm(0x04)
    with pytest.raises(RigAlarm, match="alarm bits 0x04") as info:
        slow_head.clear_preset(2)  # any reply may reveal the alarm; the head was moving
    assert info.value.code == 0x04
    wait_for(lambda: not slow_emulator.moving, what="head at rest")
    # Stopped short of its target along its path: the driver stopped it, not the arrival.
    travelled = _travelled_down_deg(10.0, slow_emulator.true_position()["pan_deg"])
    assert travelled < leg_deg - 1.0, travelled
    assert slow_head.state is RigState.ALARM
    with pytest.raises(RigAlarm, match="acknowledge_alarm"):
        slow_head.move_to(pan_deg=10.0)
    assert slow_head.acknowledge_alarm() is RigState.IDLE
    assert slow_emulator.alarms == 0
    slow_head.move_to(pan_deg=10.0)
    arrived = slow_head.wait_idle(timeout_s=30)["pan_deg"]
    assert arrived == pytest.approx(10.0, abs=slow_head.tolerance_deg)  # what counts as there


def test_port_disappearing_mid_move_raises_disconnected(
    slow_head, slow_emulator, fault_timeout, wait_for
):
    slow_head.move_to(pan_deg=300.0)
    wait_for(lambda: slow_emulator.moving, what="the head moving")
    slow_emulator.disappear()
    start = time.monotonic()
    with fault_timeout(slow_head, LONG_TIMEOUT_S), pytest.raises(RigDisconnected):
        slow_head.wait_idle(timeout_s=LONG_TIMEOUT_S)
    assert time.monotonic() - start < NO_HANG_S  # the port told, not a timeout
    assert slow_head.state is RigState.DISCONNECTED


def test_port_disappearing_mid_read_raises_disconnected(head, pelco_emulator, fault_timeout):
    pelco_emulator.disappear(after_bytes=3)  # cut inside the 7-byte position reply
    start = time.monotonic()
    with fault_timeout(head, LONG_TIMEOUT_S), pytest.raises(RigDisconnected):
        head.position()
    assert time.monotonic() - start < NO_HANG_S


def test_reconnect_after_reappearing(make_head, tmp_path):
    emulator = PelcoDEmulator(max_speed_deg_s=360.0, link_path=str(tmp_path / "ttyPTZ")).start()
    try:
        head = make_head(emulator.port)
        head.connect()
        head.move_to(pan_deg=33.0)
        head.wait_idle(timeout_s=30)
        emulator.disappear()
        with pytest.raises(RigDisconnected):
            head.position()
        emulator.reappear()
        assert head.reconnect() is RigState.IDLE
        assert head.position()["pan_deg"] == pytest.approx(33.0)
    finally:
        emulator.close()


def test_wait_idle_returns_where_the_head_stops_not_where_it_came_within_tolerance(
    slow_emulator, make_head
):
    """With a wide tolerance the head is 'there' 5 deg early, at 30 deg/s; wait_idle still
    returns the position it rests at (an early return once answered 12.48 for 12.5)."""
    head = make_head(slow_emulator.port, max_speed_deg_s=SLOW_DEG_S, tolerance_deg=5.0)
    head.connect()
    head.move_to(pan_deg=40.0)
    assert head.wait_idle(timeout_s=LONG_TIMEOUT_S)["pan_deg"] == pytest.approx(40.0, abs=0.005)
    assert not slow_emulator.moving


def test_silent_heads_are_driven_without_general_responses(make_head):
    emulator = PelcoDEmulator(general_response=False, max_speed_deg_s=360.0).start()
    try:
        head = make_head(emulator.port, acknowledged=False)
        head.connect()
        head.move_to(tilt_deg=12.5)
        assert head.wait_idle(timeout_s=30)["tilt_deg"] == pytest.approx(12.5)
    finally:
        emulator.close()


def test_wrong_address_gets_no_reply(pelco_emulator, make_head, reply_timeout_s):
    head = make_head(pelco_emulator.port, timeout_s=reply_timeout_s)  # seen only by a timeout
    head.address = 2  # the emulated head is address 1 and ignores this
    with pytest.raises(RigTimeout):
        head.connect()
    assert head.state is RigState.DISCONNECTED
