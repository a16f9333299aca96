"""Shared by the sweep, batch and rig-model tests: run the CLI, wait for files, rig models."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

# A sweep of the sim at 512 px renders and records a pose in well under a second on an idle
# machine; the bounds below are for a machine whose cores are all busy.
COMMAND_TIMEOUT_S = 600
WAIT_TIMEOUT_S = 300
SIZE_PX = "512"

# The bench the software believes in is lab.DEFAULT_RIG_MODEL (60 mm off the axis). This one
# disagrees with it: 73 mm off the axis, the rail tilted 1 deg up, the camera rolled 2 deg
# about its x axis (the rail's direction).
TILT_DEG, ROLL_DEG, OFFSET_MM = 1.0, 2.0, 73.0


def misplaced_rig_toml() -> str:
    import math

    tilt, roll = math.radians(TILT_DEG), math.radians(ROLL_DEG)
    return f"""
[[joint]]
name = "rail_mm"
type = "prismatic"
direction = [{math.cos(tilt)!r}, 0.0, {math.sin(tilt)!r}]

[[joint]]
name = "turntable_deg"
type = "revolute"
axis = [0.0, 0.0, 1.0]
point_mm = [0.0, 0.0, 0.0]

[camera]
viewpoint_mm = [{OFFSET_MM!r}, 0.0, 0.0]
mirror_axis = [0.0, {-math.sin(roll)!r}, {math.cos(roll)!r}]
x_axis = [1.0, 0.0, 0.0]
"""


def omnipolar(*args: str, timeout_s: float = COMMAND_TIMEOUT_S, check: bool = True):
    run = subprocess.run(
        [sys.executable, "-m", "omnipolar", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )
    if check:
        assert run.returncode == 0, f"omnipolar {' '.join(args)}:\n{run.stdout}\n{run.stderr}"
    return run


def start_omnipolar(*args: str, **options) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "omnipolar", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **options,
    )


def wait_for(condition, what: str, timeout_s: float = WAIT_TIMEOUT_S, process=None):
    """Poll `condition` until true; fail naming `what` after the bound (or if `process` ended)."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if process is not None and process.poll() is not None:
            out, err = process.communicate()
            raise AssertionError(f"the process ended before {what}:\n{out}\n{err}")
        if time.monotonic() > deadline:
            raise AssertionError(f"no {what} within {timeout_s} s")
        time.sleep(0.05)


def recorded(folder: Path) -> list[Path]:
    return sorted(folder.glob("frame_*.json"))


def env_with_pythonpath() -> dict[str, str]:
    """This process's environment, so that a child imports the same omnipolar."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    return env
