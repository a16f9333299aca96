"""A camera as a JSON-able dict, the form in which it travels: recorded in a sweep's
sweep.json and carried by every batch task to the worker that rebuilds it.

This is the one place that knows the form (model name, mirror parameters, K, Rc, rim), so that
it can become the project's versioned camera record without touching its callers.
"""

from __future__ import annotations

import numpy as np

import omnipolar as op

_MIRROR_PARAMETERS = {
    "hyperbolic": ("a", "b"),
    "elliptic": ("a", "b"),
    "parabolic": ("b",),
    "unified": ("xi",),
}


def camera_payload(cam) -> dict:
    """The camera as plain data (no native object travels between processes)."""
    payload = {
        "model": cam.model,
        "mirror_params": [float(v) for v in cam.mirror_params],
        "K": np.asarray(cam.K, dtype=float).tolist(),
    }
    if cam.model != "unified":
        payload["Rc"] = np.asarray(cam.Rc, dtype=float).tolist()
        payload["rim_radius"] = cam.rim_radius
    return payload


def camera_from_payload(payload: dict):
    """The camera that ``camera_payload`` described; ValueError names what is missing."""
    model = payload.get("model") if isinstance(payload, dict) else None
    if model not in _MIRROR_PARAMETERS:
        raise ValueError(
            f"camera payload: model must be one of {sorted(_MIRROR_PARAMETERS)}, got {model!r}"
        )
    names = _MIRROR_PARAMETERS[model]
    values = payload.get("mirror_params")
    if not isinstance(values, list) or len(values) != len(names):
        raise ValueError(
            f"camera payload: a {model} camera needs mirror_params {list(names)}, got {values!r}"
        )
    K = np.asarray(payload.get("K"), dtype=float)
    if model == "unified":
        return op.UnifiedCamera(xi=values[0], K=K)
    options = {"K": K, "Rc": np.asarray(payload.get("Rc", np.eye(3)), dtype=float)}
    if payload.get("rim_radius") is not None:
        options["rim_radius"] = float(payload["rim_radius"])
    cls = {
        "hyperbolic": op.HyperbolicCamera,
        "elliptic": op.EllipticCamera,
        "parabolic": op.ParabolicCamera,
    }[model]
    return cls(**dict(zip(names, values, strict=True)), **options)


def scaled_camera(cam, factor: float):
    """The same camera imaged at ``factor`` times the resolution (pixel centres at integers:
    u' = (u + 0.5) factor - 0.5), e.g. the paper's 1024 px camera at 512 px."""
    if not factor > 0:
        raise ValueError(f"scale factor must be > 0, got {factor}")
    payload = camera_payload(cam)
    K = np.asarray(payload["K"])
    K[:2, :] *= factor
    K[:2, 2] += 0.5 * factor - 0.5
    payload["K"] = K.tolist()
    return camera_from_payload(payload)
