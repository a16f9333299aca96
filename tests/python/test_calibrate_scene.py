"""calib.calibrate_scene on a synthetic sweep past the sim room's boards (their measured places,
calib.sim_target): views whose symmetric boards a detector numbered from the other end, or
turned by a quarter, are renumbered and used; a view that fits its image under no numbering is
left out with the reason (calib/calibrate_test.cc tests what one scene pins)."""

from __future__ import annotations

import numpy as np
import pytest

import omnipolar as op
from conftest import rim_circle, rotation
from omnipolar import calib
from omnipolar.app.calibrate_cli import board_points
from omnipolar.app.lab import DEFAULT_RIG_MODEL
from omnipolar.cameras import paper_camera
from omnipolar.metrics import rotation_error_deg
from omnipolar.rig.model import RigModel

NOISE_PX = 0.2
ELEVATION_DEG = 0.6  # 6 poses of far boards: 0.43 deg RMS measured (per view: 0.46)
# The true camera: the paper's mirror and K on the axis, with a lens.
TRUTH = op.HyperbolicCamera(
    28.1, 23.4, np.array(paper_camera().K), rim_radius=30.0,
    distortion=np.array([-0.05, 0.01, 0.001, -0.001]),
)  # fmt: skip


def yaw(deg):
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


POSES = [(0, 0), (0, 60), (0, 120), (300, 180), (300, 240), (300, 300)]  # rail mm, turn deg


def sweep(rng, poses=POSES, camera_on_rig=np.eye(3)):
    """(objects, pixels, frames, boards, true corners in the camera frame) of every board the
    camera images whole, from poses of the default rig (omnipolar.app.lab), the camera turned
    on it by camera_on_rig (camera <- the rig model's camera)."""
    views = ([], [], [], [], [])
    for frame, (rail, turn) in enumerate(poses):
        R, centre = yaw(turn), np.array([rail, 0.0, 0.0]) + yaw(turn) @ [60.0, 0.0, 0.0]
        for board, spec in enumerate(calib.sim_target("room").boards):
            obj = board_points(*spec.inner_corners, spec.square_mm)
            world = spec.origin_mm + obj[:, :1] * spec.col_axis + obj[:, 1:2] * spec.row_axis
            # The camera frame: the world turned by the turntable, then the camera's own turn.
            seen = (world - centre) @ R @ camera_on_rig.T
            u = TRUTH.project(seen)
            radius = np.linalg.norm(u - 511.5, axis=1)
            if not np.all(np.isfinite(u)) or radius.max() > 470 or radius.min() < 60:
                continue
            noisy = u + rng.normal(0, NOISE_PX, u.shape)
            for values, value in zip(views, (obj, noisy, frame, board, seen)):
                values.append(value)
    return views


def test_symmetric_boards_numbered_from_the_other_end_are_renumbered():
    rng = np.random.default_rng(5)
    objects, pixels, frames, boards, seen = sweep(rng)
    assert len(objects) >= 20
    pixels = [p.copy() for p in pixels]
    flipped = [2, 7, 11]  # numbered from the other end
    for i in flipped:
        pixels[i] = pixels[i][::-1]
    scrambled = 4  # a detection that is not this board's grid at all
    pixels[scrambled] = pixels[scrambled][rng.permutation(len(pixels[scrambled]))]
    result = calib.calibrate_scene(
        objects, pixels, frames, boards, model="hyperbolic", image_size=(1024, 1024),
        distortion="radtan", mirror_scale_mm=28.1, fix_tilt=True,
    )  # fmt: skip
    left_out = [i for i, _ in result.rejected]
    assert scrambled in left_out and not set(flipped) & set(left_out), result.rejected
    assert result.rms_px < 2 * NOISE_PX, result.rms_px
    # Each view's pose fits its pixels as given: in one rigid scene a view numbered from the
    # other end fits only if it was renumbered (its corners would be a board-length off).
    for i, pose in enumerate(result.poses):
        if pose is not None:
            reprojected = result.camera.project(objects[i] @ pose[0].T + pose[1])
            assert np.sqrt(np.mean(np.sum((reprojected - pixels[i]) ** 2, axis=1))) < 3 * NOISE_PX
    # The rays, not the parameters (f, b and k1, k2 trade along a valley): every pixel between
    # the camera's reflection and the rim sees its true ray's elevation (the angle to the axis:
    # a turn about the axis is the scene's to choose) within ELEVATION_DEG.
    error_deg = elevation_errors_deg(result.camera)
    print(f"\nelevations: {np.sqrt(np.mean(error_deg**2)):.4f} deg RMS, {error_deg.max():.4f} max")
    assert error_deg.max() < ELEVATION_DEG, error_deg.max()


def elevation_errors_deg(camera) -> np.ndarray:
    """|elevation error| of every 16th pixel between the camera's reflection and the rim."""
    v, u = np.mgrid[0:1024:16, 0:1024:16]
    pixels_grid = np.column_stack([u.ravel(), v.ravel()]).astype(float)
    radius = np.linalg.norm(pixels_grid - 511.5, axis=1)
    pixels_grid = pixels_grid[(radius > 60) & (radius < 440)]
    elevation = [np.degrees(np.arcsin(c.bearing(pixels_grid)[:, 2])) for c in (camera, TRUTH)]
    return np.abs(elevation[0] - elevation[1])


def believed_rig_poses(poses) -> dict:
    """{frame: the camera's pose in the base} where the default rig model puts each pose."""
    believed = RigModel.from_toml(DEFAULT_RIG_MODEL)
    return {
        f: believed.camera_pose({"rail_mm": rail, "turntable_deg": turn})
        for f, (rail, turn) in enumerate(poses)
    }


def test_the_rigs_readings_tie_the_images_and_find_the_camera_turned_on_the_rig():
    """A camera turned 0.5 deg on a rig whose model believes it upright: tied to the rig's
    readings, the fit finds the turn, and its rays beat those of a free pose per image."""
    turned = rotation([1.0, -2.0, 0.5], np.radians(0.5))
    poses = [(rail, turn) for rail in (0, 200, 400) for turn in range(0, 360, 60)]
    objects, pixels, frames, boards, _ = sweep(np.random.default_rng(3), poses, turned)
    rig_poses = believed_rig_poses(poses)
    options = dict(
        model="hyperbolic", image_size=(1024, 1024), distortion="radtan", mirror_scale_mm=28.1,
        fix_tilt=True, rim=rim_circle(TRUTH), rim_radius_mm=30.0, max_iterations=60,
    )  # fmt: skip
    tied = calib.calibrate_scene(objects, pixels, frames, boards, rig_poses=rig_poses, **options)
    free = calib.calibrate_scene(objects, pixels, frames, boards, **options)
    assert tied.rms_px < 2 * NOISE_PX, tied.rms_px
    R, t = tied.rig_correction
    turn_error_deg = rotation_error_deg(R, turned)
    errors = {name: elevation_errors_deg(r.camera) for name, r in (("tied", tied), ("free", free))}
    for name, e in errors.items():
        print(f"\n{name}: elevations {np.sqrt(np.mean(e**2)):.4f} deg RMS, {e.max():.4f} max")
    print(f"the camera's turn found to {turn_error_deg:.4f} deg, its shift {np.round(t, 3)} mm")
    assert turn_error_deg < 0.1, turn_error_deg
    assert t[2] == 0.0  # along the axis: the scene's pose in the base takes it
    assert tied.to_dict()["rig_correction"]["t_mm"] == list(t)
    assert free.rig_correction is None
    rms = {name: np.sqrt(np.mean(e**2)) for name, e in errors.items()}
    assert rms["tied"] < rms["free"] / 1.5, rms


def test_rig_poses_must_cover_every_frame_and_be_poses():
    objects, pixels, frames, boards, _ = sweep(np.random.default_rng(1))
    rig_poses = believed_rig_poses(POSES)
    options = dict(model="hyperbolic", image_size=(1024, 1024), mirror_scale_mm=28.1)
    with pytest.raises(ValueError, match=r"no rig pose for frames \[5\]"):
        calib.calibrate_scene(
            objects, pixels, frames, boards, rig_poses={f: rig_poses[f] for f in range(5)},
            **options,
        )  # fmt: skip
    rig_poses[2] = (2.0 * rig_poses[2][0], rig_poses[2][1])
    with pytest.raises(ValueError, match=r"rig_poses\[2\]: R is not a rotation"):
        calib.calibrate_scene(objects, pixels, frames, boards, rig_poses=rig_poses, **options)
    rig_poses[2] = (np.eye(3), np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match=r"rig_poses\[2\]: need a finite"):
        calib.calibrate_scene(objects, pixels, frames, boards, rig_poses=rig_poses, **options)


def test_ids_must_match_the_views():
    objects, pixels, frames, boards, _ = sweep(np.random.default_rng(1))
    with pytest.raises(ValueError, match="one per view"):
        calib.calibrate_scene(objects, pixels, frames[:-1], boards, image_size=(1024, 1024))
