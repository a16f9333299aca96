"""Accuracy of the relative motion against the Cramér-Rao bound.

Synthetic scenes through the paper's hyperbolic camera and a parabolic one: N = 200
correspondences, 0.5 px Gaussian noise on every pixel coordinate of both images, 30 % outliers
(u2 replaced by a random image point), 200 trials. Pipeline: robust E
(op.estimate_essential_robust, 2 px), then op.refine_motion on its inliers.

The bound: the Fisher information of all parameters (5 motion: the rotation vector omega with
R = exp(omega) R_true, and the 2-D tangent step of the unit t; 3 per inlier point: its position
X in F1) from the 4 pixel coordinates of each true inlier in both cameras, J^T J / sigma^2 with J
by central differences at the truth; the baseline length is held (the gauge two views cannot
fix). The structure is marginalised by the Schur complement onto the 5 motion parameters; the
bound is its inverse, CRB (5x5) per scene. Compared, over the trials k:

    rotation ratio    = sqrt( mean_k |omega_err,k|^2  / mean_k trace CRB_k[omega] )
    translation ratio = sqrt( mean_k angle(t_k, t)^2  / mean_k trace CRB_k[t dir]  )

i.e. the RMS rotation-angle error over the RMS the bound allows, and the same for the angle of
the translation direction. 1.0 is efficient. "before" is the paper's linear TLSQ on unit bearings
of the robust inliers (op.estimate_essential + op.select_motion), and RANSAC's own answer (TLSQ
weighted to pixels); "after" is op.refine_motion on RANSAC's inliers, and op.refine_motion over
all matches starting from RANSAC's inliers with its inlier selection (leave-one-out residual
< 3 sigma and positive depth). "true inliers" refines on the known correspondences: the
refinement's efficiency with the outlier classification taken out. Inlier recall is over the
true inliers.

    .venv/bin/python bench/accuracy_vs_crb.py [--trials 200] [--loss cauchy]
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

refine_motion = getattr(op, "refine_motion", None) or op._core.refine_motion

NOISE_PX = 0.5
IMAGE_SIZE = (1024, 1024)


def parabolic_camera() -> op.ParabolicCamera:
    """b = 20 mm, the 40 mm rim filling the 1024 px frame (orthographic: 12.5 px / mm)."""
    K = np.array([[12.5, 0.0, 511.5], [0.0, 12.5, 511.5], [0.0, 0.0, 1.0]])
    return op.ParabolicCamera(b=20.0, K=K, rim_radius=40.0)


def exp_so3(w: np.ndarray) -> np.ndarray:
    angle = np.linalg.norm(w)
    if angle == 0.0:
        return np.eye(3)
    k = w / angle
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def tangent_basis(t: np.ndarray) -> np.ndarray:
    """An orthonormal basis (3x2) of the plane orthogonal to the unit t."""
    a = np.cross(t, [1.0, 0, 0] if abs(t[0]) < 0.9 else [0, 1.0, 0])
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(t, a)], axis=1)


def motion_crb(cam1, cam2, R, t, X, sigma_px):
    """The 5x5 bound on (omega, t-direction step) with the points X (N,3, in F1) marginalised."""
    baseline = np.linalg.norm(t)
    direction = t / baseline
    B = tangent_basis(direction)

    def pixels(motion, points):
        w, d = motion[:3], motion[3:]
        Rm = exp_so3(w) @ R
        tm = direction + B @ d
        tm = baseline * tm / np.linalg.norm(tm)
        return np.hstack([cam1.project(points), cam2.project((points - tm) @ Rm.T)])

    zero = np.zeros(5)
    n = len(X)
    A = np.empty((n, 4, 5))  # d pixels / d motion, per point
    P = np.empty((n, 4, 3))  # d pixels / d its own point
    for k, step in enumerate([1e-7] * 5):
        e = np.zeros(5)
        e[k] = step
        A[:, :, k] = (pixels(zero + e, X) - pixels(zero - e, X)) / (2 * step)
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1e-3  # mm, on points 1..5 m away
        P[:, :, k] = (pixels(zero, X + e) - pixels(zero, X - e)) / (2e-3)
    if not (np.isfinite(A).all() and np.isfinite(P).all()):
        raise RuntimeError("a true inlier left the mirror under the difference step")
    info = np.einsum("nij,nik->jk", A, A)
    PtP = np.einsum("nij,nik->njk", P, P)
    PtA = np.einsum("nij,nik->njk", P, A)
    info -= np.einsum("nji,njk->ik", PtA, np.linalg.solve(PtP, PtA))
    return np.linalg.inv(info / sigma_px**2), B


def run(name, cam, trials, loss, loss_scale_px, seed0):
    R, t = bench_motion()
    direction = t / np.linalg.norm(t)
    rows = {k: [] for k in ("linear", "ransac", "refined", "reselected", "oracle")}
    crb_rot, crb_trans, recall, precision, recall_final, precision_final = ([] for _ in range(6))
    pred_rot, pred_trans, ms_ransac, ms_refine, ms_select = ([] for _ in range(5))
    for trial in range(trials):
        seed = seed0 + trial
        s = op.synthetic_scene(
            cam,
            cam,
            R,
            t,
            num_points=200,
            noise_px=NOISE_PX,
            outlier_fraction=0.3,
            seed=seed,
            image_size=IMAGE_SIZE,
        )
        truth = s["inlier"]
        crb, _ = motion_crb(cam, cam, R, t, s["X1"][truth], NOISE_PX)
        crb_rot.append(np.trace(crb[:3, :3]))
        crb_trans.append(np.trace(crb[3:, 3:]))

        start = time.perf_counter()
        robust = op.estimate_essential_robust(
            s["u1"], s["u2"], cam, cam, threshold_px=2.0, seed=seed
        )
        ms_ransac.append(1e3 * (time.perf_counter() - start))
        keep = robust["inliers"]
        recall.append((keep & truth).sum() / truth.sum())
        precision.append((keep & truth).sum() / keep.sum())
        rows["ransac"].append((robust["R"], robust["t"]))
        x1, x2 = cam.bearing(s["u1"][keep]), cam.bearing(s["u2"][keep])
        R_lin, t_lin, _ = op.select_motion(op.estimate_essential(x1, x2), x1, x2)
        rows["linear"].append((R_lin, t_lin))

        start = time.perf_counter()
        r = refine_motion(
            robust["R"],
            robust["t"],
            s["u1"][keep],
            s["u2"][keep],
            cam,
            cam,
            loss=loss,
            loss_scale_px=loss_scale_px,
        )
        ms_refine.append(1e3 * (time.perf_counter() - start))
        rows["refined"].append((r["R"], r["t"]))
        # All matches, RANSAC's inliers first: re-selection by leave-one-out residual (3 sigma)
        # and cheirality, refitting until the set settles.
        start = time.perf_counter()
        r2 = refine_motion(
            robust["R"],
            robust["t"],
            s["u1"],
            s["u2"],
            cam,
            cam,
            loss=loss,
            loss_scale_px=loss_scale_px,
            inlier_threshold_sigma=3.0,
            inliers=keep,
        )
        ms_select.append(1e3 * (time.perf_counter() - start))
        rows["reselected"].append((r2["R"], r2["t"]))
        final = r2["inliers"]
        recall_final.append((final & truth).sum() / truth.sum())
        precision_final.append((final & truth).sum() / final.sum())
        pred_rot.append(math.radians(r2["sigma_rotation_deg"]) ** 2)
        pred_trans.append(math.radians(r2["sigma_translation_deg"]) ** 2)
        # Known correspondences: the refinement's own efficiency, outlier handling aside.
        oracle = refine_motion(robust["R"], robust["t"], s["u1"][truth], s["u2"][truth], cam, cam)
        rows["oracle"].append((oracle["R"], oracle["t"]))

    def ratios(estimates):
        rot = [math.radians(rotation_error_deg(Re, R)) ** 2 for Re, _ in estimates]
        trans = [math.radians(angle_deg(te, direction)) ** 2 for _, te in estimates]
        return (
            math.sqrt(np.mean(rot) / np.mean(crb_rot)),
            math.sqrt(np.mean(trans) / np.mean(crb_trans)),
            math.degrees(math.sqrt(np.mean(rot))),
            math.degrees(math.sqrt(np.mean(trans))),
        )

    print(
        f"\n{name}: {trials} scenes, 200 matches, 30 % outliers, {NOISE_PX} px; "
        f"refine loss={loss} (scale {loss_scale_px} px)"
    )

    def rms_deg(squares):
        return math.degrees(math.sqrt(np.mean(squares)))

    print(
        f"  CRB (structure marginalised): RMS rotation {rms_deg(crb_rot):.4f} deg, translation "
        f"direction {rms_deg(crb_trans):.4f} deg; refine_motion's own prediction "
        f"{rms_deg(pred_rot):.4f} / {rms_deg(pred_trans):.4f} deg"
    )
    print(
        f"  {'estimate':<37} {'rot / CRB':>9} {'t dir / CRB':>11} {'RMS rot deg':>11} "
        f"{'RMS t deg':>9}"
    )
    labels = {
        "linear": "before: linear TLSQ on inliers",
        "ransac": "before: RANSAC (pixel-weighted TLSQ)",
        "refined": "after: refine on RANSAC inliers",
        "reselected": "after: refine + inlier selection",
        "oracle": "refine on the true inliers",
    }
    for key, label in labels.items():
        a, b, c, d = ratios(rows[key])
        print(f"  {label:<37} {a:>9.3f} {b:>11.3f} {c:>11.4f} {d:>9.4f}")
    print(
        f"  inliers: RANSAC recall {np.mean(recall):.4f} (min {np.min(recall):.3f}), "
        f"precision {np.mean(precision):.4f}; after selection recall {np.mean(recall_final):.4f} "
        f"(min {np.min(recall_final):.3f}), precision {np.mean(precision_final):.4f}"
    )
    print(
        f"  median time: RANSAC {np.median(ms_ransac):.2f} ms, refine {np.median(ms_refine):.2f} "
        f"ms, refine with selection {np.median(ms_select):.2f} ms"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--loss", default="none", choices=["none", "huber", "cauchy"])
    parser.add_argument("--loss-scale-px", type=float, default=1.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    pin_to_one_core()
    for name, cam in [("paper hyperbolic", paper_camera()), ("parabolic b=20", parabolic_camera())]:
        run(name, cam, args.trials, args.loss, args.loss_scale_px, args.seed)


if __name__ == "__main__":
    main()
