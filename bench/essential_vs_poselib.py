"""estimate_essential per call against PoseLib's essential_matrix_8pt (poselib==2.0.5, from
bench/setup.sh), same bearings, same process, one core. Also prints the accuracy of both.

    .venv/bin/python bench/essential_vs_poselib.py [--sizes 8 30 1000] [--noise-px 0.5]
"""

from __future__ import annotations

import argparse

import numpy as np

import omnipolar as op
from bench_common import bench_motion, pin_to_one_core, time_per_call_s
from omnipolar.cameras import paper_camera


def sign_free_error(E: np.ndarray, E_true: np.ndarray) -> float:
    E, E_true = E / np.linalg.norm(E), E_true / np.linalg.norm(E_true)
    return min(np.linalg.norm(E - E_true), np.linalg.norm(E + E_true))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[8, 30, 1000])
    parser.add_argument("--noise-px", type=float, default=0.5)
    parser.add_argument("--trials", type=int, default=50, help="scenes for the accuracy column")
    args = parser.parse_args()
    try:
        import poselib
    except ImportError:
        raise SystemExit("poselib is missing: run bench/setup.sh (it installs poselib==2.0.5)")
    pin_to_one_core()

    cam = paper_camera()
    R, t = bench_motion()
    E_true = op.essential_from_motion(R, t)

    print(
        f"estimate_essential vs poselib {poselib.__version__} essential_matrix_8pt, one core, "
        f"noise {args.noise_px} px, paper hyperbolic camera"
    )
    print(
        f"{'N':>6} {'omnipolar us':>13} {'poselib us':>11} {'ratio':>7}   "
        f"{'omnipolar |dE|':>14} {'poselib |dE|':>13}"
    )
    for n in args.sizes:
        scenes = [
            op.synthetic_scene(cam, cam, R, t, num_points=n, noise_px=args.noise_px, seed=seed)
            for seed in range(args.trials)
        ]
        bearings = [(cam.bearing(s["u1"]), cam.bearing(s["u2"])) for s in scenes]
        x1, x2 = bearings[0]
        ours_s = time_per_call_s(lambda: op.estimate_essential(x1, x2))
        peer_s = time_per_call_s(lambda: poselib.essential_matrix_8pt(x1, x2))
        ours_err = np.median(
            [sign_free_error(op.estimate_essential(a, b), E_true) for a, b in bearings]
        )
        peer_err = np.median(
            [sign_free_error(poselib.essential_matrix_8pt(a, b), E_true) for a, b in bearings]
        )
        print(
            f"{n:>6} {ours_s * 1e6:>13.2f} {peer_s * 1e6:>11.2f} {peer_s / ours_s:>6.2f}x   "
            f"{ours_err:>14.2e} {peer_err:>13.2e}"
        )
    print(
        "ratio = poselib time / omnipolar time (> 1: omnipolar is faster); |dE| = median "
        f"Frobenius error of the unit-norm E over {args.trials} scenes"
    )


if __name__ == "__main__":
    main()
