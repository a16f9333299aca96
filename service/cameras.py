"""Camera models as JSON (the calibration records) and back to omnipolar cameras."""

from __future__ import annotations

import numpy as np

import omnipolar as op

_PARAMS = {
    "hyperbolic": ("a", "b"),
    "elliptic": ("a", "b"),
    "parabolic": ("b",),
    "unified": ("xi",),
}


def camera_to_model(camera) -> dict:
    """An omnipolar Camera -> the JSON of a calibration (see schemas.CameraModel)."""
    model = camera.model
    if model not in _PARAMS:
        raise ValueError(f"camera model {model!r} is not one of {sorted(_PARAMS)}")
    rim = getattr(camera, "rim_radius", None)
    return {
        "model": model,
        "mirror_params": [float(v) for v in camera.mirror_params],
        "K": np.asarray(camera.K, dtype=float).tolist(),
        "Rc": None if model == "unified" else np.asarray(camera.Rc, dtype=float).tolist(),
        "rim_radius_mm": None if rim is None or not np.isfinite(rim) else float(rim),
    }


def camera_from_model(model: dict):
    """The JSON of a calibration -> an omnipolar Camera; ValueError names what is wrong."""
    kind = model["model"]
    if kind not in _PARAMS:
        raise ValueError(f"camera model must be one of {sorted(_PARAMS)}, got {kind!r}")
    names = _PARAMS[kind]
    params = list(model["mirror_params"])
    if len(params) != len(names):
        raise ValueError(
            f"a {kind} camera takes mirror_params {list(names)} ({len(names)} "
            f"values), got {len(params)}"
        )
    K = np.asarray(model["K"], dtype=float)
    if kind == "unified":
        if model.get("Rc") is not None or model.get("rim_radius_mm") is not None:
            raise ValueError("a unified camera has no Rc and no rim_radius_mm (give null)")
        return op.UnifiedCamera(params[0], K)
    Rc = None if model.get("Rc") is None else np.asarray(model["Rc"], dtype=float)
    rim = model.get("rim_radius_mm")
    cls = {
        "hyperbolic": op.HyperbolicCamera,
        "elliptic": op.EllipticCamera,
        "parabolic": op.ParabolicCamera,
    }[kind]
    return cls(*params, K=K, Rc=Rc, rim_radius=rim)
