"""Robust relative motion on 2000 matches with 50 % outliers (0.5 px noise), one core:
omnipolar's estimate_essential_robust (8-point LO-RANSAC over all rays, scored in catadioptric
pixels) and the same followed by refine_motion (Sampson error in pixels, with inlier
re-selection), beside OpenCV 4.10's findEssentialMat(method=USAC_MAGSAC) and PoseLib 2.0.5's
estimate_relative_pose (5-point LO-RANSAC + refinement) on what a pinhole pipeline can use:
the rays with z > 0 in a virtual pinhole looking down the mirror axis (--cone-deg narrows it),
projected to x/z, y/z.

Thresholds are the same angle for everyone: `--threshold-px` catadioptric pixels times the
camera's median angular pixel size (rad / px, from the bearing Jacobian at the observed
pixels); OpenCV gets it in normalised coordinates (K = identity), PoseLib in pixels of a virtual
pinhole whose focal length is one over that pixel size. Same scenes, same run: time per call,
inlier recall (over all true inliers, and over the true inliers the pinhole can see),
rotation and translation-direction errors.

    .venv/bin/python bench/robust_vs_peers.py [--trials 20] [--camera hyperbolic|parabolic]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from accuracy_vs_crb import parabolic_camera

import omnipolar as op
from bench_common import bench_motion, pin_to_one_core
from omnipolar.cameras import paper_camera
from omnipolar.metrics import angle_deg, rotation_error_deg

refine_motion = getattr(op, "refine_motion", None) or op._core.refine_motion

FLIP = np.diag([1.0, -1.0, -1.0])  # the mirror looks down -z; the pinhole looks along +z


def pixel_angle_rad(cam, u):
    """Median angular size of a pixel: sqrt(|J|_F^2 / 2), J = d bearing / d pixel."""
    h = 1e-3
    du = (cam.bearing(u + [h, 0]) - cam.bearing(u - [h, 0])) / (2 * h)
    dv = (cam.bearing(u + [0, h]) - cam.bearing(u - [0, h])) / (2 * h)
    size = np.sqrt((np.sum(du**2, 1) + np.sum(dv**2, 1)) / 2)
    return float(np.nanmedian(size))


def pinhole_points(d, cone_deg):
    f = d @ FLIP.T
    keep = f[:, 2] > max(math.cos(math.radians(cone_deg)), 1e-9)
    with np.errstate(divide="ignore", invalid="ignore"):
        return keep, f[:, :2] / f[:, 2:3]


def from_peer(R_peer, t_peer):
    """Peer convention x2 = R x1 + t in the flipped frames -> ours, X2 = R (X1 - t)."""
    R = FLIP @ R_peer @ FLIP
    return R, -R.T @ (FLIP @ np.ravel(t_peer))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--matches", type=int, default=2000)
    parser.add_argument("--threshold-px", type=float, default=2.0)
    parser.add_argument("--cone-deg", type=float, default=90.0)
    parser.add_argument("--camera", default="hyperbolic", choices=["hyperbolic", "parabolic"])
    args = parser.parse_args()
    import cv2

    try:
        import poselib
    except ImportError:
        raise SystemExit("poselib is missing: run bench/setup.sh (it installs poselib==2.0.5)")
    pin_to_one_core()
    cv2.setNumThreads(1)
    cam = paper_camera() if args.camera == "hyperbolic" else parabolic_camera()
    R, t = bench_motion()
    names = ["omnipolar", "omnipolar+refine", "opencv MAGSAC", "poselib"]
    rows = {k: [] for k in names}
    for trial in range(args.trials):
        s = op.synthetic_scene(
            cam,
            cam,
            R,
            t,
            num_points=args.matches,
            noise_px=0.5,
            outlier_fraction=0.5,
            seed=trial,
            image_size=(1024, 1024),
        )
        truth = s["inlier"]
        pixel_rad = pixel_angle_rad(cam, s["u1"])
        k1, p1 = pinhole_points(cam.bearing(s["u1"]), args.cone_deg)
        k2, p2 = pinhole_points(cam.bearing(s["u2"]), args.cone_deg)
        seen = k1 & k2
        visible = truth & seen

        def row(seconds, found, R_est, t_est):
            return (
                seconds,
                (found & truth).sum() / truth.sum(),
                (found & visible).sum() / max(visible.sum(), 1),
                rotation_error_deg(R_est, R),
                angle_deg(t_est, t),
            )

        start = time.perf_counter()
        ours = op.estimate_essential_robust(
            s["u1"], s["u2"], cam, cam, threshold_px=args.threshold_px, seed=trial
        )
        ours_s = time.perf_counter() - start
        rows["omnipolar"].append(row(ours_s, ours["inliers"], ours["R"], ours["t"]))
        start = time.perf_counter()
        refined = refine_motion(
            ours["R"],
            ours["t"],
            s["u1"],
            s["u2"],
            cam,
            cam,
            inlier_threshold_sigma=3.0,
            inliers=ours["inliers"],
        )
        refine_s = time.perf_counter() - start
        rows["omnipolar+refine"].append(
            row(ours_s + refine_s, refined["inliers"], refined["R"], refined["t"])
        )

        q1, q2 = p1[seen], p2[seen]
        start = time.perf_counter()
        E, mask = cv2.findEssentialMat(
            q1,
            q2,
            np.eye(3),
            method=cv2.USAC_MAGSAC,
            prob=0.999,
            threshold=args.threshold_px * pixel_rad,
            maxIters=10000,
        )
        _, R_cv, t_cv, _ = cv2.recoverPose(E[:3], q1, q2, np.eye(3), mask=mask.copy())
        cv_s = time.perf_counter() - start
        found = np.zeros(len(truth), bool)
        found[np.flatnonzero(seen)[mask.ravel() > 0]] = True
        rows["opencv MAGSAC"].append(row(cv_s, found, *from_peer(R_cv, t_cv)))

        f = 1.0 / pixel_rad
        pinhole = {"model": "PINHOLE", "width": 4000, "height": 4000, "params": [f, f, 0.0, 0.0]}
        start = time.perf_counter()
        pose, info = poselib.estimate_relative_pose(
            f * q1, f * q2, pinhole, pinhole, {"max_epipolar_error": args.threshold_px}, {}
        )
        peer_s = time.perf_counter() - start
        found = np.zeros(len(truth), bool)
        found[np.flatnonzero(seen)[np.asarray(info["inliers"], bool)]] = True
        rows["poselib"].append(row(peer_s, found, *from_peer(pose.R, pose.t)))

    print(
        f"robust motion, {args.matches} matches, 50 % outliers, 0.5 px, {args.camera} camera "
        f"(1024 px), {args.trials} scenes, one core; threshold {args.threshold_px} px = "
        f"{math.degrees(args.threshold_px * pixel_rad) * 60:.2f} arcmin; pinhole rays within "
        f"{args.cone_deg:.0f} deg of the axis ({visible.sum()} of {truth.sum()} true inliers "
        f"in the last scene)"
    )
    print(
        f"{'':>17} {'median ms':>10} {'recall all':>11} {'recall seen':>12} "
        f"{'rot err deg':>12} {'t dir err deg':>14} {'failed':>7}  "
        f"{'RMS rot / t deg of the rest':>28}"
    )
    for name, r in rows.items():
        a = np.array(r)
        # A failure: the wrong motion (rotation off by > 1 deg or direction by > 5 deg).
        failed = (a[:, 3] > 1.0) | (a[:, 4] > 5.0)
        ok = a[~failed]
        rms = (
            f"{np.sqrt(np.mean(ok[:, 3] ** 2)):.4f} / {np.sqrt(np.mean(ok[:, 4] ** 2)):.4f}"
            if len(ok)
            else "-"
        )
        print(
            f"{name:>17} {np.median(a[:, 0]) * 1e3:>10.2f} {np.median(a[:, 1]):>11.4f} "
            f"{np.median(a[:, 2]):>12.4f} {np.median(a[:, 3]):>12.4f} {np.median(a[:, 4]):>14.4f}"
            f" {failed.sum():>4}/{len(a):<3} {rms:>28}"
        )
    print(
        "Medians over the scenes. omnipolar+refine's time includes the robust E; 'recall seen' "
        "is over the true inliers whose rays the pinhole can take (for omnipolar, the same "
        "subset); 'failed' counts scenes with the wrong motion (rotation > 1 deg or direction "
        "> 5 deg off)."
    )


if __name__ == "__main__":
    main()
