"""`omnipolar calibrate` and its report on the real sets: checkerboard corners detected on
catadioptric images, the calibration, the report's files and numbers, and the errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from shared_data import DATA

from omnipolar import calib
from omnipolar._core import calib as _calib
from omnipolar.app import calibrate_cli as cli
from omnipolar.app.cli import main as omnipolar_main
from omnipolar.calib.report import write_report

VMR = DATA / "ocamcalib_vmr"
MEI = DATA / "mei_paracatadioptric"
GSOC = DATA / "opencv_omnidir_gsoc" / "omnidir_images"

# OpenCV's cv2.omnidir.calibrate on the set's reference corners, unified model without
# distortion, gives 0.36 px (ocamcalib_vmr/SOURCE.md); our corners and fit measured 0.364 px.
# 0.45 px allows the JPEG noise of other corner detections and still fails a wrong board order.
VMR_RMS_BOUND_PX = 0.45
# The reference corners of VMR are good (0.33 px RMS fits): ours agree to a median of
# 0.16-0.26 px per view; 0.3 px fails a detector that is off by a pixel at most corners.
VMR_MEDIAN_AGREEMENT_PX = 0.3


def reference_corners(path: Path) -> dict:
    """image name -> ((M, 2) pixels, (M, 3) board mm) of a derived_corners_*.txt file."""
    out: dict = {}
    for line in path.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        f = line.split()
        px, mm = out.setdefault(f[0], ([], []))
        px.append([float(f[2]), float(f[3])])
        mm.append([float(f[4]), float(f[5]), float(f[6])])
    return {k: (np.array(px), np.array(mm)) for k, (px, mm) in out.items()}


def grey(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        return np.ascontiguousarray(np.asarray(image.convert("L")))


@pytest.fixture(scope="module")
def vmr_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("vmr_report")
    code = omnipolar_main(
        [
            "calibrate",
            str(VMR),
            "--board",
            "6x7",
            "--square-mm",
            "30",
            "--model",
            "unified",
            "--out",
            str(out / "report"),
            "--export-opencv",
            str(out / "omnidir.yml"),
            "--export-kalibr",
            str(out / "camchain.yaml"),
            "--quiet",
        ]
    )
    return code, out


def test_report_files_exist_and_are_not_trivial(vmr_run):
    code, out = vmr_run
    assert code == 0
    report = out / "report"
    html = (report / "report.html").read_text()
    for name in ("residuals.png", "coverage.png", "per_view.png", "rim.png"):
        assert f'src="{name}"' in html
        with Image.open(report / name) as png:
            assert png.format == "PNG" and png.width >= 600 and png.height >= 350
            # A drawn figure, not a blank canvas: many distinct colours.
            assert len(png.convert("RGB").getcolors(maxcolors=1 << 20)) > 200
    doc = json.loads((report / "report.json").read_text())
    assert len(doc["views"]) == 10 and all(v["used"] for v in doc["views"])
    assert all(len(v["residuals_px"]) == 42 for v in doc["views"])
    assert doc["rim"] is not None and len(doc["rim"]["points_px"]) > 100
    assert sum(doc["figures"]["coverage"]["corner_counts"]) == 420
    # The exports read back as the calibrated camera (fitted without skew for Kalibr).
    K = np.array(doc["calibration"]["K"])
    for read in (
        calib.read_opencv_omnidir(out / "omnidir.yml"),
        calib.read_kalibr_camchain(out / "camchain.yaml"),
    ):
        np.testing.assert_allclose(read.camera.K, K, rtol=1e-12)
        assert read.camera.xi == pytest.approx(doc["calibration"]["mirror_params"][0], rel=1e-12)
    assert K[0, 1] == 0.0


def test_report_numbers_are_the_calibration_result(vmr_run):
    """report.json equals a calibration run here on the same detected corners."""
    _, out = vmr_run
    doc = json.loads((out / "report" / "report.json").read_text())
    names = [v["name"] for v in doc["views"]]
    assert names == [f"VMRImage{i}.jpg" for i in range(10)]
    corners = [_calib.detect_corners(grey(VMR / n), (6, 7)) for n in names]
    for v, c in zip(doc["views"], corners):
        np.testing.assert_array_equal(np.array(v["corners_px"]), c)
    board = cli.board_points(6, 7, 30.0)
    result = calib.calibrate(
        [board] * 10, corners, model="unified", image_size=(1024, 768), fix_skew=True
    )
    cal = doc["calibration"]
    assert cal["rms_px"] == result.rms_px
    assert [v["rms_px"] for v in doc["views"]] == result.per_view_rms_px
    np.testing.assert_array_equal(np.array(cal["K"]), result.camera.K)
    assert cal["corners_used"] == result.corners_used == 420
    assert result.rms_px < VMR_RMS_BOUND_PX
    # The residual vectors are the ones whose RMS the calibration reports.
    for v, rms in zip(doc["views"], result.per_view_rms_px):
        r = np.array(v["residuals_px"])
        assert np.sqrt(np.mean(np.sum(r**2, axis=1))) == pytest.approx(rms, abs=1e-9)


def test_vmr_corners_agree_with_the_reference():
    refs = reference_corners(VMR / "derived_corners_VMRImagePts.txt")
    for name, (ref_px, _) in sorted(refs.items()):
        found = _calib.detect_corners(grey(VMR / name), (6, 7))
        assert found is not None and found.shape == (42, 2), name
        # Order-free: each detected corner's nearest reference corner (corners are ~20 px
        # apart, so the nearest one is its twin).
        nearest = np.linalg.norm(found[:, None] - ref_px[None], axis=2).min(axis=1)
        assert np.median(nearest) < VMR_MEDIAN_AGREEMENT_PX, (name, np.median(nearest))
        assert np.all(nearest < 2.0), (name, nearest.max())


def test_mei_our_corners_calibrate_better_than_the_reference_corners():
    """On the Mei set the reference corners are 'only moderately accurate' (SOURCE.md) and some
    sit visibly off the corners: ours, all 10 views found, give a lower unified RMS (measured
    0.65 px against 1.08 px)."""
    refs = reference_corners(MEI / "derived_corners_calibDataMEI.txt")
    names = sorted(refs)
    ours = [_calib.detect_corners(grey(MEI / n), (6, 8)) for n in names]
    assert all(c is not None for c in ours)
    board = cli.board_points(6, 8, 42.0)
    mine = calib.calibrate([board] * 10, ours, model="unified", image_size=(1280, 1024))
    theirs = calib.calibrate(
        [refs[n][1] for n in names],
        [refs[n][0] for n in names],
        model="unified",
        image_size=(1280, 1024),
    )
    assert not mine.rejected
    assert mine.rms_px < theirs.rms_px
    assert mine.rms_px < 0.8


# The gsoc lens sits off the mirror's axis: without distortion the unified fit leaves ~2 px
# (OpenCV's omnidir on the same corners: 1.9 px); with radial-tangential distortion both give
# 0.38 px on all 18 views. 0.5 px on six of them fails a fit that ignores the distortion.
GSOC_RADTAN_RMS_BOUND_PX = 0.5


def test_gsoc_with_lens_distortion(tmp_path):
    # The JPEGs' board has 6x9 inner corners (not the 7x10 of omni_calib_data.xml's views).
    folder = tmp_path / "gsoc"
    folder.mkdir()
    for i in (1, 4, 7, 10, 13, 16):
        shutil.copy(GSOC / f"{i}.jpg", folder)
    assert (
        omnipolar_main(
            [
                "calibrate",
                str(folder),
                "--board",
                "6x9",
                "--square-mm",
                "50",
                "--distortion",
                "radtan",
                "--out",
                str(tmp_path / "r"),
                "--quiet",
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / "r" / "report.json").read_text())
    assert [v["name"] for v in doc["views"]] == [f"{i}.jpg" for i in (1, 4, 7, 10, 13, 16)]
    assert all(v["used"] and len(v["corners_px"]) == 54 for v in doc["views"])
    cal = doc["calibration"]
    assert cal["rms_px"] < GSOC_RADTAN_RMS_BOUND_PX
    assert abs(cal["distortion"][2]) > 1e-3  # the tangential term the off-axis lens needs
    # write_report checked that its distortion-aware residuals reproduce every view's RMS.
    for v in doc["views"]:
        r = np.array(v["residuals_px"])
        assert np.sqrt(np.mean(np.sum(r**2, axis=1))) == pytest.approx(v["rms_px"], abs=1e-9)


def test_replay_of_a_recording_folder_reads_the_same_views(tmp_path):
    """replay:// (the capture backend) and the Pillow folder reader give the same pixels, and
    the command calibrates from a replay, the board searched within the rim."""
    folder = tmp_path / "views"
    folder.mkdir()
    for i in (0, 3, 5, 8):
        Image.fromarray(grey(VMR / f"VMRImage{i}.jpg")).save(folder / f"view{i}.png")
    names, images = cli.read_views(str(folder))
    replay_names, replay_images = cli.read_views(f"replay://{folder}")
    assert names == [f"view{i}.png" for i in (0, 3, 5, 8)]
    assert len(replay_images) == 4
    for a, b in zip(images, replay_images):
        np.testing.assert_array_equal(a, b)
    assert (
        omnipolar_main(
            [
                "calibrate",
                f"replay://{folder}",
                "--board",
                "6x7",
                "--square-mm",
                "30",
                "--out",
                str(tmp_path / "r"),
                "--rim-mask",
                "--quiet",
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / "r" / "report.json").read_text())
    assert doc["views"][0]["name"] == "frame 0" and doc["calibration"]["rms_px"] < 0.5


def test_folder_without_a_board_exits_2(tmp_path):
    for i in range(2):
        image = calib.render_rim_image(320, 240, center=(160, 120), radius=100, seed=i + 1)
        Image.fromarray(image).save(tmp_path / f"empty{i}.png")
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "omnipolar",
            "calibrate",
            str(tmp_path),
            "--board",
            "6x8",
            "--square-mm",
            "42",
            "--quiet",
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode == 2, run.stderr
    assert "no view of 2 shows a board of 6x8 inner corners" in run.stderr
    assert not (tmp_path / "out").exists()


def test_bad_arguments(tmp_path, capsys):
    assert (
        omnipolar_main(
            ["calibrate", str(tmp_path / "missing"), "--board", "6x8", "--square-mm", "42"]
        )
        == 2
    )
    assert "not a folder" in capsys.readouterr().err
    assert omnipolar_main(["calibrate", str(tmp_path), "--board", "6x8", "--square-mm", "42"]) == 2
    assert "no images" in capsys.readouterr().err
    for board, square in (("2x8", "42"), ("6by8", "42"), ("6x8", "-1")):
        with pytest.raises(SystemExit) as exit_info:
            omnipolar_main(["calibrate", str(tmp_path), "--board", board, "--square-mm", square])
        assert exit_info.value.code == 2
    # --rim-constraint needs the data sheet's mirror and rim, and a rim in the views.
    Image.fromarray(np.full((64, 64), 128, np.uint8)).save(tmp_path / "grey.png")
    board = ["calibrate", str(tmp_path), "--board", "6x8", "--square-mm", "42", "--quiet"]
    mirror = ["--model", "hyperbolic", "--mirror-scale-mm", "28.1", "--out", str(tmp_path / "o")]
    assert omnipolar_main([*board, *mirror, "--rim-constraint"]) == 2
    assert "needs the mirror's data sheet" in capsys.readouterr().err
    assert omnipolar_main([*board, *mirror, "--rim-radius-mm", "30", "--rim-constraint"]) == 2
    assert "no mirror rim found" in capsys.readouterr().err
    # --rig-readings needs a sweep folder; a rig model is for it alone.
    assert omnipolar_main([*board, "--rig-readings"]) == 2
    assert "is not a sweep folder (no sweep.json)" in capsys.readouterr().err
    assert omnipolar_main([*board, "--rig-model", str(tmp_path / "rig.toml")]) == 2
    assert "only --rig-readings uses a rig model" in capsys.readouterr().err
    with pytest.raises(ValueError, match="pattern_size must be"):
        _calib.detect_corners(np.zeros((64, 64), np.uint8), (6,))
    with pytest.raises(ValueError, match="mask must be"):
        _calib.detect_corners(
            np.zeros((64, 64), np.uint8), (6, 8), mask=np.zeros((32, 64), np.uint8)
        )


def test_report_refuses_corners_that_do_not_match_the_result(tmp_path):
    """The report recomputes the residuals from the camera and poses; a view whose pixels are
    not the ones calibrated is caught rather than drawn."""
    names = [f"VMRImage{i}.jpg" for i in (0, 1, 2, 3)]
    corners = [_calib.detect_corners(grey(VMR / n), (6, 7)) for n in names]
    board = cli.board_points(6, 7, 30.0)
    result = calib.calibrate([board] * 4, corners, model="unified", image_size=(1024, 768))
    write_report(tmp_path / "ok", result, [board] * 4, corners)
    shifted = [c.copy() for c in corners]
    shifted[2] += 0.5
    with pytest.raises(ValueError, match="view 2: recomputed RMS"):
        write_report(tmp_path / "bad", result, [board] * 4, shifted)
    shutil.rmtree(tmp_path / "ok")


def _render_boards(path: Path, R: np.ndarray, t: np.ndarray) -> None:
    """A 640 x 480 pinhole view (f = 500 px) of two boards fixed in one world frame: a 9x6 of
    100 mm squares and, beside it, a 6x4 of 120 mm squares; X_cam = R X_world + t."""
    import cv2

    K = np.array([[500.0, 0.0, 319.5], [0.0, 500.0, 239.5], [0.0, 0.0, 1.0]])
    scale = 4  # drawn at 4x and averaged down: edges with partial pixels
    image = np.full((480 * scale, 640 * scale), 128, np.uint8)
    for (cols, rows), square, origin in (
        ((10, 7), 100.0, (0.0, 0.0)),
        ((7, 5), 120.0, (1300.0, 100.0)),
    ):
        ox, oy = origin
        margin = np.array(
            [
                [ox - square, oy - square],
                [ox + (cols + 1) * square, oy - square],
                [ox + (cols + 1) * square, oy + (rows + 1) * square],
                [ox - square, oy + (rows + 1) * square],
            ]
        )
        quads = [(margin, 255)]
        for r in range(rows):
            for c in range(cols):
                if (r + c) % 2 == 0:
                    x, y = ox + c * square, oy + r * square
                    quads.append(
                        (
                            np.array(
                                [[x, y], [x + square, y], [x + square, y + square], [x, y + square]]
                            ),
                            0,
                        )
                    )
        for quad, value in quads:
            X = np.column_stack([quad, np.zeros(4)]) @ R.T + t
            u = (X @ K.T)[:, :2] / (X @ K.T)[:, 2:]
            cv2.fillConvexPoly(
                image, np.round(u * scale * 16).astype(np.int32), value, cv2.LINE_AA, 4
            )
    small = image.reshape(480, scale, 640, scale).mean(axis=(1, 3)).round().astype(np.uint8)
    Image.fromarray(small).save(path)


def test_several_boards_of_one_scene_are_views_with_their_own_squares(tmp_path):
    """calibrate --board 6x4 --square-mm 120 --board 9x6 --square-mm 100 on views of two boards
    fixed to each other: every image gives two views, and the two boards' poses keep one rigid
    relation in every image, which holds only if each board got its own square size."""
    import cv2

    views = tmp_path / "views"
    views.mkdir()
    for k, (rx, ry, tx, ty) in enumerate(
        [
            (0, 0, 0, 0),
            (15, 0, 0, 0),
            (-15, 5, 0, 0),
            (0, 20, -200, 0),
            (10, -20, 300, 0),
            (-10, 15, 0, 150),
            (20, 10, 100, -100),
            (-20, -10, -100, 100),
        ]
    ):
        R = (
            cv2.Rodrigues(np.radians([rx, 0.0, 0.0]))[0]
            @ cv2.Rodrigues(np.radians([0.0, ry, 0.0]))[0]
        )
        t = R @ np.array([-1100.0, -400.0, 0.0]) + np.array([tx, ty, 3200.0])
        _render_boards(views / f"view_{k}.png", R, t)
    out = tmp_path / "calibration"
    code = omnipolar_main(
        [
            "calibrate",
            str(views),
            "--board",
            "6x4",
            "--square-mm",
            "120",
            "--board",
            "9x6",
            "--square-mm",
            "100",
            "--model",
            "unified",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    fit = json.loads((out / "report.json").read_text())["calibration"]
    poses = fit["poses"]
    assert len(poses) == 16 and all(p is not None for p in poses), fit["rejected"]
    assert fit["rms_px"] < 0.3, fit["rms_px"]

    # Views alternate 9x6, 6x4 (largest first). The distance between the two boards' centres
    # (which corner OpenCV labels first does not move a centre) is the world's 1221.0 mm in
    # every image; a 6x4 taken with 100 mm squares would put its centre ~500 mm nearer.
    def centre(pose, cols, rows, square):
        return (
            np.array(pose["R"]) @ [(cols - 1) * square / 2, (rows - 1) * square / 2, 0]
            + pose["t_mm"]
        )

    distances = [
        np.linalg.norm(centre(big, 9, 6, 100.0) - centre(small, 6, 4, 120.0))
        for big, small in zip(poses[0::2], poses[1::2])
    ]
    assert np.allclose(distances, np.hypot(1220.0, 50.0), atol=15.0), distances

    # --fixed-boards: the two boards are one scene the camera moves in, so their relation is one
    # pose for every image: the same distance to a fraction of a millimetre, still the world's.
    scene = tmp_path / "scene"
    code = omnipolar_main(
        ["calibrate", str(views), "--board", "6x4", "--square-mm", "120", "--board", "9x6"]
        + ["--square-mm", "100", "--model", "unified", "--fixed-boards", "--out", str(scene)]
        + ["--quiet"]
    )
    assert code == 0
    fit = json.loads((scene / "report.json").read_text())["calibration"]
    assert all(p is not None for p in fit["poses"]) and fit["rms_px"] < 0.3, fit["rejected"]
    rigid = [
        np.linalg.norm(centre(big, 9, 6, 100.0) - centre(small, 6, 4, 120.0))
        for big, small in zip(fit["poses"][0::2], fit["poses"][1::2])
    ]
    assert np.ptp(rigid) < 0.5 and abs(rigid[0] - np.hypot(1220.0, 50.0)) < 15.0, rigid

    # The same views as a hyperbolic mirror of the data sheet's scale and rim: the record is in
    # the mirror's millimetres (a fit alone cannot tell the scale, docs/design.md §7).
    mirror = tmp_path / "mirror"
    code = omnipolar_main(
        ["calibrate", str(views), "--board", "9x6", "--square-mm", "100", "--model", "hyperbolic"]
        + ["--mirror-scale-mm", "28.1", "--rim-radius-mm", "30", "--out", str(mirror), "--quiet"]
    )
    assert code == 0
    record = json.loads((mirror / "camera.json").read_text())
    assert record["model"] == "hyperbolic" and record["parameters"]["a_mm"] == 28.1, record
    assert record["rim_radius_mm"] == 30.0, record
