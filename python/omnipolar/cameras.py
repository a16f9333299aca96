"""The cameras every part of omnipolar shares: the list of models (read from the bindings) and
the paper's camera, the default of the simulated bench."""

from __future__ import annotations

import numpy as np

import omnipolar._core as _core

# Model names in the C++ list's order (geometry/mirror_models.h): the one list that the CLI,
# the service's schemas and the calibration read.
CAMERA_MODELS: tuple[str, ...] = tuple(_core.camera_models())
# Each model's mirror parameters in its order, the unit in the name: a_mm, b_mm / b_mm / xi.
CAMERA_PARAMETERS: dict[str, tuple[str, ...]] = dict(_core.camera_model_parameters())
_CLASSES = {
    "hyperbolic": _core.HyperbolicCamera,
    "elliptic": _core.EllipticCamera,
    "parabolic": _core.ParabolicCamera,
    "unified": _core.UnifiedCamera,
}

PAPER_IMAGE_SIZE_PX = 1024


def paper_camera() -> _core.HyperbolicCamera:
    """The paper's hyperbolic mirror (a = 28.1 mm, b = 23.4 mm) with f chosen so that its 30 mm
    rim fills a 1024 x 1024 frame: the sim's camera unless another is given."""
    K = np.array([[1300.0, 0.0, 511.5], [0.0, 1300.0, 511.5], [0.0, 0.0, 1.0]])
    return _core.HyperbolicCamera(a=28.1, b=23.4, K=K, rim_radius=30.0)


def make_camera(
    model: str, params, K, *, Rc=None, rim_radius_mm=None, distortion=None
) -> _core.Camera:
    """The camera of `model` (one of CAMERA_MODELS) with its mirror parameters in the model's
    order (CAMERA_PARAMETERS), the lens (K, Rc, distortion (k1, k2, p1, p2)) and the mirror rim
    (mm; None: unbounded). The unified model has no Rc and no rim: Rc must be None or the
    identity and rim_radius_mm None. ValueError names what is wrong."""
    if model not in CAMERA_MODELS:
        raise ValueError(f"camera model must be one of {list(CAMERA_MODELS)}, got {model!r}")
    params = [float(v) for v in params]
    names = CAMERA_PARAMETERS[model]
    if len(params) != len(names):
        raise ValueError(
            f"a {model} camera takes the parameters {list(names)}, got {len(params)} values"
        )
    if model == "unified":
        if Rc is not None and not np.array_equal(np.asarray(Rc, dtype=float), np.eye(3)):
            raise ValueError(f"a unified camera has no Rc (give the identity), got {Rc!r}")
        if rim_radius_mm is not None:
            raise ValueError(f"a unified camera has no rim, got rim_radius_mm = {rim_radius_mm}")
        return _core.UnifiedCamera(params[0], K, distortion=distortion)
    return _CLASSES[model](*params, K=K, Rc=Rc, rim_radius=rim_radius_mm, distortion=distortion)


def with_lens_and_rim(camera, *, distortion=None, rim_radius_mm=None) -> _core.Camera:
    """The same camera with another lens distortion (k1, k2, p1, p2) and/or mirror rim (mm);
    what is not given (None) is kept."""
    return make_camera(
        camera.model,
        camera.mirror_params,
        camera.K,
        Rc=camera.Rc,
        rim_radius_mm=camera.rim_radius if rim_radius_mm is None else rim_radius_mm,
        distortion=camera.distortion if distortion is None else [float(v) for v in distortion],
    )
