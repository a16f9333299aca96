"""The rig model's sigmas counted by frames, against the spread of many sweeps with known truth.

Every pair's motion is made from two frames' poses, each frame's pose off by its own small error,
so pairs that share a frame share its error, as a batch's pairs do. The fit's stated sigmas,
which take every pair as independent, are then too small; the delete-one-frame jackknife's
must match the spread of the fitted parameters over repeated sweeps.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from sweep_helpers import misplaced_rig_toml

from omnipolar.calib import RigModelUndetermined, fit_rig_model
from omnipolar.calib.rig_model_jackknife import frame_jackknife, tangent_coordinates
from omnipolar.rig.model import RigModel, rotation_about

TRUTH = RigModel.from_toml(misplaced_rig_toml())  # 73 mm off the axis, rail tilted, camera rolled
POSES = [(rail, turn) for rail in (0.0, 50.0, 100.0, 150.0) for turn in (0.0, 15.0, 30.0, 45.0)]
PAIRS = list(itertools.combinations(range(len(POSES)), 2))
FRAME_ROTATION_RAD = np.radians(0.01)  # each frame's pose error, the same in all its pairs
FRAME_POSITION_MM = 0.05
SWEEPS = 60
AXIS, POINT = [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]


def frame_poses(rng) -> list[tuple[np.ndarray, np.ndarray]]:
    poses = []
    for rail, turn in POSES:
        R, F = TRUTH.camera_pose({"rail_mm": rail, "turntable_deg": turn})
        error = rng.normal(0.0, FRAME_ROTATION_RAD, 3)
        off = rotation_about(error / np.linalg.norm(error), np.linalg.norm(error))
        poses.append((off @ R, F + rng.normal(0.0, FRAME_POSITION_MM, 3)))
    return poses


def fit_pairs(poses, pairs):
    """The rig model from the motions between the frames' (erroneous) poses."""
    R, t = [], []
    for a, b in pairs:
        (Ra, Fa), (Rb, Fb) = poses[a], poses[b]
        R.append(Rb.T @ Ra)
        direction = Ra.T @ (Fb - Fa)
        t.append(direction / np.linalg.norm(direction))
    n = len(pairs)
    return fit_rig_model(
        [POSES[a][0] for a, _ in pairs],
        [POSES[a][1] for a, _ in pairs],
        [POSES[b][0] for _, b in pairs],
        [POSES[b][1] for _, b in pairs],
        R,
        t,
        np.tile(np.eye(3) * (2 * FRAME_ROTATION_RAD) ** 2, (n, 1, 1)),
        np.full(n, 0.05),
        turntable_axis=AXIS,
        turntable_point_mm=POINT,
        viewpoint_direction=[1.0, 0.0, 0.0],
    )


def sweep_once(rng):
    poses = frame_poses(rng)
    fit = fit_pairs(poses, PAIRS)
    sigma, frames = frame_jackknife(
        lambda keep: fit_pairs(poses, [p for p, k in zip(PAIRS, keep) if k]),
        [a for a, _ in PAIRS],
        [b for _, b in PAIRS],
        fit,
        AXIS,
        POINT,
    )
    assert frames == len(POSES)
    return fit, sigma


@pytest.fixture(scope="module")
def sweeps():
    rng = np.random.default_rng(7)
    return [sweep_once(rng) for _ in range(SWEEPS)]


@pytest.mark.parametrize(
    "name, k",
    [("viewpoint_offset_mm", 0), ("camera_rotation_axial_deg", 3), ("rail_azimuth_deg", 4)],
)
def test_the_frames_sigma_matches_the_spread_the_stated_one_misses(sweeps, name, k):
    reference = sweeps[0][0]
    values = np.array([tangent_coordinates(f, reference, AXIS, POINT)[k] for f, _ in sweeps])
    spread = values.std(ddof=1) * (1.0 if k == 0 else np.degrees(1.0))
    stated = np.mean([f.sigma[name] for f, _ in sweeps])
    by_frames = np.mean([s[name] for _, s in sweeps])
    # 60 sweeps know the spread to ~9 % (1 sigma). Stated: 3.5-4.5x too small here. A jackknife
    # errs on the large side: 1.05-1.42x the spread over three seeds of the sweeps.
    assert stated < 0.5 * spread, f"{name}: stated {stated:.4g} against a spread of {spread:.4g}"
    assert 0.8 * spread < by_frames < 1.8 * spread, (
        f"{name}: counted by frames {by_frames:.4g} against a spread of {spread:.4g}"
    )


def test_a_jackknife_needs_frames_it_can_leave_out():
    def undetermined(keep):
        raise RigModelUndetermined(["rail_azimuth"], "one pair left")

    with pytest.raises(ValueError, match="three frames"):
        frame_jackknife(undetermined, [0, 1], [1, 2], None, AXIS, POINT)
