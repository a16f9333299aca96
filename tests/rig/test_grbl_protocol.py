"""The GRBL protocol layer alone: bytes <-> typed GRBL replies, commands formatted."""

from __future__ import annotations

import pytest

from omnipolar.rig import RigProtocolError
from omnipolar.rig import grbl_protocol as p
from omnipolar.rig.grbl_codes import alarm_meaning, error_meaning, setting_meaning


def test_ok_error_and_alarm_carry_their_meanings():
    assert p.parse_grbl_line("ok") == p.Ok()
    error = p.parse_grbl_line("error:15")
    assert error == p.Error(15, error_meaning(15))
    assert "travel" in error.meaning
    alarm = p.parse_grbl_line("ALARM:1")
    assert alarm == p.Alarm(1, alarm_meaning(1))
    assert "hard limit" in alarm.meaning
    assert "unknown" in error_meaning(99) and "unknown" in alarm_meaning(99)


@pytest.mark.parametrize(
    "line, version",
    [
        ("Grbl 1.1h ['$' for help]", "1.1h"),
        ("Grbl 1.1f ['$' for help]", "1.1f"),
        ("GrblHAL 1.1f ['$' or '$HELP' for help]", "1.1f"),
    ],
)
def test_welcome_banner(line, version):
    assert p.parse_grbl_line(line) == p.Welcome(version)


def test_full_status_report():
    report = p.parse_grbl_line(
        "<Hold:0|MPos:250.000,-1.500,0.000,30.000|Bf:15,128|Ln:99|FS:500,8000|Ov:100,90,100|"
        "A:SF|Pn:XA|WCO:0.000,1.000,0.000,0.000>"
    )
    assert isinstance(report, p.StatusReport)
    assert (report.state, report.substate) == ("Hold", 0)
    assert report.machine_position == (250.0, -1.5, 0.0, 30.0)
    assert report.work_position is None
    assert report.work_offset == (0.0, 1.0, 0.0, 0.0)
    assert (report.feed_per_min, report.spindle_rpm) == (500.0, 8000.0)
    assert report.pins == frozenset("XA")
    assert (report.planner_blocks_free, report.rx_bytes_free) == (15, 128)
    assert report.line_number == 99
    assert report.overrides_percent == (100, 90, 100)


def test_status_report_with_work_position_and_plain_feed():
    report = p.parse_status_report("<Idle|WPos:1.000,2.000,3.000|F:0>")
    assert report.work_position == (1.0, 2.0, 3.0) and report.machine_position is None
    assert report.feed_per_min == 0.0 and report.spindle_rpm is None
    assert report.pins == frozenset()


@pytest.mark.parametrize(
    "line, expected",
    [
        ("<Idle|MPos:1.0#0,0.000,0.000|FS:0,0>", "expected a number"),
        ("<Idle|FS:0,0>", "exactly one of MPos: or WPos:"),
        ("<Idle|MPos:0,0,0|WPos:0,0,0>", "exactly one of MPos: or WPos:"),
        ("<Dancing|MPos:0,0,0>", "is not one of"),
        ("<Idle|MPos:0,0,0", "not enclosed"),
        ("<Idle|MPos0,0,0>", "has no ':'"),
        ("<Hold:x|MPos:0,0,0>", "expected an integer"),
    ],
)
def test_malformed_status_reports_are_refused_with_reason(line, expected):
    with pytest.raises(RigProtocolError, match=expected):
        p.parse_grbl_line(line)


def test_settings_messages_and_feedback():
    assert p.parse_grbl_line("$110=60000.000") == p.Setting(110, 60000.0)
    assert p.parse_grbl_line("$11=0.010") == p.Setting(11, 0.01)
    assert p.parse_grbl_line("[MSG:Reset to continue]") == p.Message("Reset to continue")
    assert p.parse_grbl_line("[MSG:'$H'|'$X' to unlock]") == p.Message("'$H'|'$X' to unlock")
    assert p.parse_grbl_line("[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]") == p.Feedback(
        "GC", "G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0"
    )
    assert p.parse_grbl_line("[VER:1.1h.20190830:]") == p.Feedback("VER", "1.1h.20190830:")
    assert p.parse_grbl_line("[OPT:VZ,15,128]") == p.Feedback("OPT", "VZ,15,128")
    assert p.parse_grbl_line("[HLP:$$ $# $G]").kind == "HLP"
    assert p.parse_grbl_line("[G54:0.000,0.000,0.000]") == p.Feedback("G54", "0.000,0.000,0.000")
    assert p.parse_grbl_line("[PRB:0.000,0.000,0.000:0]") == p.Feedback(
        "PRB", "0.000,0.000,0.000:0"
    )
    assert p.parse_grbl_line(">G54G20:ok") == p.StartupLine("G54G20", "ok")
    assert p.parse_grbl_line(">G54:error:7") == p.StartupLine("G54", "error:7")


@pytest.mark.parametrize("line", ["\ufffd#Gr\ufffdl<Id", "okay", "error:x", "ALARM:", "$x=1", "[]"])
def test_garbage_is_a_protocol_error_naming_the_line(line):
    with pytest.raises(RigProtocolError) as info:
        p.parse_grbl_line(line)
    assert repr(line) in str(info.value) or line in str(info.value)


def test_line_splitter_joins_chunks_and_drops_empty_lines():
    splitter = p.LineSplitter()
    assert splitter.feed(b"o") == []
    assert splitter.feed(b"k\r\n<Idle|MPos:0,0") == ["ok"]
    assert splitter.feed(b",0>\r\n\r\nerror:9\r") == ["<Idle|MPos:0,0,0>", "error:9"]
    assert splitter.feed(b"\nGrbl\xff") == []
    assert splitter.feed(b"\n") == ["Grbl\ufffd"]


def test_encode_line_refuses_realtime_characters_and_long_lines():
    assert p.encode_line("$J=G21G90G53X1.000F100") == b"$J=G21G90G53X1.000F100\n"
    for bad in ("G1 X1 ?", "G1!", "~", "G1\nG0", "G1 X\x18"):
        with pytest.raises(ValueError, match="ASCII without"):
            p.encode_line(bad)
    with pytest.raises(ValueError, match="at most 79"):
        p.encode_line("G1" + "X1" * 40)


def test_command_formatting():
    assert p.format_jog({"X": 250.0, "A": -0.0004}, 60000) == "$J=G21G90G53X250.000A0.000F60000"
    assert p.format_linear_move({"X": 1.5}, 300.4) == "G53G1X1.500F300"
    assert p.format_setting(20, 1) == "$20=1"
    assert p.format_setting(110, 2500.5) == "$110=2500.5"
    with pytest.raises(ValueError, match="finite"):
        p.format_jog({"X": float("nan")}, 100)
    with pytest.raises(ValueError, match="positive"):
        p.format_jog({"X": 1.0}, 0)


def test_setting_meanings_name_axis_and_unit():
    assert setting_meaning(110) == ("X-axis maximum rate", "unit/min")
    assert setting_meaning(133) == ("A-axis maximum travel", "unit")
    assert setting_meaning(22) == ("homing cycle enable", "bool")


# --- Pelco-D ---------------------------------------------------------------------------------
