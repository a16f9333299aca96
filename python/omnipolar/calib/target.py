"""Alignment targets: features at measured positions round the mirror, in a small TOML file.

    from omnipolar import calib
    target = calib.load_target("lab_target.toml")   # or calib.sim_target("room")
    target.points_mm()        # (N, 3) every feature's position in the mirror frame F, mm
    calib.save_target(target, "copy.toml")

A lab measures its target once, relative to the mirror mount, and writes it down; the alignment
(calib.align_to_target) detects the features in each frame and compares where they appear with
where the believed camera would show them. Positions are in the mirror frame F (mm): origin at
the mirror's focus, z along the mirror axis from the camera towards the mirror (x and y as the
mirror's mount defines them). Format, version 1::

    format = "omnipolar-alignment-target"
    version = 1
    name = "bench A, June"            # optional

    [[board]]                         # a checkerboard
    name = "east wall"
    inner_corners = [8, 6]            # (cols, rows) inner corners, as OpenCV counts them
    square_mm = 100.0
    origin_mm = [4700.0, -200.0, -400.0]   # inner corner (col 0, row 0)
    col_axis = [0.0, 1.0, 0.0]        # unit: from corner (c, r) towards (c + 1, r)
    row_axis = [0.0, 0.0, 1.0]        # unit, perpendicular to col_axis: towards (c, r + 1)

    [[mark]]                          # an X-mark (a 2 x 2 checker sticker): its centre
    name = "ring 1, 0 deg"
    position_mm = [900.0, 0.0, -350.0]

Boards are found by OpenCV's detectors in the region where the believed camera shows them and
labelled by that prediction (so a board's own symmetry cannot swap its corners); marks are
refined from their predicted position (cornerSubPix), so they must be isolated: no other
corner within ~10 px of the image. Loading checks every field and raises ValueError naming
the file and the field.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FORMAT = "omnipolar-alignment-target"
VERSION = 1
_TARGETS = Path(__file__).with_name("targets")
_AXIS_TOLERANCE = 1e-6  # unit and perpendicular axes, to rounding of hand-written decimals

__all__ = [
    "AlignmentTarget",
    "TargetBoard",
    "TargetMark",
    "load_target",
    "save_target",
    "sim_target",
    "target_from_dict",
]


@dataclass(frozen=True)
class TargetBoard:
    """A checkerboard: inner corner (c, r) at origin_mm + s (c col_axis + r row_axis)."""

    name: str
    inner_corners: tuple[int, int]  # (cols, rows)
    square_mm: float
    origin_mm: np.ndarray = field(repr=False)
    col_axis: np.ndarray = field(repr=False)
    row_axis: np.ndarray = field(repr=False)

    def corners_mm(self) -> np.ndarray:
        """(cols * rows, 3) in OpenCV's order: corner (r, c) is row r * cols + c."""
        cols, rows = self.inner_corners
        c, r = np.meshgrid(np.arange(cols), np.arange(rows))
        steps = c.reshape(-1, 1) * self.col_axis + r.reshape(-1, 1) * self.row_axis
        return self.origin_mm + self.square_mm * steps


@dataclass(frozen=True)
class TargetMark:
    name: str
    position_mm: np.ndarray


@dataclass(frozen=True)
class AlignmentTarget:
    boards: tuple[TargetBoard, ...] = ()
    marks: tuple[TargetMark, ...] = ()
    name: str = ""

    def points_mm(self) -> np.ndarray:
        """Every feature, boards' corners first (board by board), then the marks; (N, 3)."""
        parts = [b.corners_mm() for b in self.boards]
        parts += [m.position_mm.reshape(1, 3) for m in self.marks]
        return np.vstack(parts) if parts else np.zeros((0, 3))

    def transformed(self, R, t) -> AlignmentTarget:
        """The target in another frame: X' = R (X - t) (a rig pose, X_camera = R (X_world - t))."""
        R = np.asarray(R, dtype=float)
        t = np.asarray(t, dtype=float)
        boards = tuple(
            TargetBoard(
                b.name,
                b.inner_corners,
                b.square_mm,
                R @ (b.origin_mm - t),
                R @ b.col_axis,
                R @ b.row_axis,
            )
            for b in self.boards
        )
        marks = tuple(TargetMark(m.name, R @ (m.position_mm - t)) for m in self.marks)
        return AlignmentTarget(boards, marks, self.name)


def _vector(value, where: str) -> np.ndarray:
    if not (isinstance(value, list) and len(value) == 3):
        raise ValueError(f"{where} must be a list of 3 numbers, got {value!r}")
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise ValueError(f"{where} must be a list of 3 numbers, got {value!r}")
    array = np.array(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{where} must be finite, got {value!r}")
    return array


def _fields(entry, required: tuple[str, ...], optional: tuple[str, ...], where: str) -> dict:
    if not isinstance(entry, dict):
        raise ValueError(f"{where} must be a table, got {entry!r}")
    missing = [k for k in required if k not in entry]
    unknown = sorted(set(entry) - set(required) - set(optional))
    if missing or unknown:
        raise ValueError(
            f"{where}: "
            + (f"missing {missing}" if missing else "")
            + ("; " if missing and unknown else "")
            + (f"unknown {unknown}" if unknown else "")
        )
    return entry


def _board(entry, where: str) -> TargetBoard:
    keys = ("inner_corners", "square_mm", "origin_mm", "col_axis", "row_axis")
    entry = _fields(entry, keys, ("name",), where)
    corners = entry["inner_corners"]
    if not (
        isinstance(corners, list)
        and len(corners) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and v >= 3 for v in corners)
    ):
        raise ValueError(
            f"{where}.inner_corners must be [cols, rows], integers >= 3, got {corners!r}"
        )
    square = entry["square_mm"]
    if isinstance(square, bool) or not isinstance(square, (int, float)) or not square > 0:
        raise ValueError(f"{where}.square_mm must be a number > 0, got {square!r}")
    col = _vector(entry["col_axis"], f"{where}.col_axis")
    row = _vector(entry["row_axis"], f"{where}.row_axis")
    for name, axis in (("col_axis", col), ("row_axis", row)):
        if abs(np.linalg.norm(axis) - 1.0) > _AXIS_TOLERANCE:
            raise ValueError(f"{where}.{name} must be a unit vector, got {axis.tolist()}")
    if abs(col @ row) > _AXIS_TOLERANCE:
        raise ValueError(f"{where}: col_axis and row_axis must be perpendicular")
    return TargetBoard(
        str(entry.get("name", "")),
        (corners[0], corners[1]),
        float(square),
        _vector(entry["origin_mm"], f"{where}.origin_mm"),
        col,
        row,
    )


def target_from_dict(data: dict, where: str = "target") -> AlignmentTarget:
    """A target from the parsed file (see the module docstring); ValueError naming the field."""
    data = _fields(data, ("format", "version"), ("name", "board", "mark"), where)
    if data["format"] != FORMAT:
        raise ValueError(f"{where}: format must be {FORMAT!r}, got {data['format']!r}")
    if data["version"] != VERSION:
        raise ValueError(
            f"{where}: version {data['version']!r} is not known (this reads {VERSION})"
        )
    boards = tuple(_board(b, f"{where}: board[{k}]") for k, b in enumerate(data.get("board", [])))
    marks = []
    for k, m in enumerate(data.get("mark", [])):
        m = _fields(m, ("position_mm",), ("name",), f"{where}: mark[{k}]")
        marks.append(
            TargetMark(str(m.get("name", "")), _vector(m["position_mm"], f"{where}: mark[{k}]"))
        )
    if not boards and not marks:
        raise ValueError(f"{where}: a target needs at least one [[board]] or [[mark]]")
    return AlignmentTarget(boards, tuple(marks), str(data.get("name", "")))


def load_target(path) -> AlignmentTarget:
    """Reads a target file (TOML, see the module docstring)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not TOML ({error})") from None
    return target_from_dict(data, str(path))


def _number(x: float) -> str:
    text = repr(float(x))
    return text if math.isfinite(x) else "nan"


def _list(values) -> str:
    return "[" + ", ".join(_number(v) for v in values) + "]"


def save_target(target: AlignmentTarget, path) -> None:
    """Writes `target` as a version 1 TOML file (load_target reads it back exactly)."""
    lines = [
        "# omnipolar alignment target (see omnipolar.calib.target): positions in the mirror",
        "# frame F, mm.",
        f'format = "{FORMAT}"',
        f"version = {VERSION}",
    ]
    if target.name:
        lines.append(f"name = {_quoted(target.name)}")
    for b in target.boards:
        lines += [
            "",
            "[[board]]",
            f"name = {_quoted(b.name)}",
            f"inner_corners = [{b.inner_corners[0]}, {b.inner_corners[1]}]",
            f"square_mm = {_number(b.square_mm)}",
            f"origin_mm = {_list(b.origin_mm)}",
            f"col_axis = {_list(b.col_axis)}",
            f"row_axis = {_list(b.row_axis)}",
        ]
    for m in target.marks:
        lines += [
            "",
            "[[mark]]",
            f"name = {_quoted(m.name)}",
            f"position_mm = {_list(m.position_mm)}",
        ]
    Path(path).write_text("\n".join(lines) + "\n")


def _quoted(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def sim_target(scene: str = "room") -> AlignmentTarget:
    """The sim's built-in target: its scene's checkerboards at their poses (the world frame,
    which is the mirror frame of a sim camera at the default pose R = I, t = 0). Shipped as a
    target file (omnipolar/calib/targets/sim_<scene>.toml); tests check it against the scene."""
    if scene not in ("room", "corridor"):
        raise ValueError(f"scene must be 'room' or 'corridor', got {scene!r}")
    return load_target(_TARGETS / f"sim_{scene}.toml")
