"""`omnipolar session`, the main job, end to end on the simulated bench: the sim camera
following a GRBL emulator on a real pty through the real driver."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from omnipolar.metrics import angle_deg, rotation_error_deg

REPORT_KEYS = {
    "E",
    "R",
    "t",
    "rig_R",
    "rig_t",
    "rotation_error_deg",
    "translation_error_deg",
    "inliers",
    "matches",
    "median_residual_px",
    "frames",
}


def test_the_session_writes_a_report_consistent_with_the_rig(tmp_path):
    out = tmp_path / "session"
    run = subprocess.run(
        [sys.executable, "-m", "omnipolar", "session", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert run.returncode == 0, run.stderr
    assert "rotation error" in run.stdout
    report = json.loads((out / "report.json").read_text())
    assert REPORT_KEYS <= set(report)
    # The errors the report states are those of its own matrices against the rig's.
    R, rig_R = np.array(report["R"]), np.array(report["rig_R"])
    assert report["rotation_error_deg"] == pytest.approx(rotation_error_deg(R, rig_R), abs=1e-9)
    assert report["translation_error_deg"] == pytest.approx(
        angle_deg(np.array(report["t"]), np.array(report["rig_t"])), abs=1e-9
    )
    # Default move: 150 mm of rail and 15 deg of turntable; hundreds of sub-pixel matches.
    assert report["rotation_error_deg"] < 0.3
    assert report["translation_error_deg"] < 1.0
    assert report["inliers"] >= 100 and report["matches"] >= report["inliers"]
    # Both positions rest on the emulated rig's homing, and the report says so.
    assert [s["method"] for s in report["position_statements"]] == ["home", "home"]
    E = np.array(report["E"])
    assert np.linalg.norm(E) == pytest.approx(1.0, abs=1e-9)
    for name in report["frames"] + ["report.html", "fig8.png", "fig9.png", "residuals.png"]:
        assert (out / name).stat().st_size > 1000, name
    page = (out / "report.html").read_text()
    assert "fig8.png" in page and "fig9.png" in page


def test_a_bad_move_is_a_usage_error(tmp_path):
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "omnipolar",
            "session",
            "--move",
            "rail_mm=abc",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 2
    assert "rail_mm=150" in run.stderr
