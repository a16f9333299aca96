"""Robust E on 2000 matches with 50 % outliers (paper's hyperbolic camera, 0.5 px noise), one
core: omnipolar's estimate_essential_robust (all rays, scored in catadioptric pixels) beside
PoseLib 2.0.5's estimate_relative_pose (5-point RANSAC + refinement) on what a pinhole pipeline
can use: the rays within 75 deg of the mirror axis, projected onto a virtual pinhole (f = 1000).
Same scenes, same run: time per call, inliers found and pose errors.

    .venv/bin/python bench/robust_essential_vs_poselib.py [--trials 20]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import omnipolar as op
from bench_common import bench_motion, pin_to_one_core
from omnipolar.cameras import paper_camera
from omnipolar.metrics import angle_deg, rotation_error_deg

VIRTUAL_F = 1000.0
CONE_DEG = 75.0
FLIP = np.diag([1.0, -1.0, -1.0])  # the mirror looks down -z; the pinhole looks along +z


def pinhole_points(d):
    f = d @ FLIP.T
    keep = f[:, 2] > math.cos(math.radians(CONE_DEG))
    return keep, VIRTUAL_F * f[:, :2] / f[:, 2:3]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--matches", type=int, default=2000)
    args = parser.parse_args()
    try:
        import poselib
    except ImportError:
        raise SystemExit("poselib is missing: run bench/setup.sh (it installs poselib==2.0.5)")
    pin_to_one_core()
    cam = paper_camera()
    R, t = bench_motion()
    pinhole = {
        "model": "PINHOLE",
        "width": 4000,
        "height": 4000,
        "params": [VIRTUAL_F, VIRTUAL_F, 0.0, 0.0],
    }
    rows = {"omnipolar": [], "poselib": []}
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
        start = time.perf_counter()
        ours = op.estimate_essential_robust(
            s["u1"], s["u2"], cam, cam, threshold_px=2.0, seed=trial
        )
        ours_s = time.perf_counter() - start
        rows["omnipolar"].append(
            (
                ours_s,
                (ours["inliers"] & truth).sum() / truth.sum(),
                rotation_error_deg(ours["R"], R),
                angle_deg(ours["t"], t),
            )
        )

        k1, p1 = pinhole_points(cam.bearing(s["u1"]))
        k2, p2 = pinhole_points(cam.bearing(s["u2"]))
        keep = k1 & k2
        start = time.perf_counter()
        pose, info = poselib.estimate_relative_pose(
            p1[keep], p2[keep], pinhole, pinhole, {"max_epipolar_error": 1.0}, {}
        )
        peer_s = time.perf_counter() - start
        # PoseLib: x2 = R x1 + t in the flipped frames; ours: X2 = R (X1 - t).
        R_peer = FLIP @ pose.R @ FLIP
        t_peer = -R_peer.T @ (FLIP @ pose.t)
        found = np.zeros(len(truth), bool)
        found[np.flatnonzero(keep)[np.asarray(info["inliers"], bool)]] = True
        rows["poselib"].append(
            (
                peer_s,
                (found & truth).sum() / truth.sum(),
                rotation_error_deg(R_peer, R),
                angle_deg(t_peer, t),
            )
        )
    print(
        f"robust E, {args.matches} matches, 50 % outliers, 0.5 px, paper hyperbolic camera, "
        f"{args.trials} scenes, one core"
    )
    print(
        f"{'':>10} {'median ms':>10} {'inlier recall':>14} {'rot err deg':>12} "
        f"{'t dir err deg':>14}"
    )
    for name, r in rows.items():
        a = np.array(r)
        print(
            f"{name:>10} {np.median(a[:, 0]) * 1e3:>10.2f} {np.median(a[:, 1]):>14.3f} "
            f"{np.median(a[:, 2]):>12.3f} {np.median(a[:, 3]):>14.3f}"
        )
    print(
        f"recall is over all true inliers; PoseLib sees only the rays within {CONE_DEG:.0f} deg "
        "of the axis (a pinhole cannot take the rest). Target for omnipolar: <= 5 ms."
    )


if __name__ == "__main__":
    main()
