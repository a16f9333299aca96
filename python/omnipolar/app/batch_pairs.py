"""Which pairs of a sweep's frames a batch runs (``--pairs``).

all                  every two frames of different poses (the same pose twice has no
                     baseline: the pipeline would refuse it)
neighbours           frames of the same pass one grid step apart in one axis (a list
                     sweep: consecutive poses)
max-baseline-mm=X    every pair of ``all`` whose rig baseline (the rig model's, from the
                     reported positions) is at most X mm
"""

from __future__ import annotations

import math

import numpy as np

RULES = ("all", "neighbours", "max-baseline-mm=X")


def parse_rule(text: str) -> tuple[str, float | None]:
    """("all" | "neighbours" | "max-baseline-mm", X or None); ValueError otherwise."""
    if text in ("all", "neighbours", "neighbors"):
        return ("neighbours" if text == "neighbors" else text), None
    name, _, value = text.partition("=")
    if name == "max-baseline-mm":
        try:
            limit = float(value)
        except ValueError:
            limit = math.nan
        if math.isfinite(limit) and limit > 0:
            return name, limit
    raise ValueError(f"--pairs must be one of {', '.join(RULES)} (X > 0, mm), got {text!r}")


def select_pairs(frames: dict, rule: str, limit_mm: float | None, rig_model) -> list[tuple]:
    """(a, b) with a < b over the recorded ``frames`` (index -> RecordedFrame), sorted."""
    indices = sorted(frames)
    if rule == "neighbours":
        pairs = _neighbour_pairs(frames)
    else:
        pairs = [
            (a, b)
            for i, a in enumerate(indices)
            for b in indices[i + 1 :]
            if frames[a].pose.target != frames[b].pose.target
        ]
    if rule == "max-baseline-mm":
        pairs = [
            (a, b)
            for a, b in pairs
            if np.linalg.norm(rig_model.motion(frames[a].position, frames[b].position)[1])
            <= limit_mm
        ]
    return pairs


def _neighbour_pairs(frames: dict) -> list[tuple[int, int]]:
    by_place = {}
    for index, frame in frames.items():
        pose = frame.pose
        place = pose.grid if pose.grid is not None else (index,)
        by_place[(pose.pass_index, *place)] = index
    pairs = set()
    for (pass_index, *place), index in by_place.items():
        steps = [(1, 0), (0, 1), (1, 1), (1, -1)] if len(place) == 2 else [(1,)]
        for step in steps:
            other = by_place.get((pass_index, *(p + s for p, s in zip(place, step, strict=True))))
            if other is not None:
                pairs.add((min(index, other), max(index, other)))
    return sorted(pairs)
