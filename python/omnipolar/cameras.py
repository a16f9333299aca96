"""The cameras every part of omnipolar shares: the list of models (read from the bindings) and
the paper's camera, the default of the simulated bench."""

from __future__ import annotations

import numpy as np

from omnipolar import _core

# Model names in the C++ list's order (geometry/mirror_models.h): the one list that the CLI,
# the service's schemas and the calibration read.
CAMERA_MODELS: tuple[str, ...] = tuple(_core.camera_models())

PAPER_IMAGE_SIZE_PX = 1024


def paper_camera() -> _core.HyperbolicCamera:
    """The paper's hyperbolic mirror (a = 28.1 mm, b = 23.4 mm) with f chosen so that its 30 mm
    rim fills a 1024 x 1024 frame: the sim's camera unless another is given."""
    K = np.array([[1300.0, 0.0, 511.5], [0.0, 1300.0, 511.5], [0.0, 0.0, 1.0]])
    return _core.HyperbolicCamera(a=28.1, b=23.4, K=K, rim_radius=30.0)
