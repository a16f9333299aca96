"""The rig model of a rail + turntable bench from the camera's own motions (hand-eye).

    from omnipolar import calib
    fit = calib.fit_rig_model(rail_a_mm, turntable_a_deg, rail_b_mm, turntable_b_deg, R, t,
                              rotation_covariance, sigma_translation_deg,
                              turntable_axis=[0, 0, 1], turntable_point_mm=[0, 0, 0],
                              viewpoint_direction=[1, 0, 0], viewpoint_height_mm=0.0)
    fit.viewpoint_offset_mm, fit.sigma["viewpoint_offset_mm"], fit.camera_rotation, ...

One row per pair of frames: the rig's readings at both frames and the motion the pipeline
measured (X_b = R (X_a - t), t unit, the pipeline's rotation covariance in rad^2 and its
translation sigma). The turntable axis, its point, the direction about the axis in which the
viewpoint lies and its height along the axis fix the base frame: no motion can tell them
(calib/rig_model_fit.h). Degenerate sweeps raise ``RigModelUndetermined`` naming the
parameters they cannot determine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from omnipolar import _core

# The fitted parameters, in the covariance's order (mm, then radians).
PARAMETERS: tuple[str, ...] = tuple(_core.calib.RIG_MODEL_PARAMETERS)
_DESCRIPTIONS = {
    "viewpoint_offset_mm": "the viewpoint's offset from the turntable axis (mm)",
    "camera_rotation_radial": "the camera's tilt about the offset's direction",
    "camera_rotation_tangential": "the camera's tilt about the direction normal to the offset",
    "camera_rotation_axial": "the camera's turn about the turntable axis",
    "rail_azimuth": "the rail's direction about the turntable axis",
    "rail_tilt": "the rail's tilt out of the turntable's plane",
}


class RigModelUndetermined(ValueError):
    """The pairs cannot determine some parameters; ``parameters`` names them."""

    def __init__(self, parameters: list[str], reason: str) -> None:
        described = "; ".join(f"{p} ({_DESCRIPTIONS.get(p, p)})" for p in parameters)
        super().__init__(f"the sweep does not determine {described}: {reason}")
        self.parameters = list(parameters)
        self.reason = reason


@dataclass(frozen=True)
class RigModelFit:
    viewpoint_offset_mm: float
    viewpoint_mm: np.ndarray  # (3,) base frame
    camera_rotation: np.ndarray  # (3, 3) camera -> base at the zero pose
    rail_direction: np.ndarray  # (3,) unit, base frame
    covariance: np.ndarray  # (6, 6) in PARAMETERS' order: mm, then rad
    sigma: dict[str, float]  # 1-sigma per parameter: viewpoint_offset_mm, the rest *_deg
    variance_factor: float  # the common factor the pairs' covariances were scaled by
    rms_rotation_residual_deg: float
    rms_translation_residual_deg: float
    num_pairs: int


def fit_rig_model(
    rail_a_mm,
    turntable_a_deg,
    rail_b_mm,
    turntable_b_deg,
    R,
    t,
    rotation_covariance,
    sigma_translation_deg,
    *,
    turntable_axis=(0.0, 0.0, 1.0),
    turntable_point_mm=(0.0, 0.0, 0.0),
    viewpoint_direction=(1.0, 0.0, 0.0),
    viewpoint_height_mm: float = 0.0,
) -> RigModelFit:
    """Fit the rig model to N pairs: readings (N,), R (N, 3, 3), t (N, 3) unit,
    rotation_covariance (N, 3, 3) rad^2, sigma_translation_deg (N,)."""
    readings = np.column_stack(
        [
            np.asarray(rail_a_mm, dtype=float),
            np.radians(np.asarray(turntable_a_deg, dtype=float)),
            np.asarray(rail_b_mm, dtype=float),
            np.radians(np.asarray(turntable_b_deg, dtype=float)),
        ]
    )
    n = len(readings)
    R = _per_pair(R, (3, 3), n, "R")
    cov = _per_pair(rotation_covariance, (3, 3), n, "rotation_covariance")
    t = _per_pair(t, (3,), n, "t")
    sigma_t = np.radians(np.asarray(sigma_translation_deg, dtype=float).reshape(-1, 1))
    answer = _core.calib.fit_rig_model(
        readings,
        R.reshape(n, 9),
        t,
        cov.reshape(n, 9),
        sigma_t,
        turntable_axis,
        turntable_point_mm,
        viewpoint_direction,
        float(viewpoint_height_mm),
    )
    if not answer["determined"]:
        raise RigModelUndetermined(answer["undetermined"], answer["message"])
    sigma = np.asarray(answer["sigma"])
    return RigModelFit(
        viewpoint_offset_mm=float(answer["viewpoint_offset_mm"]),
        viewpoint_mm=np.asarray(answer["viewpoint_mm"]),
        camera_rotation=np.asarray(answer["camera_rotation"]),
        rail_direction=np.asarray(answer["rail_direction"]),
        covariance=np.asarray(answer["covariance"]),
        sigma=sigma_by_name(sigma),
        variance_factor=float(answer["variance_factor"]),
        rms_rotation_residual_deg=float(answer["rms_rotation_residual_deg"]),
        rms_translation_residual_deg=float(answer["rms_translation_residual_deg"]),
        num_pairs=int(answer["num_pairs"]),
    )


def sigma_by_name(sigma) -> dict[str, float]:
    """Six 1-sigmas in PARAMETERS' order (mm, then rad) as fit.sigma holds them (mm, then deg)."""
    return {
        name if k == 0 else f"{name}_deg": float(sigma[k] if k == 0 else math.degrees(sigma[k]))
        for k, name in enumerate(PARAMETERS)
    }


def _per_pair(values, shape: tuple[int, ...], n: int, name: str) -> np.ndarray:
    array = np.asarray(values, dtype=float)
    if array.shape != (n, *shape):
        raise ValueError(f"{name} must have shape {(n, *shape)} (one per pair), got {array.shape}")
    return array
