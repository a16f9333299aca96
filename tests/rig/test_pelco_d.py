"""PelcoDHead against the Pelco-D emulator on a pty: commands, verified replies, faults."""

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

SLACK_S = 0.4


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
    assert head.wait_idle(timeout_s=3) == {"pan_deg": 90.0, "tilt_deg": -10.0}
    assert head.state is RigState.IDLE
    commands = {f[3]: f[4] << 8 | f[5] for f in pelco_emulator.frames_received}
    assert commands[0x4B] == 9000 and commands[0x4D] == 35000  # -10 deg wraps to 350.00
    assert pelco_emulator.true_position() == pytest.approx({"pan_deg": 90.0, "tilt_deg": -10.0})


def test_move_by_and_pan_wraps_the_short_way(head, pelco_emulator):
    head.move_to(pan_deg=350.0)
    head.wait_idle(timeout_s=3)
    stop, samples = threading.Event(), []
    sampler = threading.Thread(target=_sample_pan, args=(pelco_emulator, stop, samples))
    sampler.start()
    try:
        assert head.move_by(pan_deg=30.0)["pan_deg"] == pytest.approx(20.0)
        assert head.wait_idle(timeout_s=3)["pan_deg"] == pytest.approx(20.0)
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
        assert head.wait_idle(timeout_s=3)["pan_deg"] == pytest.approx(290.0)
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
    assert time.monotonic() - start < 1.5
    speed_deg_s = 32 / 63 * pelco_emulator.max_speed_deg_s
    assert 0.5 * speed_deg_s * 0.2 < position["pan_deg"] - 10.0 < 2.0 * speed_deg_s * 0.2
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


def test_stop_during_a_move_leaves_the_head_steady(head, pelco_emulator):
    head.move_to(pan_deg=170.0)
    time.sleep(0.1)
    assert head.stop() is RigState.IDLE
    first = head.position()
    time.sleep(0.1)
    assert head.position() == first
    assert 10.0 < first["pan_deg"] < 170.0
    assert pelco_emulator.true_position()["pan_deg"] == pytest.approx(first["pan_deg"], abs=0.01)


def test_presets_set_go_and_clear(head, pelco_emulator):
    head.move_to(pan_deg=45.0, tilt_deg=20.0)
    head.wait_idle(timeout_s=3)
    head.set_preset(7)
    assert pelco_emulator.presets[7] == pytest.approx((45.0, 20.0))
    head.move_to(pan_deg=200.0, tilt_deg=-20.0)
    head.wait_idle(timeout_s=3)
    head.go_to_preset(7)
    assert head.wait_idle(timeout_s=3) == pytest.approx({"pan_deg": 45.0, "tilt_deg": 20.0})
    head.clear_preset(7)
    assert 7 not in pelco_emulator.presets
    with pytest.raises(RigPositionUnknown, match="preset 7"):
        head.go_to_preset(7)


def test_home_recalibrates_by_remote_reset(head, pelco_emulator):
    head.move_to(pan_deg=120.0, tilt_deg=30.0)
    head.wait_idle(timeout_s=3)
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


def test_every_reply_is_checked_even_with_noise(head, pelco_emulator):
    pelco_emulator.send_garbage()  # no sync byte in it: skipped, counted
    assert head.position() == {"pan_deg": 10.0, "tilt_deg": 0.0}
    assert head.noise_bytes == 6
    pelco_emulator.send_garbage(bytes((0xFF, 0x01, 0x00, 0x59, 0x00)))  # a false sync byte
    time.sleep(0.05)
    head.move_to(pan_deg=20.0)  # the stale bytes are discarded before the command goes out
    assert head.wait_idle(timeout_s=3)["pan_deg"] == pytest.approx(20.0)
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


def test_dropped_reply_times_out(head, pelco_emulator, reply_timeout_s):
    pelco_emulator.drop_next_reply()
    start = time.monotonic()
    with pytest.raises(RigTimeout, match="no 7-byte reply"):
        head.position()
    assert time.monotonic() - start < reply_timeout_s + SLACK_S
    assert head.state is RigState.UNKNOWN
    head.move_to(pan_deg=15.0)  # a query confirms the position before the move
    assert head.wait_idle(timeout_s=3)["pan_deg"] == pytest.approx(15.0)


def test_stall_times_out_then_recovers(head, pelco_emulator, reply_timeout_s):
    pelco_emulator.stall(1.2)
    start = time.monotonic()
    with pytest.raises(RigTimeout):
        head.move_to(pan_deg=50.0)
    assert time.monotonic() - start < 2 * reply_timeout_s + SLACK_S
    assert head.state is RigState.UNKNOWN
    with pytest.raises(RigPositionUnknown, match="move refused: position unknown"):
        head.move_to(pan_deg=60.0)  # the confirming query goes unanswered: nothing is sent
    time.sleep(1.2)
    # The command was in the head's input all along: it ran once the head woke up. A timed-out
    # command may have executed; the driver does not guess, it asks.
    assert head.position()["pan_deg"] == pytest.approx(50.0)
    assert head.state is RigState.IDLE


def test_reset_by_itself_mid_move_is_noticed_and_the_position_reconfirmed(head, pelco_emulator):
    head.move_to(pan_deg=300.0)
    time.sleep(0.05)
    pelco_emulator.reset_by_itself()
    with pytest.raises(RigTimeout):
        head.wait_idle(timeout_s=3)  # the head answers nothing while it recalibrates
    assert not head.position_known
    deadline = time.monotonic() + 3
    while pelco_emulator.calibrating and time.monotonic() < deadline:
        time.sleep(0.01)
    assert head.position() == {"pan_deg": 0.0, "tilt_deg": 0.0}


def test_alarm_in_a_reply_stops_the_head_and_locks_moves(head, pelco_emulator, wait_for):
    head.move_to(pan_deg=200.0)
    time.sleep(0.05)
    pelco_emulator.set_alarm(0x04)
    with pytest.raises(RigAlarm, match="alarm bits 0x04") as info:
        head.clear_preset(2)  # any reply may reveal the alarm; the head was moving
    assert info.value.code == 0x04
    wait_for(lambda: not pelco_emulator.moving, timeout_s=1.0, what="head at rest")
    assert pelco_emulator.true_position()["pan_deg"] < 190.0  # stopped short: the driver did it
    assert head.state is RigState.ALARM
    with pytest.raises(RigAlarm, match="acknowledge_alarm"):
        head.move_to(pan_deg=10.0)
    assert head.acknowledge_alarm() is RigState.IDLE
    assert pelco_emulator.alarms == 0
    head.move_to(pan_deg=10.0)
    assert head.wait_idle(timeout_s=3)["pan_deg"] == pytest.approx(10.0)


def test_port_disappearing_mid_move_raises_disconnected(head, pelco_emulator, reply_timeout_s):
    head.move_to(pan_deg=300.0)
    time.sleep(0.05)
    pelco_emulator.disappear()
    start = time.monotonic()
    with pytest.raises(RigDisconnected):
        head.wait_idle(timeout_s=3)
    assert time.monotonic() - start < reply_timeout_s
    assert head.state is RigState.DISCONNECTED


def test_port_disappearing_mid_read_raises_disconnected(head, pelco_emulator, reply_timeout_s):
    pelco_emulator.disappear(after_bytes=3)  # cut inside the 7-byte position reply
    start = time.monotonic()
    with pytest.raises(RigDisconnected):
        head.position()
    assert time.monotonic() - start < reply_timeout_s


def test_reconnect_after_reappearing(make_head, tmp_path):
    from omnipolar.rig.emulators import PelcoDEmulator

    emulator = PelcoDEmulator(max_speed_deg_s=360.0, link_path=str(tmp_path / "ttyPTZ")).start()
    try:
        head = make_head(emulator.port)
        head.connect()
        head.move_to(pan_deg=33.0)
        head.wait_idle(timeout_s=3)
        emulator.disappear()
        with pytest.raises(RigDisconnected):
            head.position()
        emulator.reappear()
        assert head.reconnect() is RigState.IDLE
        assert head.position()["pan_deg"] == pytest.approx(33.0)
    finally:
        emulator.close()


def test_silent_heads_are_driven_without_general_responses(make_head):
    from omnipolar.rig.emulators import PelcoDEmulator

    emulator = PelcoDEmulator(general_response=False, max_speed_deg_s=360.0).start()
    try:
        head = make_head(emulator.port, acknowledged=False)
        head.connect()
        head.move_to(tilt_deg=12.5)
        assert head.wait_idle(timeout_s=3)["tilt_deg"] == pytest.approx(12.5)
    finally:
        emulator.close()


def test_wrong_address_gets_no_reply(pelco_emulator, make_head):
    head = make_head(pelco_emulator.port)
    head.address = 2  # the emulated head is address 1 and ignores this
    with pytest.raises(RigTimeout):
        head.connect()
    assert head.state is RigState.DISCONNECTED
