"""The rig model from the images, end to end on a sim whose true rig is not the one the
software believes: sweep -> batch -> rig-model fit recovers the truth, and a session with the
fitted model matches the rig's motion as the exact sim does; a one-axis sweep is refused."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from sweep_helpers import OFFSET_MM, SIZE_PX, TILT_DEG, misplaced_rig_toml, omnipolar

from omnipolar.app.lab import SIM_URI
from omnipolar.metrics import angle_deg, rotation_error_deg
from omnipolar.rig.model import RigModel, load_rig_model

# A 5 x 7 sweep at 1024 px determines the viewpoint's offset within 0.5 mm, and the tilts (the
# rail's out of the turntable's plane, the camera's mirror axis against the turntable axis)
# within 0.05 deg.
MAX_OFFSET_ERROR_MM, MAX_TILT_ERROR_DEG = 0.5, 0.05
# The common turn of the camera and the rail about the turntable axis, against the viewpoint's
# direction, rests only on the part of each translation the turntable causes. With the batch's
# features at full resolution it came out within 0.05 deg of the truth for five room textures,
# with a stated sigma of ~0.03 deg; on the image reduced 2 x 2 it was up to 0.31 deg off, 5 of its
# sigmas (docs/design.md §11). It must be right within 3 of its sigmas, and they below 0.05 deg.
SIGMAS = 3.0
# The exact sim's bounds in test_session.py (150 mm of rail, 15 deg of turntable, 1024 px).
SESSION_ROTATION_DEG, SESSION_TRANSLATION_DEG = 0.3, 1.0


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    root = tmp_path_factory.mktemp("handeye")
    truth = root / "truth.toml"
    truth.write_text(misplaced_rig_toml())
    out = root / "sweep"
    camera = f"{SIM_URI}&rig_model={truth}"
    omnipolar(
        "sweep",
        "--out",
        str(out),
        "--rail",
        "0:200:50",
        "--turntable",
        "0:90:15",
        "--camera",
        camera,
        "--quiet",
    )
    omnipolar("batch", str(out), "--workers", "2", "--quiet")
    run = omnipolar("rig-model", "fit", str(out), "--out", str(root / "rig.toml"))
    assert "reduced" not in run.stderr  # the batch's default: features at full resolution
    return root, camera, run.stdout


def _about_axis_deg(R: np.ndarray) -> float:
    """The angle of the rotation R about the turntable axis (z), degrees."""
    return math.degrees(math.atan2(R[1, 0] - R[0, 1], R[0, 0] + R[1, 1]))


def test_the_fit_recovers_the_sims_true_rig(fitted):
    root, _, stdout = fitted
    print(stdout)
    truth = RigModel.from_toml(misplaced_rig_toml())
    model = load_rig_model(root / "rig.toml")  # the rig-model schema, read back
    assert model.axis_names == ["rail_mm", "turntable_deg"]
    summary = json.loads((root / "rig.json").read_text())
    sigma = summary["sigma"]
    offset = np.linalg.norm(model.viewpoint_mm[:2])
    assert offset == pytest.approx(summary["viewpoint_offset_mm"], abs=1e-9)
    assert abs(offset - OFFSET_MM) < MAX_OFFSET_ERROR_MM
    assert np.linalg.norm(model.viewpoint_mm - truth.viewpoint_mm) < MAX_OFFSET_ERROR_MM
    mirror_axis, true_axis = model.camera_rotation[:, 2], truth.camera_rotation[:, 2]
    assert angle_deg(mirror_axis, true_axis) < MAX_TILT_ERROR_DEG  # the 2 deg roll
    assert summary["rail_tilt_deg"] == pytest.approx(TILT_DEG, abs=MAX_TILT_ERROR_DEG)
    turn = _about_axis_deg(truth.camera_rotation.T @ model.camera_rotation)
    rail = model.joints[0].vector
    azimuth = math.degrees(math.atan2(rail[1], rail[0]))  # the truth's is 0
    print(f"common turn: camera {turn:+.4f}, rail {azimuth:+.4f} deg")
    assert abs(turn) < SIGMAS * sigma["camera_rotation_axial_deg"]
    assert abs(azimuth) < SIGMAS * sigma["rail_azimuth_deg"]
    assert sigma["camera_rotation_axial_deg"] < MAX_TILT_ERROR_DEG
    assert sigma["rail_azimuth_deg"] < MAX_TILT_ERROR_DEG
    assert rotation_error_deg(model.camera_rotation, truth.camera_rotation) < 0.2
    # The offset and the tilts come with 1-sigmas well inside the bounds.
    assert sigma["viewpoint_offset_mm"] < MAX_OFFSET_ERROR_MM / 3
    for name in ("camera_rotation_radial_deg", "camera_rotation_tangential_deg", "rail_tilt_deg"):
        assert sigma[name] < MAX_TILT_ERROR_DEG / 3, name
    # The 1-sigmas counted by frames (each of the 35 left out in turn, test_rig_model_jackknife):
    # the pairs share frames, so not below the stated ones by much, and the turn within 3 of them.
    frames = summary["sigma_by_frames"]
    assert summary["frames_left_out"] == 35 and "counted by frames" in stdout
    for name in ("camera_rotation_axial_deg", "rail_azimuth_deg", "viewpoint_offset_mm"):
        assert frames[name] > 0.7 * sigma[name], name
    assert abs(turn) < SIGMAS * frames["camera_rotation_axial_deg"]
    assert "counted by frames" in (root / "rig.toml").read_text()


def _session(out, camera: str, *rig_model: str) -> dict:
    omnipolar("session", "--camera", camera, *rig_model, "--out", str(out))
    return json.loads((out / "report.json").read_text())


def test_a_session_with_the_fitted_model_matches_the_rigs_motion(fitted):
    root, camera, _ = fitted
    believed = _session(root / "believed", camera)  # the default model: 60 mm, no tilt
    assert (
        believed["rotation_error_deg"] > SESSION_ROTATION_DEG
        or believed["translation_error_deg"] > SESSION_TRANSLATION_DEG
    ), "the default model should disagree with this rig"
    fitted_report = _session(root / "fitted", camera, "--rig-model", str(root / "rig.toml"))
    assert fitted_report["rotation_error_deg"] < SESSION_ROTATION_DEG
    assert fitted_report["translation_error_deg"] < SESSION_TRANSLATION_DEG
    print(
        f"default model: {believed['rotation_error_deg']:.3f} / "
        f"{believed['translation_error_deg']:.3f} deg; fitted: "
        f"{fitted_report['rotation_error_deg']:.3f} / {fitted_report['translation_error_deg']:.3f}"
    )


def test_a_sweep_of_the_rail_alone_names_what_it_cannot_determine(tmp_path):
    out = tmp_path / "sweep"
    omnipolar(
        "sweep",
        "--out",
        str(out),
        "--rail",
        "0:200:100",  # at 512 px the pipeline needs ~100 mm to see a baseline
        "--turntable",
        "0",
        "--size",
        SIZE_PX,
        "--quiet",
    )
    omnipolar("batch", str(out), "--pairs", "all", "--workers", "1", "--quiet")
    run = omnipolar("rig-model", "fit", str(out), "--out", str(tmp_path / "rig.toml"), check=False)
    assert run.returncode == 2
    assert (
        "omnipolar rig-model: error: the sweep does not determine viewpoint_offset_mm" in run.stderr
    )
    assert "turntable never turned" in run.stderr
    assert not (tmp_path / "rig.toml").exists()


@pytest.mark.parametrize(
    ("options", "downscale"),
    [({"detector": "akaze"}, 2), ({"detector": "akaze", "downscale": 2}, 2), ({"downscale": 1}, 1)],
)
def test_the_fit_knows_the_image_reduction_of_the_batchs_features(tmp_path, options, downscale):
    # A table from before the option was computed at the pipeline's default, the reduced image.
    from omnipolar.app.batch_store import TABLE, PairStore
    from omnipolar.app.rig_model_cli import features_downscale

    with PairStore(tmp_path / TABLE) as store:
        store.check_settings({"options": options, "rig_model_toml": ""})
    assert features_downscale(tmp_path) == downscale


def test_the_fit_refuses_malformed_pairs():
    from omnipolar import calib

    R = np.eye(3)[None].repeat(3, axis=0)
    with pytest.raises(ValueError, match="t must be a unit vector"):
        calib.fit_rig_model(
            [0, 0, 50],
            [0, 15, 0],
            [50, 15, 50],
            [15, 30, 15],
            R,
            [[100.0, 0, 0]] * 3,
            np.eye(3)[None].repeat(3, 0) * 1e-6,
            [0.1] * 3,
        )
    with pytest.raises(ValueError, match=r"R must have shape \(3, 3, 3\)"):
        calib.fit_rig_model(
            [0, 0, 50],
            [0, 15, 0],
            [50, 15, 50],
            [15, 30, 15],
            np.eye(3),
            [[1.0, 0, 0]] * 3,
            np.eye(3)[None].repeat(3, 0) * 1e-6,
            [0.1] * 3,
        )
