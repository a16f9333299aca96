"""numpy values -> plain JSON: arrays become nested lists, NaN and infinities become null
(JSON has neither; a NaN row of a polyline is a break, a NaN epipole is one not imaged)."""

from __future__ import annotations

import math

import numpy as np


def jsonable(value):
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def polyline_json(points: np.ndarray) -> list:
    """An (M, 2) polyline with NaN rows -> [[u, v], ..., null, ...]: null marks a break."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    rows = points.tolist()
    for i in np.flatnonzero(~np.isfinite(points).all(axis=1)).tolist():
        rows[i] = None
    return rows
