"""The per-point cost of lens distortion: project and bearing of every model with a
radial-tangential lens beside the same camera without it, and the unified model's project
beside cv2.omnidir.projectPoints (OpenCV's implementation of the same formula), all measured in
this run on one core on one batch of points (ns per point).

    .venv/bin/python bench/camera_distortion.py [--points 200000]

Distortion adds the formula on the way out (a few multiplications, plus the fold check) and a
Newton inverse on the way in (3-5 iterations of a 2x2 solve); the undistorted camera keeps the
original code path (no test, no extra arithmetic).
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np

import omnipolar as op
from bench_common import pin_to_one_core, time_per_call_s

K_PAPER = np.array([[1300.0, 0.0, 511.5], [0.0, 1300.0, 511.5], [0.0, 0.0, 1.0]])
K_UNIFIED = np.array([[300.0, 0.2, 512.0], [0.0, 301.0, 510.0], [0.0, 0.0, 1.0]])
K_PARABOLIC = np.array([[12.0, 0.0, 512.0], [0.0, 12.0, 510.0], [0.0, 0.0, 1.0]])
CAMERAS = {
    "hyperbolic": (
        lambda d: op.HyperbolicCamera(28.1, 23.4, K_PAPER, rim_radius=30.0, distortion=d),
        (-0.25, 0.08, 1e-3, -2e-3),
    ),
    "elliptic": (
        lambda d: op.EllipticCamera(30.0, 20.0, K_UNIFIED * [[1.8], [1.8], [1]], distortion=d),
        (-0.12, 0.02, 5e-4, 1e-3),
    ),
    "parabolic": (
        lambda d: op.ParabolicCamera(20.0, K_PARABOLIC, rim_radius=40.0, distortion=d),
        (-0.03, 0.002, 3e-4, -2e-4),
    ),
    "unified": (
        lambda d: op.UnifiedCamera(1.1, K_UNIFIED, distortion=d),
        (-0.28, 0.07, 1.2e-3, -8e-4),
    ),
}


def sphere(n: int) -> np.ndarray:
    d = np.random.default_rng(0).normal(size=(n, 3))
    return 1500.0 * d / np.linalg.norm(d, axis=1, keepdims=True)


def ns_per_point(fn, n: int) -> float:
    return time_per_call_s(fn) / n * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--points", type=int, default=200_000)
    args = parser.parse_args()
    pin_to_one_core()
    X_all = sphere(args.points)
    print(f"ns per point, one core, {args.points} points on the sphere (those imaged)")
    print(f"{'model':<11} {'call':<8} {'no distortion':>14} {'radtan':>9} {'ratio':>6}  peer")
    for model, (make, d) in CAMERAS.items():
        plain, lens = make(None), make(d)
        imaged = np.all(np.isfinite(lens.project(X_all)), axis=1)
        X = np.ascontiguousarray(X_all[imaged])
        u_plain, u_lens = plain.project(X), lens.project(X)
        n = len(X)
        rows = {
            "project": (
                ns_per_point(lambda: plain.project(X), n),
                ns_per_point(lambda: lens.project(X), n),
            ),
            "bearing": (
                ns_per_point(lambda: plain.bearing(u_plain), n),
                ns_per_point(lambda: lens.bearing(u_lens), n),
            ),
        }
        for call, (t_plain, t_lens) in rows.items():
            peer = ""
            if model == "unified" and call == "project":
                points = X.reshape(-1, 1, 3)
                zero = np.zeros((3, 1))
                D = np.array(d).reshape(1, 4)
                xi = lens.mirror_params[0]

                def omnidir():
                    return cv2.omnidir.projectPoints(points, zero, zero, K_UNIFIED, xi, D)

                peer_u = omnidir()[0].reshape(-1, 2)
                agree = np.max(np.linalg.norm(peer_u - u_lens, axis=1))
                peer = f"cv2.omnidir.projectPoints {ns_per_point(omnidir, n):.1f} ns "
                peer += f"(max |ours - cv2| {agree:.1e} px)"
            print(
                f"{model:<11} {call:<8} {t_plain:>14.1f} {t_lens:>9.1f} "
                f"{t_lens / t_plain:>6.2f}  {peer}"
            )


if __name__ == "__main__":
    main()
