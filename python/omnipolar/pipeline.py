"""The two-view pipeline: from a pair of catadioptric frames to E, the motion and the conics.

    from omnipolar import pipeline
    result = pipeline.estimate_pair(image_a, image_b, cam_a, cam_b, points=clicks)
    result.R, result.t, result.inliers, result.conics, result.timings_ms
    result.to_dict()                    # JSON-able

Stages (each timed): features in the mirror annulus matched mutually with a ratio test
(``op.match_features``, C++) -> robust E over bearings on the whole sphere scored in pixels
(``op.estimate_essential_robust``) -> refinement of (R, t on the unit sphere) by Ceres on the
inliers' pixel Sampson error, with its covariance (``op.refine_motion``) -> residuals, epipoles,
conics and physical arcs under the refined motion. Residuals are the first-order geometric
error of each pair in pixels (both images' noise), the quantity the refinement minimises.

A camera with lens distortion (its ``distortion``) goes through it at every stage: features,
residuals, epipoles and arcs are in the image's real pixels; the conic matrices are the paper's
exact conics in B's undistorted pixels (``cam_b.undistort_pixels`` maps a real pixel there, so
``op.conic_distance(A, cam_b.undistort_pixels(u))`` measures a pixel against one). RANSAC scores
its pairs in undistorted pixels; the refinement and the residuals are in real ones.
Manual correspondences (``matches=``, e.g. pairs a person clicked) skip the first stage and go
through the same estimator.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

import omnipolar as op

MIN_PAIRS = 8


class PairError(ValueError):
    """The pair gives no motion: too few matches, mostly outliers, or no baseline."""


@dataclass(frozen=True)
class PairOptions:
    detector: str = "akaze"
    ratio: float = 0.8
    # Features on the image reduced downscale x downscale (1: full resolution). Full resolution
    # costs ~4.5x the time and gives 3x the matches and 2.5x smaller motion errors; the reduced
    # image's also share a systematic part across pairs (docs/design.md §11).
    downscale: int = 2
    threshold_px: float = 2.0  # RANSAC inlier threshold, distance from the epipolar conics
    inlier_threshold_sigma: float = 3.0  # refinement's inlier re-selection, in noise sigmas
    seed: int = 0
    arc_samples: int = 256


@dataclass
class PairResult:
    E: np.ndarray  # R [t]x scaled to unit Frobenius norm
    R: np.ndarray
    t: np.ndarray  # unit: the direction of camera B's centre in A's frame
    u_a: np.ndarray  # (N, 2) px, every match
    u_b: np.ndarray
    inliers: np.ndarray  # (N,) bool, as the refinement re-selected them
    residuals_px: np.ndarray  # (N,) geometric (Sampson) pixel error, refined motion
    covariance: np.ndarray  # (5, 5): rotation vector (rad), t tangent (rad)
    sigma_rotation_deg: float
    sigma_translation_deg: float
    epipoles_a: np.ndarray  # (2, 2) real px, images of +-t's line in A
    epipoles_b: np.ndarray
    points: np.ndarray  # (M, 2) px in A, the points whose conics are given
    conics: np.ndarray  # (M, 3, 3) in B's undistorted pixels (its real ones without distortion)
    conic_kinds: list[str]
    arcs: list[np.ndarray]  # physical arcs in B, real px, (K, 2) with NaN rows between pieces
    manual: bool
    timings_ms: dict[str, float] = field(default_factory=dict)

    @property
    def num_inliers(self) -> int:
        return int(self.inliers.sum())

    @property
    def median_residual_px(self) -> float:
        return float(np.median(self.residuals_px[self.inliers]))

    def to_dict(self) -> dict:
        return {
            "E": _listed(self.E),
            "R": _listed(self.R),
            "t": _listed(self.t),
            "matches": int(len(self.u_a)),
            "num_inliers": self.num_inliers,
            "inliers": [bool(v) for v in self.inliers],
            "u_a": _listed(self.u_a),
            "u_b": _listed(self.u_b),
            "residuals_px": _listed(self.residuals_px),
            "median_residual_px": self.median_residual_px,
            "covariance": _listed(self.covariance),
            "sigma_rotation_deg": self.sigma_rotation_deg,
            "sigma_translation_deg": self.sigma_translation_deg,
            "epipoles_a": _listed(self.epipoles_a),
            "epipoles_b": _listed(self.epipoles_b),
            "points": _listed(self.points),
            "conics": _listed(self.conics),
            "conic_kinds": list(self.conic_kinds),
            "arcs": [_listed(a) for a in self.arcs],
            "manual": self.manual,
            "timings_ms": dict(self.timings_ms),
        }


def estimate_pair(
    image_a: np.ndarray | None,
    image_b: np.ndarray | None,
    cam_a,
    cam_b,
    *,
    matches: tuple[np.ndarray, np.ndarray] | None = None,
    points: np.ndarray | None = None,
    options: PairOptions | None = None,
    progress: Callable[[str, float], None] | None = None,
) -> PairResult:
    """E, (R, t), inliers, covariance and conics for a frame pair. ``matches`` (u_a, u_b),
    each (N, 2) px, replaces feature matching (the images may then be None). ``points``: (M, 2)
    px in image A whose conics and arcs in B are returned. ``progress(stage, fraction)`` is
    called as the stages finish."""
    options = options or PairOptions()
    report = progress or (lambda stage, fraction: None)
    timings: dict[str, float] = {}
    start = time.perf_counter()

    if matches is None:
        if image_a is None or image_b is None:
            raise ValueError("estimate_pair needs two images, or matches=(u_a, u_b)")
        clock = time.perf_counter()
        found = op.match_features(
            image_a,
            image_b,
            cam_a,
            cam_b,
            detector=options.detector,
            ratio=options.ratio,
            downscale=options.downscale,
        )
        u_a, u_b = found["u1"], found["u2"]
        timings["features"] = _ms_since(clock)
    else:
        u_a, u_b = _manual_matches(matches)
        timings["features"] = 0.0
    report("features", 0.25)
    if len(u_a) < MIN_PAIRS:
        raise PairError(f"{len(u_a)} matches, at least {MIN_PAIRS} are needed")

    clock = time.perf_counter()
    try:
        robust = op.estimate_essential_robust(
            u_a, u_b, cam_a, cam_b, threshold_px=options.threshold_px, seed=options.seed
        )
    except ValueError as error:
        raise PairError(f"robust E failed on {len(u_a)} matches: {error}") from error
    timings["robust"] = _ms_since(clock)
    _refuse_pure_rotation(
        u_a[robust["inliers"]], u_b[robust["inliers"]], cam_a, cam_b, options.threshold_px
    )
    report("robust", 0.5)

    clock = time.perf_counter()
    # All matches with RANSAC's mask: the refinement re-selects inliers by their leave-one-out
    # pixel residual (3 sigma) and positive depth, so that high-leverage false positives drop
    # out and missed inliers come back (bench/accuracy_vs_crb.py: 2.2x -> 1.09x the CRB).
    try:
        refined = op.refine_motion(
            robust["R"],
            robust["t"],
            u_a,
            u_b,
            cam_a,
            cam_b,
            inliers=robust["inliers"],
            inlier_threshold_sigma=options.inlier_threshold_sigma,
        )
    except ValueError as error:
        raise PairError(f"refinement failed: {error}") from error
    E = refined["E"] / np.linalg.norm(refined["E"])  # unit Frobenius norm, as estimate_essential
    inliers = refined["inliers"]
    residuals = np.abs(refined["residuals_px"])
    timings["refine"] = _ms_since(clock)
    report("refine", 0.75)

    clock = time.perf_counter()
    R, t = refined["R"], refined["t"]
    e_a, e_b = op.epipoles(E, cam_a, cam_b)
    points = np.zeros((0, 2)) if points is None else _points(points, "points")
    conics = op.epipolar_conic(E, points, cam_a, cam_b) if len(points) else np.zeros((0, 3, 3))
    kinds = [op.conic_kind(A) for A in conics]
    arcs = [
        op.epipolar_arc(E, p, cam_a, cam_b, R=R, t=t, samples=options.arc_samples) for p in points
    ]
    timings["conics"] = _ms_since(clock)
    timings["total"] = _ms_since(start)
    report("done", 1.0)
    return PairResult(
        E=E,
        R=R,
        t=t,
        u_a=u_a,
        u_b=u_b,
        inliers=inliers,
        residuals_px=residuals,
        covariance=refined["covariance"],
        sigma_rotation_deg=refined["sigma_rotation_deg"],
        sigma_translation_deg=refined["sigma_translation_deg"],
        epipoles_a=e_a,
        epipoles_b=e_b,
        points=points,
        conics=conics,
        conic_kinds=kinds,
        arcs=arcs,
        manual=matches is not None,
        timings_ms=timings,
    )


def conic_for_point(
    E: np.ndarray,
    u_a,
    cam_a,
    cam_b,
    R: np.ndarray | None = None,
    t: np.ndarray | None = None,
    samples: int = 256,
) -> dict:
    """The epipolar conic in image B of pixel u_a of image A (in B's undistorted pixels), its
    kind, its physical arc (real pixels; the imaged part of the whole conic when R, t are not
    given) and B's epipoles (real pixels)."""
    u = _points(u_a, "u_a").reshape(-1)
    if u.shape != (2,):
        raise ValueError(f"u_a must be one pixel (2,), got shape {np.shape(u_a)}")
    conic = op.epipolar_conic(E, u, cam_a, cam_b)
    return {
        "conic": conic,
        "kind": op.conic_kind(conic),
        "arc": op.epipolar_arc(E, u, cam_a, cam_b, R=R, t=t, samples=samples),
        "epipoles_b": op.epipoles(E, cam_a, cam_b)[1],
    }


def _refuse_pure_rotation(u_a, u_b, cam_a, cam_b, threshold_px: float) -> None:
    """A pair a rotation alone explains has no baseline: E (and t) are then undetermined."""
    x_a, x_b = cam_a.bearing(u_a), cam_b.bearing(u_b)
    U, _, Vt = np.linalg.svd(x_b.T @ x_a)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt  # Kabsch: x_b ~ R x_a
    moved = cam_b.project(x_a @ R.T)
    error = np.linalg.norm(moved - u_b, axis=1)
    error = error[np.isfinite(error)]
    if len(error) and np.median(error) < threshold_px:
        raise PairError(
            f"no baseline: a pure rotation explains the {len(u_a)} inliers to a median "
            f"{np.median(error):.2f} px (threshold {threshold_px} px); move the rig along the "
            "rail between the frames"
        )


def _manual_matches(matches) -> tuple[np.ndarray, np.ndarray]:
    try:
        u_a, u_b = matches
    except (TypeError, ValueError):
        raise ValueError("matches must be a pair (u_a, u_b) of (N, 2) pixel arrays") from None
    u_a, u_b = _points(u_a, "u_a"), _points(u_b, "u_b")
    if len(u_a) != len(u_b):
        raise ValueError(f"u_a and u_b must have as many rows, got {len(u_a)} and {len(u_b)}")
    return u_a, u_b


def _points(values, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64)
    if array.ndim == 1 and array.shape == (2,):
        array = array[None]
    if array.ndim != 2 or array.shape[1] != 2:
        raise ValueError(f"{name} must be (N, 2) pixels, got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} has non-finite values")
    return array


def _listed(array) -> list | float | None:
    """A JSON-able copy: NaN and infinities become None."""
    values = np.asarray(array, dtype=np.float64).tolist()
    return _clean(values)


def _clean(value):
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value if math.isfinite(value) else None


def _ms_since(clock: float) -> float:
    return (time.perf_counter() - clock) * 1000.0
