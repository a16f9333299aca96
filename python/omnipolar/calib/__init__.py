"""omnipolar.calib: the mirror rim, the rendered pattern of Fig. 7, alignment, calibration.

from omnipolar import calib
rim = calib.fit_rim(image)   # .center (u, v), .radius, .center_sigma, .radius_sigma, .points
"""

from omnipolar._core.calib import detect_corners  # noqa: F401  (checkerboard corners)
from omnipolar.calib.alignment import *  # noqa: F401,F403  (alignment to a target)
from omnipolar.calib.board import *  # noqa: F401,F403  (checkerboard calibration, interop)
from omnipolar.calib.rig_model import (  # noqa: F401  (the rig model from the camera's motions)
    RigModelFit,
    RigModelUndetermined,
    fit_rig_model,
)
from omnipolar.calib.rim import *  # noqa: F401,F403  (rim fit, pattern, alignment)
from omnipolar.calib.scene import calibrate_scene  # noqa: F401  (boards fixed in one scene)
from omnipolar.calib.target import *  # noqa: F401,F403  (alignment targets, TOML files)
