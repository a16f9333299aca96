"""omnipolar.calib.fit_rim on synthetic images with known truth and on the real sets.

Real-set truth was measured by hand: at 9-16 places round the rim
where it is clearly visible I printed the grey profile along the image row (or column) that
crosses it, read off the two plateau levels by eye, and took the pixel position where the
profile passes half-way between them, interpolating between the two pixels either side. A
circle fitted to those points (geometric least squares, in this file) is the truth; the
tolerance is 3x the standard error of its centre (from the scatter of my readings, 0.2-0.6 px)
plus a margin for the difference between "half-way" and the detector's steepest point on a
two-step (bevelled) or JPEG-ringing edge. One image per set was measured; the other images of
a set are checked for consistency (same camera, same rim).
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from shared_data import DATA

from omnipolar import calib


def circle_fit(points):
    """Geometric circle fit (Gauss-Newton from Kasa): centre, radius, centre standard error."""
    p = np.asarray(points, dtype=np.float64)
    s = np.linalg.lstsq(np.c_[p, np.ones(len(p))], -(p**2).sum(1), rcond=None)[0]
    c = -s[:2] / 2
    r = np.sqrt(c @ c - s[2])
    for _ in range(20):
        d = p - c
        n = np.hypot(*d.T)
        J = np.c_[-d / n[:, None], -np.ones(len(p))]
        step = np.linalg.lstsq(J, -(n - r), rcond=None)[0]
        c, r = c + step[:2], r + step[2]
    res = np.hypot(*(p - c).T) - r
    cov = np.linalg.inv(J.T @ J) * (res @ res) / (len(p) - 3)
    return c, r, np.sqrt(np.diag(cov)[:2])


# (u, v) of the half-way crossing, read by hand from printed profiles (see module docstring).
HAND = {
    # img_para_001.pgm: full, sharp rim; the edge has a 2-3 px grey step (the mirror's bevel).
    "mei": (
        "mei_paracatadioptric/img_para_001.pgm",
        [
            (994.84, 521),
            (290.0, 521),
            (641, 169.2),
            (641, 874.9),
            (366.6, 300),
            (916.5, 300),
            (310.7, 400),
            (973.7, 400),
            (308.6, 640),
            (973.8, 640),
            (365.35, 742),
            (916.6, 742),
            (450, 225.5),
            (450, 817.7),
            (830, 222.9),
            (830, 818.95),
        ],
    ),
    # VMRImage0.jpg: rim cut by the top and bottom borders; sharp, JPEG ringing. Row 84 on the
    # left was too ambiguous to read and is left out.
    "vmr": (
        "ocamcalib_vmr/VMRImage0.jpg",
        [
            (855.35, 84),
            (89.65, 234),
            (943.8, 234),
            (64.4, 384),
            (969.4, 384),
            (90.25, 534),
            (943.5, 534),
            (177.7, 684),
            (855.2, 684),
        ],
    ),
    # 5.jpg: low contrast (8-30 grey levels where the scene behind is dark), polarity changing
    # round the rim; only rows with a readable step are used.
    "gsoc": (
        "opencv_omnidir_gsoc/omnidir_images/5.jpg",
        [
            (1065.8, 136),
            (157.2, 200),
            (1103.7, 200),
            (108.2, 350),
            (1153.3, 350),
            (100.95, 436),
            (1161.05, 436),
            (104.9, 500),
            (1157.4, 500),
            (122.9, 586),
            (1137.6, 586),
            (146.0, 650),
        ],
    ),
}
# The margin beyond 3 sigma of the hand fit: the detector takes the steepest point, my reading
# the half-way point; on the mei bevel and the gsoc low-contrast edge they differ by up to
# ~0.5 px on one side, which moves a centre by about half that.
MARGIN_PX = {"mei": 0.3, "vmr": 0.2, "gsoc": 0.5}
# Same camera, same rim: the spread allowed between the images of a set (JPEG and the scene
# near the rim change the edge points; the cameras did not move).
CONSISTENCY_PX = {"mei": 1.5, "vmr": 0.6, "gsoc": 1.2}
SETS = {
    "mei": sorted((DATA / "mei_paracatadioptric").glob("img_para_*.pgm")),
    "vmr": sorted((DATA / "ocamcalib_vmr").glob("VMRImage*.jpg")),
    "gsoc": sorted((DATA / "opencv_omnidir_gsoc" / "omnidir_images").glob("*.jpg")),
}


def grey(path):
    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    assert image is not None, f"cannot read the real image {path}"
    return image


@pytest.mark.parametrize("name", sorted(HAND))
def test_real_rim_matches_the_hand_measured_circle(name):
    path, points = HAND[name]
    center, radius, sigma = circle_fit(points)
    rim = calib.fit_rim(grey(DATA / path))
    tolerance = 3.0 * sigma + MARGIN_PX[name]
    error = np.abs(rim.center - center)
    assert np.all(error < tolerance), (name, rim, center, radius, tolerance)
    assert abs(rim.radius - radius) < 1.0, (name, rim.radius, radius)


@pytest.mark.parametrize("name", sorted(SETS))
def test_real_rim_is_the_same_in_every_image_of_a_set(name):
    centers, radii = [], []
    for path in SETS[name]:
        rim = calib.fit_rim(grey(path))
        centers.append(rim.center)
        radii.append(rim.radius)
    centers = np.array(centers)
    assert len(centers) >= 10
    spread = np.abs(centers - np.median(centers, axis=0)).max()
    assert spread < CONSISTENCY_PX[name], (name, centers)
    assert np.ptp(radii) < 2 * CONSISTENCY_PX[name], (name, radii)


def test_real_partial_rim_uses_only_visible_arcs():
    rim = calib.fit_rim(grey(SETS["vmr"][0]))
    # The circle (radius ~452 about v ~384) leaves the 768-row frame: all points lie inside it
    # and none on the top or bottom border.
    assert rim.radius > 384
    assert rim.points[:, 1].min() > 5 and rim.points[:, 1].max() < 762


KIT = DATA / "kit_omnicam_stereo"


@pytest.mark.parametrize("side", ["left", "right"])
def test_soft_vignetted_rim_is_refused_not_guessed(side):
    # kit_omnicam_stereo: the mirror fades into the housing over 40-60 px and touches the
    # border; there is no edge to locate to a pixel. At the default settings the detector must
    # say so rather than return a circle through the vignetting.
    image = grey(KIT / f"{side}_img_0000.png")
    with pytest.raises(ValueError, match="no mirror rim found"):
        calib.fit_rim(image)


def fall_profiles(image: np.ndarray, origin, radii, degrees_step: float = 1.0):
    """Radial grey profiles (rays from `origin` every degrees_step, lightly smoothed), NaN
    outside the frame: (rays, len(radii))."""
    angles = np.radians(np.arange(0.0, 360.0, degrees_step))
    d = np.stack([np.cos(angles), np.sin(angles)], 1)
    p = np.asarray(origin, float) + radii[None, :, None] * d[:, None, :]
    smooth = cv2.GaussianBlur(image.astype(np.float32), (0, 0), 1.5)
    prof = cv2.remap(
        smooth, p[..., 0].astype(np.float32), p[..., 1].astype(np.float32), cv2.INTER_LINEAR
    )
    h, w = image.shape
    inside = (p[..., 0] >= 0) & (p[..., 1] >= 0) & (p[..., 0] <= w - 2) & (p[..., 1] <= h - 2)
    return np.where(inside, prof, np.nan), d


def measure_fall(image: np.ndarray, origin, radii, housing: float):
    """What the rim's fall looks like: the rays' kinds (rim outside the frame, saturated
    flare, too little contrast, clean), the 10-90 % fall width of the clean ones, and their
    half-way points (the crossing the hand measurements of the other sets use)."""
    prof, d = fall_profiles(image, origin, radii)
    kinds = {"cut": 0, "saturated": 0, "low contrast": 0, "clean": 0}
    widths, halves = [], []
    for y, direction in zip(prof, d):
        ok = np.isfinite(y)
        if y[np.nonzero(ok)[0].max()] > housing + 15:
            kinds["cut"] += 1  # still bright at the border: the rim lies outside the frame
            continue
        bright = np.nonzero(ok & (y > housing + 0.5 * (np.nanmax(y) - housing)))[0]
        edge = bright.max()
        inner = y[max(0, edge - 60) : max(1, edge - 20)]
        if np.nanmax(y[max(0, edge - 60) : edge + 1]) >= 250:
            kinds["saturated"] += 1
            continue
        plateau = np.nanmedian(inner)
        if not plateau - housing >= 40:
            kinds["low contrast"] += 1
            continue
        kinds["clean"] += 1

        def outermost(fraction):
            return radii[np.nonzero(ok & (y >= housing + fraction * (plateau - housing)))[0].max()]

        widths.append(outermost(0.1) - outermost(0.9))
        halves.append(np.asarray(origin) + outermost(0.5) * direction)
    return kinds, np.array(widths), np.array(halves)


@pytest.mark.parametrize("side", ["left", "right"])
def test_why_the_soft_vignetted_rim_cannot_be_located(side):
    """kit_omnicam_stereo's rim is not found, and this measures why (both images, rays every
    degree from the visible disc's centre (700, 704), the housing's level read in the corner):
      - 28 % of the rays meet the border before the rim, 12 % cross saturated windows whose
        flare glows tens of px into the housing, 12-15 % see too little contrast (< 40 grey
        levels above the housing): fewer than half show a clean fall;
      - a clean fall takes ~40 px from 90 % to 10 % of its plateau (median; p10 25 px, p90
        60-76 px); a rim blurred by 1.5 px, measured the same way, takes ~7 px;
      - so the half-way point (what the other sets' truth reads) follows the scene's own
        brightness across that width rather than the rim: the clean rays' half-way points lie
        9-17 px rms (up to 57-129 px) off their best circle, and circles fitted to the left and
        right halves of them have centres 35-90 px apart.
    A rim cannot be located to a pixel, or to ten, from such a fall; fit_rim refuses (see
    test_soft_vignetted_rim_is_refused_not_guessed) rather than return one of those circles."""
    image = grey(KIT / f"{side}_img_0000.png")
    housing = float(np.median(image[:60, :60]))
    kinds, widths, halves = measure_fall(image, (700.0, 704.0), np.arange(560.0, 900.0), housing)
    assert kinds["clean"] < 0.5 * sum(kinds.values()), kinds
    assert kinds["cut"] > 0.2 * sum(kinds.values()), kinds
    assert np.median(widths) > 30.0, np.median(widths)
    centre, radius, _ = circle_fit(halves)
    spread = np.hypot(*(halves - centre).T) - radius
    assert np.sqrt(np.mean(spread**2)) > 5.0
    left, right = halves[:, 0] < 700.0, halves[:, 0] > 700.0
    assert np.hypot(*(circle_fit(halves[left])[0] - circle_fit(halves[right])[0])) > 20.0
    # A rim blurred by 1.5 px, measured the same way, falls in a few pixels.
    sharp = calib.render_rim_image(1024, 1024, (511.5, 511.5), 450.0, blur_px=1.5, seed=3)
    _, sharp_widths, _ = measure_fall(sharp, (511.5, 511.5), np.arange(300.0, 600.0), 35.0)
    assert np.median(sharp_widths) < 10.0, np.median(sharp_widths)


# Synthetic: the rim is exactly the rendered circle (see calib.render_rim_image).
# 0.05 px is the benchmark's target; 360 edge points scattered by 0.1-0.4 px give a centre
# sigma of 0.01-0.03 px, so this allows ~2-5 sigma.
SYNTHETIC_TOLERANCE_PX = 0.05


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_synthetic_full_rim(seed):
    truth = np.array([509.3, 517.8])
    image = calib.render_rim_image(1024, 1024, truth, 401.7, blur_px=1.8, noise_grey=4.0, seed=seed)
    rim = calib.fit_rim(image)
    assert np.hypot(*(rim.center - truth)) < SYNTHETIC_TOLERANCE_PX
    assert abs(rim.radius - 401.7) < 0.1
    # The reported sigma means something: the error is within 5 sigma (plus rounding).
    assert np.all(np.abs(rim.center - truth) < 5 * rim.center_sigma + 0.005)
    assert rim.points.shape[1] == 2 and len(rim.points) > 300
    assert rim.radius_sigma > 0


def test_synthetic_partial_rim_and_rgb_input():
    truth = np.array([516.0, 384.5])
    image = calib.render_rim_image(1024, 768, truth, 452.0, blur_px=2.0, seed=4)
    rim = calib.fit_rim(np.dstack([image] * 3))
    assert np.hypot(*(rim.center - truth)) < 2 * SYNTHETIC_TOLERANCE_PX


def test_synthetic_tilted_rim_gives_an_ellipse():
    truth = np.array([505.0, 520.0])
    image = calib.render_rim_image(
        1024, 1024, truth, 408.0, semi_minor=396.0, angle_rad=-0.4, seed=6
    )
    rim = calib.fit_rim(image, ellipse=True)
    e = rim.ellipse
    assert e is not None
    assert np.hypot(*(e.center - truth)) < SYNTHETIC_TOLERANCE_PX
    assert abs(e.semi_major - 408.0) < 0.1 and abs(e.semi_minor - 396.0) < 0.1
    assert abs(e.angle_rad + 0.4) < 0.01
    assert "Ellipse(" in repr(rim)


def test_guess_skips_the_coarse_stage():
    truth = np.array([500.0, 530.0])
    image = calib.render_rim_image(1024, 1024, truth, 390.0, seed=8)
    rim = calib.fit_rim(image, center=truth + 3.0, radius=393.0)
    assert np.hypot(*(rim.center - truth)) < SYNTHETIC_TOLERANCE_PX


def test_no_rim_and_bad_input_are_value_errors():
    with pytest.raises(ValueError, match="no mirror rim found"):
        calib.fit_rim(np.full((256, 256), 128, np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        calib.fit_rim(np.zeros((256, 256)))
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        calib.fit_rim(np.zeros((256, 256, 4), np.uint8))
    with pytest.raises(ValueError, match="at least 32x32"):
        calib.fit_rim(np.zeros((16, 16), np.uint8))
    with pytest.raises(ValueError, match="num_rays"):
        calib.fit_rim(np.zeros((256, 256), np.uint8), num_rays=2)
    with pytest.raises(ValueError, match="radius given without center"):
        calib.fit_rim(np.zeros((256, 256), np.uint8), radius=100.0)
