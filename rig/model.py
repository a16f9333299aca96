"""The rig model: how rig axis positions move the camera's viewpoint F, so that the motion
(R, t) between two rig positions is known and can be compared with an estimated E.

A small TOML file lists the joints from the base to the camera (a rail carrying a turntable
carrying the camera, say) and where the camera sits at the zero pose; every vector is in the
base frame at the zero pose, lengths in mm. ::

    [[joint]]
    name = "rail_mm"               # the rig axis it follows; the suffix gives the unit
    type = "prismatic"
    direction = [1.0, 0.0, 0.0]    # the rail's direction of travel

    [[joint]]
    name = "turntable_deg"
    type = "revolute"
    axis = [0.0, 0.0, 1.0]         # positive angles turn right-handed about this axis
    point_mm = [0.0, 0.0, 0.0]     # a point on the turntable axis (at rail 0)

    [camera]
    viewpoint_mm = [120.0, 0.0, 300.0]  # F: 120 mm off the turntable axis
    mirror_axis = [0.0, 0.0, 1.0]       # the camera's z axis
    x_axis = [1.0, 0.0, 0.0]            # optional: the camera's x axis

Convention (the project's): X2 = R (X1 - t), t = the centre of camera 2 in camera 1's frame;
angles in radians in the API (joint values named ``*_deg`` are degrees, ``*_rad`` radians).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_JOINT_KEYS = {
    "prismatic": {"name", "type", "direction"},
    "revolute": {"name", "type", "axis", "point_mm"},
}
_CAMERA_KEYS = {"viewpoint_mm", "mirror_axis", "x_axis"}


@dataclass(frozen=True)
class Joint:
    """One axis of the rig: a translation along ``vector`` (mm) or a rotation about the line
    through ``point_mm`` along ``vector`` (right-handed)."""

    name: str
    kind: str
    vector: np.ndarray
    point_mm: np.ndarray

    def value_of(self, position: Mapping[str, float]) -> float:
        """This joint's value from a rig position: mm, or radians for a revolute joint."""
        if self.name not in position:
            raise ValueError(f"rig position {dict(position)} has no value for joint {self.name!r}")
        value = float(position[self.name])
        if not math.isfinite(value):
            raise ValueError(f"joint {self.name!r} value must be finite, got {value!r}")
        return math.radians(value) if self.name.endswith("_deg") else value

    def transform(self, value: float) -> tuple[np.ndarray, np.ndarray]:
        """(rotation, translation) of this joint at ``value``: x -> R x + d."""
        if self.kind == "prismatic":
            return np.eye(3), self.vector * value
        rotation = rotation_about(self.vector, value)
        return rotation, self.point_mm - rotation @ self.point_mm


def rotation_about(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rodrigues' formula: the rotation by ``angle_rad`` about the unit vector ``axis``."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1.0 - math.cos(angle_rad)) * (k @ k)


class RigModel:
    """Joints from base to camera and the camera's zero pose (see the module docstring)."""

    def __init__(
        self, joints: list[Joint], viewpoint_mm: np.ndarray, camera_rotation: np.ndarray
    ) -> None:
        names = [j.name for j in joints]
        if len(set(names)) != len(names):
            raise ValueError(f"joint names must be unique, got {names}")
        self.joints = joints
        self.viewpoint_mm = viewpoint_mm
        self.camera_rotation = camera_rotation  # columns: the camera's x, y, z in the base

    @property
    def axis_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @classmethod
    def from_toml(cls, text: str) -> RigModel:
        """Parse the TOML description; ``ValueError`` names the offending entry."""
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"rig model is not valid TOML: {exc}") from exc
        unknown = set(data) - {"joint", "camera"}
        if unknown:
            raise ValueError(
                f"rig model: unknown sections {sorted(unknown)}; expected [[joint]] and [camera]"
            )
        joints = [_parse_joint(entry, i) for i, entry in enumerate(data.get("joint", []))]
        camera = data.get("camera")
        if not isinstance(camera, dict):
            raise ValueError("rig model needs a [camera] table with viewpoint_mm and mirror_axis")
        unknown = set(camera) - _CAMERA_KEYS
        if unknown:
            raise ValueError(
                f"[camera]: unknown keys {sorted(unknown)}; expected {sorted(_CAMERA_KEYS)}"
            )
        viewpoint = _vector(camera, "viewpoint_mm", "[camera]", unit=False)
        z = _vector(camera, "mirror_axis", "[camera]")
        if "x_axis" in camera:
            x_hint = _vector(camera, "x_axis", "[camera]")
        else:
            x_hint = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = x_hint - (x_hint @ z) * z
        if np.linalg.norm(x) < 1e-6:
            raise ValueError("[camera]: x_axis must not be parallel to mirror_axis")
        x /= np.linalg.norm(x)
        return cls(joints, viewpoint, np.column_stack([x, np.cross(z, x), z]))

    def camera_pose(self, position: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
        """(R_base_from_camera (3, 3), viewpoint F in the base frame (3,), mm) at ``position``:
        a base point is X_base = R X_camera + F."""
        rotation, translation = np.eye(3), np.zeros(3)
        for joint in self.joints:  # base first: T = T_1(q_1) T_2(q_2) ... T_camera
            joint_rotation, joint_translation = joint.transform(joint.value_of(position))
            translation = rotation @ joint_translation + translation
            rotation = rotation @ joint_rotation
        return rotation @ self.camera_rotation, rotation @ self.viewpoint_mm + translation

    def motion(
        self, position1: Mapping[str, float], position2: Mapping[str, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) from rig position 1 to 2 with X2 = R (X1 - t); t (mm) is camera 2's centre
        in camera 1's frame."""
        rotation1, centre1 = self.camera_pose(position1)
        rotation2, centre2 = self.camera_pose(position2)
        return rotation2.T @ rotation1, rotation1.T @ (centre2 - centre1)


def load_rig_model(path: str | Path) -> RigModel:
    """Read a rig model TOML file (see ``RigModel``)."""
    return RigModel.from_toml(Path(path).read_text(encoding="utf-8"))


def _parse_joint(entry: object, index: int) -> Joint:
    where = f"[[joint]] #{index + 1}"
    if not isinstance(entry, dict):
        raise ValueError(f"{where} must be a table")
    kind = entry.get("type")
    if kind not in _JOINT_KEYS:
        raise ValueError(f"{where}: type must be 'prismatic' or 'revolute', got {kind!r}")
    unknown = set(entry) - _JOINT_KEYS[kind]
    if unknown:
        raise ValueError(f"{where}: unknown keys {sorted(unknown)} for a {kind} joint")
    name = entry.get("name")
    suffixes = ("_mm",) if kind == "prismatic" else ("_deg", "_rad")
    if not isinstance(name, str) or not name.isidentifier() or not name.endswith(suffixes):
        raise ValueError(
            f"{where}: name must be an identifier ending in {' or '.join(suffixes)} "
            f"for a {kind} joint, got {name!r}"
        )
    if kind == "prismatic":
        return Joint(name, kind, _vector(entry, "direction", where), np.zeros(3))
    point = _vector(entry, "point_mm", where, unit=False) if "point_mm" in entry else np.zeros(3)
    return Joint(name, kind, _vector(entry, "axis", where), point)


def _vector(table: Mapping[str, object], key: str, where: str, unit: bool = True) -> np.ndarray:
    if key not in table:
        raise ValueError(f"{where}: missing {key} (a list of 3 numbers)")
    value = table[key]
    try:
        vector = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: {key} must be 3 numbers, got {value!r}") from None
    if vector.shape != (3,) or not np.all(np.isfinite(vector)):
        raise ValueError(f"{where}: {key} must be 3 finite numbers, got {value!r}")
    if unit:
        norm = np.linalg.norm(vector)
        if norm < 1e-12:
            raise ValueError(f"{where}: {key} must not be the zero vector")
        vector = vector / norm
    return vector
