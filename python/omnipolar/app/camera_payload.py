"""A camera in the form in which it travels: the camera record (omnipolar.camera_record),
recorded in a sweep's sweep.json and carried by every batch task to the worker that rebuilds
it, distortion included.

Sweeps recorded before the record existed hold an older plain form (model, mirror_params, K,
Rc, rim_radius, no distortion); it is still read, so that their batches keep running.
"""

from __future__ import annotations

import numpy as np

import omnipolar as op
from omnipolar.camera_record import camera_record_from_dict, camera_record_to_dict

_PLAIN_PARAMETERS = {
    "hyperbolic": ("a", "b"),
    "elliptic": ("a", "b"),
    "parabolic": ("b",),
    "unified": ("xi",),
}


def camera_payload(cam, *, image_size=None) -> dict:
    """The camera record of `cam` as a dict (no native object travels between processes)."""
    return camera_record_to_dict(cam, image_size=image_size)


def camera_from_payload(payload: dict):
    """The camera that ``camera_payload`` (or a sweep before it) described; ValueError names
    what is wrong."""
    if isinstance(payload, dict) and "format" in payload:
        return camera_record_from_dict(payload, source="camera payload").camera
    return _camera_from_plain(payload)


def _camera_from_plain(payload) -> object:
    model = payload.get("model") if isinstance(payload, dict) else None
    if model not in _PLAIN_PARAMETERS:
        raise ValueError(
            f"camera payload: not a camera record, and model must be one of "
            f"{sorted(_PLAIN_PARAMETERS)}, got {model!r}"
        )
    names = _PLAIN_PARAMETERS[model]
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
    u' = (u + 0.5) factor - 0.5), e.g. the paper's 1024 px camera at 512 px. The distortion acts
    on normalised lens coordinates, so it carries over unchanged."""
    if not factor > 0:
        raise ValueError(f"scale factor must be > 0, got {factor}")
    record = camera_record_to_dict(cam)
    K = np.asarray(record["K"])
    K[:2, :] *= factor
    K[:2, 2] += 0.5 * factor - 0.5
    record["K"] = K.tolist()
    return camera_record_from_dict(record).camera
