"""Alignment that tells the truth: the camera's misplacement against its mirror from one frame.

    from omnipolar import calib
    report = calib.align_to_target(cam, image, calib.sim_target())   # or load_target(FILE)
    report.offset_mm, report.tilt_deg            # the estimated misplacement
    report.sigma_offset_mm, report.sigma_tilt_deg
    report.determined                            # 5 bools: offset x, y, z, tilt x, y
    report.advice                                # moves for the determined components only
    report.aligned
    report.to_json()                             # the object `omnipolar align --json` prints

Convention (the sim's, capture/sim/sim_truth.h): offset_mm is the lens centre minus the mirror's
second focus F' in the mirror frame F (mm; z along the mirror axis from the camera towards the
mirror); tilt_deg (x, y) the lens turned about its own centre by the rotation vector (x, y, 0) of
F. An exact estimate of sim://?offset_mm=0.8,-0.6,1.5&tilt_deg=0.5,-0.3 is those numbers, and the
advice undoes them: "move the camera 0.80 mm along -x", "tilt the camera -0.50 deg about x (its
optical axis towards +y)".

Observations, all found in the frame: the rim (calib.fit_rim's edge points), the camera's own
reflection (the dark disc's edge, whose size also gives the camera body's radius), and the
target's features at their known positions (boards found by OpenCV in the region where the
camera's current estimate shows them and labelled by that prediction; then every feature
refined from its prediction). The estimate is joint (Ceres), K and the mirror held at the
believed camera's values (see calib/alignment.h for what each observation determines). The
rim alone leaves lateral offset against tilt open; the reflection's edge narrows it (on the
sim to ~0.08 mm and 0.05 deg: not determined) and only as far as the camera's body is the
model's disc about the lens centre; the target's features close it (~0.01 mm) without that
assumption.

Determined: a component's 2 sigma must fit within its tolerance (0.1 mm, 0.05 deg), so that
"within tolerance" and "move by x" both hold at 95 %. Aligned: every component determined and
within its tolerance of zero. A model that does not fit the frame (target residuals over
MAX_TARGET_RMS_PX, e.g. an uncalibrated lens distortion) determines nothing, and says so.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from omnipolar._core import calib as _calib
from omnipolar.calib.rim import fit_rim
from omnipolar.calib.target import AlignmentTarget

__all__ = [
    "AlignmentReport",
    "COMPONENTS",
    "DETERMINED_FRACTION",
    "MAX_TARGET_RMS_PX",
    "TOLERANCE_DEG",
    "TOLERANCE_MM",
    "align_to_target",
    "alignment_advice",
]

TOLERANCE_MM = 0.1  # an assembler can set a lens centre to about a tenth of a millimetre
TOLERANCE_DEG = 0.05  # ... and its tilt to 0.05 deg (1 px at the rim of the paper's camera)
DETERMINED_FRACTION = 0.5  # determined when 2 sigma <= tolerance
COMPONENTS = ("offset x", "offset y", "offset z", "tilt x", "tilt y")
# Expected errors of one observation on the sim (measured, bench/align_accuracy.py): a rim edge
# point carries the one-ray-a-pixel staircase (~0.2-0.3 px rms), a board corner ~0.18 px. The
# reflection's edge points are as good one by one (~0.25 px), but their errors run together
# along the edge (the staircase and the floor's texture just outside pull neighbours alike),
# so 180 of them carry far less than 180 independent points: weighted as 1 px, the disc alone
# gives sigmas (0.07-0.09 mm lateral) that its measured errors (up to 0.096 mm) respect.
RIM_SIGMA_PX = 0.3
DISC_SIGMA_PX = 1.0
TARGET_SIGMA_PX = 0.15
# Above this RMS the target's corners do not fit the model (a wrong lens, K, mirror or target
# file): the estimate would be a number fitted to the wrong model, so nothing is determined.
# The right model leaves 0.18 px on the sim (the corners' own noise); an unknown radial
# distortion k1 = -0.03 leaves 0.29 px (and moves the axial estimate by 0.28 mm): caught. Below
# |k1| ~ 0.025 it is not: k1 = +-0.01 leaves 0.20 px and ~0.09 mm of axial bias, +-0.02 0.22-
# 0.24 px and 0.18 mm. Align a camera whose lens is calibrated (its distortion passed in). A lab
# whose corners are noisier raises the bound (align_to_target's max_target_rms_px).
MAX_TARGET_RMS_PX = 0.25
# The prior of an estimate without target features (offset mm, tilt rad): twice the widest
# misplacement the alignment is made for (2 mm lateral, 3 mm axial, 1 deg).
VALLEY_PRIOR_SIGMA = np.array([4.0, 4.0, 6.0, np.radians(2.0), np.radians(2.0)])
MAX_ITERATIONS = 30
_CURVE_SAMPLES = 180
_BOARD_MARGIN_PX = 30.0  # the detection region round a board's predicted corners
_LABEL_MAX_RMS_SPACING = 0.35  # a labelling must put corners within this many spacings
_REFINE_MAX_SHIFT_PX = 4.0
_FOLLOW_FRACTION = 0.8  # a live loop follows its features while it finds this many of them
_MARK_HALF_WINDOW_PX = 4  # an X-mark of 4 cm at 2 m spans ~8 px of the paper's camera


@dataclass(frozen=True)
class AlignmentReport:
    offset_mm: np.ndarray  # (3,)
    tilt_deg: np.ndarray  # (2,)
    sigma_offset_mm: np.ndarray  # (3,) inf where the data cannot tell
    sigma_tilt_deg: np.ndarray  # (2,)
    determined: tuple  # 5 bools, in COMPONENTS' order
    advice: list
    aligned: bool
    covariance: np.ndarray = field(repr=False)  # (5, 5): mm, rad
    rim_points: int = 0
    disc_points: int = 0
    target_points: int = 0
    boards_found: tuple = ()
    rim_rms_px: float = 0.0
    disc_rms_px: float = 0.0
    target_rms_px: float = 0.0
    camera_radius_mm: float = 0.0
    usable: bool = False
    notes: tuple = ()
    message: str = field(default="", repr=False)
    time_s: float = 0.0
    # Where each target feature was found (N, 2; NaN where not), for the next frame and views.
    target_pixels: np.ndarray = field(default=None, repr=False)
    # The lens estimated with the misplacement (fit_distortion=True), k1, k2, p1, p2, and its
    # 1-sigmas; None when the lens was given (or is the camera's own).
    distortion: np.ndarray | None = None
    sigma_distortion: np.ndarray | None = None

    def to_json(self) -> dict:
        """The object `omnipolar align --once --json` prints (JSON-ready; inf as None)."""

        def numbers(values):
            return [float(v) if np.isfinite(v) else None for v in values]

        answer = {
            "offset_mm": numbers(self.offset_mm),
            "tilt_deg": numbers(self.tilt_deg),
            "sigma_offset_mm": numbers(self.sigma_offset_mm),
            "sigma_tilt_deg": numbers(self.sigma_tilt_deg),
            "determined": [bool(d) for d in self.determined],
            "advice": list(self.advice),
            "aligned": bool(self.aligned),
        }
        if self.distortion is not None:  # the lens was estimated too
            answer["distortion"] = numbers(self.distortion)
            answer["sigma_distortion"] = numbers(self.sigma_distortion)
        return answer


def alignment_advice(offset_mm, tilt_deg, determined) -> tuple[list, bool]:
    """(advice, aligned) for an estimate: moves only for determined components beyond their
    tolerance, a statement of the undetermined ones (never a move), "aligned" otherwise."""
    advice = []
    moves = []
    dx, dy, dz = (float(v) for v in offset_mm)
    if determined[2] and abs(dz) > TOLERANCE_MM:
        side = "away from" if dz > 0 else "towards"
        moves.append(f"move the camera {abs(dz):.2f} mm {side} the mirror")
    for k, (axis, value) in enumerate((("x", dx), ("y", dy))):
        if determined[k] and abs(value) > TOLERANCE_MM:
            moves.append(
                f"move the camera {abs(value):.2f} mm along {'-' if value > 0 else '+'}{axis}"
            )
    # A turn a about x takes the optical axis from +z towards -y (about y: towards +x); the
    # correction -a takes it back.
    ax, ay = (float(v) for v in tilt_deg)
    if determined[3] and abs(ax) > TOLERANCE_DEG:
        moves.append(
            f"tilt the camera {-ax:+.2f} deg about x (its optical axis towards "
            f"{'+y' if ax > 0 else '-y'})"
        )
    if determined[4] and abs(ay) > TOLERANCE_DEG:
        moves.append(
            f"tilt the camera {-ay:+.2f} deg about y (its optical axis towards "
            f"{'-x' if ay > 0 else '+x'})"
        )
    undetermined = [name for name, d in zip(COMPONENTS, determined) if not d]
    if undetermined:
        advice.append("not determined by this frame (no move advised): " + ", ".join(undetermined))
    aligned = not undetermined and not moves
    if aligned:
        advice.append(f"aligned: every component within {TOLERANCE_MM} mm and {TOLERANCE_DEG} deg")
    return moves + advice, aligned


def _grey(image) -> np.ndarray:
    array = np.asarray(image)
    if array.dtype != np.uint8 or array.ndim not in (2, 3):
        raise ValueError(
            f"image must be uint8 (H, W) or (H, W, 3), got {array.dtype} {array.shape}"
        )
    if array.ndim == 3:
        array = (array @ np.array([0.299, 0.587, 0.114])).round().clip(0, 255).astype(np.uint8)
    return np.ascontiguousarray(array)


def _distortion(distortion):
    if distortion is None:
        return None
    d = np.asarray(distortion, dtype=float)
    if d.shape != (4,) or not np.all(np.isfinite(d)):
        raise ValueError(
            f"distortion must be 4 finite numbers (k1, k2, p1, p2), got {distortion!r}"
        )
    return d


def _circle_of(curve: np.ndarray) -> tuple[np.ndarray, float]:
    centre = np.nanmean(curve, axis=0)
    return centre, float(np.nanmean(np.hypot(*(curve - centre).T)))


def _symmetries(cols: int, rows: int) -> list[np.ndarray]:
    """Index maps of the grid's symmetries (a detection may label it from any corner, mirrored
    too: the mirror reverses the image)."""
    c, r = np.meshgrid(np.arange(cols), np.arange(rows))
    maps = []
    for cc, rr in ((c, r), (cols - 1 - c, r), (c, rows - 1 - r), (cols - 1 - c, rows - 1 - r)):
        maps.append((rr * cols + cc).ravel())
    if cols == rows:
        for cc, rr in ((r, c), (cols - 1 - r, c), (r, rows - 1 - c), (cols - 1 - r, rows - 1 - c)):
            maps.append((rr * cols + cc).ravel())
    return maps


def _board_mask(shape, predicted: np.ndarray, margin_px: float) -> np.ndarray:
    """uint8 mask of the predicted corners' region, dilated by margin_px (a disc per corner
    and the hull between them, drawn as filled discs along the grid)."""
    height, width = shape
    mask = np.zeros(shape, np.uint8)
    ok = np.isfinite(predicted).all(axis=1)
    if not ok.any():
        return mask
    lo = np.maximum(np.floor(predicted[ok].min(axis=0) - margin_px), 0).astype(int)
    hi = np.minimum(np.ceil(predicted[ok].max(axis=0) + margin_px), [width - 1, height - 1]).astype(
        int
    )
    u, v = np.meshgrid(np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1))
    near = np.zeros(u.shape, bool)
    for p in predicted[ok]:
        near |= (u - p[0]) ** 2 + (v - p[1]) ** 2 <= margin_px**2
    mask[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1][near] = 255
    return mask


def _spacing(predicted: np.ndarray, cols: int) -> float:
    grid = predicted.reshape(-1, cols, 2)
    steps = np.concatenate(
        [
            np.hypot(*np.diff(grid, axis=1).reshape(-1, 2).T),
            np.hypot(*np.diff(grid, axis=0).reshape(-1, 2).T),
        ]
    )
    steps = steps[np.isfinite(steps)]
    return float(np.median(steps)) if len(steps) else 0.0


def _detect_board(grey, board, predicted: np.ndarray):
    """(pixels (N, 2) labelled as the target's corners, or None, and why not)."""
    cols, rows = board.inner_corners
    if np.isfinite(predicted).all(axis=1).sum() < len(predicted):
        return None, f"board {board.name!r} is not wholly on the mirror"
    spacing = _spacing(predicted, cols)
    mask = _board_mask(grey.shape, predicted, max(_BOARD_MARGIN_PX, 2.0 * spacing))
    found = _calib.detect_corners(grey, (cols, rows), mask=mask, exhaustive=False)
    if found is None:
        return None, f"board {board.name!r} not found where it was expected"
    best, best_rms = None, np.inf
    for index in _symmetries(cols, rows):
        labelled = np.empty_like(found)
        labelled[index] = found
        rms = float(np.sqrt(np.mean(np.sum((labelled - predicted) ** 2, axis=1))))
        if rms < best_rms:
            best, best_rms = labelled, rms
    if best_rms > max(_LABEL_MAX_RMS_SPACING * spacing, 2.0) + 3.0:
        return None, (
            f"board {board.name!r}: the corners found are {best_rms:.1f} px from their "
            "prediction (another board, or a misplacement beyond what the rim and disc say)"
        )
    return best, None


def align_to_target(
    camera,
    image,
    target: AlignmentTarget | None = None,
    *,
    pose=None,
    distortion=None,
    camera_radius_mm: float = 0.0,
    previous: AlignmentReport | None = None,
    max_target_rms_px: float = MAX_TARGET_RMS_PX,
    fit_distortion: bool = False,
) -> AlignmentReport:
    """Estimates the camera's misplacement from one frame (see the module docstring).

    camera: the believed HyperbolicCamera or EllipticCamera with a rim (its K, Rc and mirror are
    held). target: features at known positions (None: the rim and the camera's reflection
    alone, which leave lateral offset and tilt undetermined). pose: (R, t) of the frame,
    X_F = R (X_target - t), when the target is given in another frame (the sim's world, a rig
    base). distortion: the
    lens's (k1, k2, p1, p2) when known. previous: the last frame's report (a live loop): its
    estimate starts this one and its features are followed from their predicted places rather
    than detected afresh, as long as they are still found there. fit_distortion: estimate the
    lens's distortion with the misplacement (a lens not yet calibrated), from `distortion` (or
    the camera's own, or the previous report's); it needs the target's features, and the report
    carries the lens (report.distortion, report.sigma_distortion).

    Raises ValueError for a bad argument, a camera the model refuses, or a frame with no rim.
    """
    started = time.perf_counter()
    grey = _grey(image)
    d = _distortion(distortion)
    if target is not None and pose is not None:
        target = target.transformed(*pose)
    if previous is not None and not previous.usable:
        previous = None
    notes = []
    start = (np.zeros(3), np.zeros(2))
    if previous is not None:
        start = (np.asarray(previous.offset_mm, float), np.radians(previous.tilt_deg))
        if fit_distortion and previous.distortion is not None:
            d = np.asarray(previous.distortion, float)
    fit = bool(fit_distortion)
    curves = _calib._misplaced_curves(
        camera, start[0], start[1], d, camera_radius_mm, _CURVE_SAMPLES
    )

    # The rim, and from it where to look for the disc: both move together when the lens moves.
    model_rim_centre, _ = _circle_of(curves["rim"])
    rim = fit_rim(grey, ellipse=True)
    disc_centre, disc_radius = _circle_of(curves["disc"])
    disc_centre = disc_centre + (np.asarray(rim.center) - model_rim_centre)
    disc = _calib._fit_reflection_disc(grey, disc_centre, disc_radius)
    disc_points = None if disc is None else disc["points"]
    if disc is None:
        notes.append("the camera's reflection (the dark disc) was not found")
    radius0 = float(curves["camera_radius_mm"])
    if previous is not None and camera_radius_mm <= 0:
        radius0 = previous.camera_radius_mm
    observe = _Observations(camera, d, radius0, rim.points, disc_points, fit)

    pixels = points = all_pixels = None
    boards_found: list = []
    raw = None
    if target is not None and previous is not None and previous.target_points >= 3:
        # Follow the features from where the last estimate puts them.
        pixels, points, all_pixels = _refine_target(grey, camera, d, _raw_of(previous), target)
        if pixels is not None and len(points) >= _FOLLOW_FRACTION * previous.target_points:
            raw = observe.estimate(start, pixels, points)
            d = observe.distortion
            boards_found = list(previous.boards_found)
            if raw["target_rms_px"] > max_target_rms_px:
                raw = None  # lost them: find them afresh
    if raw is None:
        raw = observe.estimate(start)
        if target is None:
            notes.append(
                "no alignment target: the rim and the camera's reflection alone cannot pin a "
                "lateral offset against a tilt"
            )
        else:
            pixels, points, boards_found, target_notes = _find_target(grey, camera, d, raw, target)
            notes += target_notes
            if pixels is not None:
                raw = observe.estimate(_start_of(raw), pixels, points)
                d = observe.distortion
                # Every feature again from the refined estimate's prediction: the boards
                # OpenCV missed and the marks join, and each corner is re-read where it is
                # now expected.
                refined = _refine_target(grey, camera, d, raw, target)
                if refined[0] is not None:
                    pixels, points, all_pixels = refined
                    raw = observe.estimate(_start_of(raw), pixels, points)
                    d = observe.distortion

    covariance = np.asarray(raw["covariance"])
    diagonal = np.diag(covariance)
    sigma = np.where(np.isfinite(diagonal), np.sqrt(np.abs(diagonal)), np.inf)
    offset = np.asarray(raw["offset_mm"], float)
    tilt_deg = np.degrees(np.asarray(raw["tilt_rad"], float))
    sigma_offset, sigma_tilt = sigma[:3], np.degrees(sigma[3:])
    tolerance = np.array([TOLERANCE_MM] * 3 + [TOLERANCE_DEG] * 2)
    determined = np.concatenate([sigma_offset, sigma_tilt]) <= DETERMINED_FRACTION * tolerance
    usable = bool(raw["usable"])
    if not usable:
        notes.append(f"the estimate did not converge: {raw['message']}")
        determined[:] = False
    if points is not None and raw["target_rms_px"] > max_target_rms_px:
        notes.append(
            f"the target's features do not fit the camera model (rms {raw['target_rms_px']:.2f} px "
            f"> {max_target_rms_px} px): calibrate the lens (K, distortion) or check the target "
            "file before aligning"
        )
        determined[:] = False
    beyond = np.abs(np.concatenate([offset, np.radians(tilt_deg)])) > VALLEY_PRIOR_SIGMA
    if beyond.any():
        # Far outside what an assembly gets wrong: the believed camera (K, mirror, lens) does
        # not describe this frame, and a precise-looking move would send the assembler off.
        notes.append(
            "the estimate (offset "
            + ", ".join(f"{v:+.2f}" for v in offset)
            + " mm, tilt "
            + ", ".join(f"{v:+.2f}" for v in tilt_deg)
            + " deg) is beyond twice the misplacement the alignment is made for (2 mm lateral, "
            "3 mm axial, 1 deg): the believed camera does not fit this frame; check the "
            "calibration (its K and mirror) before aligning"
        )
        determined[:] = False
    advice, aligned = alignment_advice(offset, tilt_deg, determined)
    lens = lens_sigma = None
    if fit and points is not None:
        lens = np.asarray(raw["distortion"], float)
        lens_diagonal = np.diag(np.asarray(raw["distortion_covariance"]))
        lens_sigma = np.where(np.isfinite(lens_diagonal), np.sqrt(np.abs(lens_diagonal)), np.inf)
    elif fit:
        notes.append(
            "the lens is estimated from the target's features: "
            + ("there is no target" if target is None else "none were found")
        )
    return AlignmentReport(
        offset_mm=offset,
        tilt_deg=tilt_deg,
        sigma_offset_mm=sigma_offset,
        sigma_tilt_deg=sigma_tilt,
        determined=tuple(bool(x) for x in determined),
        advice=advice,
        aligned=aligned,
        covariance=covariance,
        rim_points=len(rim.points),
        disc_points=0 if disc_points is None else len(disc_points),
        target_points=0 if points is None else len(points),
        boards_found=tuple(boards_found),
        rim_rms_px=float(raw["rim_rms_px"]),
        disc_rms_px=float(raw["disc_rms_px"]),
        target_rms_px=float(raw["target_rms_px"]),
        camera_radius_mm=float(raw["camera_radius_mm"]),
        usable=usable,
        notes=tuple(notes),
        message=str(raw["message"]),
        time_s=time.perf_counter() - started,
        target_pixels=all_pixels,
        distortion=lens,
        sigma_distortion=lens_sigma,
    )


class _Observations:
    """The rim and disc of one frame, estimated alone or with target features."""

    def __init__(
        self, camera, distortion, radius_mm, rim_points, disc_points, fit_distortion=False
    ) -> None:
        self.camera, self.distortion, self.radius_mm = camera, distortion, radius_mm
        self.rim_points, self.disc_points = rim_points, disc_points
        self.fit_distortion = fit_distortion

    def estimate(self, start, pixels=None, points=None) -> dict:
        # Without target features the rim's valley (shift against tilt) is open: a wide prior
        # about the start keeps the search short, and the covariance then shows it is all
        # there was in that direction (undetermined). With them, no prior.
        # The lens is fitted only with the target's features (the rim alone cannot tell its
        # radial terms from the axial offset); each fit starts from the last one's lens.
        prior = None if pixels is not None else VALLEY_PRIOR_SIGMA
        fit = self.fit_distortion and pixels is not None
        raw = _calib._align_observations(
            self.camera,
            self.rim_points,
            self.disc_points,
            pixels,
            points,
            self.distortion,
            self.radius_mm,
            start[0],
            start[1],
            RIM_SIGMA_PX,
            DISC_SIGMA_PX,
            TARGET_SIGMA_PX,
            prior,
            MAX_ITERATIONS,
            fit,
        )
        if fit:
            self.distortion = np.asarray(raw["distortion"], float)
        return raw


def _raw_of(report: AlignmentReport) -> dict:
    return {"offset_mm": report.offset_mm, "tilt_rad": np.radians(report.tilt_deg)}


def _start_of(raw) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(raw["offset_mm"], float), np.asarray(raw["tilt_rad"], float)


def _predict(camera, d, raw, points: np.ndarray) -> np.ndarray:
    if len(points) == 0:
        return np.zeros((0, 2))
    return _calib._project_misplaced_points(camera, points, raw["offset_mm"], raw["tilt_rad"], d)


def _find_target(grey, camera, d, raw, target: AlignmentTarget):
    """Features found afresh: each board where the estimate so far expects it (its corners
    labelled by that prediction); a target of marks only is refined from its prediction."""
    notes, pixels, points, names = [], [], [], []
    for board in target.boards:
        corners = board.corners_mm()
        predicted = _predict(camera, d, raw, corners)
        if not np.isfinite(predicted).any():
            continue  # out of the mirror's view: not a failure
        found, why = _detect_board(grey, board, predicted)
        if found is None:
            notes.append(why)
            continue
        pixels.append(found)
        points.append(corners)
        names.append(board.name)
    if not target.boards:
        refined_pixels, refined_points, _ = _refine_target(grey, camera, d, raw, target)
        if refined_pixels is None:
            notes.append("fewer than 3 of the target's marks were found")
        return refined_pixels, refined_points, names, notes
    if not pixels:
        notes.append("no board of the target was found in this frame")
        return None, None, names, notes
    return np.vstack(pixels), np.vstack(points), names, notes


def _refine_target(grey, camera, d, raw, target: AlignmentTarget):
    """Every feature refined (cornerSubPix) from its prediction: (pixels, points, all pixels
    with NaN rows where not found)."""
    all_points = target.points_mm()
    predicted = _predict(camera, d, raw, all_points)
    windows = [
        max(
            2,
            min(
                6, int(0.3 * _spacing(_predict(camera, d, raw, b.corners_mm()), b.inner_corners[0]))
            ),
        )
        for b in target.boards
    ]
    refined = np.full_like(predicted, np.nan)
    row = 0
    for board, window in zip(target.boards, windows):
        n = len(board.corners_mm())
        refined[row : row + n] = _calib._refine_corners(
            grey, predicted[row : row + n], window, _REFINE_MAX_SHIFT_PX
        )
        row += n
    if len(target.marks):
        refined[row:] = _calib._refine_corners(
            grey, predicted[row:], _MARK_HALF_WINDOW_PX, _REFINE_MAX_SHIFT_PX
        )
    ok = np.isfinite(refined).all(axis=1)
    if ok.sum() < 3:
        return None, None, refined
    return refined[ok], all_points[ok], refined
