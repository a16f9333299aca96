"""`omnipolar calibrate`: checkerboard views -> corners -> rim -> calibration -> report.

    omnipolar calibrate FOLDER_OR_REPLAY --board 6x8 --square-mm 42 --model parabolic \\
        [--board 9x6 --square-mm 100 ...] [--distortion none|radtan] [--out DIR]
        [--mirror-scale-mm A] [--rim-radius-mm R] [--export-opencv FILE.yml]
        [--export-kalibr FILE.yaml] [--rim-mask] [--rim-constraint] [--fixed-boards]
        [--rig-readings [--rig-model FILE.toml]]

Writes DIR/camera.json, the camera record (omnipolar.camera_record: the fitted camera with its
distortion, the image size and the fitted rim circle), which `omnipolar session`, `serve` and
`align` take with --calibration DIR/camera.json and PUT /api/calibration accepts as it is; and
DIR/report.html with its figures and DIR/report.json (the fit's numbers).

FOLDER_OR_REPLAY: a folder of images (png, pgm, ppm, jpg, bmp, tif; read with Pillow, in
natural name order), or a capture recorded by `omnipolar capture` (a folder of frame_*.json
sidecars, or replay://FOLDER), read through omnipolar.capture's replay backend. --board is
the number of INNER corners, columns x rows. Exit status 2 with a message on bad input or when
no view shows the board.

Several boards in one scene (a lab's walls, the sim's room): give --board and --square-mm once
per board, in pairs. Every image is searched for each board, the largest first, and a board found
is painted out of the search for the rest, so a smaller pattern cannot be found inside a larger
board; each board found is a view of its own (its own pose). --mirror-scale-mm is the mirror's
data-sheet size (a for hyperbolic and elliptic mirrors, b for the parabolic; images cannot tell
it, docs/design.md §7) and --rim-radius-mm its rim: with both, the camera record is in the
mirror's millimetres, as `omnipolar align --calibration` needs. --rim-constraint makes the rim an
observation of the fit: the rim of --rim-radius-mm, imaged, must fall on the rim circle fitted in
the first view, with the lens held on the mirror's axis (Rc = I: align the camera first). Boards
far from the camera leave the mirror, the focal length and the principal point open: on the sim
room b 21.1 mm for 23.4, f 1537 px for 1300; with the rim 23.5 mm, 1297.5 px (docs/design.md §7).

--fixed-boards: the boards do not move between the images (the camera does, e.g. a sweep of the
rig): each image has one camera pose and each board one pose in the scene (calib.calibrate_scene),
and a symmetric board's corners are renumbered to agree from image to image. On the sim room's
aligned bench it halves the rays' elevation error (0.32 -> 0.13 deg with --rim-constraint).
--rig-readings goes further on a sweep folder: each image's pose is where the rig reported it,
through the rig model, up to one correction of the camera on the rig, so no image's height can
absorb an error of the elevations: 0.13 -> 0.05 deg on the same sweep, and its session's
translation direction 0.17 -> 0.03 deg (docs/design.md §7).

Also runnable as `python -m omnipolar calibrate ...`.
"""

from __future__ import annotations

import argparse
import re
from dataclasses import replace
from pathlib import Path

import numpy as np

from omnipolar.app.rig_model_option import add_rig_model_argument, rig_model_from
from omnipolar.cameras import CAMERA_MODELS, with_lens_and_rim
from omnipolar.metrics import rotation_error_deg

_IMAGE_SUFFIXES = {".png", ".pgm", ".ppm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}


def _natural_key(path: Path):
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", path.name)]


def _grey(array: np.ndarray) -> np.ndarray:
    if array.ndim == 3:  # RGB (Pillow / the replay backend's order) -> grey
        array = (array[..., :3].astype(np.float64) @ [0.299, 0.587, 0.114]).round()
    if array.dtype == np.uint16:
        array = array / 257.0
    return np.ascontiguousarray(np.clip(array, 0, 255).astype(np.uint8))


def _folder_images(folder: Path):
    from PIL import Image

    files = sorted(
        (p for p in folder.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES), key=_natural_key
    )
    for path in files:
        with Image.open(path) as image:
            yield path.name, _grey(np.asarray(image))


def _replay_frames(folder: Path):
    from omnipolar import capture

    uri = f"replay://{folder.resolve()}?loop=0"
    device = None
    for pixel_format in ("Mono8", "Mono16", "RGB8"):
        try:
            device = capture.open(uri, pixel_format=pixel_format)
            break
        except ValueError:  # the recording has another format
            continue
    if device is None:
        raise ValueError(f"cannot replay {folder}: not Mono8, Mono16 or RGB8")
    with device:
        while True:
            try:
                frame = device.next_frame(timeout_ms=5000)
            except capture.CaptureTimeout:  # the end of the recording
                return
            yield f"frame {frame.sequence}", _grey(np.array(frame.array))


def read_views(source: str):
    """(names, grey images) of a folder of images or of a recorded capture."""
    replay = source.startswith("replay://")
    folder = Path(source[len("replay://") :].split("?")[0] if replay else source)
    if not folder.is_dir():
        raise ValueError(f"{source}: not a folder of images or a recording")
    if replay or any(folder.glob("frame_*.json")):
        views = list(_replay_frames(folder))
    else:
        views = list(_folder_images(folder))
    if not views:
        raise ValueError(f"{source}: no images ({', '.join(sorted(_IMAGE_SUFFIXES))})")
    sizes = {im.shape for _, im in views}
    if len(sizes) != 1:
        raise ValueError(f"{source}: the images must share one size, got {sorted(sizes)}")
    return [n for n, _ in views], [im for _, im in views]


def _board(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not m or int(m.group(1)) < 3 or int(m.group(2)) < 3:
        raise argparse.ArgumentTypeError(
            f"--board must be COLSxROWS inner corners, each >= 3 (e.g. 6x8), got {text!r}"
        )
    return int(m.group(1)), int(m.group(2))


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a number > 0 (mm), got {text!r}")
    return value


def board_specs(boards, squares) -> list[tuple[tuple[int, int], float]]:
    """((cols, rows), square_mm) per board, largest first; --square-mm once for all boards or
    once per --board, in the same order."""
    if len(squares) not in (1, len(boards)):
        raise ValueError(
            f"--square-mm must be given once or once per --board ({len(boards)}), "
            f"got {len(squares)}"
        )
    specs = list(zip(boards, squares * len(boards) if len(squares) == 1 else squares))
    if len({size for size, _ in specs}) != len(specs):
        raise ValueError(f"each --board size once, got {[f'{c}x{r}' for (c, r), _ in specs]}")
    return sorted(specs, key=lambda spec: -spec[0][0] * spec[0][1])


# A board found is painted out of the search for the next ones: discs of this many corner
# spacings round its inner corners cover its outer squares and its white margin.
_FOUND_BOARD_MARGIN_SPACINGS = 1.6


def without_board(mask: np.ndarray, corners: np.ndarray, cols: int) -> np.ndarray:
    """`mask` (uint8, 255 where a board may be) with the board of `corners` painted out."""
    grid = corners.reshape(-1, cols, 2)
    steps = np.concatenate(
        [
            np.hypot(*np.diff(grid, axis=1).reshape(-1, 2).T),
            np.hypot(*np.diff(grid, axis=0).reshape(-1, 2).T),
        ]
    )
    radius = _FOUND_BOARD_MARGIN_SPACINGS * float(np.median(steps))
    lo = np.maximum(np.floor(corners.min(axis=0) - radius), 0).astype(int)
    hi = np.minimum(np.ceil(corners.max(axis=0) + radius), [mask.shape[1] - 1, mask.shape[0] - 1])
    hi = hi.astype(int)
    v, u = np.mgrid[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1]
    near = np.zeros(u.shape, bool)
    for cu, cv in corners:
        near |= (u - cu) ** 2 + (v - cv) ** 2 <= radius**2
    out = mask.copy()
    out[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1][near] = 0
    return out


def detect_boards(image, specs, mask, detect) -> list[dict]:
    """One detection report per board spec (largest first), each found board painted out of
    the search for the following ones. detect(image, (cols, rows), mask) -> report dict."""
    reports = []
    for (cols, rows), _ in specs:
        found = detect(image, (cols, rows), mask)
        reports.append(found)
        if found["corners"] is not None and len(specs) > 1:
            base = mask if mask is not None else np.full(image.shape, 255, np.uint8)
            mask = without_board(base, np.asarray(found["corners"]), cols)
    return reports


def board_points(cols: int, rows: int, square_mm: float) -> np.ndarray:
    """(cols * rows, 3) inner corners in row-major order (row r, column c at r * cols + c),
    X = c * square, Y = r * square, Z = 0 (mm): the order detect_corners returns."""
    r, c = np.mgrid[0:rows, 0:cols]
    return np.column_stack(
        [c.ravel() * square_mm, r.ravel() * square_mm, np.zeros(rows * cols)]
    ).astype(np.float64)


# --rim-mask searches the rim's own disc (grown by this fraction of the radius). Not more: a
# larger disc leaves a ring of dark housing between the rim and the painted grey, a strong
# circular edge that cost the sector-based detector img_para_002 of the Mei set (2 % did).
_RIM_MASK_GROWTH = 0.0


def _sweep_views(source: str, rig_model_path):
    """(names, grey images, {image: the camera's pose in the rig's base}) of a sweep folder, in
    pose order: each image's reported rig position through the rig model (--rig-model, or the
    one the sweep was taken with)."""
    from PIL import Image

    from omnipolar.app.sweep_files import read_sweep

    folder = Path(source)
    if not (folder / "sweep.json").is_file():
        raise ValueError(f"--rig-readings: {source} is not a sweep folder (no sweep.json)")
    sweep = read_sweep(folder)
    model = rig_model_from(rig_model_path) or sweep.rig_model
    names, images, poses = [], [], {}
    for k, (index, frame) in enumerate(sorted(sweep.frames().items())):
        with Image.open(frame.png) as image:
            images.append(_grey(np.asarray(image)))
        names.append(f"pose {index}")
        poses[k] = model.camera_pose(frame.position)
    if not images:
        raise ValueError(f"--rig-readings: the sweep {source} has no frame yet")
    return names, images, poses


def rim_disc_mask(shape, center, radius: float) -> np.ndarray:
    """(H, W) uint8, 255 within `radius` px of `center` (u, v)."""
    v, u = np.mgrid[0 : shape[0], 0 : shape[1]]
    inside = (u - center[0]) ** 2 + (v - center[1]) ** 2 <= radius**2
    return np.ascontiguousarray(inside.astype(np.uint8) * 255)


def run(args) -> int:
    from tqdm import tqdm

    from omnipolar import calib
    from omnipolar._core import calib as _calib
    from omnipolar.calib.report import write_report
    from omnipolar.camera_record import save_camera

    rig_poses = None
    if args.rig_model is not None and not args.rig_readings:
        raise ValueError("--rig-model: only --rig-readings uses a rig model")
    if args.rig_readings:
        names, images, rig_poses = _sweep_views(args.source, args.rig_model)
    else:
        names, images = read_views(args.source)
    specs = board_specs(args.board, args.square_mm)
    if args.rim_radius_mm is not None and args.model == "unified":
        raise ValueError("--rim-radius-mm: the unified model has no mirror rim")
    if args.rim_constraint and (args.rim_radius_mm is None or args.mirror_scale_mm is None):
        raise ValueError(
            "--rim-constraint needs the mirror's data sheet: --mirror-scale-mm and --rim-radius-mm"
        )

    # The rim of the first view that has one; the report draws it and the coverage is measured
    # against it. A calibration does not need it, so a failed fit only leaves it out.
    rim, rim_image = None, images[0]
    for image in images:
        try:
            rim, rim_image = calib.fit_rim(image), image
            break
        except ValueError:
            continue
    if args.rim_constraint and rim is None:
        raise ValueError("--rim-constraint: no mirror rim found in any view")
    mask = None
    if args.rim_mask:
        if rim is None:
            raise ValueError("--rim-mask: no mirror rim found in any view")
        mask = rim_disc_mask(images[0].shape, rim.center, rim.radius * (1 + _RIM_MASK_GROWTH))

    # One calibration view per board found: (image, board) pairs, in image order.
    view_names, objects, detections, image_points = [], [], [], []
    view_frames, view_boards = [], []  # for --fixed-boards: the image and the board of a view
    for frame, (name, image) in enumerate(
        tqdm(list(zip(names, images)), desc="corners", unit="view", disable=args.quiet)
    ):
        for board, (((cols, rows), square), found) in enumerate(
            zip(specs, detect_boards(image, specs, mask, _calib._detect_board))
        ):
            view_frames.append(frame)
            view_boards.append(board)
            view_names.append(name if len(specs) == 1 else f"{name} {cols}x{rows}")
            objects.append(board_points(cols, rows, square))
            detections.append(found)
            image_points.append(found["corners"])
    detected = [i for i, p in enumerate(image_points) if p is not None]
    if not detected:
        boards = " or ".join(f"{c}x{r}" for (c, r), _ in specs)
        raise ValueError(
            f"no view of {len(images)} shows a board of {boards} inner corners "
            f"(check --board: it counts inner corners, columns x rows)"
        )

    height, width = images[0].shape
    fit, scene = calib.calibrate, {}
    if args.fixed_boards or args.rig_readings:  # one pose per board (docs/design.md §7)
        fit = calib.calibrate_scene
        scene = {"frames": view_frames, "boards": view_boards, "rig_poses": rig_poses}
    result = fit(
        objects,
        image_points,
        model=args.model,
        image_size=(width, height),
        distortion=args.distortion,
        loss=args.loss,
        fix_skew=args.export_kalibr is not None,
        mirror_scale_mm=args.mirror_scale_mm,
        fix_tilt=args.rim_constraint,  # the lens on the axis: else its tilt trades with c
        rim=rim if args.rim_constraint else None,
        rim_radius_mm=args.rim_radius_mm if args.rim_constraint else None,
        **scene,
    )
    out = Path(args.out)
    html_path = write_report(
        out,
        result,
        objects,
        image_points,
        view_names=view_names,
        rim=rim,
        image=rim_image,
        detections=detections,
        title=f"omnipolar calibration of {args.source}",
    )
    # The camera record: the calibration as session, serve and PUT /api/calibration take it.
    record = result.record(rim)
    if args.rim_radius_mm is not None:  # the data sheet's rim (the fit knows no rim)
        record = replace(
            record, camera=with_lens_and_rim(result.camera, rim_radius_mm=args.rim_radius_mm)
        )
    camera_path = out / "camera.json"
    save_camera(record, camera_path)
    if args.export_opencv:  # the exact unified equivalent of a mirror camera, distortion included
        calib.write_opencv_omnidir(args.export_opencv, record)
    if args.export_kalibr:
        calib.write_kalibr_camchain(args.export_kalibr, record)

    used = sum(pose is not None for pose in result.poses)
    print(
        f"{args.model}: RMS {result.rms_px:.3f} px over {result.corners_used} corners of "
        f"{used} of {len(objects)} views ({len(objects) - len(detected)} without a board, "
        f"{len(detected) - used} rejected)"
    )
    K = result.camera.K
    print(
        f"  K: f = ({K[0, 0]:.2f}, {K[1, 1]:.2f}) px, c = ({K[0, 2]:.2f}, {K[1, 2]:.2f}) px; "
        f"mirror {[round(float(p), 6) for p in result.camera.mirror_params]}"
        + (
            f"; distortion {np.round(result.camera.distortion, 5).tolist()}"
            if args.distortion != "none"
            else ""
        )
    )
    for i, reason in result.rejected:
        print(f"  not used {view_names[i]}: {reason if i in detected else detections[i]['reason']}")
    if rim is not None:
        print(
            f"  rim: centre ({rim.center[0]:.2f}, {rim.center[1]:.2f}) px, radius "
            f"{rim.radius:.2f} px"
            + (f"; the fit images it to {result.rim_rms_px:.3f} px" if args.rim_constraint else "")
        )
    if result.rig_correction is not None:
        R, t = (np.asarray(v) for v in result.rig_correction)
        turn = rotation_error_deg(R, np.eye(3))
        shift = -R.T @ t  # the viewpoint in the believed camera's frame
        print(
            f"  the camera on the rig, against the rig model: turned {turn:.3f} deg, viewpoint "
            f"at ({shift[0]:+.2f}, {shift[1]:+.2f}, {shift[2]:+.2f}) mm in the believed camera"
        )
    print(f"  camera: {camera_path}")
    print(f"  report: {html_path}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="calibrate from checkerboard views; writes camera.json and an HTML report",
        description="Detects the checkerboard's inner corners in every view, fits the mirror "
        "rim, calibrates the camera model and writes camera.json (the camera record that "
        "session, serve and PUT /api/calibration take), report.html, its figures and "
        "report.json.",
    )
    p.add_argument(
        "source",
        metavar="FOLDER_OR_REPLAY",
        help="a folder of images, or a recorded capture (folder or replay://FOLDER)",
    )
    p.add_argument(
        "--board",
        type=_board,
        required=True,
        action="append",
        metavar="COLSxROWS",
        help="inner corners of the board, columns x rows (e.g. 6x8); once per board of a "
        "scene with several",
    )
    p.add_argument(
        "--square-mm",
        type=_positive,
        required=True,
        action="append",
        metavar="S",
        help="side of a board square (mm); once, or once per --board in the same order",
    )
    p.add_argument(
        "--mirror-scale-mm",
        type=_positive,
        metavar="A",
        help="the mirror's size from its data sheet (a of a hyperbolic or elliptic mirror, b of "
        "a parabolic one; default 1 mm: only the mirror's shape is then meaningful)",
    )
    p.add_argument(
        "--rim-radius-mm",
        type=_positive,
        metavar="R",
        help="the mirror's rim radius (mm) for the camera record (default: none)",
    )
    p.add_argument(
        "--fixed-boards",
        action="store_true",
        help="the boards stay put while the camera moves (a rig's sweep past a room's boards): "
        "one pose per image and one per board, not one per view; pins the principal point "
        "and the rays' elevations that free views leave open",
    )
    p.add_argument(
        "--rig-readings",
        action="store_true",
        help="FOLDER is a sweep (omnipolar sweep): tie each image to the rig's reported "
        "position through the rig model, so the images' poses are the rig's, up to one "
        "correction of the camera on the rig (implies --fixed-boards; pins the rays' "
        "elevations that a free pose per image lets its height absorb)",
    )
    add_rig_model_argument(p)
    p.add_argument(
        "--rim-constraint",
        action="store_true",
        help="the mirror rim (--rim-radius-mm, with --mirror-scale-mm) joins the fit: imaged, it "
        "must fall on the rim circle found in the views; pins the mirror, focal length and "
        "principal point that far boards leave open (mirror models; holds the lens on the "
        "mirror's axis, Rc = I: align the camera first)",
    )
    p.add_argument(
        "--model", choices=CAMERA_MODELS, default="unified", help="camera model (default: unified)"
    )
    p.add_argument(
        "--distortion",
        choices=("none", "radtan"),
        default="none",
        help="lens distortion to fit: none (default) or radtan (OpenCV's k1, k2, p1, "
        "p2; a lens off the mirror's axis needs it)",
    )
    p.add_argument(
        "--loss",
        choices=("huber", "cauchy", "squared"),
        default="huber",
        help="robust loss on the corners' pixel residuals (default huber, 1 px); "
        "squared is what cv2.omnidir minimises (same RMS on the same corners)",
    )
    p.add_argument(
        "--out",
        default="calibration_report",
        metavar="DIR",
        help="output folder: camera.json and the report (default: ./calibration_report)",
    )
    p.add_argument(
        "--export-opencv",
        metavar="FILE.yml",
        help="also write the unified equivalent as an OpenCV omnidir YAML",
    )
    p.add_argument(
        "--export-kalibr",
        metavar="FILE.yaml",
        help="also write a Kalibr camchain (omni model; calibrates without skew)",
    )
    p.add_argument(
        "--rim-mask",
        action="store_true",
        help="search the board only within the mirror rim (fitted on the first view "
        "that shows one): no false boards in the housing",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)
