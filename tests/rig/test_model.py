"""The rig model: TOML -> joints -> camera poses -> (R, t) with X2 = R (X1 - t)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from omnipolar.rig import RigModel, load_rig_model

RAIL_AND_TURNTABLE = """
[[joint]]
name = "rail_mm"
type = "prismatic"
direction = [2.0, 0.0, 0.0]       # normalised: 1 mm of rail = 1 mm along x

[[joint]]
name = "turntable_deg"
type = "revolute"
axis = [0.0, 0.0, 1.0]
point_mm = [0.0, 0.0, 0.0]

[camera]
viewpoint_mm = [120.0, 0.0, 300.0]
mirror_axis = [0.0, 0.0, 1.0]
x_axis = [1.0, 0.0, 0.0]
"""
EXACT = 1e-12  # pure rotations and translations of exact inputs: rounding only


def rotation_z(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture
def model() -> RigModel:
    return RigModel.from_toml(RAIL_AND_TURNTABLE)


def test_rail_move_is_a_pure_translation(model):
    rotation, t = model.motion(
        {"rail_mm": 0.0, "turntable_deg": 0.0}, {"rail_mm": 250.0, "turntable_deg": 0.0}
    )
    np.testing.assert_allclose(rotation, np.eye(3), atol=EXACT)
    np.testing.assert_allclose(t, [250.0, 0.0, 0.0], atol=EXACT)


def test_turntable_swings_the_offset_viewpoint(model):
    rotation, t = model.motion(
        {"rail_mm": 0.0, "turntable_deg": 0.0}, {"rail_mm": 0.0, "turntable_deg": 90.0}
    )
    # F goes from (120, 0) to (0, 120) round the axis; camera 2 is turned by +90 deg.
    np.testing.assert_allclose(t, [-120.0, 120.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(rotation, rotation_z(-math.pi / 2), atol=EXACT)


def test_motion_satisfies_the_convention_for_scene_points(model):
    rng = np.random.default_rng(20240611)  # fixed seed: the test is deterministic
    first = {"rail_mm": 37.0, "turntable_deg": -20.0}
    second = {"rail_mm": 410.0, "turntable_deg": 75.0}
    rotation, t = model.motion(first, second)
    r1, c1 = model.camera_pose(first)
    r2, c2 = model.camera_pose(second)
    points_base = rng.uniform(-2000.0, 2000.0, size=(20, 3))
    x1 = (points_base - c1) @ r1  # rows: R1^T (X - c1)
    x2 = (points_base - c2) @ r2
    np.testing.assert_allclose(x2, (x1 - t) @ rotation.T, atol=1e-9)
    np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rotation) == pytest.approx(1.0)
    np.testing.assert_allclose(t, r1.T @ (c2 - c1), atol=1e-12)  # camera 2's centre in F1


def test_the_turntable_axis_rides_on_the_rail(model):
    _, centre = model.camera_pose({"rail_mm": 100.0, "turntable_deg": 180.0})
    np.testing.assert_allclose(centre, [100.0 - 120.0, 0.0, 300.0], atol=1e-9)


def test_radian_joints_and_camera_axes_defaulted():
    model = RigModel.from_toml("""
[[joint]]
name = "pan_rad"
type = "revolute"
axis = [0, 0, 1]
[camera]
viewpoint_mm = [0, 0, 0]
mirror_axis = [0, 0, -1]
""")
    rotation0, _ = model.camera_pose({"pan_rad": 0.0})
    np.testing.assert_allclose(rotation0[:, 2], [0, 0, -1])
    np.testing.assert_allclose(rotation0.T @ rotation0, np.eye(3), atol=EXACT)
    assert np.linalg.det(rotation0) == pytest.approx(1.0)
    rotation, t = model.motion({"pan_rad": 0.0}, {"pan_rad": math.pi / 3})
    np.testing.assert_allclose(t, 0.0, atol=EXACT)  # viewpoint on the axis: no translation
    assert math.degrees(math.acos((np.trace(rotation) - 1) / 2)) == pytest.approx(60.0)


def test_load_from_file(tmp_path, model):
    path = tmp_path / "rig.toml"
    path.write_text(RAIL_AND_TURNTABLE)
    loaded = load_rig_model(path)
    assert loaded.axis_names == ["rail_mm", "turntable_deg"]
    np.testing.assert_allclose(loaded.viewpoint_mm, model.viewpoint_mm)


@pytest.mark.parametrize(
    "text, message",
    [
        ("[camera]\nviewpoint_mm=[0,0,0]\n", "missing mirror_axis"),
        ("[[joint]]\nname='rail_mm'\ntype='screw'\n[camera]\n", "prismatic' or 'revolute"),
        ("[[joint]]\nname='rail'\ntype='prismatic'\ndirection=[1,0,0]\n", "ending in _mm"),
        ("[[joint]]\nname='turn_mm'\ntype='revolute'\naxis=[0,0,1]\n", "_deg or _rad"),
        (
            "[[joint]]\nname='rail_mm'\ntype='prismatic'\ndirection=[0,0,0]\n[camera]\n"
            "viewpoint_mm=[0,0,0]\nmirror_axis=[0,0,1]\n",
            "zero vector",
        ),
        ("[[joint]]\nname='rail_mm'\ntype='prismatic'\ndirection=[1,0]\n", "3 finite numbers"),
        (
            "[[joint]]\nname='rail_mm'\ntype='prismatic'\ndirection=[1,0,0]\ncolour='red'\n",
            "unknown keys \\['colour'\\]",
        ),
        ("[camera]\nviewpoint_mm=[0,0,0]\nmirror_axis=[0,0,1]\nx_axis=[0,0,2]\n", "parallel"),
        ("[cam]\n", "unknown sections"),
        ("[camera\n", "not valid TOML"),
    ],
)
def test_bad_models_name_the_problem(text, message):
    with pytest.raises(ValueError, match=message):
        RigModel.from_toml(text)


def test_positions_must_name_every_joint(model):
    with pytest.raises(ValueError, match="no value for joint 'turntable_deg'"):
        model.camera_pose({"rail_mm": 1.0})
    with pytest.raises(ValueError, match="finite"):
        model.camera_pose({"rail_mm": float("nan"), "turntable_deg": 0.0})
