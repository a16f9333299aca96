"""The emulators against the protocol documentation, through raw pyserial (no driver): so that
the drivers' peers are themselves checked, not just agreed with."""

from __future__ import annotations

import time

import pytest
import serial

from omnipolar.rig.emulators import GrblEmulator, PelcoDEmulator


def test_banner_after_boot_on_open_and_input_lost_while_booting(make_raw):
    emulator = GrblEmulator(reset_on_open=True, boot_s=0.2).start()
    try:
        port = make_raw(emulator.port)
        port.send(b"?")  # the bootloader hears nothing
        lines = port.lines_until("[MSG:")
        assert lines == ["Grbl 1.1h ['$' for help]", "[MSG:'$H'|'$X' to unlock]"]
        assert port.status().startswith("<Alarm|MPos:0.000,0.000,0.000,0.000|")
        port.close()
    finally:
        emulator.close()


def test_status_report_fields(raw, grbl_emulator):
    first = raw.status()
    assert first == "<Alarm|MPos:0.000,0.000,0.000,0.000|FS:0,0|WCO:0.000,0.000,0.000,0.000>"
    assert "WCO" not in raw.status()  # WCO only every so many reports
    grbl_emulator.settings[10] = 3  # MPos and the buffer state
    assert "|Bf:15,128" in raw.status()
    grbl_emulator.press_limit_switch("Y")
    assert "|Pn:Y" in raw.status()


def test_alarm_lock_unlock_and_error_codes(raw):
    assert raw.ask("G0X1", last="error") == ["error:9"]  # G-code locked in alarm
    assert raw.ask("$X") == ["[MSG:Caution: Unlocked]", "ok"]
    assert raw.ask("") == ["ok"]  # an empty line is acknowledged, for syncing
    cases = {
        "Q1": "error:20",
        "G1X": "error:2",
        "1": "error:1",
        "$Q": "error:3",
        "G1X1": "error:22",
        "G0X1X2": "error:25",
        "G0G1X1": "error:24",  # two axis commands (gcode.c checks this before the groups)
        "G90G91X1": "error:21",
        "G1" + "X1" * 40: "error:11",
        "$J=X1": "error:22",
        "$J=G54X1F9": "error:16",  # only G20/21, G90/91 and G53 in a jog
        "$J=M3X1F9": "error:16",
        "$J=T1X1F9": "error:36",  # a jog uses F, N and the axis words only
        "G4": "error:28",
        "$20=1.5x": "error:2",
        "$110=-5": "error:4",
    }
    for line, expected in cases.items():
        assert raw.ask(line, last="error") == [expected], line


def test_help_parameters_startup_lines(raw):
    assert raw.ask("$")[0].startswith("[HLP:$$ $# $G $I $N")
    parameters = raw.ask("$#")
    assert parameters[0] == "[G54:0.000,0.000,0.000,0.000]" and parameters[-2].startswith("[PRB:")
    assert raw.ask("$N") == ["$N0=", "$N1=", "ok"]


def test_jog_soft_limit_and_state_rules(raw, grbl_emulator):
    raw.ask("$H")
    assert raw.ask("$J=G53X600F6000", last="error") == ["error:15"]
    assert raw.ask("$J=G53X300F3000") == ["ok"]  # 50 mm/s: jogging for seconds
    assert raw.status().startswith("<Jog|")
    assert raw.ask("G1X1F100", last="error") == ["error:9"]  # no G-code during a jog
    assert raw.ask("$H", last="error") == ["error:8"]  # not idle
    raw.send(b"\x85")  # jog cancel
    assert raw.wait_for_state("Idle").startswith("<Idle|MPos:")
    assert 0.0 < grbl_emulator.reported_position()["X"] < 300.0


def test_gcode_soft_limit_is_a_critical_alarm_2(raw, grbl_emulator, wait_for):
    raw.ask("$H")
    raw.send(b"G0X900\n")
    assert raw.lines_until("[MSG:") == ["ALARM:2", "[MSG:Reset to continue]"]
    raw.send(b"$X\n")  # ignored until a reset: it stays in the RX buffer
    wait_for(lambda: grbl_emulator.rx == bytearray(b"$X\n"), what="$X received")
    assert raw.status().startswith("<Alarm|")
    raw.send(b"\x18")
    assert raw.lines_until("[MSG:")[-2:] == [
        "Grbl 1.1h ['$' for help]",
        "[MSG:'$H'|'$X' to unlock]",
    ]
    assert grbl_emulator.reported_position()["X"] == 0.0  # stopped under control, kept


def test_dwell_takes_its_time_and_g92_shows_as_work_position(raw, grbl_emulator):
    raw.ask("$X")
    start = time.monotonic()
    raw.ask("G4P0.2")
    assert time.monotonic() - start >= 0.2  # 'ok' once the dwell is over (load only adds)
    raw.ask("G92X-5")
    grbl_emulator.settings[10] = 0
    assert raw.status().startswith("<Idle|WPos:-5.000,0.000,0.000,0.000|")


def test_feed_hold_in_idle_and_resume(raw):
    raw.ask("$X")
    raw.send(b"!")
    assert raw.status().startswith("<Hold:0|")
    raw.send(b"~")
    assert raw.status().startswith("<Idle|")


def test_hard_limit_when_driving_past_the_switch(raw, grbl_emulator):
    grbl_emulator.settings[20] = 0  # soft limits off: only the switch protects the machine
    raw.ask("$H")
    raw.send(b"G0X-5\n")
    assert raw.lines_until("[MSG:")[-2:] == ["ALARM:1", "[MSG:Reset to continue]"]
    assert grbl_emulator.true_position()["X"] <= -1.0  # at (or past) the switch at -pulloff


def test_homing_runs_the_switch_cycle_and_sets_the_origin(raw, grbl_emulator):
    grbl_emulator.settings.update({24: 600.0, 25: 3000.0, 27: 2.0})  # visible durations
    start = time.monotonic()
    assert raw.ask("$H", last="ok") == ["ok"]
    elapsed = time.monotonic() - start
    # search 22 mm at 50 mm/s, then pull-off / locate / pull-off 3 x 2 mm at 10 mm/s: 'ok' no
    # sooner (load only adds)
    assert elapsed >= 0.99 * (22.0 / 50.0 + 0.6)  # (0.99: float round-off only)
    assert grbl_emulator.true_position() == pytest.approx({"X": 0.0, "Y": 0.0, "Z": 0.0, "A": 0.0})


def test_pelco_emulator_ignores_bad_checksums_and_other_addresses():
    emulator = PelcoDEmulator(start_pan_deg=12.34).start()
    port = serial.Serial(emulator.port, 9600, timeout=0.1)
    try:
        query = bytes((0xFF, 0x01, 0x00, 0x51, 0x00, 0x00, 0x52))
        port.write(query[:6] + b"\x53")  # bad checksum
        port.write(bytes((0xFF, 0x02, 0x00, 0x51, 0x00, 0x00, 0x53)))  # address 2
        assert port.read(7) == b""
        port.write(query)
        assert port.read(7) == bytes((0xFF, 0x01, 0x00, 0x59, 0x04, 0xD2, 0x30))  # 1234
        stop = bytes((0xFF, 0x01, 0x00, 0x00, 0x00, 0x00, 0x01))
        emulator.set_alarm(0x10)
        port.write(stop)
        assert port.read(4) == bytes((0xFF, 0x01, 0x10, 0x11))  # checksum + alarm byte
        assert emulator.bad_frames == 1
    finally:
        port.close()
        emulator.close()
