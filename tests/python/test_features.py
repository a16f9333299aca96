"""Correspondences between two catadioptric images (pipeline/features.h) from Python, checked
against the simulator's ground truth: two views of the textured room rendered at known poses."""

import math

import numpy as np
import pytest
from shared_data import DATA

import omnipolar as op
from conftest import rotation
from omnipolar import _core, capture
from omnipolar.cameras import paper_camera

# omnipolar re-exports them; the test also runs against a bare build of _core.
match_features = getattr(op, "match_features", _core.match_features)
annulus_mask = getattr(op, "annulus_mask", _core.annulus_mask)

SIDE_PX = 1024
# A match is correct when u2 lies within this distance of the true epipolar conic of u1: the
# detectors localise to about a pixel of the half-resolution image they run on (~1 px here); a
# wrong match lands anywhere on the mirror, hundreds of pixels off but for the few that fall
# near the conic by chance.
EPIPOLAR_TOL_PX = 2.0
KIT_DIR = DATA / "kit_omnicam_stereo"


@pytest.fixture(scope="module")
def cam():
    return paper_camera()


@pytest.fixture(scope="module")
def room_pair(cam):
    """Two views at a modest rig motion, X2 = R (X1 - t): 180 mm, a 12 deg turn."""
    R = rotation([-0.04, 0.06, 1.0], math.radians(12.0)).T
    t = np.array([-60.0, 170.0, -25.0])
    views = []
    for pose in ((np.eye(3), np.zeros(3)), (R, t)):
        with capture.open(
            "sim://?scene=room&noise=0&seed=1", camera=cam, pose=pose, width=SIDE_PX, height=SIDE_PX
        ) as sim:
            views.append(sim.next_frame(timeout_ms=5000).array.copy())
    return views[0], views[1], R, t


def inside(mask, u):
    cols, rows = np.rint(u[:, 0]).astype(int), np.rint(u[:, 1]).astype(int)
    ok = (cols >= 0) & (rows >= 0) & (cols < mask.shape[1]) & (rows < mask.shape[0])
    return ok & (mask[np.clip(rows, 0, mask.shape[0] - 1), np.clip(cols, 0, mask.shape[1] - 1)] > 0)


def epipolar_distances(result, cam1, cam2, R, t):
    E = op.essential_from_motion(R, t)
    conics = op.epipolar_conic(E, result["u1"], cam1, cam2)
    return np.array([op.conic_distance(A, u) for A, u in zip(conics, result["u2"])])


def check_structure(result, mask1, mask2, cam1, cam2):
    n = len(result["u1"])
    for key, shape in (
        ("u1", (n, 2)),
        ("u2", (n, 2)),
        ("x1", (n, 3)),
        ("x2", (n, 3)),
        ("distance", (n,)),
    ):
        assert result[key].shape == shape and result[key].dtype == np.float64, key
    assert n <= min(result["keypoints1"], result["keypoints2"])
    assert result["time_ms"] > 0.0
    assert inside(mask1, result["u1"]).all() and inside(mask2, result["u2"]).all()
    # Mutual matching: no pixel of either image in two matches.
    assert len(np.unique(result["u1"], axis=0)) == n
    assert len(np.unique(result["u2"], axis=0)) == n
    np.testing.assert_allclose(result["x1"], cam1.bearing(result["u1"]), atol=1e-12)
    np.testing.assert_allclose(result["x2"], cam2.bearing(result["u2"]), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(result["x1"], axis=1), 1.0, atol=1e-12)


# Measured on this pair: AKAZE 795 matches, 0.984 correct; SIFT 1856 matches, 0.969 correct.
@pytest.mark.parametrize(
    "detector, min_matches, min_correct", [("akaze", 400, 0.95), ("sift", 800, 0.90)]
)
def test_matches_agree_with_the_true_motion(cam, room_pair, detector, min_matches, min_correct):
    image1, image2, R, t = room_pair
    result = match_features(image1, image2, cam, cam, detector=detector)
    mask = annulus_mask(cam, SIDE_PX, SIDE_PX)
    check_structure(result, mask, mask, cam, cam)
    distances = epipolar_distances(result, cam, cam, R, t)
    correct = float(np.mean(distances < EPIPOLAR_TOL_PX))
    print(f"{detector}: {len(distances)} matches, {correct:.3f} within {EPIPOLAR_TOL_PX} px")
    assert len(distances) >= min_matches
    assert correct >= min_correct


def test_a_lower_ratio_keeps_fewer_and_surer_matches(cam, room_pair):
    image1, image2, R, t = room_pair
    loose = match_features(image1, image2, cam, cam, ratio=0.95)
    strict = match_features(image1, image2, cam, cam, ratio=0.6)
    assert len(strict["u1"]) < len(loose["u1"])
    correct = [
        np.mean(epipolar_distances(r, cam, cam, R, t) < EPIPOLAR_TOL_PX) for r in (strict, loose)
    ]
    assert correct[0] >= correct[1]


def test_a_strided_image_gives_the_same_matches(cam, room_pair):
    image1, image2, _, _ = room_pair
    padded = np.zeros((SIDE_PX, 2 * SIDE_PX), np.uint8)
    padded[:, ::2] = image1
    view = padded[:, ::2]  # not C-contiguous: copied, same pixels
    a = match_features(view, image2, cam, cam)
    b = match_features(image1, image2, cam, cam)
    np.testing.assert_array_equal(a["u1"], b["u1"])
    np.testing.assert_array_equal(a["u2"], b["u2"])


def test_one_feature_thread_gives_the_same_matches(cam, room_pair):
    """A batch worker sizes OpenCV's pool to 1 (OnePairPerThread); the matches must not change."""
    image1, image2, _, _ = room_pair
    default = op.feature_threads()
    pooled = match_features(image1, image2, cam, cam)
    op.set_feature_threads(1)
    try:
        assert op.feature_threads() == 1
        alone = match_features(image1, image2, cam, cam)
    finally:
        op.set_feature_threads(default)
    assert op.feature_threads() == default
    np.testing.assert_array_equal(alone["u1"], pooled["u1"])
    np.testing.assert_array_equal(alone["u2"], pooled["u2"])


def test_annulus_mask(cam):
    mask = annulus_mask(cam, SIDE_PX, SIDE_PX)
    assert mask.shape == (SIDE_PX, SIDE_PX) and mask.dtype == np.uint8
    assert set(np.unique(mask)) == {0, 255}
    centre = cam.K[:2, 2]
    assert mask[int(centre[1]), int(centre[0])] == 0  # the camera's reflection
    assert mask[0, 0] == 0  # beyond the rim
    # A point seen 45 deg below the horizon (well inside the annulus) is kept.
    u = cam.project(np.array([1000.0, 0.0, -1000.0]))
    assert mask[int(round(u[1])), int(round(u[0]))] == 255
    # The margin and the disc only take pixels away.
    bare = annulus_mask(cam, SIDE_PX, SIDE_PX, reflection_half_angle_deg=0.0, margin_px=0.0)
    wide = annulus_mask(cam, SIDE_PX, SIDE_PX, reflection_half_angle_deg=30.0, margin_px=20.0)
    assert not np.any(mask & ~bare) and not np.any(wide & ~mask)
    assert np.count_nonzero(wide) < np.count_nonzero(mask) < np.count_nonzero(bare)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"image1": np.zeros((64, 64))}, "image1 must have dtype uint8, got float64"),
        ({"image2": np.zeros((64, 64, 3), np.uint8)}, r"image2 must have shape \(H, W\)"),
        ({"image1": np.zeros((0, 64), np.uint8)}, "image1 must not be empty"),
        ({"image1": [[1, 2], [3, 4]]}, "image1 must be a numpy uint8 array"),
        ({"detector": "orb"}, "detector must be 'akaze' or 'sift', got 'orb'"),
        ({"ratio": 0.0}, r"ratio must be in \(0, 1\]"),
        ({"ratio": 1.2}, r"ratio must be in \(0, 1\]"),
        ({"ratio": float("nan")}, r"ratio must be in \(0, 1\]"),
        ({"max_features": 0}, "max_features must be in 1..100000"),
        ({"margin_px": float("inf")}, r"margin_px must be in \[0, 1000\]"),
        ({"reflection_half_angle_deg": float("nan")}, "reflection_half_angle_deg must be finite"),
        ({"reflection_half_angle_deg": 90.0}, r"reflection_half_angle_rad must be in \[0, pi/2\)"),
        ({"downscale": 0}, "downscale must be in 1..4"),
    ],
)
def test_bad_input_is_a_value_error(cam, change, message):
    args = {"image1": np.zeros((64, 64), np.uint8), "image2": np.zeros((64, 64), np.uint8)}
    args.update(change)
    image1, image2 = args.pop("image1"), args.pop("image2")
    with pytest.raises(ValueError, match=message):
        match_features(image1, image2, cam, cam, **args)


def test_bad_mask_arguments_are_value_errors(cam):
    with pytest.raises(ValueError, match="mask size must be in 1..16384"):
        annulus_mask(cam, 0, 100)
    with pytest.raises(ValueError, match="margin_px"):
        annulus_mask(cam, 100, 100, margin_px=-1.0)


# --- a real pair ---------------------------------------------------------------------------
# The KIT omnicam stereo rig (kit_omnicam_stereo/SOURCE.md): two hyper-catadioptric cameras at
# one instant, uncalibrated. So the camera below is an approximation made for this test, not a
# calibration: the paper's mirror with its axis image at the centre of the dark reflection disc
# (740, 745) px (found by thresholding both images), f = 1650 px so that the 30 mm rim falls at
# 600 px, inside the soft vignetted ring of the real mirror, and a 40 deg reflection cone, which
# covers the ~130 px disc. Without a calibration the matches cannot be checked against a
# motion; the test checks what holds regardless: inside the mask, mutual, and plentiful.
KIT_CENTRE_PX = (740.0, 745.0)
KIT_REFLECTION_DEG = 40.0


def kit_camera():
    K = np.array([[1650.0, 0.0, KIT_CENTRE_PX[0]], [0.0, 1650.0, KIT_CENTRE_PX[1]], [0, 0, 1.0]])
    return op.HyperbolicCamera(a=28.1, b=23.4, K=K, rim_radius=30.0)


def test_real_stereo_pair_gives_plentiful_matches_inside_the_annulus():
    import cv2

    left = cv2.imread(str(KIT_DIR / "left_img_0000.png"), cv2.IMREAD_GRAYSCALE)
    right = cv2.imread(str(KIT_DIR / "right_img_0000.png"), cv2.IMREAD_GRAYSCALE)
    cam = kit_camera()
    result = match_features(left, right, cam, cam, reflection_half_angle_deg=KIT_REFLECTION_DEG)
    mask = annulus_mask(
        cam, left.shape[1], left.shape[0], reflection_half_angle_deg=KIT_REFLECTION_DEG
    )
    check_structure(result, mask, mask, cam, cam)
    print(
        f"KIT pair: {result['keypoints1']} / {result['keypoints2']} keypoints, "
        f"{len(result['u1'])} matches, {result['time_ms']:.0f} ms"
    )
    assert len(result["u1"]) >= 80  # measured: 130 (AKAZE defaults; a wide-baseline, hard pair)
    # The dark disc is left alone: no match within its ~130 px radius of its centre.
    radius = np.linalg.norm(result["u1"] - KIT_CENTRE_PX, axis=1)
    assert radius.min() > 140.0
