"""Errors between an estimated motion and the truth, in degrees: the one definition that the
session, the service, the benchmarks and the tests share."""

from __future__ import annotations

import math

import numpy as np


def rotation_error_deg(R_est: np.ndarray, R_true: np.ndarray) -> float:
    """The angle of the rotation R_est^T R_true (0 when they agree)."""
    cosine = (np.trace(np.asarray(R_est).T @ np.asarray(R_true)) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, float(cosine)))))


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    """The angle between two directions (e.g. translation directions); NaN for a zero vector."""
    norm = float(np.linalg.norm(a) * np.linalg.norm(b))
    if norm == 0.0:
        return float("nan")
    return math.degrees(math.acos(min(1.0, max(-1.0, float(np.dot(a, b)) / norm))))
