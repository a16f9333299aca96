"""What the calibration page shows: the pattern of Fig. 7 computed from the calibration in use
(the mirror rim, circles of equal elevation, radial lines of equal azimuth, projected through
the camera model), the rim fitted to the live frame, and the alignment an assembler acts on:
the camera's misplacement against its mirror, estimated by omnipolar.calib.align_to_target
from the rim, the camera's own reflection and the alignment target, with the same numbers and
advice as ``omnipolar align``.

The target: for the lab's sim camera its room's boards, placed in the camera's frame by the
pose the rig reports (the sim's world is the rig's base frame); for another camera the lab's
target file when the service was given one (``target``), else none (the rim and the
reflection alone, which say so). A frame the alignment cannot read (no rim in it) is a note on
the page with the reason; any other failure is an error of the request, never a silence.
"""

from __future__ import annotations

import threading
import weakref

import numpy as np

from omnipolar import calib

from .jsonable import jsonable, polyline_json

ELEVATIONS_DEG = tuple(range(-75, 31, 15))  # circles of equal elevation (those imaged)
AZIMUTHS_DEG = tuple(range(0, 360, 30))  # radial lines of equal azimuth
MIN_PIECE_POINTS = 8
# Each lab's last alignment starts its next (a live view follows the target's features rather
# than detecting them afresh every request), for the same camera model; one at a time.
_LAST_ALIGNMENT: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_ALIGNMENT_LOCK = threading.Lock()


def _directions(elevation_rad: np.ndarray, azimuth_rad: np.ndarray) -> np.ndarray:
    return np.column_stack(
        [
            np.cos(elevation_rad) * np.cos(azimuth_rad),
            np.cos(elevation_rad) * np.sin(azimuth_rad),
            np.sin(elevation_rad) * np.ones_like(azimuth_rad),
        ]
    )


def pattern(camera) -> dict:
    """Polylines (pixels (u, v), null = break) of the rim and the elevation / azimuth grid."""
    azimuth = np.radians(np.arange(0.0, 360.5, 2.0))
    circles = []
    for elevation in ELEVATIONS_DEG:
        points = camera.project(_directions(np.full_like(azimuth, np.radians(elevation)), azimuth))
        if np.isfinite(points).all(axis=1).sum() >= MIN_PIECE_POINTS:
            circles.append({"elevation_deg": elevation, "points": polyline_json(points)})
    elevation = np.radians(np.arange(-89.0, 89.5, 1.0))
    lines = []
    for azimuth_deg in AZIMUTHS_DEG:
        points = camera.project(
            _directions(elevation, np.full_like(elevation, np.radians(azimuth_deg)))
        )
        if np.isfinite(points).all(axis=1).sum() >= MIN_PIECE_POINTS:
            lines.append({"azimuth_deg": azimuth_deg, "points": polyline_json(points)})
    rim = camera.rim_pixels(360)
    return {
        "rim": polyline_json(np.vstack([rim, rim[:1]])) if len(rim) else [],
        "elevation_circles": circles,
        "azimuth_lines": lines,
    }


def model_rim_circle(camera) -> dict | None:
    """Centre (u, v) px and mean radius px of the model's rim (a circle when Rc = I)."""
    rim = camera.rim_pixels(360)
    if not len(rim):
        return None
    centre = rim.mean(axis=0)
    return {"center": centre.tolist(), "radius": float(np.mean(np.hypot(*(rim - centre).T)))}


def fitted_rim(image: np.ndarray) -> tuple[dict | None, str | None]:
    """(fit, reason): the rim fitted by calib.fit_rim, or None and why not (fit_rim's
    ValueError: no rim in the frame)."""
    try:
        rim = calib.fit_rim(image)
    except ValueError as error:
        return None, f"no rim fit: {error}"
    return jsonable(
        {
            "center": np.asarray(rim.center, dtype=float),
            "radius": float(rim.radius),
            "center_sigma": np.asarray(rim.center_sigma, dtype=float),
            "radius_sigma": float(rim.radius_sigma),
            "points": len(rim.points),
        }
    ), None


def alignment_target(lab, target=None):
    """(target, pose) for the lab's frames: the service's target file, in the camera's mirror
    frame; else for a sim camera its room's boards, in the sim's world (the rig's base frame),
    placed by the pose the rig reports; else (None, None)."""
    if target is not None:
        return target, None
    if lab is None or not lab.simulated_camera:
        return None, None
    status = lab.status()
    if not status["position_known"]:
        return None, None
    R_base_from_camera, viewpoint = lab.model.camera_pose(status["position"])
    return calib.sim_target(_sim_scene(lab.camera_uri)), (R_base_from_camera.T, viewpoint)


def _sim_scene(uri: str) -> str:
    query = uri.partition("?")[2]
    for item in query.split("&"):
        key, _, value = item.partition("=")
        if key == "scene":
            return value
    return "room"


def alignment(
    image: np.ndarray, camera, *, lab=None, target=None
) -> tuple[dict | None, str | None]:
    """calib.align_to_target's estimate of the camera's misplacement against the mirror in
    ``image``, in an assembler's units (mm, degrees, advice): (answer, None), or (None, why)
    when the frame cannot be read (ValueError: no rim, a camera the model refuses)."""
    chosen, pose = alignment_target(lab, target)
    model = (np.asarray(camera.K).tobytes(), tuple(camera.mirror_params), camera.rim_radius)
    with _ALIGNMENT_LOCK:
        last = _LAST_ALIGNMENT.get(lab) if lab is not None else None
        previous = last[1] if last is not None and last[0] == model else None
        try:
            report = calib.align_to_target(camera, image, chosen, pose=pose, previous=previous)
        except ValueError as error:
            if lab is not None:
                _LAST_ALIGNMENT.pop(lab, None)
            return None, f"alignment failed: {error}"
        if lab is not None:
            _LAST_ALIGNMENT[lab] = (model, report)
    answer = report.to_json()
    answer.update(
        {
            "notes": list(report.notes),
            "boards_found": list(report.boards_found),
            "target_points": report.target_points,
            "rim_rms_px": report.rim_rms_px,
            "disc_rms_px": report.disc_rms_px,
            "target_rms_px": report.target_rms_px,
            "camera_radius_mm": report.camera_radius_mm,
            "usable": report.usable,
            "time_s": report.time_s,
        }
    )
    return jsonable(answer), None
