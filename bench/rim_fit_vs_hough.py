"""Mirror-rim centre: omnipolar.calib.fit_rim beside OpenCV's HoughCircles and fitEllipse.

Synthetic 1024x1024 rim images with known truth (calib.render_rim_image: the rim is the exact
circle, Gaussian-blurred, with vignetting, the camera's dark reflection, scene wedges, glare
and noise) at realistic blur (1-2.5 px) and noise (2-5 grey levels). Each method sees the same
images; we report the centre error (median and max over the images, px) and the time per frame
(best of repeats, one core). Targets: <= 0.05 px, >= 10x better than HoughCircles,
<= 5 ms per frame.

    PYTHONPATH=... python bench/rim_fit_vs_hough.py [--images 20]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from bench_common import pin_to_one_core, time_per_call_s
from omnipolar import calib


def make_images(count: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    for i in range(count):
        center = np.array([511.5, 511.5]) + rng.uniform(-20.0, 20.0, 2)
        radius = rng.uniform(380.0, 450.0)
        image = calib.render_rim_image(
            1024,
            1024,
            center,
            radius,
            blur_px=rng.uniform(1.0, 2.5),
            noise_grey=rng.uniform(2.0, 5.0),
            inside_grey=rng.uniform(150, 210),
            outside_grey=rng.uniform(20, 60),
            vignetting=rng.uniform(0.1, 0.4),
            seed=i + 1,
        )
        yield image, center, radius


def ours(image):
    return calib.fit_rim(image).center


def hough(image, radii=(350, 480)):
    # Blur first, as OpenCV's documentation advises; the radius range brackets the truth.
    blurred = cv2.GaussianBlur(image, (5, 5), 1.5)
    circles = cv2.HoughCircles(
        blurred,
        cv2.HOUGH_GRADIENT,
        dp=1,
        minDist=1000,
        param1=100,
        param2=30,
        minRadius=radii[0],
        maxRadius=radii[1],
    )
    return None if circles is None else circles[0, 0, :2].astype(np.float64)


def hough_alt(image, radii=(350, 480)):
    blurred = cv2.GaussianBlur(image, (5, 5), 1.5)
    circles = cv2.HoughCircles(
        blurred,
        cv2.HOUGH_GRADIENT_ALT,
        dp=1.5,
        minDist=1000,
        param1=100,
        param2=0.8,
        minRadius=radii[0],
        maxRadius=radii[1],
    )
    return None if circles is None else circles[0, 0, :2].astype(np.float64)


def fit_ellipse_contour(image):
    # The bright disc by Otsu's threshold; fitEllipse on its largest outer contour.
    _, mask = cv2.threshold(image, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    largest = max(contours, key=cv2.contourArea)
    (u, v), _, _ = cv2.fitEllipse(largest)
    return np.array([u, v])


def fit_ellipse_canny(image):
    # fitEllipse on the Canny edge points of the outermost ring (points beyond 0.9 of the
    # Otsu disc's equivalent radius), so that interior edges are not fitted.
    _, mask = cv2.threshold(image, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    m = cv2.moments(mask, binaryImage=True)
    c = np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])
    r = np.sqrt(m["m00"] / np.pi)
    edges = cv2.Canny(cv2.GaussianBlur(image, (5, 5), 1.5), 50, 120)
    v, u = np.nonzero(edges)
    pts = np.c_[u, v].astype(np.float32)
    pts = pts[np.hypot(*(pts - c).T) > 0.9 * r]
    (u0, v0), _, _ = cv2.fitEllipse(pts)
    return np.array([u0, v0])


METHODS = {
    "omnipolar fit_rim": ours,
    "cv2.HoughCircles (GRADIENT)": hough,
    "cv2.HoughCircles (GRADIENT_ALT)": hough_alt,
    "cv2.fitEllipse (largest contour)": fit_ellipse_contour,
    "cv2.fitEllipse (Canny, outer ring)": fit_ellipse_canny,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--images", type=int, default=20)
    args = parser.parse_args()
    pin_to_one_core()
    images = list(make_images(args.images))
    print(f"{len(images)} synthetic 1024x1024 rim images, blur 1-2.5 px, noise 2-5 grey levels")
    print(
        f"{'method':36s} {'median err px':>13s} {'max err px':>10s} {'failed':>6s} {'ms/frame':>9s}"
    )
    results = {}
    for name, method in METHODS.items():
        errors, failed = [], 0
        for image, center, _ in images:
            found = method(image)
            if found is None:
                failed += 1
                continue
            errors.append(float(np.hypot(*(found - center))))
        times = [
            time_per_call_s(lambda im=im: method(im), min_time_s=0.1, repeats=3)
            for im, _, _ in images[:5]
        ]
        ms = 1e3 * float(np.median(times))
        med = float(np.median(errors)) if errors else float("nan")
        results[name] = med
        print(
            f"{name:36s} {med:13.4f} {max(errors, default=float('nan')):10.4f} {failed:6d} "
            f"{ms:9.2f}"
        )
    ratio = results["cv2.HoughCircles (GRADIENT)"] / results["omnipolar fit_rim"]
    print(f"HoughCircles (GRADIENT) median error / ours: {ratio:.0f}x")
    image = images[0][0]
    previous = calib.fit_rim(image)
    tracked = time_per_call_s(
        lambda: calib.fit_rim(image, center=previous.center, radius=previous.radius), 0.2, 3
    )
    ellipse = time_per_call_s(lambda: calib.fit_rim(image, ellipse=True), 0.2, 3)
    print(
        f"fit_rim with the previous frame's circle as guess: {1e3 * tracked:.2f} ms; "
        f"with ellipse=True: {1e3 * ellipse:.2f} ms"
    )
    real_images()


def real_images() -> None:
    """The same methods on the real images whose rim was measured by hand (tests/python/
    test_rim.py): centre distance from the hand circle, whose own sigma is 0.1-0.6 px."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "python"))
    from test_rim import DATA, HAND, circle_fit  # noqa: E402

    print("\nreal images, centre distance (px) from the hand-measured circle (its sigma):")
    print(f"{'method':36s} " + " ".join(f"{name:>14s}" for name in sorted(HAND)))
    truths = {name: circle_fit(points) for name, (_, points) in HAND.items()}
    images = {
        name: cv2.imread(str(DATA / path), cv2.IMREAD_GRAYSCALE) for name, (path, _) in HAND.items()
    }
    print(
        f"{'(hand circle sigma)':36s} "
        + " ".join(f"{np.hypot(*truths[n][2]):14.2f}" for n in sorted(HAND))
    )
    for label, method in METHODS.items():
        cells = []
        for name in sorted(HAND):
            # Hough gets the radius range 0.9-1.1 of the hand radius: a generous prior.
            r = truths[name][1]
            kwargs = {"radii": (int(0.9 * r), int(1.1 * r))} if "Hough" in label else {}
            try:
                found = method(images[name], **kwargs)
            except (ValueError, cv2.error):
                found = None
            cells.append(
                "failed" if found is None else f"{np.hypot(*(found - truths[name][0])):.2f}"
            )
        print(f"{label:36s} " + " ".join(f"{c:>14s}" for c in cells))


if __name__ == "__main__":
    main()
