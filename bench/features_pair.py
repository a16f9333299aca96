"""Correspondences on one 1024 x 1024 pair of the sim room (paper's hyperbolic camera, the
benchmarks' motion): omnipolar's match_features (AKAZE and SIFT; annulus mask, detection on the
half-resolution image, both images on two threads, mutual + ratio matching) beside OpenCV's own
pipeline in Python (cv2 4.10: AKAZE_create / SIFT_create, BFMatcher.knnMatch k=2 + Lowe's
ratio, with the same mask; AKAZE also with our 2 sublevels an octave), at half and at full
resolution. Same images, same run: time per
pair (detection + description + matching), matches, and the fraction within 2 px of the true
epipolar conic.

    .venv/bin/python bench/features_pair.py [--one-core]

Two cores by default (the issue's 80 ms end-to-end target is for this 2-core machine);
--one-core pins the process to one.
"""

from __future__ import annotations

import argparse

import numpy as np

import omnipolar as op
from bench_common import bench_motion, pin_to_one_core, time_per_call_s
from omnipolar import _core, capture
from omnipolar.cameras import paper_camera
from omnipolar.metrics import rotation_error_deg

SIDE_PX = 1024
RATIO = 0.8
EPIPOLAR_TOL_PX = 2.0

match_features = getattr(op, "match_features", _core.match_features)
annulus_mask = getattr(op, "annulus_mask", _core.annulus_mask)


def render_pair(cam, R, t):
    views = []
    for pose in ((np.eye(3), np.zeros(3)), (R, t)):
        with capture.open(
            "sim://?scene=room&noise=2&seed=1", camera=cam, pose=pose, width=SIDE_PX, height=SIDE_PX
        ) as sim:
            views.append(sim.next_frame(timeout_ms=5000).array.copy())
    return views


def fraction_correct(u1, u2, cam, R, t):
    if len(u1) == 0:
        return float("nan")
    E = op.essential_from_motion(R, t)
    conics = op.epipolar_conic(E, u1, cam, cam)
    d = np.array([op.conic_distance(A, u) for A, u in zip(conics, u2)])
    return float(np.mean(d < EPIPOLAR_TOL_PX))


def opencv_pipeline(cv2, detector: str, scale: int, akaze_layers: int = 4):
    """OpenCV's usual two-view matching: detectAndCompute with the mask, knnMatch k=2, ratio."""
    if detector == "akaze":
        det, norm = cv2.AKAZE_create(nOctaveLayers=akaze_layers), cv2.NORM_HAMMING
    else:
        det, norm = cv2.SIFT_create(), cv2.NORM_L2
    matcher = cv2.BFMatcher(norm)

    def run(image1, image2, mask):
        if scale > 1:
            size = (image1.shape[1] // scale, image1.shape[0] // scale)
            image1 = cv2.resize(image1, size, interpolation=cv2.INTER_AREA)
            image2 = cv2.resize(image2, size, interpolation=cv2.INTER_AREA)
            mask = np.where(
                cv2.resize(mask, size, interpolation=cv2.INTER_AREA) == 255, 255, 0
            ).astype(np.uint8)
        k1, d1 = det.detectAndCompute(image1, mask)
        k2, d2 = det.detectAndCompute(image2, mask)
        pairs = matcher.knnMatch(d1, d2, k=2)
        good = [p[0] for p in pairs if len(p) == 2 and p[0].distance < RATIO * p[1].distance]
        offset = 0.5 * (scale - 1)  # reduced pixel centre -> full-resolution pixel
        u1 = np.array([k1[m.queryIdx].pt for m in good]).reshape(-1, 2) * scale + offset
        u2 = np.array([k2[m.trainIdx].pt for m in good]).reshape(-1, 2) * scale + offset
        return u1, u2

    return run


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--one-core", action="store_true", help="pin the process to one core")
    args = parser.parse_args()
    if args.one_core:
        pin_to_one_core()
    import cv2

    cam = paper_camera()
    R, t = bench_motion()
    image1, image2 = render_pair(cam, R, t)
    mask = annulus_mask(cam, SIDE_PX, SIDE_PX)

    rows = []

    def measure(name, scale, fn, u_of):
        result = fn()
        u1, u2 = u_of(result)
        rows.append(
            (
                name,
                f"1/{scale}",
                time_per_call_s(fn, min_time_s=0.5, repeats=3),
                len(u1),
                fraction_correct(u1, u2, cam, R, t),
            )
        )

    peer_name = f"cv2 {cv2.__version__}"
    for detector in ("akaze", "sift"):
        for scale in (2, 1):
            measure(
                f"omnipolar match_features {detector}",
                scale,
                lambda d=detector, s=scale: match_features(
                    image1, image2, cam, cam, detector=d, ratio=RATIO, downscale=s
                ),
                lambda r: (r["u1"], r["u2"]),
            )
            peer = opencv_pipeline(cv2, detector, scale)
            measure(
                f"{peer_name} {detector} + BF knn + ratio",
                scale,
                lambda p=peer: p(image1, image2, mask),
                lambda r: r,
            )
            if detector == "akaze" and scale == 2:
                # The same AKAZE settings as ours (2 sublevels an octave): the matcher and the
                # glue alone differ.
                peer = opencv_pipeline(cv2, detector, scale, akaze_layers=2)
                measure(
                    f"{peer_name} {detector}(2 sublevels) + BF knn + ratio",
                    scale,
                    lambda p=peer: p(image1, image2, mask),
                    lambda r: r,
                )

    # End to end on our default: features -> robust E -> the epipolar conics of every match.
    def end_to_end():
        r = match_features(image1, image2, cam, cam, ratio=RATIO)
        robust = op.estimate_essential_robust(r["u1"], r["u2"], cam, cam)
        return op.epipolar_conic(robust["E"], r["u1"], cam, cam), robust

    features_s = time_per_call_s(
        lambda: match_features(image1, image2, cam, cam, ratio=RATIO), min_time_s=0.5, repeats=3
    )
    total_s = time_per_call_s(end_to_end, min_time_s=0.5, repeats=3)
    _, robust = end_to_end()
    rotation_err_deg = rotation_error_deg(robust["R"], R)

    cores = "1 core" if args.one_core else "2 cores"
    print(f"1024 x 1024 sim room pair, motion 20 deg / 300 mm, ratio {RATIO}, {cores}")
    print(f"{'pipeline':52s} {'scale':>5s} {'ms/pair':>8s} {'matches':>8s} {'correct':>8s}")
    for name, scale, seconds, n, correct in rows:
        print(f"{name:52s} {scale:>5s} {1e3 * seconds:8.1f} {n:8d} {correct:8.3f}")
    print(
        f"end to end (match_features akaze -> estimate_essential_robust -> conics): "
        f"{1e3 * total_s:.1f} ms/pair, of which features {1e3 * features_s:.1f} ms; "
        f"{robust['num_inliers']} inliers, rotation error {rotation_err_deg:.3f} deg"
    )


if __name__ == "__main__":
    main()
