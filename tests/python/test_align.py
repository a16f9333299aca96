"""Alignment against a bench that can be wrong: the sim's true camera is misplaced (and its lens
distorted), its frames carry the truth, and calib.align_to_target must find it from the frame
alone — within 0.1 mm and 0.05 deg, advising only what it determines, and converging when its
advice is followed on the sim."""

from __future__ import annotations

import re

import numpy as np
import pytest

from omnipolar import calib, capture
from omnipolar.cameras import paper_camera

# The accuracy the assembler is promised (omnipolar.calib.alignment's tolerances).
OFFSET_TOLERANCE_MM = 0.1
TILT_TOLERANCE_DEG = 0.05
# Misplacements within the box the alignment is made for (+-2 mm lateral, +-3 mm axial, +-1 deg),
# drawn once from seed 20260617 and fixed here, corners of the box included.
MISPLACEMENTS = [
    ((0.8, -0.6, 1.5), (0.5, -0.3)),
    ((2.0, 2.0, -3.0), (1.0, -1.0)),
    ((-2.0, -1.9, 3.0), (-1.0, 1.0)),
    ((-0.37, 1.42, -1.21), (0.12, 0.77)),
]


def sim_frame(uri: str):
    """(image, meta) of one frame of a software-triggered sim."""
    with capture.open(uri, camera=paper_camera(), trigger="software") as device:
        device.trigger()
        frame = device.next_frame(timeout_ms=30000)
        return frame.array.copy(), device.frame_meta(frame.sequence)


def sim_uri(offset_mm, tilt_deg, extra: str = "") -> str:
    return (
        "sim://?noise=1&fps=0&offset_mm="
        + ",".join(f"{v:.6g}" for v in offset_mm)
        + "&tilt_deg="
        + ",".join(f"{v:.6g}" for v in tilt_deg)
        + extra
    )


def errors(report, meta) -> np.ndarray:
    return np.concatenate(
        [report.offset_mm - meta["offset_mm"], report.tilt_deg - meta["tilt_deg"]]
    )


def assert_within_tolerance(report, meta, context: str) -> None:
    e = errors(report, meta)
    assert np.all(np.abs(e[:3]) < OFFSET_TOLERANCE_MM), (context, e, report)
    assert np.all(np.abs(e[3:]) < TILT_TOLERANCE_DEG), (context, e, report)


def moves(advice) -> list[str]:
    return [line for line in advice if line.startswith(("move the camera", "tilt the camera"))]


@pytest.mark.parametrize("offset_mm, tilt_deg", MISPLACEMENTS)
def test_a_misplaced_camera_is_found_within_a_tenth_of_a_millimetre(offset_mm, tilt_deg):
    image, meta = sim_frame(sim_uri(offset_mm, tilt_deg))
    assert not meta["exact"] and np.allclose(meta["offset_mm"], offset_mm)
    report = calib.align_to_target(paper_camera(), image, calib.sim_target("room"))
    assert_within_tolerance(report, meta, f"truth {offset_mm} mm, {tilt_deg} deg")
    assert all(report.determined) and not report.aligned
    assert len(report.boards_found) >= 4 and report.target_points > 150, report
    # The reported sigmas mean something: the error is within 4 sigma (plus the staircase of a
    # one-ray-a-pixel image, ~0.01 mm / 0.01 deg, which the sigmas do not know of).
    sigma = np.concatenate([report.sigma_offset_mm, report.sigma_tilt_deg])
    assert np.all(np.abs(errors(report, meta)) < 4 * sigma + 0.01), (errors(report, meta), sigma)


def test_an_exact_camera_is_aligned_and_nothing_is_advised():
    image, meta = sim_frame("sim://?noise=1&fps=0")
    assert meta["exact"]
    report = calib.align_to_target(paper_camera(), image, calib.sim_target("room"))
    assert report.aligned, report
    assert moves(report.advice) == [] and report.advice[0].startswith("aligned"), report.advice
    assert all(report.determined)
    assert np.all(np.abs(report.offset_mm) < OFFSET_TOLERANCE_MM)
    assert np.all(np.abs(report.tilt_deg) < TILT_TOLERANCE_DEG)


def apply_advice(offset_mm, tilt_deg, advice):
    """What an assembler does with the advice, read from its words, on the sim's parameters."""
    offset, tilt = np.array(offset_mm, float), np.array(tilt_deg, float)
    for line in advice:
        if m := re.fullmatch(r"move the camera ([\d.]+) mm along ([+-])([xy])", line):
            offset["xy".index(m[3])] += float(m[1]) * (1 if m[2] == "+" else -1)
        elif m := re.fullmatch(r"move the camera ([\d.]+) mm (towards|away from) the mirror", line):
            offset[2] += float(m[1]) * (1 if m[2] == "towards" else -1)
        elif m := re.fullmatch(r"tilt the camera ([+-][\d.]+) deg about ([xy]) \(.*\)", line):
            tilt["xy".index(m[2])] += float(m[1])
        else:
            assert not line.startswith(("move", "tilt")), f"advice not understood: {line!r}"
    return offset, tilt


@pytest.mark.parametrize("offset_mm, tilt_deg", MISPLACEMENTS[1:3])
def test_following_the_advice_aligns_the_sim_in_three_rounds(offset_mm, tilt_deg):
    offset, tilt = offset_mm, tilt_deg
    history = []
    for _ in range(3):
        image, meta = sim_frame(sim_uri(offset, tilt))
        report = calib.align_to_target(paper_camera(), image, calib.sim_target("room"))
        history.append((np.round(offset, 3).tolist(), np.round(tilt, 3).tolist(), report.advice))
        if report.aligned:
            break
        offset, tilt = apply_advice(offset, tilt, report.advice)
    assert report.aligned, history
    assert np.all(np.abs(meta["offset_mm"]) <= OFFSET_TOLERANCE_MM), history
    assert np.all(np.abs(meta["tilt_deg"]) <= TILT_TOLERANCE_DEG), history


DISTORTION = (-0.1, 0.02, 0.0005, -0.0003)


def test_a_distorted_lens_the_software_knows_changes_nothing():
    image, meta = sim_frame(
        sim_uri((0.5, -0.4, 1.0), (0.3, 0.2), "&distortion=" + ",".join(map(str, DISTORTION)))
    )
    assert np.allclose(meta["distortion"], DISTORTION)
    report = calib.align_to_target(
        paper_camera(), image, calib.sim_target("room"), distortion=meta["distortion"]
    )
    assert_within_tolerance(report, meta, "known distortion")
    assert all(report.determined)


def test_a_distorted_lens_the_software_does_not_know_is_said_and_nothing_is_advised():
    image, meta = sim_frame(
        sim_uri((0.5, -0.4, 1.0), (0.3, 0.2), "&distortion=" + ",".join(map(str, DISTORTION)))
    )
    report = calib.align_to_target(paper_camera(), image, calib.sim_target("room"))
    # Fitted to the wrong lens, the estimate is off by up to a millimetre; it must not be sold.
    assert not any(report.determined) and not report.aligned, report
    assert moves(report.advice) == [], report.advice
    assert any("calibrate the lens" in note for note in report.notes), report.notes
    assert report.target_rms_px > calib.MAX_TARGET_RMS_PX


# The lens estimate against the truth: within this many of its own sigmas (k2 trades against
# k1 and the axial offset, so its sigma is wide and honest; p1, p2 are tight).
LENS_SIGMAS = 4.0


@pytest.mark.parametrize(
    "lens", [(-0.05, 0.01, 0.001, -0.001), (0.04, -0.02, -0.0015, 0.0008)], ids=["barrel", "pin"]
)
def test_a_lens_no_one_has_calibrated_is_fitted_with_the_misplacement(lens):
    image, meta = sim_frame(
        sim_uri((0.8, -0.6, 1.5), (0.5, -0.3), "&distortion=" + ",".join(map(str, lens)))
    )
    target = calib.sim_target("room")
    report = calib.align_to_target(paper_camera(), image, target, fit_distortion=True)
    assert_within_tolerance(report, meta, f"fitted lens {lens}")
    assert all(report.determined), report
    assert report.target_rms_px < calib.MAX_TARGET_RMS_PX, report
    error = np.abs(report.distortion - np.asarray(lens))
    assert np.all(error <= LENS_SIGMAS * report.sigma_distortion), (
        report.distortion,
        report.sigma_distortion,
    )
    assert report.to_json()["distortion"] == list(report.distortion)
    # A live loop carries the fitted lens from frame to frame.
    again = calib.align_to_target(
        paper_camera(), image, target, fit_distortion=True, previous=report
    )
    assert_within_tolerance(again, meta, "followed")
    assert np.all(
        np.abs(again.distortion - np.asarray(lens)) <= LENS_SIGMAS * again.sigma_distortion
    )


def test_without_a_target_the_lens_is_not_fitted_and_that_is_said():
    image, _ = sim_frame(sim_uri((0.3, 0.2, 0.5), (0.1, 0.1), "&distortion=-0.03,0,0,0"))
    report = calib.align_to_target(paper_camera(), image, None, fit_distortion=True)
    assert report.distortion is None and "distortion" not in report.to_json()
    assert any("lens is estimated from the target" in note for note in report.notes), report.notes


def test_a_believed_camera_that_does_not_fit_the_frame_advises_nothing(tmp_path):
    """A checkerboard calibration's central fit of a misplaced camera (f 1995 px for 1300, b
    18.4 mm for 23.4, as `calibrate` fitted it on the sim room) is not the mirror's camera: no
    board is found where it expects them, and the rim and disc alone put the lens 37 mm off.
    A number that far outside any assembly error must not become a move."""
    import omnipolar as op

    K = np.array([[1995.3, 1.9, 645.6], [0.0, 1978.4, 470.4], [0.0, 0.0, 1.0]])
    believed = op.HyperbolicCamera(
        28.1, 18.424, K, rim_radius=30.0, distortion=(0.0332, 0.2631, -0.0257, 0.0481)
    )
    image, _ = sim_frame(sim_uri((0.3, 0.0, 0.0), (0.0, 0.0)))
    report = calib.align_to_target(believed, image, calib.sim_target("room"))
    assert not any(report.determined) and moves(report.advice) == [], report.advice
    assert any("does not fit this frame" in note for note in report.notes), report.notes


def test_without_a_target_the_rim_and_reflection_still_advise_only_what_they_determine():
    image, meta = sim_frame(sim_uri((1.2, -0.9, 2.0), (0.6, -0.4)))
    report = calib.align_to_target(paper_camera(), image, None)
    assert any("no alignment target" in note for note in report.notes)
    assert report.determined[2]  # the rim's size fixes the axial offset
    assert abs(report.offset_mm[2] - meta["offset_mm"][2]) < OFFSET_TOLERANCE_MM
    # The reflection narrows shift against tilt, but not to the tolerance: nothing is moved.
    assert report.determined == (False, False, True, False, False), report
    assert moves(report.advice) == [
        line for line in report.advice if line.endswith("the mirror")
    ], report.advice
    assert not report.aligned
    # Whatever is advised is right: every component named in a move is within tolerance.
    for k, (value, truth) in enumerate(
        zip(np.r_[report.offset_mm, report.tilt_deg], np.r_[meta["offset_mm"], meta["tilt_deg"]])
    ):
        if report.determined[k]:
            tolerance = OFFSET_TOLERANCE_MM if k < 3 else TILT_TOLERANCE_DEG
            assert abs(value - truth) < tolerance, (k, report)


def test_the_rim_alone_leaves_shift_against_tilt_open_and_says_so():
    """The old rim-only estimate (calib.align): the valley the issue describes."""
    image, _ = sim_frame(sim_uri((1.2, -0.9, 2.0), (0.6, -0.4)))
    old = calib.align(paper_camera(), image)
    assert np.all(old.offset_sigma_mm[:2] > 0.1)
    assert not any(line.startswith("move the camera") and " along " in line for line in old.advice)


def test_a_live_loop_follows_the_target_from_frame_to_frame():
    uri = sim_uri((0.8, -0.6, 1.5), (0.5, -0.3))
    with capture.open(uri, camera=paper_camera()) as device:
        report = None
        for _ in range(3):
            frame = device.next_frame(timeout_ms=30000)
            meta = device.frame_meta(frame.sequence)
            report = calib.align_to_target(
                paper_camera(), frame.array, calib.sim_target("room"), previous=report
            )
            assert_within_tolerance(report, meta, "live")
    assert report.target_points > 150


def test_a_target_of_marks_alone_is_found_from_its_prediction(tmp_path):
    """X-marks at measured positions (here: corners of the floor board and the far walls'
    boards, every third one, written to a target file as marks)."""
    boards = calib.sim_target("room").boards
    points = np.vstack(
        [b.corners_mm()[::3] for b in boards if b.name.startswith(("floor", "y max"))]
    )
    marks = tuple(calib.TargetMark(f"mark {k}", p) for k, p in enumerate(points))
    path = tmp_path / "marks.toml"
    calib.save_target(calib.AlignmentTarget((), marks, "marks"), path)
    image, meta = sim_frame(sim_uri((1.0, 0.7, -1.5), (-0.4, 0.6)))
    report = calib.align_to_target(paper_camera(), image, calib.load_target(path))
    assert report.target_points >= 0.8 * len(marks), report
    assert_within_tolerance(report, meta, "marks")


def test_bad_arguments_are_value_errors():
    image, _ = sim_frame("sim://?noise=1&fps=0")
    with pytest.raises(ValueError, match="distortion"):
        calib.align_to_target(paper_camera(), image, None, distortion=(0.1, 0.2))
    with pytest.raises(ValueError, match="uint8"):
        calib.align_to_target(paper_camera(), image.astype(float), None)
    with pytest.raises(ValueError, match="no mirror rim"):
        calib.align_to_target(paper_camera(), np.full((512, 512), 90, np.uint8), None)
