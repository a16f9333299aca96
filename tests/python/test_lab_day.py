"""A lab's day on a wrong bench, end to end, as a lab runs it (README "A lab's day",
docs/design.md §7): real `python -m omnipolar` processes on a sim whose camera sits off its
mirror's focus (0.8, -0.6, 1.5 mm; 0.5, -0.3 deg) behind a lens no one has calibrated
(k1..p2 = -0.05, 0.01, 0.001, -0.001).

1. `align --fit-distortion --once --json` rounds: each estimates the misplacement from one
   frame; the test applies each correction to the sim (subtracts the estimate from the URI's
   offset and tilt), until align says aligned.
2. `sweep`: the rig moves the camera past the sim room's boards (3 rail positions x 6 turns).
3. `calibrate --distortion radtan --rim-constraint --rig-readings`: the sweep's boards, the
   mirror's rim and the rig's readings; camera.json is the camera the lab now knows.
4. `session --calibration camera.json --rig-model`, and the same session with the paper's
   camera, on the same bench.

The software believes only what it measured: the true lens is in the sim's URI and nowhere
else. The sessions' URIs name the true camera (camera=the paper's record, with the residual
misplacement and the lens on top), since `session --calibration X` passes X to the sim as the
camera to render through. Run with `pytest -s` to see the figures."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

import omnipolar as op
from omnipolar import capture
from omnipolar.app.lab import DEFAULT_RIG_MODEL
from omnipolar.cameras import paper_camera

TRUE_OFFSET_MM = np.array([0.8, -0.6, 1.5])
TRUE_TILT_DEG = np.array([0.5, -0.3])
TRUE_LENS = np.array([-0.05, 0.01, 0.001, -0.001])
SIM = "sim://?scene=room&noise=1"
MAX_ROUNDS = 4  # two suffice (measured); more means the corrections do not converge
# The alignment's promise (omnipolar.calib.alignment): 0.1 mm and 0.05 deg per component.
OFFSET_TOLERANCE_MM = 0.1
TILT_TOLERANCE_DEG = 0.05
# An estimate is within this many of its own sigmas of the truth, or within the tolerance.
SIGMAS = 4.0
# The sweep past the room's boards: the rail's 3 positions and the turntable's 6 (mm, deg).
SWEEP = ["--rail", "0:400:200", "--turntable", "0:300:60"]
# The room's boards the calibration looks for (calib.sim_target("room"): the four an upright
# camera on the rig images whole), largest first, and the mirror's data sheet.
BOARDS = ["9x6", "100", "8x6", "100", "7x7", "150", "6x4", "120"]
MIRROR = ["--model", "hyperbolic", "--mirror-scale-mm", "28.1", "--rim-radius-mm", "30"]
# The day's session against the rig's motion.
ROTATION_BOUND_DEG = 0.05
TRANSLATION_BOUND_DEG = 0.2
# "Measurably worse": each session captures its own frames (the sim's sensor noise differs from
# run to run), so the paper's camera must be worse by more than a session's own 1-sigma. That
# holds for the rotation (measured: the paper's 0.013-0.016 deg over 10 runs, the calibrated
# camera's 0.002-0.006 over 5, sigma 0.004). The translation direction is worse too (0.11-0.18
# deg against 0.027-0.049) but by ~1.5 of its sigma (0.06), so only the sign of that difference
# is asserted (the runs' spread, ~0.02 deg, is a third of the gap).
MEASURABLY_SIGMAS = 1.0
WAIT_S = 300  # a bound for one command on a loaded machine; nothing is timed


def omnipolar(*args: str) -> str:
    run = subprocess.run(
        [sys.executable, "-m", "omnipolar", *args],
        capture_output=True,
        text=True,
        timeout=WAIT_S,
    )
    assert run.returncode == 0, f"omnipolar {' '.join(args)}:\n{run.stderr}"
    return run.stdout


def numbers(values) -> str:
    return ", ".join(f"{v:+.4f}" for v in values)


def bench(offset_mm, tilt_deg, truth=None) -> str:
    """The sim's URI: the true misplacement and lens (on top of `truth`, a camera record, when
    the software passes the sim another camera than the paper's)."""
    uri = (
        f"{SIM}&offset_mm={','.join(f'{v:.6f}' for v in offset_mm)}"
        f"&tilt_deg={','.join(f'{v:.6f}' for v in tilt_deg)}"
        f"&distortion={','.join(str(v) for v in TRUE_LENS)}"
    )
    return uri + (f"&camera={truth}" if truth is not None else "")


def session(out, camera_uri: str, calibration, rig_model) -> dict:
    omnipolar(
        "session",
        "--camera",
        camera_uri,
        "--calibration",
        str(calibration),
        "--rig-model",
        str(rig_model),
        "--out",
        str(out),
    )
    return json.loads((out / "report.json").read_text())


def test_a_labs_day_aligns_calibrates_and_measures_the_rigs_motion(tmp_path):
    truth = tmp_path / "paper.json"  # the true camera, for the sim only
    op.save_camera(paper_camera(), truth, image_size=(1024, 1024))
    rig_model = tmp_path / "rig.toml"  # the bench's model: the default bench, the sim's too
    rig_model.write_text(DEFAULT_RIG_MODEL)

    # 1. Alignment rounds, each correction applied to the sim.
    offset, tilt = TRUE_OFFSET_MM.copy(), TRUE_TILT_DEG.copy()
    print()
    for round_ in range(1, MAX_ROUNDS + 1):
        answer = json.loads(
            omnipolar("align", "--camera", bench(offset, tilt), "--once", "--json",
                      "--fit-distortion")
        )  # fmt: skip
        est_offset, est_tilt = np.array(answer["offset_mm"]), np.array(answer["tilt_deg"])
        print(
            f"align round {round_}: offset ({numbers(est_offset)}) mm, true ({numbers(offset)}); "
            f"tilt ({numbers(est_tilt)}) deg, true ({numbers(tilt)}); lens "
            f"({numbers(answer['distortion'])}), true ({numbers(TRUE_LENS)}); "
            f"aligned {answer['aligned']}"
        )
        assert answer["determined"] == [True] * 5, answer
        offset_bound = np.maximum(SIGMAS * np.array(answer["sigma_offset_mm"]), OFFSET_TOLERANCE_MM)
        tilt_bound = np.maximum(SIGMAS * np.array(answer["sigma_tilt_deg"]), TILT_TOLERANCE_DEG)
        assert np.all(np.abs(est_offset - offset) <= offset_bound), (est_offset, offset)
        assert np.all(np.abs(est_tilt - tilt) <= tilt_bound), (est_tilt, tilt)
        if answer["aligned"]:
            break
        # The correction, to the URI's 6 decimals: the bench is then exactly what is tracked.
        offset, tilt = np.round(offset - est_offset, 6), np.round(tilt - est_tilt, 6)
    assert answer["aligned"], f"not aligned after {MAX_ROUNDS} rounds: {answer['advice']}"
    # The bench itself, not only the estimate, is within the tolerances.
    assert np.all(np.abs(offset) <= OFFSET_TOLERANCE_MM), offset
    assert np.all(np.abs(tilt) <= TILT_TOLERANCE_DEG), tilt

    # 2. The rig moves the camera past the room's boards.
    sweep = tmp_path / "sweep"
    omnipolar("sweep", "--out", str(sweep), *SWEEP, "--camera", bench(offset, tilt),
              "--rig-model", str(rig_model), "--quiet")  # fmt: skip
    # 3. The calibration: the boards, the rim and the rig's readings.
    calibration = tmp_path / "calibration"
    boards = [
        a for b, s in zip(BOARDS[::2], BOARDS[1::2]) for a in ("--board", b, "--square-mm", s)
    ]
    print(
        omnipolar("calibrate", str(sweep), *boards, *MIRROR, "--distortion", "radtan",
                  "--rim-constraint", "--rig-readings", "--out", str(calibration), "--quiet")
    )  # fmt: skip
    report = json.loads((calibration / "report.json").read_text())["calibration"]
    assert report["rig_correction"] is not None and report["rms_px"] < 0.5, report["rms_px"]
    calibrated = calibration / "camera.json"

    # The premise of the sessions: with the calibrated camera believed (and passed to the sim),
    # the sim still renders the true bench.
    believed = op.load_camera(calibrated)
    with capture.open(bench(offset, tilt, truth), camera=believed, trigger="software") as device:
        device.trigger()
        meta = device.frame_meta(device.next_frame(timeout_ms=WAIT_S * 1000).sequence)
    assert meta["camera_file"] == str(truth) and np.allclose(meta["distortion"], TRUE_LENS)
    assert np.allclose(meta["offset_mm"], offset, rtol=0, atol=1e-9), meta["offset_mm"]
    assert np.allclose(meta["tilt_deg"], tilt, rtol=0, atol=1e-9), meta["tilt_deg"]

    # 4. The same session with each camera the lab could believe.
    sessions = {}
    for name, camera in (("calibrated camera", calibrated), ("paper's camera", truth)):
        out = tmp_path / name.replace(" ", "_")
        report = session(out, bench(offset, tilt, truth), camera, rig_model)
        sessions[name] = report
        print(
            f"session with the {name}: rotation error {report['rotation_error_deg']:.4f} deg "
            f"(sigma {report['sigma_rotation_deg']:.4f}), translation direction error "
            f"{report['translation_error_deg']:.4f} deg (sigma "
            f"{report['sigma_translation_deg']:.4f}), {report['inliers']} inliers"
        )
    best, paper = sessions["calibrated camera"], sessions["paper's camera"]
    # E used that camera (the record's rim circle, found in the sweep's images, is not E's).
    record = json.loads(calibrated.read_text())
    assert best["camera"] == {**record, "rim_circle_px": None}, best["camera"]
    assert best["rotation_error_deg"] <= ROTATION_BOUND_DEG, best["rotation_error_deg"]
    assert best["translation_error_deg"] <= TRANSLATION_BOUND_DEG, best["translation_error_deg"]
    margin = MEASURABLY_SIGMAS * max(best["sigma_rotation_deg"], paper["sigma_rotation_deg"])
    gap = paper["rotation_error_deg"] - best["rotation_error_deg"]
    assert gap > margin, ("rotation", paper["rotation_error_deg"], best["rotation_error_deg"])
    assert paper["translation_error_deg"] > best["translation_error_deg"], (
        "translation",
        paper["translation_error_deg"],
        best["translation_error_deg"],
    )
