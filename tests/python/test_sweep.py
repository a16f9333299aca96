"""`omnipolar sweep` on the simulated bench: every pose once, resumable after kill -9, a rig
fault stops it naming the pose, and the folder stays a recording replay:// reads."""

from __future__ import annotations

import json
import signal

import pytest
from sweep_helpers import (
    SIZE_PX,
    omnipolar,
    recorded,
    start_omnipolar,
    wait_for,
)

from omnipolar.app.sweep_plan import grid_plan, parse_range, read_pose_list

GRID = ["--rail", "0:100:50", "--turntable", "0:30:15"]  # 3 x 3 poses


def poses_of(folder):
    """Every recorded frame's (pose index, target, reported position), from the sidecars."""
    found = []
    for sidecar in recorded(folder):
        meta = json.loads(sidecar.read_text())
        assert sidecar.stem == f"frame_{meta['sweep_pose']:06d}"
        assert sidecar.with_suffix(".png").stat().st_size > 1000
        found.append(meta)
    return found


def test_a_sweep_records_each_pose_once_with_the_rig_position_and_the_time(tmp_path):
    out = tmp_path / "sweep"
    omnipolar("sweep", "--out", str(out), *GRID, "--repeat", "2", "--size", SIZE_PX, "--quiet")
    metas = poses_of(out)
    assert [m["sweep_pose"] for m in metas] == list(range(18))
    plan = grid_plan(parse_range("0:100:50", "r"), parse_range("0:30:15", "t"), repeat=2)
    for meta, pose in zip(metas, plan, strict=True):
        assert meta["sweep_pass"] == pose.pass_index
        assert (meta["grid_rail"], meta["grid_turntable"]) == pose.grid
        for axis, value in pose.target.items():
            assert meta[f"target_{axis}"] == value
            assert meta[f"rig_{axis}"] == pytest.approx(value, abs=1e-3)  # GRBL's 3 decimals
        assert meta["time_unix_s"] > 1.6e9 and meta["time_utc"].endswith("Z")
        assert meta["position_method"] == "home"  # what the reported position rests on
    times = [m["time_unix_s"] for m in metas]
    assert times == sorted(times)
    # Still the recording format: replay:// plays the frames back, 512 px Mono8.
    from omnipolar import capture

    with capture.open(f"replay://{out}") as replay:
        frame = replay.next_frame(timeout_ms=5000)
        assert (frame.width, frame.height) == (512, 512)
    description = json.loads((out / "recording.json").read_text())
    assert description["backend"] == "sim"
    # A second run of the same command finds everything recorded and records nothing.
    again = omnipolar("sweep", "--out", str(out), *GRID, "--repeat", "2", "--size", SIZE_PX)
    assert "18 recorded before, 0 now" in again.stdout
    assert len(recorded(out)) == 18


def test_a_sweep_killed_with_sigkill_continues_without_gap_or_duplicate(tmp_path):
    out = tmp_path / "sweep"
    args = ["sweep", "--out", str(out), *GRID, "--size", SIZE_PX, "--quiet"]
    first = start_omnipolar(*args)
    try:
        wait_for(lambda: len(recorded(out)) >= 2, "two recorded frames", process=first)
        first.send_signal(signal.SIGKILL)
    finally:
        first.kill()
        first.communicate()
    assert first.returncode == -signal.SIGKILL
    before = {m["sweep_pose"] for m in poses_of(out)}
    assert len(before) < 9, "the sweep finished before the kill: the test proved nothing"
    again = omnipolar(*args)
    assert f"{len(before)} recorded before, {9 - len(before)} now" in again.stderr
    metas = poses_of(out)
    assert sorted(m["sweep_pose"] for m in metas) == list(range(9))
    assert not list(out.glob("*.tmp"))


def test_a_rig_fault_stops_the_sweep_naming_the_pose_and_the_reason(tmp_path):
    from omnipolar.app.lab import _EMULATOR_SETTINGS
    from omnipolar.rig.emulators import GrblEmulator

    out = tmp_path / "sweep"
    with GrblEmulator("XYZA", settings={**_EMULATOR_SETTINGS, 21: 1}) as emulator:
        sweep = start_omnipolar(
            "sweep", "--out", str(out), *GRID, "--size", SIZE_PX, "--rig", emulator.port, "--quiet"
        )
        try:
            wait_for(lambda: len(recorded(out)) >= 2, "two recorded frames", process=sweep)
            emulator.press_limit_switch("X")  # a hard limit: ALARM:1, motion lost
            _, stderr = sweep.communicate(timeout=300)
        finally:
            sweep.kill()
    assert sweep.returncode == 2, stderr
    assert "omnipolar sweep: error: stopped at pose" in stderr
    assert "Alarm" in stderr or "ALARM" in stderr, stderr
    assert "run the same command again to continue" in stderr
    stopped_at = int(stderr.split("stopped at pose ")[1].split()[0])
    metas = poses_of(out)
    assert len(metas) >= 2 and all(m["sweep_pose"] < stopped_at for m in metas)
    assert len(metas) == stopped_at  # the poses before the fault, each whole


def test_another_sweep_in_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "sweep"
    omnipolar(
        "sweep",
        "--out",
        str(out),
        "--rail",
        "0:50:50",
        "--turntable",
        "0",
        "--quiet",
        "--size",
        SIZE_PX,
    )
    other = omnipolar("sweep", "--out", str(out), *GRID, "--size", SIZE_PX, check=False)
    assert other.returncode == 2
    assert "holds another sweep (its poses differ" in other.stderr


def test_plans_and_their_errors(tmp_path):
    assert parse_range("0:300:50", "--rail") == [0, 50, 100, 150, 200, 250, 300]
    assert parse_range("0:90:15", "--turntable")[-1] == 90
    assert parse_range("12.5", "--rail") == [12.5]
    for bad, why in (
        ("0:300", "START:STOP:STEP"),
        ("0:300:0", "STEP must be > 0"),
        ("300:0:50", "STOP must be >= START"),
        ("a:b:c", "START:STOP:STEP"),
    ):
        with pytest.raises(ValueError, match=why):
            parse_range(bad, "--rail")
    plan = grid_plan([0.0, 50.0], [0.0, 15.0, 30.0])
    # Boustrophedon: consecutive poses are one step of one axis apart.
    assert [p.grid for p in plan] == [(0, 0), (0, 1), (0, 2), (1, 2), (1, 1), (1, 0)]
    poses = tmp_path / "poses.csv"
    poses.write_text("# my poses\nrail_mm,turntable_deg\n0,0\n100,15\n")
    assert read_pose_list(poses) == [
        {"rail_mm": 0.0, "turntable_deg": 0.0},
        {"rail_mm": 100.0, "turntable_deg": 15.0},
    ]
    poses.write_text("rail_mm,turntable_deg\n0,zero\n")
    with pytest.raises(ValueError, match="row 2: expected 2 finite numbers"):
        read_pose_list(poses)
    run = omnipolar("sweep", "--out", str(tmp_path / "x"), "--rail", "0:100:50", check=False)
    assert run.returncode == 2 and "needs both --rail" in run.stderr
