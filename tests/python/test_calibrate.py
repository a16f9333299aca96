"""omnipolar.calib.calibrate: synthetic boards with known truth, OpenCV's projection of our
result, and the real sets of ../shared/data against RMS figures measured for OpenCV."""

import json
from collections import OrderedDict

import cv2
import numpy as np
import pytest
from shared_data import DATA

import omnipolar as op
from conftest import rim_circle
from omnipolar import calib
from omnipolar.cameras import paper_camera

NOISE_PX = 0.3  # a good corner detector's error, per axis
# Each estimate within 5 of its standard deviations (from result.covariance) of the truth: a
# 6e-7 chance per parameter of failing when the covariance is right.
SIGMAS = 5.0


def board(cols=8, rows=6, square_mm=30.0):
    g = np.array([[c * square_mm, r * square_mm, 0.0] for r in range(rows) for c in range(cols)])
    return g


def render_views(camera, count, rng, distort=None):
    """Boards all round the viewpoint, facing it within ~35 deg, 400-900 mm away."""
    views_obj, views_img, poses = [], [], []
    B = board()
    centre = B.mean(axis=0)
    while len(views_img) < count:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        z = -d
        x = np.cross(rng.normal(size=3), z)
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(z, x), z])
        R = cv2.Rodrigues(rng.normal(size=3) * 0.3)[0] @ R
        t = rng.uniform(400, 900) * d - R @ centre
        u = camera.project(B @ R.T + t)
        if not np.all(np.isfinite(u)):
            continue
        views_obj.append(B)
        views_img.append(u + NOISE_PX * rng.normal(size=u.shape))
        poses.append((R, t))
    return views_obj, views_img, poses


def test_recovers_a_hyperbolic_camera_within_its_covariance():
    K = np.array([[1300.0, 0.8, 512.3], [0.0, 1290.0, 509.6], [0.0, 0.0, 1.0]])
    Rc = cv2.Rodrigues(np.array([0.01, 0.003, 0.0]))[0]
    truth = op.HyperbolicCamera(28.1, 23.4, K, Rc=Rc, rim_radius=30.0)
    rng = np.random.default_rng(11)
    obj, img, _ = render_views(truth, 14, rng)
    r = calib.calibrate(
        obj, img, model="hyperbolic", image_size=(1024, 1024), loss="squared", mirror_scale_mm=28.1
    )
    assert r.rejected == [] and r.converged
    # rms_px is the RMS of the 2-D residual norm: sqrt(2) x the per-axis noise, less ~2 % for
    # the fitted parameters; ~1300 residuals give a ~2 % spread, so 10 % cannot fail by chance.
    assert r.rms_px == pytest.approx(np.sqrt(2) * NOISE_PX, rel=0.1)
    assert r.camera.a == 28.1  # the gauge, held
    w = cv2.Rodrigues(r.camera.Rc)[0].ravel()
    truth_of = {
        "fx": K[0, 0],
        "fy": K[1, 1],
        "skew": K[0, 1],
        "cx": K[0, 2],
        "cy": K[1, 2],
        "b_mm": 23.4,
        "tilt_x_rad": 0.01,
        "tilt_y_rad": 0.003,
    }
    est_of = {
        "fx": r.camera.K[0, 0],
        "fy": r.camera.K[1, 1],
        "skew": r.camera.K[0, 1],
        "cx": r.camera.K[0, 2],
        "cy": r.camera.K[1, 2],
        "b_mm": r.camera.b,
        "tilt_x_rad": w[0],
        "tilt_y_rad": w[1],
    }
    assert set(r.parameter_names) == set(truth_of)
    for name, sigma in r.sigmas.items():
        assert abs(est_of[name] - truth_of[name]) < SIGMAS * sigma, (name, sigma)
    json.dumps(r.to_dict())  # JSON-ready


@pytest.mark.parametrize(
    "model, truth, scale",
    [
        (
            "hyperbolic",
            lambda: op.HyperbolicCamera(
                28.1,
                23.4,
                np.array([[1300.0, 0.0, 512.3], [0.0, 1290.0, 509.6], [0.0, 0.0, 1.0]]),
                Rc=cv2.Rodrigues(np.array([0.01, 0.003, 0.0]))[0],
                rim_radius=30.0,
                distortion=(-0.25, 0.08, 1e-3, -2e-3),
            ),
            28.1,
        ),
        (
            "parabolic",  # b = 20 mm held: the distortion acts on the orthographic point / b
            lambda: op.ParabolicCamera(
                20.0,
                np.array([[12.0, 0.0, 512.0], [0.0, 12.1, 510.0], [0.0, 0.0, 1.0]]),
                rim_radius=40.0,
                distortion=(-0.03, 0.002, 3e-4, -2e-4),
            ),
            20.0,
        ),
    ],
)
def test_the_fitted_camera_carries_its_lens_distortion(model, truth, scale):
    """Boards imaged through a distorted lens, fitted with distortion="radtan": the camera the
    fit returns reproduces the corners at the noise level through its own project(), because it
    carries the distortion; the same camera with the distortion dropped does not.

    The lens's radial terms trade against the mirror's shape and the focal length (the valley of
    calibrate.h), so a hyperbolic fit may land elsewhere in it with the same residuals; with the
    parabolic mirror's shape fixed (xi = 1, b held) the coefficients themselves come back."""
    truth = truth()
    obj, img, _ = render_views(truth, 16, np.random.default_rng(5))
    r = calib.calibrate(
        obj,
        img,
        model=model,
        image_size=(1024, 1024),
        loss="squared",
        distortion="radtan",
        fix_skew=True,
        mirror_scale_mm=scale,
    )
    assert r.rms_px == pytest.approx(np.sqrt(2) * NOISE_PX, rel=0.1)
    assert r.camera.distortion == tuple(r.distortion)
    assert any(abs(k) > 1e-3 for k in r.camera.distortion)
    dropped = type(r.camera)(
        *r.camera.mirror_params, K=r.camera.K, Rc=r.camera.Rc, rim_radius=r.camera.rim_radius
    )
    squares = []
    for v, (R, t) in enumerate(r.poses):
        X = obj[v] @ R.T + t
        rms = np.sqrt(np.mean(np.sum((r.camera.project(X) - img[v]) ** 2, axis=1)))
        assert rms == pytest.approx(r.per_view_rms_px[v], rel=1e-9)
        squares.append(np.sum((dropped.project(X) - img[v]) ** 2, axis=1))
    rms_dropped = float(np.sqrt(np.nanmean(np.concatenate(squares))))
    print(f"{model}: RMS {r.rms_px:.3f} px with its distortion, {rms_dropped:.3f} px without")
    assert rms_dropped > 1.5 * r.rms_px
    if model == "parabolic":
        for name, true_value, got in zip(("k1", "k2", "p1", "p2"), truth.distortion, r.distortion):
            sigma = r.sigmas[name]
            assert abs(got - true_value) < SIGMAS * sigma, (name, got, true_value, sigma)


def test_our_radtan_projection_is_opencvs():
    """Fitting with distortion, then projecting our result with cv2.omnidir.projectPoints,
    gives our own per-view residuals: the two models are the same function."""
    obj, img, size = load_corner_text(
        DATA / "ocamcalib_vmr/derived_corners_VMRImagePts.txt", (1024, 768)
    )
    r = calib.calibrate(obj, img, model="unified", image_size=size, distortion="radtan")
    for v, (R, t) in enumerate(r.poses):
        proj, _ = cv2.omnidir.projectPoints(
            obj[v].reshape(1, -1, 3),
            cv2.Rodrigues(R)[0],
            t,
            r.camera.K,
            r.camera.xi,
            r.distortion.reshape(1, 4),
        )
        rms = np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img[v]) ** 2, axis=1)))
        assert rms == pytest.approx(r.per_view_rms_px[v], rel=1e-9)


def test_failed_detections_are_rejected_with_reasons():
    truth = op.UnifiedCamera(0.9, np.array([[300.0, 0.2, 512], [0, 301, 510], [0, 0, 1]]))
    obj, img, _ = render_views(truth, 6, np.random.default_rng(3))
    img[1] = None
    img[4] = np.full((48, 2), np.nan)
    r = calib.calibrate(obj, img, model="unified", image_size=(1024, 1024))
    assert [i for i, _ in r.rejected] == [1, 4]
    assert "detection failed" in r.rejected[0][1] and "only 0" in r.rejected[1][1]
    assert r.poses[1] is None and np.isnan(r.per_view_rms_px[4])
    assert r.to_dict()["per_view_rms_px"][1] is None


def test_bad_input_is_a_value_error():
    obj = [board()]
    with pytest.raises(ValueError, match="model"):
        calib.calibrate(obj, [np.zeros((48, 2))], model="fisheye", image_size=(10, 10))
    with pytest.raises(ValueError, match="image_size"):
        calib.calibrate(obj, [np.zeros((48, 2))], model="unified")
    with pytest.raises(ValueError, match="same views"):
        calib.calibrate(obj, [], model="unified", image_size=(10, 10))
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        calib.calibrate(obj, [np.zeros((48, 3))], model="unified", image_size=(10, 10))
    with pytest.raises(ValueError, match="loss"):
        calib.calibrate(obj, [np.zeros((48, 2))], image_size=(10, 10), loss="l1")


def test_the_rim_joins_the_fit():
    """calibrate(rim=..., rim_radius_mm=...) images the rim onto its circle: the true circle is
    met to a fraction of a pixel, and one 3 px too large pulls the focal length with it (the
    boards alone say nothing of the rim; calib/calibrate_test.cc measures what the rim pins)."""
    truth = op.HyperbolicCamera(28.1, 23.4, np.array(paper_camera().K), rim_radius=30.0)
    obj, img, _ = render_views(truth, 8, np.random.default_rng(3))
    options = dict(model="hyperbolic", image_size=(1024, 1024), mirror_scale_mm=28.1)
    boards_only = calib.calibrate(obj, img, **options)
    right = calib.calibrate(obj, img, rim=rim_circle(truth), rim_radius_mm=30.0, **options)
    wrong = calib.calibrate(obj, img, rim=rim_circle(truth, 3.0), rim_radius_mm=30.0, **options)
    assert np.isnan(boards_only.rim_rms_px) and right.to_dict()["rim_rms_px"] < 0.15
    f = [r.camera.K[0, 0] for r in (boards_only, right, wrong)]
    assert abs(f[1] - 1300.0) < 3.0, f  # boards alone: 1166 px (the valley of design §7)
    assert f[2] - f[1] > 5.0, f  # measured +8.6 px: 3 px of 471 is 0.6 %
    with pytest.raises(ValueError, match="go together"):
        calib.calibrate(obj, img, rim=rim_circle(truth), **options)
    with pytest.raises(ValueError, match="unified model has no mirror rim"):
        calib.calibrate(
            obj, img, image_size=(1024, 1024), rim=rim_circle(truth), rim_radius_mm=30.0
        )


def load_corner_text(path, size):
    views = OrderedDict()
    for line in path.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, u, v, X, Y, Z = line.split()
            views.setdefault(name, []).append([float(x) for x in (u, v, X, Y, Z)])
    rows = [np.array(v) for v in views.values()]
    return [r[:, 2:5] for r in rows], [r[:, 0:2] for r in rows], size


# OpenCV's RMS on the same corners, measured by bench/calibration_vs_omnidir.py (cv2 4.10,
# 2026-12-13; RMS of the 2-D residual norm, recomputed from OpenCV's result with
# cv2.omnidir.projectPoints over the views it kept). Ours must be no worse (+0.5 % for
# solver tolerances).
OPENCV_RMS_PX = {
    ("ocamcalib_vmr", "radtan"): 0.3326,  # all 10 views
    ("ocamcalib_vmr", "none"): 0.3573,
    ("mei_paracatadioptric", "none"): 1.1002,  # OpenCV keeps 8 of 10 (drops 003, 006)
}
SETS = {
    "ocamcalib_vmr": (DATA / "ocamcalib_vmr/derived_corners_VMRImagePts.txt", (1024, 768)),
    "mei_paracatadioptric": (
        DATA / "mei_paracatadioptric/derived_corners_calibDataMEI.txt",
        (1280, 1024),
    ),
}
OPENCV_KEPT = {"ocamcalib_vmr": list(range(10)), "mei_paracatadioptric": [0, 1, 3, 4, 6, 7, 8, 9]}


@pytest.mark.parametrize("name,distortion", list(OPENCV_RMS_PX))
def test_real_set_rms_no_worse_than_opencv(name, distortion):
    obj, img, size = load_corner_text(*SETS[name])
    everything = calib.calibrate(
        obj, img, model="unified", image_size=size, distortion=distortion, loss="squared"
    )
    assert everything.rejected == []  # no view OpenCV keeps is rejected (nor any other)
    kept = OPENCV_KEPT[name]
    same = calib.calibrate(
        [obj[v] for v in kept],
        [img[v] for v in kept],
        model="unified",
        image_size=size,
        distortion=distortion,
        loss="squared",
    )
    assert same.rms_px <= OPENCV_RMS_PX[(name, distortion)] * 1.005


def test_real_set_hyperbolic_and_parabolic_fits():
    # Measured by the bench: hyperbolic 0.3344 px on VMR (a 1.8 deg lens tilt, better than the
    # tilt-free unified model's 0.3573), parabolic 1.663 px on Mei's paracatadioptric set
    # (OpenCV with xi fixed at 1 and no distortion: 1.86 px on 8 views, SOURCE.md).
    obj, img, size = load_corner_text(*SETS["ocamcalib_vmr"])
    r = calib.calibrate(obj, img, model="hyperbolic", image_size=size, loss="squared")
    assert r.rms_px < 0.3573 and r.rejected == []
    obj, img, size = load_corner_text(*SETS["mei_paracatadioptric"])
    r = calib.calibrate(obj, img, model="parabolic", image_size=size, loss="squared")
    assert r.rms_px < 1.70 and r.rejected == []
    assert isinstance(r.camera, op.ParabolicCamera)


def test_own_corners_squared_loss_gives_opencvs_rms():
    """On corners our detector found (gsoc, 8 views, 6x9 inner corners), the squared loss
    reaches the RMS that cv2.omnidir.calibrate reaches on the same corners, in this run."""
    from omnipolar.app.calibrate_cli import board_points, read_views

    _, images = read_views(str(DATA / "opencv_omnidir_gsoc" / "omnidir_images"))
    corners = [calib.detect_corners(image, (6, 9)) for image in images[:8]]
    found = [c for c in corners if c is not None]
    assert len(found) == 8
    board = board_points(6, 9, 1.0)
    height, width = images[0].shape
    ours = calib.calibrate(
        [board] * len(found), found, model="unified", image_size=(width, height), loss="squared"
    )
    flags = (
        cv2.omnidir.CALIB_FIX_K1
        | cv2.omnidir.CALIB_FIX_K2
        | cv2.omnidir.CALIB_FIX_P1
        | cv2.omnidir.CALIB_FIX_P2
    )
    rms, *_, kept = cv2.omnidir.calibrate(
        [board.reshape(-1, 1, 3)] * len(found),
        [c.reshape(-1, 1, 2) for c in found],
        (width, height),
        np.eye(3),
        np.array([[1.0]]),
        np.zeros((1, 4)),
        flags,
        (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-8),
    )
    assert len(np.ravel(kept)) == len(found) and not ours.rejected
    assert ours.rms_px <= rms * 1.001, (ours.rms_px, rms)


def _checkerboard(image, origin, squares, square_px) -> None:
    """Paints a board of squares = (cols, rows) squares (black first) with a white margin."""
    x0, y0 = origin
    cols, rows = squares
    image[
        y0 - square_px : y0 + (rows + 1) * square_px, x0 - square_px : x0 + (cols + 1) * square_px
    ] = 255
    for r in range(rows):
        for c in range(cols):
            if (r + c) % 2 == 0:
                y, x = y0 + r * square_px, x0 + c * square_px
                image[y : y + square_px, x : x + square_px] = 0


def test_several_boards_in_one_view_are_each_found_once_in_their_own_place():
    """calibrate --board 9x6 --board 6x4: a 6x4 pattern also fits inside the 9x6 board, so the
    largest is found first and painted out; the 6x4 is then the board that is one."""
    from omnipolar._core import calib as _calib
    from omnipolar.app.calibrate_cli import board_specs, detect_boards

    image = np.full((480, 900), 128, np.uint8)
    _checkerboard(image, (60, 80), (10, 7), 30)  # 9x6 inner corners
    _checkerboard(image, (560, 120), (7, 5), 30)  # 6x4 inner corners
    specs = board_specs([(6, 4), (9, 6)], [120.0, 100.0])
    assert specs == [((9, 6), 100.0), ((6, 4), 120.0)]  # largest first, squares kept with them
    reports = detect_boards(image, specs, None, _calib._detect_board)
    big, small = (np.asarray(r["corners"]) for r in reports)
    assert big.shape == (54, 2) and small.shape == (24, 2)
    assert np.all(big[:, 0] < 400) and np.all(small[:, 0] > 560), (big.mean(0), small.mean(0))
    # Why: alone, the 6x4 search finds a 6x4 inside the 9x6 board.
    alone = _calib._detect_board(image, (6, 4), None)["corners"]
    assert alone is not None and np.all(np.asarray(alone)[:, 0] < 400)
    with pytest.raises(ValueError, match="once or once per --board"):
        board_specs([(9, 6), (6, 4), (8, 6)], [100.0, 120.0])
    with pytest.raises(ValueError, match="each --board size once"):
        board_specs([(9, 6), (9, 6)], [100.0])
