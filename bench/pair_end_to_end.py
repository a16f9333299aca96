"""A 1024 x 1024 frame pair end to end (features -> robust E -> refinement -> conics) on this
2-core machine: omnipolar.pipeline.estimate_pair beside the pipeline a pinhole user would write
with OpenCV in the same run (AKAZE on the same annulus mask, BFMatcher k = 2 with the ratio test,
cv2.findEssentialMat with USAC_MAGSAC on the rays with z > 0 projected onto a virtual pinhole,
cv2.recoverPose). Frames: the sim room from the emulated rig (known motion). Target <= 80 ms.

    .venv/bin/python bench/pair_end_to_end.py [--pairs 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import omnipolar as op
from omnipolar import pipeline
from omnipolar.app.lab import open_lab
from omnipolar.metrics import angle_deg, rotation_error_deg

FLIP = np.diag([1.0, -1.0, -1.0])  # the mirror sees mostly -z; the virtual pinhole looks along +z


def capture_pairs(count: int):
    pairs = []
    with open_lab() as lab:
        lab.home()
        for k in range(count):
            start = {"rail_mm": 50.0 + 20 * k, "turntable_deg": 5.0 + 3 * k}
            lab.move(**start)
            a = lab.capture()
            lab.move(rail_mm=start["rail_mm"] + 150.0, turntable_deg=start["turntable_deg"] + 15)
            b = lab.capture()
            pairs.append((a.image, b.image, *lab.rig_motion(a.position, b.position)))
        return pairs, lab.camera


def opencv_pair(cv2, image_a, image_b, cam, mask):
    """What a pinhole pipeline does: its own features and USAC on the forward-looking rays."""
    akaze = cv2.AKAZE_create()
    ka, da = akaze.detectAndCompute(image_a, mask)
    kb, db = akaze.detectAndCompute(image_b, mask)
    knn = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(da, db, k=2)
    good = [m for m, n in (p for p in knn if len(p) == 2) if m.distance < 0.8 * n.distance]
    u_a = np.array([ka[m.queryIdx].pt for m in good])
    u_b = np.array([kb[m.trainIdx].pt for m in good])
    x_a, x_b = cam.bearing(u_a) @ FLIP.T, cam.bearing(u_b) @ FLIP.T
    front = (x_a[:, 2] > 0.1) & (x_b[:, 2] > 0.1)
    p_a = x_a[front, :2] / x_a[front, 2:]
    p_b = x_b[front, :2] / x_b[front, 2:]
    E, inl = cv2.findEssentialMat(
        p_a, p_b, np.eye(3), method=cv2.USAC_MAGSAC, prob=0.999, threshold=2.0 / 400.0
    )
    _, R, t, _ = cv2.recoverPose(E, p_a, p_b, np.eye(3), mask=inl)
    # Back to the mirror frame: x_pinhole = FLIP x, so R_mirror = FLIP R FLIP, t likewise.
    # OpenCV's x_b = R x_a + t is X2 = R (X1 - t') with t' = -R^T t.
    R_m = FLIP @ R @ FLIP
    t_m = FLIP @ (-R.T @ t.ravel())
    return R_m, t_m, int(inl.sum()), len(good)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--pairs", type=int, default=5)
    args = parser.parse_args()
    try:
        import cv2
    except ImportError:
        raise SystemExit("cv2 is missing: run bench/setup.sh")
    pairs, cam = capture_pairs(args.pairs)
    mask = op.annulus_mask(cam, 1024, 1024)
    rows = {"omnipolar": [], "opencv": []}
    for image_a, image_b, R, t in pairs:
        for _ in range(2):  # the first call of each warms caches
            clock = time.perf_counter()
            result = pipeline.estimate_pair(
                image_a, image_b, cam, cam, points=np.array([[300.0, 400.0]])
            )
            ours_ms = (time.perf_counter() - clock) * 1e3
            clock = time.perf_counter()
            R_cv, t_cv, inl_cv, matches_cv = opencv_pair(cv2, image_a, image_b, cam, mask)
            cv_ms = (time.perf_counter() - clock) * 1e3
        rows["omnipolar"].append(
            (
                ours_ms,
                result.num_inliers,
                len(result.u_a),
                rotation_error_deg(result.R, R),
                angle_deg(result.t, t),
                result.timings_ms,
            )
        )
        rows["opencv"].append(
            (cv_ms, inl_cv, matches_cv, rotation_error_deg(R_cv, R), angle_deg(t_cv, t), None)
        )
    print(f"{args.pairs} pairs of 1024x1024 sim frames, 150 mm + 15 deg apart; median over pairs")
    print(f"{'pipeline':<34}{'ms/pair':>9}{'inliers':>9}{'matches':>9}{'rot err':>10}{'t err':>9}")
    labels = {
        "omnipolar": "omnipolar (whole sphere, C++)",
        "opencv": "OpenCV AKAZE+USAC_MAGSAC (z>0)",
    }
    for name, data in rows.items():
        med = [statistics.median(r[k] for r in data) for k in range(5)]
        print(
            f"{labels[name]:<34}{med[0]:>9.1f}{med[1]:>9.0f}{med[2]:>9.0f}"
            f"{med[3]:>9.3f}°{med[4]:>8.3f}°"
        )
    stages = rows["omnipolar"][0][5].keys()
    print(
        "omnipolar stages (median ms): "
        + ", ".join(
            f"{s} {statistics.median(r[5][s] for r in rows['omnipolar']):.1f}" for s in stages
        )
    )


if __name__ == "__main__":
    main()
