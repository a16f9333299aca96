"""``omnipolar rig``: help with units and examples, the commands against an emulator (with and
without homing switches), errors raised to the caller and reported as the top-level CLI does,
Ctrl-C stopping a move, and ``emulate`` as a real process printing its port."""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import subprocess
import sys
import time

import pytest

from omnipolar.rig import RigAlarm
from omnipolar.rig.cli import main, register

LIMITS = "rail_mm=-50:400,turntable_deg=-360:360"  # a rig without homing has none in GRBL
CHILD_TIMEOUT_S = 30.0  # bound of every wait on a child process (its start-up included)
TIMEOUT_S = "5"  # the rig's reply timeout: generous, so that load never fakes a fault


def _default_sigint() -> None:
    """In the child: Ctrl-C as a terminal delivers it, even when the tests run in a background
    job (whose children inherit SIGINT ignored, and Python then never raises it)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _help(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0
    return capsys.readouterr().out


def test_help_explains_units_and_gives_examples(capsys):
    text = _help(capsys, ["--help"])
    for expected in (
        "mm",
        "degrees",
        "examples:",
        "omnipolar rig emulate grbl",
        "home",
        "zero",
        "--rail-mm 250 --turntable-deg 30",
        "OMNIPOLAR_RIG_PORT",
    ):
        assert expected in text


def test_move_options_follow_the_configured_axes(capsys):
    text = _help(capsys, ["move", "--help"])
    assert "--rail-mm MM" in text and "--turntable-deg DEG" in text and "in degrees" in text
    text = _help(capsys, ["--axes", "x=slider_mm,z=spin_deg", "move", "--help"])
    assert "--slider-mm MM" in text and "--spin-deg DEG" in text and "--rail-mm" not in text
    text = _help(capsys, ["--driver=pelco-d", "move", "--help"])
    assert "--pan-deg DEG" in text and "--tilt-deg DEG" in text


def test_register_adds_rig_to_a_top_level_parser():
    parser = argparse.ArgumentParser(prog="omnipolar")
    register(parser.add_subparsers(dest="command"), argv=["rig", "status"])
    args = parser.parse_args(["rig", "--port", "loop://", "status", "--json"])
    assert args.command == "rig" and args.rig_command == "status" and args.json
    assert args.run is args.func and callable(args.run)  # the top-level CLI calls args.run


def test_commands_against_an_emulator(capsys, grbl_emulator):
    port = ["--port", grbl_emulator.port, "--timeout-s", TIMEOUT_S]
    assert main(port + ["move", "--rail-mm", "10"]) == 2  # position unknown: refused
    err = capsys.readouterr().err
    assert err.startswith("omnipolar rig: error: move refused: the controller is in alarm")
    assert "home()" in err and "omnipolar rig zero" in err
    assert main(port + ["home"]) == 0
    assert "rail_mm=0.000 mm" in capsys.readouterr().out
    assert main(port + ["move", "--rail-mm", "250", "--turntable-deg", "30"]) == 0
    assert "rail_mm=250.000 mm, turntable_deg=30.000 degrees" in capsys.readouterr().out
    assert main(port + ["move", "--by", "--turntable-deg", "15"]) == 0
    assert main(port + ["status", "--json"]) == 0
    status = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert status["state"] == "idle"
    assert status["position"] == {"rail_mm": 250.0, "turntable_deg": 45.0}
    assert status["limits"]["rail_mm"] == [0.0, 500.0]
    assert status["position_statement"]["method"] == "home"
    assert main(port + ["move", "--rail-mm", "9999"]) == 2
    assert "outside the soft limits" in capsys.readouterr().err
    assert main(port + ["stop"]) == 0
    assert "state: idle" in capsys.readouterr().out
    assert main(port + ["status"]) == 0
    assert "position: rail_mm=250.000 mm" in capsys.readouterr().out


def test_pelco_commands_against_an_emulator(capsys, pelco_emulator):
    port = ["--driver", "pelco-d", "--port", pelco_emulator.port, "--timeout-s", TIMEOUT_S]
    assert main(port + ["move", "--pan-deg", "40", "--tilt-deg", "-5"]) == 0
    assert "pan_deg=40.000 degrees, tilt_deg=-5.000 degrees" in capsys.readouterr().out


def test_zero_states_the_position_of_a_rig_without_homing(capsys, make_grbl_emulator):
    emulator = make_grbl_emulator(settings={20: 0, 21: 0, 22: 0})  # no switches at all
    port = ["--port", emulator.port, "--timeout-s", TIMEOUT_S, "--limits", LIMITS]
    assert main(port + ["home"]) == 2
    assert "set_position() (omnipolar rig zero)" in capsys.readouterr().err
    assert main(port + ["zero", "--turntable-deg", "90"]) == 0  # rail at 0 by default
    assert "stated: rail_mm=0.000 mm, turntable_deg=90.000 degrees" in capsys.readouterr().out
    # A later command is another process: it finds the statement in the controller.
    assert main(port + ["move", "--rail-mm", "-20", "--turntable-deg", "45"]) == 0
    assert "at: rail_mm=-20.000 mm, turntable_deg=45.000 degrees" in capsys.readouterr().out
    assert main(port + ["status"]) == 0
    out = capsys.readouterr().out
    assert "position: rail_mm=-20.000 mm" in out
    assert "from:     set_position (values unknown; before this connection)" in out
    assert emulator.coordinate_system == "G55"


def test_usage_and_rig_errors_are_reported_with_status_2(capsys, monkeypatch, pelco_emulator):
    monkeypatch.delenv("OMNIPOLAR_RIG_PORT", raising=False)
    assert main(["status"]) == 2
    assert (
        capsys.readouterr().err
        == "omnipolar rig: error: give --port (or set $OMNIPOLAR_RIG_PORT)\n"
    )
    assert main(["--port", "/dev/ttyNOPE9", "status"]) == 2
    assert "omnipolar rig: error: could not open serial port" in capsys.readouterr().err
    assert main(["--driver", "pelco-d", "--port", pelco_emulator.port, "zero"]) == 2
    assert "Pelco-D head knows its absolute position" in capsys.readouterr().err


def test_run_raises_for_the_top_level_cli_to_report(grbl_emulator):
    """``omnipolar.app.cli.main`` reports what ``run`` raises; ``run`` prints no error itself."""
    parser = argparse.ArgumentParser(prog="omnipolar")
    argv = ["rig", "--port", grbl_emulator.port, "--timeout-s", TIMEOUT_S, "move", "--rail-mm", "1"]
    register(parser.add_subparsers(dest="command"), argv=argv)
    args = parser.parse_args(argv)
    with pytest.raises(RigAlarm, match="omnipolar rig zero"):  # found in alarm: homing enabled
        args.run(args)
    args = parser.parse_args(["rig", "--port", grbl_emulator.port, "move"])
    with pytest.raises(ValueError, match="move needs at least one of --rail-mm --turntable-deg"):
        args.run(args)


def test_ctrl_c_during_a_move_stops_the_rig(make_grbl_emulator):
    """The move's interrupt handler stops the rig, then the interrupt exits with 130."""
    emulator = make_grbl_emulator(settings={110: 3000.0})  # the rail at 50 mm/s
    port = ["--port", emulator.port, "--timeout-s", TIMEOUT_S]
    assert main(port + ["home"]) == 0
    process = subprocess.Popen(
        [sys.executable, "-m", "omnipolar.rig", *port, "move", "--rail-mm", "400"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    try:
        end = time.monotonic() + CHILD_TIMEOUT_S
        while emulator.machine_state != "Jog":
            assert process.poll() is None and time.monotonic() < end, "no jog started"
            time.sleep(0.01)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=CHILD_TIMEOUT_S)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=5)
    assert process.returncode == 130, err
    assert "interrupted: rig stopped" in err and "omnipolar rig: interrupted" in err
    assert emulator.machine_state == "Idle", (err, emulator.received_lines[-6:])
    assert 0.0 < emulator.reported_position()["X"] < 400.0  # stopped short, under control
    assert emulator.alarms_raised == []


def test_emulate_prints_its_port_and_stops_on_ctrl_c(capsys, tmp_path):
    # A link of our own: the pty's /dev/pts number may be reused by anyone once it is freed.
    link = tmp_path / "ttyGRBL"
    process = subprocess.Popen(
        [sys.executable, "-m", "omnipolar.rig", "emulate", "grbl", "--fast", "--link", str(link)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
        preexec_fn=_default_sigint,
    )
    try:
        ready, _, _ = select.select([process.stdout], [], [], CHILD_TIMEOUT_S)
        assert ready, f"the emulator printed no port within {CHILD_TIMEOUT_S} s"
        port = process.stdout.readline().strip()
        assert port == str(link) and os.path.realpath(port).startswith("/dev/pts/")
        assert main(["--port", port, "--timeout-s", TIMEOUT_S, "home"]) == 0
        assert "rail_mm=0.000 mm" in capsys.readouterr().out
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=CHILD_TIMEOUT_S) == 0
        assert not os.path.lexists(link)  # the emulator cleaned up
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=5)
