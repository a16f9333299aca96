"""Cameras shared by the Python tests: one per model, with skew, non-square pixels and tilt."""

import math

import numpy as np
import pytest

import omnipolar as op


def rotation(axis, angle_rad):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle_rad) * K + (1 - math.cos(angle_rad)) * K @ K


def rim_circle(camera, radius_offset_px=0.0):
    """The circle through the camera's rim pixels (an algebraic fit: they lie on one), as
    calib.fit_rim gives it (.center, .radius)."""
    from types import SimpleNamespace

    u = camera.rim_pixels(360)
    A = np.column_stack([2 * u, np.ones(len(u))])
    x = np.linalg.lstsq(A, (u**2).sum(axis=1), rcond=None)[0]
    return SimpleNamespace(
        center=x[:2], radius=float(np.sqrt(x[2] + x[:2] @ x[:2])) + radius_offset_px
    )


def intrinsics(f, skew=0.0, aspect=1.0, c=(512.0, 510.0)):
    return np.array([[f, skew, c[0]], [0.0, f * aspect, c[1]], [0.0, 0.0, 1.0]])


CAMERAS = {
    "hyperbolic": lambda: op.HyperbolicCamera(
        a=28.1,
        b=23.4,
        K=intrinsics(1300, 0.8, 0.992),
        Rc=rotation([1, 0.3, 0], 0.01),
        rim_radius=30.0,
    ),
    "elliptic": lambda: op.EllipticCamera(
        a=30.0, b=20.0, K=intrinsics(540, 0.3, 0.993), Rc=rotation([0.2, 1, 0], 0.008)
    ),
    "parabolic": lambda: op.ParabolicCamera(
        b=20.0, K=intrinsics(12.0, 0.01, 1.008), Rc=rotation([0, 0, 1], 0.17), rim_radius=40.0
    ),
    "unified": lambda: op.UnifiedCamera(xi=0.9, K=intrinsics(300, 0.2, 1.003)),
}


@pytest.fixture(params=sorted(CAMERAS))
def camera(request):
    return CAMERAS[request.param]()


@pytest.fixture
def motion():
    return rotation([-0.2, 0.1, 1.0], 0.4), np.array([250.0, -140.0, 60.0])
