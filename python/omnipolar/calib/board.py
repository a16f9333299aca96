"""Checkerboard calibration of every camera model (Ceres, calib/calibrate.h), and interop.

    result = calib.calibrate(object_points, image_points, model="hyperbolic",
                             image_size=(1280, 1024))
    result.camera, result.rms_px, result.per_view_rms_px, result.poses, result.covariance

Gauge (what images cannot tell): the mirror's scale. Hyperbolic / elliptic hold
a = mirror_scale_mm and estimate b; parabolic holds b (only f b is observable); give your
mirror's data-sheet value, else 1 mm is used and only the shape (b / a) means something. The
lens tilt Rc has two parameters (a turn about the axis is a board pose). With
``distortion="radtan"`` the lens distortion (k1, k2, p1, p2, OpenCV's) is fitted too; the camera
carries it (``result.camera.distortion``, also ``result.distortion``), so ``result.camera.project``
gives the real pixels, and ``result.record()`` is the camera record (omnipolar.save_camera) with
the image size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omnipolar._core import calib as _calib
from omnipolar.calib.interop import *  # noqa: F401,F403
from omnipolar.calib.interop import __all__ as _interop_all
from omnipolar.camera_record import CameraRecord, as_rim_circle
from omnipolar.cameras import CAMERA_MODELS

__all__ = ["CalibrationResult", "calibrate", *_interop_all]


@dataclass
class CalibrationResult:
    """The fitted camera, the board poses (X_F = R X_board + t, mm) and the fit's quality."""

    camera: object  # HyperbolicCamera | EllipticCamera | ParabolicCamera | UnifiedCamera
    distortion: np.ndarray  # (4,) k1, k2, p1, p2: camera.distortion (zeros unless "radtan")
    rms_px: float  # RMS of the per-corner residual norm over the used views
    per_view_rms_px: list  # one float per input view, nan for a rejected view
    poses: list  # (R (3,3), t (3,)) per input view, None for a rejected view
    covariance: np.ndarray  # (P, P) of the free intrinsics, in parameter_names' order
    parameter_names: list
    rejected: list  # (view index, reason)
    corners_used: int
    iterations: int
    converged: bool
    solver_message: str
    image_size: tuple
    rim_rms_px: float = math.nan  # with `rim`: the imaged rim's RMS distance from its circle
    # calibrate_scene with rig_poses: (R, t) of the camera <- the rig's believed camera
    rig_correction: tuple | None = None

    def record(self, rim=None) -> CameraRecord:
        """The camera record of the fitted camera, with the image size and (when given) the
        rim circle fitted in the images."""
        return CameraRecord(self.camera, tuple(self.image_size), as_rim_circle(rim))

    @property
    def sigmas(self) -> dict:
        """Standard deviation of each free intrinsic parameter (its unit: px, mm, rad)."""
        if self.covariance.size == 0:
            return {}
        return dict(zip(self.parameter_names, np.sqrt(np.diag(self.covariance)).tolist()))

    def to_dict(self) -> dict:
        """JSON-ready: lists and floats only (nan as None)."""

        def num(v):
            return None if v is None or not math.isfinite(v) else float(v)

        cam = self.camera
        return {
            "model": cam.model,
            "mirror_params": [float(v) for v in cam.mirror_params],
            "K": cam.K.tolist(),
            "Rc": cam.Rc.tolist(),
            "distortion": self.distortion.tolist(),
            "image_size": list(self.image_size),
            "rms_px": float(self.rms_px),
            "per_view_rms_px": [num(v) for v in self.per_view_rms_px],
            "poses": [
                None if p is None else {"R": p[0].tolist(), "t_mm": p[1].tolist()}
                for p in self.poses
            ],
            "covariance": self.covariance.tolist(),
            "parameter_names": list(self.parameter_names),
            "sigmas": self.sigmas,
            "rejected": [{"view": int(i), "reason": r} for i, r in self.rejected],
            "corners_used": self.corners_used,
            "iterations": self.iterations,
            "converged": self.converged,
            "solver_message": self.solver_message,
            "rim_rms_px": num(self.rim_rms_px),
            "rig_correction": None
            if self.rig_correction is None
            else {
                "R": np.asarray(self.rig_correction[0]).tolist(),
                "t_mm": np.asarray(self.rig_correction[1]).tolist(),
            },
        }


def rim_observation(rim, rim_radius_mm) -> tuple | None:
    """The binding's rim: (centre u, centre v, radius px, rim radius mm), or None."""
    if (rim is None) != (rim_radius_mm is None):
        raise ValueError(
            "rim and rim_radius_mm go together (the circle and its size on the mirror)"
        )
    if rim is None:
        return None
    return (float(rim.center[0]), float(rim.center[1]), float(rim.radius), float(rim_radius_mm))


def calibrate(
    object_points,
    image_points,
    model: str = "unified",
    image_size=None,
    initial=None,
    loss: str = "huber",
    loss_scale_px: float = 1.0,
    distortion: str = "none",
    fix_skew: bool = False,
    fix_tilt: bool = False,
    fix_xi: float | None = None,
    mirror_scale_mm: float | None = None,
    max_iterations: int = 200,
    rim=None,
    rim_radius_mm: float | None = None,
) -> CalibrationResult:
    """Calibrates `model` from views of a planar board.

    object_points: list of (M, 3) board corners (mm, Z = 0); image_points: list of (M, 2) pixels
    (u = column, v = row), None or empty where the detection failed, NaN rows for missed
    corners. image_size: (width, height) px. initial: a Camera to start from (else a search).
    loss: "huber" | "cauchy" | "squared", leaving the quadratic at loss_scale_px.
    distortion: "none" | "radtan". rim: the mirror rim's circle fitted in the images (.center,
    .radius px; fit_rim's), with rim_radius_mm the rim's radius on the mirror (data sheet,
    in mirror_scale_mm's gauge): the imaged rim must fall on that circle, which pins the
    principal point (mirror models; docs/design.md §7). Raises ValueError on inconsistent input.
    """
    if model not in CAMERA_MODELS:
        raise ValueError(f"model must be one of {CAMERA_MODELS}, got {model!r}")
    if image_size is None or len(image_size) != 2:
        raise ValueError(f"image_size must be (width, height) in px, got {image_size!r}")
    w, h = (int(v) for v in image_size)
    object_points, image_points = list(object_points), list(image_points)
    raw = _calib._calibrate(
        object_points,
        image_points,
        model,
        (w, h),
        initial,
        loss,
        float(loss_scale_px),
        distortion,
        bool(fix_skew),
        bool(fix_tilt),
        fix_xi,
        mirror_scale_mm,
        int(max_iterations),
        rim_observation(rim, rim_radius_mm),
    )
    return CalibrationResult(
        camera=raw["camera"],
        distortion=raw["distortion"],
        rms_px=raw["rms_px"],
        per_view_rms_px=list(raw["per_view_rms_px"]),
        poses=list(raw["poses"]),
        covariance=raw["covariance"],
        parameter_names=list(raw["parameter_names"]),
        rejected=[tuple(r) for r in raw["rejected"]],
        corners_used=raw["corners_used"],
        iterations=raw["iterations"],
        converged=raw["converged"],
        solver_message=raw["solver_message"],
        image_size=(w, h),
        rim_rms_px=raw["rim_rms_px"],
    )
