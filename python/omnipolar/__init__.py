"""omnipolar: capture, calibration and epipolar geometry for central catadioptric cameras.

The geometry follows Svoboda & Pajdla, *Epipolar Geometry for Central Catadioptric Cameras*
(IJCV 2002); conventions are in docs/design.md §2. Arrays are float64 numpy arrays; lengths in mm,
angles in radians, pixels (u = column, v = row).
"""

# The geometry is loaded on first use (PEP 562), so that a package that needs no C++, such as
# omnipolar.rig, imports without the extension and its camera stack (docs/design.md §1).
_GEOMETRY = (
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
    "feature_threads",
    "match_features",
    "refine_motion",
    "sampson_error_px",
    "select_motion",
    "set_feature_threads",
    "synthetic_scene",
)

# The camera record (omnipolar.camera_record), loaded on first use like the geometry it needs.
_RECORD = ("CameraRecord", "RimCircle", "load_camera", "load_camera_record", "save_camera")

__version__ = "0.1.0"

__all__ = [*_GEOMETRY, *_RECORD]


def __getattr__(name: str):
    if name in _GEOMETRY:
        from omnipolar import _core

        value = getattr(_core, name)
    elif name in _RECORD:
        from omnipolar import camera_record

        value = getattr(camera_record, name)
    else:
        raise AttributeError(f"module 'omnipolar' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
