"""Calibration from boards fixed in one scene, seen by a camera that moves past them (a rig's
sweep): one pose per image and one per board instead of one per view (calib/calibrate_scene.h,
docs/design.md §7).

The start is a per-view calibration (calibrate). Its poses give each image's pose in the scene
and each board's, by consensus: a board whose pattern is symmetric (a checkerboard with an
even number of squares in all, or a square one) can be numbered from either end, or turned by a
quarter, from one image to the next, so each view's corners are relabelled to the numbering
that agrees with the rest of its image. A view that agrees under no numbering is left out,
with the reason.
"""

from __future__ import annotations

import numpy as np

from omnipolar._core import calib as _calib
from omnipolar.calib.board import CalibrationResult, calibrate, rim_observation

# A view agrees with its image's pose when the board's predicted and own orientations differ by
# less than this: per-view poses of small, far boards are off by up to ~5 deg (measured), and a
# renumbering turns the board by 90 or 180.
AGREE_DEG = 30.0
# A view whose corners its own per-view pose misses by more than this many times the views'
# median RMS (and over 1 px) is not this board's grid: a false detection would define its board.
OUTLIER_RMS = 5.0


def _grid(board_mm: np.ndarray) -> tuple[int, int]:
    """(cols, rows) of a row-major grid of corners (calibrate_cli.board_points' order)."""
    cols = int(np.argmax(board_mm[1:, 1] != board_mm[0, 1])) + 1 if len(board_mm) > 1 else 1
    if cols == 1 and np.all(board_mm[:, 1] == board_mm[0, 1]):
        cols = len(board_mm)
    return cols, len(board_mm) // cols


def _numberings(cols: int, rows: int) -> list[np.ndarray]:
    """The corner numberings of one board that a detector may give (identity first)."""
    grid = np.arange(cols * rows).reshape(rows, cols)
    numberings = [grid.ravel(), grid[::-1, ::-1].ravel()]
    if cols == rows:
        numberings += [np.rot90(grid, 1).ravel(), np.rot90(grid, 3).ravel()]
    return numberings


def _rigid(A: np.ndarray, B: np.ndarray):
    """(R, t) with R A_i + t ~ B_i (Kabsch)."""
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    U, _, Vt = np.linalg.svd((B - cb).T @ (A - ca))
    R = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    return R, cb - R @ ca


def _compose(a, b):
    return a[0] @ b[0], a[0] @ b[1] + a[1]


def _inverse(a):
    return a[0].T, -a[0].T @ a[1]


def _as_pose(pose, frame):
    R, t = np.asarray(pose[0], float), np.asarray(pose[1], float)
    if (
        R.shape != (3, 3)
        or t.shape != (3,)
        or not (np.all(np.isfinite(R)) and np.all(np.isfinite(t)))
    ):
        raise ValueError(f"rig_poses[{frame}]: need a finite (R (3, 3), F (3,)), got {pose!r}")
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"rig_poses[{frame}]: R is not a rotation")
    return R, t


def _angle_deg(Ra, Rb) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1.0) / 2.0, -1.0, 1.0))))


def scene_start(object_points, poses, frames, boards, per_view_rms=None):
    """Consensus of per-view poses: (frame poses {frame: camera <- scene}, board poses {board:
    scene <- board}, numbering per used view {view: corner order}, the reference board).
    Views whose per-view RMS marks them as outliers (OUTLIER_RMS) take no part."""
    rms = np.asarray(per_view_rms if per_view_rms is not None else [0.0] * len(poses), float)
    limit = max(1.0, OUTLIER_RMS * float(np.nanmedian(rms))) if np.any(np.isfinite(rms)) else 1.0
    candidates = {}
    for i, pose in enumerate(poses):
        if pose is None or not rms[i] <= limit:
            continue
        X = np.asarray(object_points[i], float)
        seen = X @ pose[0].T + pose[1]
        # Under numbering n, pixel j shows corner n[j]: the pose that maps X[n] onto what was seen.
        candidates[i] = [(n, _rigid(X[n], seen)) for n in _numberings(*_grid(X))]
    views_of: dict[int, list[int]] = {}
    for i in candidates:
        views_of.setdefault(frames[i], []).append(i)
    if not views_of:
        raise ValueError("no view has a pose to start the scene from")
    counts = np.bincount([boards[i] for i in candidates])
    reference = int(np.argmax(counts))
    frame_poses, board_poses, numbering = {}, {reference: (np.eye(3), np.zeros(3))}, {}
    first = max(views_of, key=lambda f: (any(boards[i] == reference for i in views_of[f]),
                                         len(views_of[f])))  # fmt: skip
    first_view = next(i for i in views_of[first] if boards[i] == reference)
    frame_poses[first] = poses[first_view]
    todo = set(views_of)
    while todo:
        known = {f: [i for i in views_of[f] if boards[i] in board_poses] for f in todo}
        frame = max(todo, key=lambda f: len(known[f]))
        todo.discard(frame)
        if frame not in frame_poses:
            if not known[frame]:
                continue  # shares no board with the scene so far
            best = None
            for i in known[frame]:
                for _, pose in candidates[i]:
                    guess = _compose(pose, _inverse(board_poses[boards[i]]))
                    votes = sum(
                        min(
                            _angle_deg(_compose(guess, board_poses[boards[j]])[0], q[0])
                            for _, q in candidates[j]
                        )
                        < AGREE_DEG
                        for j in known[frame]
                    )
                    if best is None or votes > best[0]:
                        best = (votes, guess)
            frame_poses[frame] = best[1]
        for i in views_of[frame]:
            if boards[i] not in board_poses:
                board_poses[boards[i]] = _compose(_inverse(frame_poses[frame]), candidates[i][0][1])
                numbering[i] = candidates[i][0][0]
                continue
            predicted = _compose(frame_poses[frame], board_poses[boards[i]])
            errors = [_angle_deg(predicted[0], q[0]) for _, q in candidates[i]]
            k = int(np.argmin(errors))
            if errors[k] < AGREE_DEG:
                numbering[i] = candidates[i][k][0]
    return frame_poses, board_poses, numbering, reference


def _mean_pose(poses):
    """The rotation nearest the mean of the rotations (SVD) and the mean translation."""
    U, _, Vt = np.linalg.svd(sum(R for R, _ in poses))
    R = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt
    return R, np.mean([t for _, t in poses], axis=0)


def calibrate_scene(
    object_points,
    image_points,
    frames,
    boards,
    model: str = "unified",
    image_size=None,
    rig_poses=None,
    rig_free_offset: bool = True,
    **options,
) -> CalibrationResult:
    """Calibrates `model` from views of boards fixed in one scene: frames[i] is the image view
    i is from, boards[i] the board it shows (ints). Takes calibrate's options (loss, distortion,
    fix_skew, fix_tilt, fix_xi, mirror_scale_mm, max_iterations, rim, rim_radius_mm). The
    result's poses are each view's camera <- board pose for its corners as given (renumbered or
    not); views left out are in `rejected`.

    rig_poses ties the images to a rig: {frame: (R, F)}, the camera's pose in the rig's base
    (X_base = R X_camera + F, mm: RigModel.camera_pose of the frame's reading) for every frame.
    Then only the scene's pose in the base and a correction of the camera on the rig (its
    turn, and with rig_free_offset its viewpoint across the mirror axis) are fitted, not a pose
    per image (calib/calibrate_scene.h); the correction is the result's rig_correction."""
    object_points, image_points = list(object_points), list(image_points)
    frames, boards = [int(f) for f in frames], [int(b) for b in boards]
    if not len(frames) == len(boards) == len(object_points):
        raise ValueError(
            f"frames and boards: one per view ({len(object_points)}), got {len(frames)} and "
            f"{len(boards)}"
        )
    per_view = calibrate(object_points, image_points, model=model, image_size=image_size, **options)
    frame_poses, board_poses, numbering, reference = scene_start(
        object_points, per_view.poses, frames, boards, per_view.per_view_rms_px
    )
    used = [i for i in sorted(numbering) if frames[i] in frame_poses]
    rejected = list(per_view.rejected) + [
        (
            i,
            f"its own pose misses its corners by {per_view.per_view_rms_px[i]:.2f} px (not the "
            "board's grid?), or agrees with its image's under no numbering of its corners",
        )
        for i, pose in enumerate(per_view.poses)
        if pose is not None and i not in numbering
    ]
    frame_index = {f: k for k, f in enumerate(sorted({frames[i] for i in used}))}
    board_order = [reference] + sorted({boards[i] for i in used} - {reference})
    board_index = {b: k for k, b in enumerate(board_order)}
    rig = {}
    if rig_poses is not None:
        missing = sorted(set(frame_index) - set(rig_poses))
        if missing:
            raise ValueError(f"rig_poses: no rig pose for frames {missing}")
        # C_f (camera <- base) per image; W's start: the mean over images of C_f^-1 F_f.
        cameras = [_inverse(_as_pose(rig_poses[f], f)) for f in sorted(frame_index)]
        starts = [frame_poses[f] for f in sorted(frame_index)]
        base = _mean_pose([_compose(_inverse(c), f) for c, f in zip(cameras, starts)])
        rig = {"rig_cameras": cameras, "rig_base": base, "free_offset": bool(rig_free_offset)}
    relabelled = []
    for i in used:
        seen = np.asarray(image_points[i], float)
        points = np.full_like(seen, np.nan)
        points[numbering[i]] = seen
        relabelled.append(points)
    raw = _calib._calibrate_scene(
        [object_points[i] for i in used],
        relabelled,
        [(frame_index[frames[i]], board_index[boards[i]]) for i in used],
        per_view.camera,
        [frame_poses[f] for f in sorted(frame_index)],
        [board_poses[b] for b in board_order],
        model,
        tuple(int(v) for v in image_size),
        options.get("loss", "huber"),
        float(options.get("loss_scale_px", 1.0)),
        options.get("distortion", "none"),
        bool(options.get("fix_skew", False)),
        bool(options.get("fix_tilt", False)),
        options.get("fix_xi"),
        options.get("mirror_scale_mm"),
        int(options.get("max_iterations", 200)),
        rim_observation(options.get("rim"), options.get("rim_radius_mm")),
        **rig,
    )
    poses, per_view_rms = [None] * len(object_points), [float("nan")] * len(object_points)
    for k, i in enumerate(used):
        # The fit's pose is of the renumbered corners; the grid's symmetry G (G X_j = X_n[j])
        # turns it into the pose of the corners as given, which the view's pixels fit as well.
        X = np.asarray(object_points[i], float)
        poses[i] = _compose(raw["poses"][k], _rigid(X, X[numbering[i]]))
        per_view_rms[i] = raw["per_view_rms_px"][k]
    return CalibrationResult(
        camera=raw["camera"],
        distortion=raw["distortion"],
        rms_px=raw["rms_px"],
        per_view_rms_px=per_view_rms,
        poses=poses,
        covariance=raw["covariance"],
        parameter_names=list(raw["parameter_names"]),
        rejected=sorted(rejected),
        corners_used=raw["corners_used"],
        iterations=per_view.iterations + raw["iterations"],
        converged=raw["converged"],
        solver_message=raw["solver_message"],
        image_size=tuple(int(v) for v in image_size),
        rim_rms_px=raw["rim_rms_px"],
        rig_correction=raw.get("rig_correction"),
    )
