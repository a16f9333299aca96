"""omnipolar: capture, calibration and epipolar geometry for central catadioptric cameras.

The geometry follows Svoboda & Pajdla, *Epipolar Geometry for Central Catadioptric Cameras*
(IJCV 2002); conventions are in DESIGN.md §2. Arrays are float64 numpy arrays; lengths in mm,
angles in radians, pixels (u = column, v = row).
"""

from omnipolar._core import (
    Camera,
    EllipticCamera,
    HyperbolicCamera,
    ParabolicCamera,
    UnifiedCamera,
    annulus_mask,
    conic_distance,
    conic_kind,
    decompose_essential,
    epipolar_arc,
    epipolar_conic,
    epipoles,
    essential_from_motion,
    estimate_essential,
    estimate_essential_robust,
    match_features,
    refine_motion,
    sampson_error_px,
    select_motion,
    synthetic_scene,
)

__version__ = "0.1.0"

__all__ = [
    "Camera",
    "EllipticCamera",
    "HyperbolicCamera",
    "ParabolicCamera",
    "UnifiedCamera",
    "annulus_mask",
    "conic_distance",
    "conic_kind",
    "decompose_essential",
    "epipolar_arc",
    "epipolar_conic",
    "epipoles",
    "essential_from_motion",
    "estimate_essential",
    "estimate_essential_robust",
    "match_features",
    "refine_motion",
    "sampson_error_px",
    "select_motion",
    "synthetic_scene",
]
