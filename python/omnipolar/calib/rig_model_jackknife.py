"""The rig model's 1-sigmas counted by frames: a delete-one-frame jackknife.

    sigma, frames = frame_jackknife(refit, frame_a, frame_b, fit, turntable_axis, point_mm)

fit_rig_model takes every pair as an independent measurement. A batch's pairs share frames (a
5 x 7 sweep's 595 possible pairs come from 35 frames, each in 34 of them), so an error a frame
carries is counted once per pair that uses it, and the stated sigmas shrink with the number of
pairs rather than with what the frames hold. Leaving out one frame at a time, with every pair
that uses it, and refitting gives sigmas that count frames instead (docs/design.md §11).
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from omnipolar.calib.rig_model import RigModelFit, RigModelUndetermined, sigma_by_name


def tangent_coordinates(
    fit: RigModelFit, reference: RigModelFit, turntable_axis, turntable_point_mm
) -> np.ndarray:
    """`fit` against `reference` in the covariance's six coordinates (calib/rig_model_fit.h):
    offset (mm), the camera's rotation vector in the gauge frame (rad), the rail's azimuth and
    tilt (rad)."""
    axis = np.asarray(turntable_axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    offset = reference.viewpoint_mm - np.asarray(turntable_point_mm, dtype=float)
    radial = offset - (offset @ axis) * axis
    radial /= np.linalg.norm(radial)
    gauge = np.column_stack([radial, np.cross(axis, radial), axis])
    omega = gauge.T @ _log(fit.camera_rotation @ reference.camera_rotation.T)
    d = reference.rail_direction
    u = np.cross(axis, d)
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    rail = fit.rail_direction
    return np.array(
        [fit.viewpoint_offset_mm - reference.viewpoint_offset_mm, *omega, rail @ u, rail @ v]
    )


def frame_jackknife(
    refit: Callable[[np.ndarray], RigModelFit],
    frame_a,
    frame_b,
    reference: RigModelFit,
    turntable_axis,
    turntable_point_mm,
) -> tuple[dict[str, float], int]:
    """(1-sigmas keyed as fit.sigma, frames left out) from refit(keep), keep a boolean mask over
    the pairs. A frame whose pairs the rest cannot do without (the refit is undetermined) is not
    left out."""
    frame_a, frame_b = np.asarray(frame_a), np.asarray(frame_b)
    changes = []
    for frame in np.unique(np.concatenate([frame_a, frame_b])):
        keep = (frame_a != frame) & (frame_b != frame)
        try:
            fit = refit(keep)
        except RigModelUndetermined:
            continue
        changes.append(tangent_coordinates(fit, reference, turntable_axis, turntable_point_mm))
    n = len(changes)
    if n < 3:
        raise ValueError(f"a jackknife needs three frames that can be left out, the pairs had {n}")
    changes = np.array(changes)
    variance = (n - 1) / n * ((changes - changes.mean(axis=0)) ** 2).sum(axis=0)
    return sigma_by_name(np.sqrt(variance)), n


def _log(R: np.ndarray) -> np.ndarray:
    """The rotation vector of R (angles below pi)."""
    angle = math.acos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
    vee = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    return vee if angle < 1e-12 else vee * (angle / math.sin(angle))
