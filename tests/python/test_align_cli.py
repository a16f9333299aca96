"""`omnipolar align` as an assembler runs it: a real process on a wrong sim bench, its one JSON
object, the live loop stopped by Ctrl-C (a real SIGINT), and a bad camera reported by name."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time

import numpy as np

KEYS = [
    "offset_mm",
    "tilt_deg",
    "sigma_offset_mm",
    "sigma_tilt_deg",
    "determined",
    "advice",
    "aligned",
]
# The accuracy the assembler is promised (omnipolar.calib.alignment's tolerances).
OFFSET_TOLERANCE_MM = 0.1
TILT_TOLERANCE_DEG = 0.05
WAIT_S = 120  # a bound for a loaded machine; nothing is timed


def align(*args: str, timeout_s: float = WAIT_S) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "omnipolar", "align", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def test_once_json_prints_the_misplacement_in_the_sims_convention():
    run = align(
        "--camera", "sim://?noise=1&offset_mm=0.8,-0.6,1.5&tilt_deg=0.5,-0.3", "--once", "--json"
    )
    assert run.returncode == 0, run.stderr
    answer = json.loads(run.stdout)
    assert list(answer) == KEYS
    assert np.allclose(answer["offset_mm"], [0.8, -0.6, 1.5], atol=OFFSET_TOLERANCE_MM), answer
    assert np.allclose(answer["tilt_deg"], [0.5, -0.3], atol=TILT_TOLERANCE_DEG), answer
    assert answer["determined"] == [True] * 5 and answer["aligned"] is False
    assert len(answer["sigma_offset_mm"]) == 3 and len(answer["sigma_tilt_deg"]) == 2
    # Undoing +0.8 mm along x and +1.5 mm towards the mirror, to within the tolerance.
    advised = {}
    for line in answer["advice"]:
        if m := re.fullmatch(r"move the camera ([\d.]+) mm (along -x|away from the mirror)", line):
            advised[m[2]] = float(m[1])
    assert abs(advised["along -x"] - 0.8) < OFFSET_TOLERANCE_MM, answer["advice"]
    assert abs(advised["away from the mirror"] - 1.5) < OFFSET_TOLERANCE_MM, answer["advice"]


def test_once_on_an_exact_camera_says_aligned():
    run = align("--once")
    assert run.returncode == 0, run.stderr
    assert "ALIGNED" in run.stdout, run.stdout


def _default_sigint() -> None:
    """In the child: Ctrl-C as a terminal delivers it, also when the tests run in a background
    job (whose children inherit SIGINT ignored, so that Python never raises it: the loop would
    run on)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_the_live_loop_prints_estimates_until_ctrl_c():
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "omnipolar",
            "align",
            "--camera",
            "sim://?noise=1&offset_mm=0,0.5,0",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )
    try:
        lines = []
        deadline = time.monotonic() + WAIT_S
        while len(lines) < 3 and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            if line.startswith("offset"):
                lines.append(line)
        assert len(lines) == 3, process.stderr.read() if process.poll() is not None else lines
        assert all("along -y" in line for line in lines), lines
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=WAIT_S)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0, err
    assert "stopped after" in err and "estimates/s" in err, err


def test_a_bad_camera_is_reported_by_name_and_exits_2():
    run = align("--camera", "sim://?tilt_deg=12,0", "--once")
    assert run.returncode == 2
    assert "omnipolar align: error:" in run.stderr and "tilt_deg" in run.stderr, run.stderr
    run = align("--distortion", "0.1,0.2", "--once")
    assert run.returncode == 2 and "k1,k2,p1,p2" in run.stderr, run.stderr


def test_calibration_is_the_camera_align_believes(tmp_path):
    """--calibration FILE: the record's camera, its lens included, is what the frame is compared
    with. The sim's truth is named explicitly (camera=the paper's record, with the lens and the
    misplacement on top), since the sim otherwise renders through the believed camera."""
    import omnipolar as op
    from omnipolar.cameras import paper_camera

    truth = tmp_path / "paper.json"
    op.save_camera(paper_camera(), truth, image_size=(1024, 1024))
    lens = (-0.05, 0.01, 0.001, -0.001)
    nominal = paper_camera()
    believed = tmp_path / "camera.json"
    op.save_camera(
        op.HyperbolicCamera(28.1, 23.4, nominal.K, rim_radius=30.0, distortion=lens),
        believed,
        image_size=(1024, 1024),
    )
    uri = (
        f"sim://?noise=1&offset_mm=0.8,-0.6,1.5&tilt_deg=0.5,-0.3&camera={truth}"
        f"&distortion={','.join(map(str, lens))}"
    )
    run = align("--camera", uri, "--calibration", str(believed), "--once", "--json")
    assert run.returncode == 0, run.stderr
    answer = json.loads(run.stdout)
    assert np.allclose(answer["offset_mm"], [0.8, -0.6, 1.5], atol=OFFSET_TOLERANCE_MM), answer
    assert np.allclose(answer["tilt_deg"], [0.5, -0.3], atol=TILT_TOLERANCE_DEG), answer
    assert answer["determined"] == [True] * 5, answer
    # The same frame believed through the paper's camera (no lens): the corners do not fit.
    run = align("--camera", uri, "--once", "--json")
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["determined"] == [False] * 5, run.stdout


def test_a_calibrated_lens_and_distortion_together_are_a_usage_error(tmp_path):
    import omnipolar as op
    from omnipolar.cameras import paper_camera

    nominal = paper_camera()
    believed = tmp_path / "camera.json"
    op.save_camera(
        op.HyperbolicCamera(28.1, 23.4, nominal.K, rim_radius=30.0, distortion=(-0.05, 0, 0, 0)),
        believed,
        image_size=(1024, 1024),
    )
    run = align("--calibration", str(believed), "--distortion", "0.1,0,0,0", "--once")
    assert run.returncode == 2, run.stderr
    assert "--calibration" in run.stderr and "--distortion" in run.stderr, run.stderr
    unbounded = tmp_path / "unified.json"
    op.save_camera(op.UnifiedCamera(0.9, nominal.K), unbounded, image_size=(1024, 1024))
    run = align("--calibration", str(unbounded), "--once")
    assert run.returncode == 2 and "hyperbolic or elliptic" in run.stderr, run.stderr
