"""``omnipolar rig``: help with units and examples, the commands against an emulator, and
``emulate`` as a real process printing its port."""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import subprocess
import sys

import pytest

from omnipolar.rig.cli import main, register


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
    port = ["--port", grbl_emulator.port, "--timeout-s", "0.5"]
    assert main(port + ["move", "--rail-mm", "10"]) == 1  # position unknown: refused
    assert "home" in capsys.readouterr().err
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
    assert main(port + ["move", "--rail-mm", "9999"]) == 1
    assert "outside the soft limits" in capsys.readouterr().err
    assert main(port + ["stop"]) == 0
    assert "state: idle" in capsys.readouterr().out
    assert main(port + ["status"]) == 0
    assert "position: rail_mm=250.000 mm" in capsys.readouterr().out


def test_pelco_commands_against_an_emulator(capsys, pelco_emulator):
    port = ["--driver", "pelco-d", "--port", pelco_emulator.port, "--timeout-s", "0.5"]
    assert main(port + ["move", "--pan-deg", "40", "--tilt-deg", "-5"]) == 0
    assert "pan_deg=40.000 degrees, tilt_deg=-5.000 degrees" in capsys.readouterr().out


def test_usage_errors(capsys, monkeypatch):
    monkeypatch.delenv("OMNIPOLAR_RIG_PORT", raising=False)
    assert main(["status"]) == 2
    assert "--port" in capsys.readouterr().err
    assert main(["--port", "/dev/ttyNOPE9", "status"]) == 1
    assert "could not open serial port" in capsys.readouterr().err


def test_emulate_prints_its_port_and_stops_on_ctrl_c(capsys):
    process = subprocess.Popen(
        [sys.executable, "-m", "omnipolar.rig.cli", "emulate", "grbl", "--fast"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )
    try:
        ready, _, _ = select.select([process.stdout], [], [], 10.0)
        assert ready, "the emulator printed no port within 10 s"
        port = process.stdout.readline().strip()
        assert os.path.exists(port)
        assert main(["--port", port, "home"]) == 0
        assert "rail_mm=0.000 mm" in capsys.readouterr().out
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=5) == 0
        assert not os.path.exists(port)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(timeout=5)
