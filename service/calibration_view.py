"""What the calibration page shows: the pattern of Fig. 7 computed from the calibration in use
(the mirror rim, circles of equal elevation, radial lines of equal azimuth, projected through
the camera model), the rim fitted to the live frame by omnipolar.calib when it has
``fit_rim``, and the numbers an assembler acts on. Alignment (camera-to-mirror misplacement)
comes from ``calib.align`` when the calib package provides it; otherwise the page shows only
what the rim fit alone tells: how far the fitted rim centre is from the model's."""

from __future__ import annotations

import numpy as np

from .jsonable import jsonable, polyline_json

ELEVATIONS_DEG = tuple(range(-75, 31, 15))  # circles of equal elevation (those imaged)
AZIMUTHS_DEG = tuple(range(0, 360, 30))  # radial lines of equal azimuth
MIN_PIECE_POINTS = 8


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
    """(fit, reason): the rim fitted by calib.fit_rim, or None and why not. calib is optional
    and still growing: any failure of it is a note on the page, never a failed request."""
    fit_rim = _calib_function("fit_rim")
    if isinstance(fit_rim, str):
        return None, fit_rim
    try:
        rim = fit_rim(image)
    except Exception as error:  # noqa: BLE001 (see the docstring)
        return None, f"no rim fit: {type(error).__name__}: {error}"
    return jsonable(
        {
            "center": np.asarray(rim.center, dtype=float),
            "radius": float(rim.radius),
            "center_sigma": np.asarray(rim.center_sigma, dtype=float),
            "radius_sigma": float(rim.radius_sigma),
            "points": len(getattr(rim, "points", ())),
        }
    ), None


def alignment(image: np.ndarray, camera) -> tuple[dict | None, str | None]:
    """calib.align's estimate of the camera's misplacement against the mirror from the rim of
    ``image``, in an assembler's units (mm, degrees, advice), if calib has it."""
    align = _calib_function("align")
    if isinstance(align, str):
        return None, align
    try:
        report = align(camera, image)
        answer = {
            "offset_mm": report.offset_mm,
            "offset_sigma_mm": report.offset_sigma_mm,
            "tilt_deg": report.tilt_deg,
            "tilt_sigma_deg": report.tilt_sigma_deg,
            "advice": list(report.advice),
            "rim_rms_px": report.rim_rms_px,
            "usable": bool(report.usable),
            "message": report.message,
        }
    except Exception as error:  # noqa: BLE001 (optional, see fitted_rim)
        return None, f"alignment failed: {type(error).__name__}: {error}"
    return jsonable(answer), None


def _calib_function(name: str):
    """omnipolar.calib's ``name``, or a string saying why there is none."""
    try:
        from omnipolar import calib
    except ImportError as error:
        return f"omnipolar.calib is not installed ({error})"
    function = getattr(calib, name, None)
    return function if function is not None else f"omnipolar.calib has no {name} yet"
