"""The poses of a sweep: a grid over the rail and the turntable, or a list file, repeated.

    plan = grid_plan(parse_range("0:300:50", "--rail"), parse_range("0:90:15", "--turntable"),
                     repeat=2)
    plan[k].index, plan[k].pass_index, plan[k].grid, plan[k].target

A pose's index is its place in the plan, and its frame is frame_<index>: a sweep that stops and
runs again records each pose exactly once. Within a pass the grid is walked boustrophedon
(the turntable sweeps up, then down at the next rail value), so consecutive poses are grid
neighbours and every move is one step of one axis.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

RAIL_AXIS = "rail_mm"
TURNTABLE_AXIS = "turntable_deg"
_MAX_POSES = 100_000


@dataclass(frozen=True)
class Pose:
    index: int  # place in the plan = frame index
    pass_index: int  # 0 .. repeat - 1
    grid: tuple[int, int] | None  # (rail index, turntable index) of a grid sweep, else None
    target: dict[str, float]  # axis name -> value (mm / deg as the name says)

    def to_json(self) -> dict:
        return {
            "index": self.index,
            "pass": self.pass_index,
            "grid": list(self.grid) if self.grid is not None else None,
            "target": dict(self.target),
        }

    @classmethod
    def from_json(cls, data: dict) -> Pose:
        grid = data.get("grid")
        return cls(
            index=int(data["index"]),
            pass_index=int(data["pass"]),
            grid=tuple(int(g) for g in grid) if grid is not None else None,
            target={str(k): float(v) for k, v in data["target"].items()},
        )

    def describe(self) -> str:
        where = ", ".join(f"{axis}={value:g}" for axis, value in self.target.items())
        return f"pose {self.index} (pass {self.pass_index + 1}, {where})"


def parse_range(text: str, option: str) -> list[float]:
    """``start:stop:step`` (stop included when the steps land on it) or one value."""
    parts = text.split(":")
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        raise ValueError(
            f"{option} must be START:STOP:STEP (e.g. 0:300:50) or one value, got {text!r}"
        ) from None
    if not all(math.isfinite(n) for n in numbers):
        raise ValueError(f"{option} must be finite numbers, got {text!r}")
    if len(numbers) == 1:
        return numbers
    if len(numbers) != 3:
        raise ValueError(f"{option} must be START:STOP:STEP (e.g. 0:300:50), got {text!r}")
    start, stop, step = numbers
    if step <= 0:
        raise ValueError(f"{option}: STEP must be > 0, got {step:g} in {text!r}")
    if stop < start:
        raise ValueError(f"{option}: STOP must be >= START, got {text!r}")
    count = math.floor((stop - start) / step + 1e-9) + 1
    if count > _MAX_POSES:
        raise ValueError(f"{option}: {count} values is more than {_MAX_POSES}")
    return [start + k * step for k in range(count)]


def grid_plan(rail_mm: list[float], turntable_deg: list[float], repeat: int = 1) -> list[Pose]:
    """Every (rail, turntable) of the grid, boustrophedon, ``repeat`` passes."""
    _check_repeat(repeat)
    if len(rail_mm) * len(turntable_deg) * repeat > _MAX_POSES:
        raise ValueError(f"the sweep has more than {_MAX_POSES} poses")
    poses = []
    for pass_index in range(repeat):
        for i, rail in enumerate(rail_mm):
            order = range(len(turntable_deg))
            for j in order if i % 2 == 0 else reversed(order):
                target = {RAIL_AXIS: rail, TURNTABLE_AXIS: turntable_deg[j]}
                poses.append(Pose(len(poses), pass_index, (i, j), target))
    return poses


def list_plan(targets: list[dict[str, float]], repeat: int = 1) -> list[Pose]:
    """The listed positions in their order, ``repeat`` passes."""
    _check_repeat(repeat)
    if not targets:
        raise ValueError("the pose list is empty")
    return [
        Pose(p * len(targets) + k, p, None, dict(target))
        for p in range(repeat)
        for k, target in enumerate(targets)
    ]


def read_pose_list(path: Path) -> list[dict[str, float]]:
    """A CSV file whose header names the axes (``rail_mm,turntable_deg``) and whose rows are
    positions; blank lines and lines starting with # are skipped."""
    try:
        lines = [
            line
            for line in Path(path).read_text(encoding="utf-8").splitlines()
            if line.strip() and not line.lstrip().startswith("#")
        ]
    except UnicodeDecodeError as error:
        raise ValueError(f"pose list {path} is not text: {error}") from None
    if not lines:
        raise ValueError(
            f"pose list {path} is empty: expected a header such as rail_mm,turntable_deg"
        )
    rows = list(csv.reader(lines))
    axes = [name.strip() for name in rows[0]]
    if not all(name.isidentifier() and name.endswith(("_mm", "_deg", "_rad")) for name in axes):
        raise ValueError(
            f"pose list {path}: the header must name axes ending in _mm, _deg or _rad "
            f"(e.g. rail_mm,turntable_deg), got {rows[0]}"
        )
    targets = []
    for number, row in enumerate(rows[1:], start=2):
        try:
            values = [float(v) for v in row]
        except ValueError:
            values = []
        if len(values) != len(axes) or not all(math.isfinite(v) for v in values):
            raise ValueError(
                f"pose list {path}, row {number}: expected {len(axes)} finite numbers "
                f"({', '.join(axes)}), got {row}"
            )
        targets.append(dict(zip(axes, values, strict=True)))
    return targets


def _check_repeat(repeat: int) -> None:
    if repeat < 1:
        raise ValueError(f"--repeat must be >= 1, got {repeat}")
