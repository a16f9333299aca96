"""The emulated GRBL's work coordinates, power-up and report cadences against the GRBL 1.1h
firmware (gnea/grbl), through raw pyserial: every expected line below is what the firmware's
code prints for that input (gcode.c, system.c, protocol.c, report.c, main.c, config.h)."""

from __future__ import annotations

import pytest

NO_HOMING = {20: 0, 22: 0}  # GRBL refuses soft limits without homing (error:10)


@pytest.fixture
def idle_raw(make_grbl_emulator, make_raw):
    """A raw port on an emulated GRBL without homing: it powers up Idle (main.c)."""
    emulator = make_grbl_emulator(settings=NO_HOMING, reset_on_open=True)
    port = make_raw(emulator.port)
    port.lines_until("Grbl 1.1h")
    return emulator, port


def test_power_up_without_homing_is_idle_with_no_unlock_message(idle_raw):
    emulator, port = idle_raw
    # protocol_main_loop prints the alarm lock message only in alarm; $G is the next line.
    assert port.ask("$G") == ["[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]", "ok"]
    zeros = "0.000,0.000,0.000,0.000"
    assert port.status() == f"<Idle|MPos:{zeros}|FS:0,0|WCO:{zeros}>"  # first after a reset
    assert port.ask("$H", last="error") == ["error:5"]  # homing disabled ($22=0)
    assert port.ask("$20=1", last="error") == ["error:10"]


def test_parameters_print_every_stored_system_then_g92_tlo_and_probe(raw):
    zeros = "0.000,0.000,0.000,0.000"
    expected = [f"[{name}:{zeros}]" for name in ("G54", "G55", "G56", "G57", "G58", "G59")]
    expected += [f"[G28:{zeros}]", f"[G30:{zeros}]", f"[G92:{zeros}]", "[TLO:0.000]"]
    expected += [f"[PRB:{zeros}:0]", "ok"]
    assert raw.ask("$#") == expected  # allowed in Alarm (system.c: IDLE or ALARM)


def test_g10_l20_makes_the_current_position_read_the_given_values(idle_raw):
    emulator, port = idle_raw
    assert port.ask("$J=G21G90G53X100A30F60000") == ["ok"]
    port.wait_for_state("Idle")
    assert port.ask("G10L20P2X10A5") == ["ok"]  # G55 = MPos - G92 - value
    assert port.ask("$#")[1] == "[G55:90.000,0.000,0.000,25.000]"
    assert port.ask("$G")[0].startswith("[GC:G0 G54 ")  # storing does not select it
    assert port.ask("G55") == ["ok"]
    # A change of WCO resets the report counter: the next report carries the new WCO.
    assert port.status() == (
        "<Idle|MPos:100.000,0.000,0.000,30.000|FS:0,0|WCO:90.000,0.000,0.000,25.000>"
    )
    emulator.settings[10] = 0  # $10=0: WPos = MPos - WCO
    assert port.status().startswith("<Idle|WPos:10.000,0.000,0.000,5.000|")
    assert port.ask("$G")[0] == "[GC:G0 G55 G17 G21 G90 G94 M5 M9 T0 F0 S0]"
    # A jog without G53 is in the selected work coordinates.
    assert port.ask("$J=G21G90X20F60000") == ["ok"]
    assert port.wait_for_state("Idle").startswith("<Idle|WPos:20.000,0.000,0.000,5.000|")
    assert emulator.reported_position()["X"] == pytest.approx(110.0)


def test_a_reset_selects_g54_clears_g92_and_keeps_the_stored_systems(idle_raw):
    emulator, port = idle_raw
    port.ask("G10L20P2X-5")  # G55.X = 0 - (-5) = 5
    port.ask("G55")
    port.ask("G92X1")  # G92 = MPos - G55 - 1 = -6: WCO = 5 + (-6) = -1
    assert port.ask("$#")[-4] == "[G92:-6.000,0.000,0.000,0.000]"
    assert port.status().endswith("|WCO:-1.000,0.000,0.000,0.000>")
    port.send(b"\x18")
    assert port.lines_until("Grbl") == ["Grbl 1.1h ['$' for help]"]
    assert port.ask("$G")[0].startswith("[GC:G0 G54 ")  # gc_init
    parameters = port.ask("$#")
    assert parameters[1] == "[G55:5.000,0.000,0.000,0.000]"  # EEPROM
    assert parameters[-4] == "[G92:0.000,0.000,0.000,0.000]"
    assert port.status().endswith("|WCO:0.000,0.000,0.000,0.000>")  # counter zeroed too


def test_g10_and_g92_errors_in_the_firmware_order(idle_raw):
    _, port = idle_raw
    cases = {
        "G10L20P1": "error:26",  # no axis words
        "G10X1": "error:28",  # neither P nor L
        "G10P1X1": "error:20",  # L missing: L0 is not 2 or 20
        "G10L3P1X1": "error:20",
        "G10L2P1R1X1": "error:20",  # R is not supported with L2
        "G10L20P7X1": "error:29",  # P above the six systems
        "G10G0L20P1X1": "error:24",  # G10 and a motion both want the axis words
        "G10L20P1X1Y1X2": "error:25",
        "G92": "error:26",
        "G10L20P1X1G80": "error:31",  # G80 with axis words, even for G10
        "G10L20P1X1Q2": "error:20",  # an unsupported word
        "G4P1L2": "error:36",  # L unused outside G10
        "G55G54": "error:21",
    }
    for line, expected in cases.items():
        assert port.ask(line, last="error") == [expected], line
    assert port.ask("G10L20X7") == ["ok"]  # P missing with L given: P0, the active system
    assert port.ask("$#")[0] == "[G54:-7.000,0.000,0.000,0.000]"
    assert port.ask("G10L2P6X3A4") == ["ok"]  # L2 writes the values themselves
    assert port.ask("$#")[5] == "[G59:3.000,0.000,0.000,4.000]"


def test_g10_is_g_code_and_locked_out_in_alarm(raw):
    assert raw.status().startswith("<Alarm|")  # homing enabled: powers up locked
    assert raw.ask("G10L20P2X0", last="error") == ["error:9"]
    assert raw.ask("G92.1", last="error") == ["error:9"]
    assert raw.ask("$X") == ["[MSG:Caution: Unlocked]", "ok"]
    assert raw.ask("G10L20P2X0") == ["ok"]


def test_an_offset_change_waits_for_the_queued_motion(idle_raw):
    emulator, port = idle_raw
    port.send(b"G1X200F30000\nG10L20P1X0\n")
    assert port.lines_until("ok") == ["ok"]  # the move is queued
    # FORCE_BUFFER_SYNC_DURING_WCO_CHANGE: G10's 'ok' comes once the planner is empty.
    assert port.lines_until("ok") == ["ok"]
    assert emulator.machine_state == "Idle"
    assert emulator.reported_position()["X"] == pytest.approx(200.0)
    assert port.ask("$#")[0] == "[G54:200.000,0.000,0.000,0.000]"


def test_startup_lines_run_at_every_initialisation_unless_in_alarm(idle_raw, raw):
    emulator, port = idle_raw
    assert port.ask("$N0=G55") == ["ok"]
    assert port.ask("$N") == ["$N0=G55", "$N1=", "ok"]
    port.send(b"\x18")
    assert port.lines_until(">") == ["Grbl 1.1h ['$' for help]", ">G55:ok"]
    assert port.ask("$G")[0].startswith("[GC:G0 G55 ")
    assert raw.ask("$N0=G20", last="error") == ["error:8"]  # storing needs Idle, not Alarm


def test_wco_and_overrides_cadence_idle_and_busy(raw):
    """report.c: WCO when its counter is 0, then every 10th report idle / 30th busy; Ov the
    report after a WCO, then every 10th idle / 20th busy. Alarm is not busy; Hold is."""
    idle = [raw.status() for _ in range(22)]
    assert [i for i, r in enumerate(idle, 1) if "|WCO:" in r] == [1, 11, 21]
    assert [i for i, r in enumerate(idle, 1) if "|Ov:100,100,100" in r] == [2, 12, 22]
    raw.send(b"\x18")  # zeroes both counters
    raw.lines_until("[MSG:'$H'")
    raw.ask("$X")
    raw.send(b"!")  # a feed hold in Idle completes at once: Hold:0, a busy state
    busy = [raw.status() for _ in range(42)]
    assert all(r.startswith("<Hold:0|") for r in busy)
    assert [i for i, r in enumerate(busy, 1) if "|WCO:" in r] == [1, 31]
    assert [i for i, r in enumerate(busy, 1) if "|Ov:" in r] == [2, 22, 42]


def test_limits_checked_at_initialisation(raw, grbl_emulator):
    grbl_emulator.press_limit_switch("X")  # ignored in Alarm: no ALARM:1
    raw.send(b"\x18")
    assert raw.lines_until("[MSG:'$H'") == [
        "Grbl 1.1h ['$' for help]",
        "[MSG:Check Limits]",  # CHECK_LIMITS_AT_INIT with hard limits on
        "[MSG:'$H'|'$X' to unlock]",
    ]
    assert "|Pn:X" in raw.status()
