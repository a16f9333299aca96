"""The mirror rim: its detection and geometric circle / ellipse fit.

    from omnipolar import calib
    rim = calib.fit_rim(image)      # image: (H, W) uint8, or (H, W, 3) uint8 taken as BGR
    rim.center        # (2,) float64 (u, v) px, u = column, v = row, origin at pixel centres
    rim.radius        # px
    rim.center_sigma  # (2,) standard deviations of u and v (px), from the fit's residuals
    rim.radius_sigma  # px
    rim.covariance    # (3, 3) of (u, v, radius), px^2
    rim.points        # (N, 2) the inlier sub-pixel edge points the fit used
    rim.rms_px        # their root mean square distance from the circle
    rim.ellipse       # an Ellipse when fit_rim(..., ellipse=True), else None

fit_rim(image, *, ellipse=False, center=None, radius=None, num_rays=360, band_px=12.0,
        smoothing_px=1.5, across_px=2, min_snr=4.0, inlier_px=2.0, huber_px=1.0, coarse_size=256,
        min_inlier_fraction=0.15)
    center: a rough centre (px) to cast the coarse rays from (default: the image centre);
    with radius as well, the coarse stage is skipped and the rim is searched within band_px of
    that circle (the fast path for a live stream: pass the previous frame's fit). Raises
    ValueError for a bad image or option and when no rim is found.

    The sigmas say how well the edge points agree with a circle; a bias common to all of them
    (a soft, vignetted rim whose steepest point is not where one would click) is not in them.

render_rim_image(...) renders a synthetic rim image with known truth (tests, benchmarks).

The pattern of the paper's Fig. 7 and the alignment of camera and mirror:

render_pattern(cam, *, elevations_deg=(-60, ..., 30), azimuths_deg=(0, 30, ..., 330),
               samples=360, offset_mm=None, tilt_rad=None) -> Pattern
    .rim, .elevation_circles, .azimuth_lines: lists of (M, 2) float64 pixel polylines (one per
    imaged piece), .elevation_of_circle_deg, .azimuth_of_line_deg. Elevation is above the
    plane z = 0 of the mirror frame, azimuth from +x towards +y. With offset_mm (3,) / tilt_rad
    (2,) the pattern is that of the camera misplaced by them (centre at F' + offset_mm, the lens
    turned about its centre by the rotation vector (x, y, 0): the sim's convention,
    omnipolar.calib.alignment): the non-central projection, solved per point by Newton's method
    on the mirror. Misplacement needs a HyperbolicCamera or EllipticCamera with rim_radius.
draw_pattern(image, cam, *, thickness=1, **the same) -> (H, W, 3) uint8 RGB with the rim red,
    the elevation circles green and the azimuth lines blue-ish.
align(cam, rim=None, *, feature_pixels=None, feature_directions=None, rim_sigma_px=0.1,
      feature_sigma_px=0.3) -> Alignment
    rim: a Rim from fit_rim(image, ellipse=True) (its ellipse, else its circle), or an image
    (fitted here). feature_pixels (N, 2) with feature_directions (N, 3): scene targets at known
    directions in the mirror frame. K and the mirror are held fixed.
    .offset_mm (3,) camera centre - F' (mm, mirror frame), .tilt_deg (2,) about x and y,
    .offset_sigma_mm, .tilt_sigma_deg (inf where the data cannot tell), .K (held fixed),
    .advice: list of strings such as "move the camera 0.40 mm towards the mirror", only for
    components whose 2 sigma is within 0.1 mm / 0.05 deg (the others are named as not
    determined), .usable, .message (Ceres' report). The rim alone fixes the axial offset but
    cannot tell a lateral shift from a tilt (their image effects differ only at second order):
    the sigmas say so; features at several elevations separate them. For the whole job from a
    frame (the rim, the camera's reflection and a target) use calib.align_to_target.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from omnipolar import _core

__all__ = [
    "Rim",
    "Ellipse",
    "fit_rim",
    "render_rim_image",
    "Pattern",
    "render_pattern",
    "draw_pattern",
    "Alignment",
    "align",
    "project_misplaced",
]


@dataclass(frozen=True)
class Ellipse:
    """A geometric ellipse fit: centre (u, v) px, semi-axes px, major-axis angle (rad, from +u
    towards +v); covariance of (u, v, s11, s12, s22) for the shape matrix S of
    x(t) = c + S (cos t, sin t)."""

    center: np.ndarray
    semi_major: float
    semi_minor: float
    angle_rad: float
    covariance: np.ndarray = field(repr=False)
    rms_px: float

    @property
    def center_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance)[:2])

    def __repr__(self) -> str:
        u, v = self.center
        return (
            f"Ellipse(center=({u:.3f}, {v:.3f}), semi_major={self.semi_major:.3f}, "
            f"semi_minor={self.semi_minor:.3f}, angle_deg={np.degrees(self.angle_rad):.2f}, "
            f"rms_px={self.rms_px:.3f})"
        )


@dataclass(frozen=True)
class Rim:
    center: np.ndarray
    radius: float
    covariance: np.ndarray = field(repr=False)
    points: np.ndarray = field(repr=False)
    rms_px: float
    ellipse: Ellipse | None = None

    @property
    def center_sigma(self) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance)[:2])

    @property
    def radius_sigma(self) -> float:
        return float(np.sqrt(self.covariance[2, 2]))

    def __repr__(self) -> str:
        u, v = self.center
        su, sv = self.center_sigma
        text = (
            f"Rim(center=({u:.3f}, {v:.3f}) +- ({su:.3f}, {sv:.3f}), "
            f"radius={self.radius:.3f} +- {self.radius_sigma:.3f}, "
            f"points={len(self.points)}, rms_px={self.rms_px:.3f}"
        )
        if self.ellipse is not None:
            text += f", ellipse={self.ellipse!r}"
        return text + ")"


def _check_image(image) -> np.ndarray:
    array = np.asarray(image)
    if array.dtype != np.uint8:
        raise ValueError(f"image must be uint8, got dtype {array.dtype}")
    if not (array.ndim == 2 or (array.ndim == 3 and array.shape[2] == 3)):
        raise ValueError(f"image must have shape (H, W) or (H, W, 3), got {array.shape}")
    if min(array.shape[:2]) < 32:
        raise ValueError(f"image must be at least 32x32 px, got {array.shape[1]}x{array.shape[0]}")
    return np.ascontiguousarray(array)


def fit_rim(
    image,
    *,
    ellipse: bool = False,
    center=None,
    radius: float | None = None,
    num_rays: int = 360,
    band_px: float = 12.0,
    smoothing_px: float = 1.5,
    across_px: int = 2,
    min_snr: float = 4.0,
    inlier_px: float = 2.0,
    huber_px: float = 1.0,
    coarse_size: int = 256,
    min_inlier_fraction: float = 0.15,
) -> Rim:
    """Finds the mirror rim in `image` and fits a circle (and an ellipse when asked).

    See the module docstring for the result and the options."""
    array = _check_image(image)
    if radius is not None and center is None:
        raise ValueError("radius given without center: a rim guess needs both")
    if center is not None:
        center = np.asarray(center, dtype=np.float64)
        if center.shape != (2,) or not np.all(np.isfinite(center)):
            raise ValueError(f"center must be a finite (2,) (u, v), got {center!r}")
    raw = _core.calib._fit_rim(
        array,
        ellipse,
        center,
        radius,
        num_rays,
        coarse_size,
        band_px,
        smoothing_px,
        across_px,
        min_snr,
        inlier_px,
        huber_px,
        min_inlier_fraction,
    )
    if raw is None:
        raise ValueError(
            "no mirror rim found: too few edge points agree with one circle "
            f"(image {array.shape[1]}x{array.shape[0]}; try center=/radius= guesses or a "
            "lower min_snr)"
        )
    fitted_ellipse = None
    if "ellipse" in raw:
        e = raw["ellipse"]
        fitted_ellipse = Ellipse(
            center=e["center"].reshape(2),
            semi_major=e["semi_major"],
            semi_minor=e["semi_minor"],
            angle_rad=e["angle_rad"],
            covariance=e["covariance"],
            rms_px=e["rms_px"],
        )
    return Rim(
        center=raw["center"].reshape(2),
        radius=raw["radius"],
        covariance=raw["covariance"],
        points=raw["points"],
        rms_px=raw["rms_px"],
        ellipse=fitted_ellipse,
    )


def render_rim_image(
    width: int = 1024,
    height: int = 1024,
    center=(511.5, 511.5),
    radius: float = 400.0,
    *,
    semi_minor: float | None = None,
    angle_rad: float = 0.0,
    blur_px: float = 1.5,
    noise_grey: float = 3.0,
    inside_grey: float = 190.0,
    outside_grey: float = 35.0,
    vignetting: float = 0.3,
    reflection_fraction: float = 0.25,
    wedges: int = 12,
    glare_spots: int = 4,
    seed: int = 1,
) -> np.ndarray:
    """A synthetic (height, width) uint8 rim image whose rim is exactly the circle (center,
    radius) — or the ellipse with semi-axes radius and semi_minor at angle_rad — blurred by a
    Gaussian of blur_px, with vignetting, the camera's dark reflection, scene wedges, glare
    spots and Gaussian noise of noise_grey."""
    return _core.calib._render_rim_image(
        width,
        height,
        np.asarray(center, dtype=np.float64),
        radius,
        radius if semi_minor is None else semi_minor,
        angle_rad,
        blur_px,
        noise_grey,
        inside_grey,
        outside_grey,
        vignetting,
        reflection_fraction,
        wedges,
        glare_spots,
        seed,
    )


DEFAULT_ELEVATIONS_DEG = (-60.0, -45.0, -30.0, -15.0, 0.0, 15.0, 30.0)
DEFAULT_AZIMUTHS_DEG = tuple(float(a) for a in range(0, 360, 30))


@dataclass(frozen=True)
class Pattern:
    rim: list
    elevation_circles: list
    azimuth_lines: list
    elevation_of_circle_deg: list
    azimuth_of_line_deg: list

    def __repr__(self) -> str:
        return (
            f"Pattern(rim={len(self.rim)} pieces, elevation_circles="
            f"{len(self.elevation_circles)}, azimuth_lines={len(self.azimuth_lines)})"
        )


def _misplacement(offset_mm, tilt_rad):
    offset = None if offset_mm is None else np.asarray(offset_mm, dtype=np.float64)
    tilt = None if tilt_rad is None else np.asarray(tilt_rad, dtype=np.float64)
    if offset is not None and offset.shape != (3,):
        raise ValueError(f"offset_mm must have shape (3,), got {offset.shape}")
    if tilt is not None and tilt.shape != (2,):
        raise ValueError(f"tilt_rad must have shape (2,), got {tilt.shape}")
    return offset, tilt


def render_pattern(
    cam,
    *,
    elevations_deg=DEFAULT_ELEVATIONS_DEG,
    azimuths_deg=DEFAULT_AZIMUTHS_DEG,
    samples: int = 360,
    offset_mm=None,
    tilt_rad=None,
) -> Pattern:
    """The Fig. 7 pattern as pixel polylines (see the module docstring)."""
    offset, tilt = _misplacement(offset_mm, tilt_rad)
    raw = _core.calib._render_pattern(
        cam,
        [float(e) for e in elevations_deg],
        [float(a) for a in azimuths_deg],
        samples,
        offset,
        tilt,
    )
    return Pattern(**raw)


def draw_pattern(
    image,
    cam,
    *,
    elevations_deg=DEFAULT_ELEVATIONS_DEG,
    azimuths_deg=DEFAULT_AZIMUTHS_DEG,
    samples: int = 360,
    offset_mm=None,
    tilt_rad=None,
    thickness: int = 1,
) -> np.ndarray:
    """`image` ((H, W) or (H, W, 3) uint8, taken as RGB) with the pattern drawn over it."""
    array = _check_image(image)
    offset, tilt = _misplacement(offset_mm, tilt_rad)
    return _core.calib._draw_pattern(
        array,
        cam,
        [float(e) for e in elevations_deg],
        [float(a) for a in azimuths_deg],
        samples,
        offset,
        tilt,
        thickness,
    )


@dataclass(frozen=True)
class Alignment:
    offset_mm: np.ndarray
    tilt_deg: np.ndarray
    covariance: np.ndarray = field(repr=False)  # (offset xyz mm, tilt xy rad)
    K: np.ndarray = field(repr=False)
    advice: list
    rim_rms_px: float
    feature_rms_px: float
    usable: bool
    message: str = field(repr=False)

    @property
    def offset_sigma_mm(self) -> np.ndarray:
        return np.sqrt(np.diag(self.covariance)[:3])

    @property
    def tilt_sigma_deg(self) -> np.ndarray:
        return np.degrees(np.sqrt(np.diag(self.covariance)[3:]))

    def __repr__(self) -> str:
        o, so = self.offset_mm, self.offset_sigma_mm
        t, st = self.tilt_deg, self.tilt_sigma_deg
        return (
            "Alignment(offset_mm=("
            + ", ".join(f"{a:.3f}+-{b:.3f}" for a, b in zip(o, so))
            + "), tilt_deg=("
            + ", ".join(f"{a:.3f}+-{b:.3f}" for a, b in zip(t, st))
            + f"), advice={self.advice})"
        )


def align(
    cam,
    rim=None,
    *,
    feature_pixels=None,
    feature_directions=None,
    rim_sigma_px: float = 0.1,
    feature_sigma_px: float = 0.3,
) -> Alignment:
    """Estimates the camera's misplacement against the mirror (see the module docstring)."""
    if rim is not None and not isinstance(rim, Rim):
        rim = fit_rim(rim, ellipse=True)
    ellipse = None
    if rim is not None:
        if rim.ellipse is not None:
            e = rim.ellipse
            ellipse = (e.center, e.semi_major, e.semi_minor, e.angle_rad)
        else:
            ellipse = (rim.center, rim.radius, rim.radius, 0.0)
    if (feature_pixels is None) != (feature_directions is None):
        raise ValueError("feature_pixels and feature_directions go together")
    if rim is None and feature_pixels is None:
        raise ValueError("align needs the rim, features, or both")
    raw = _core.calib._align(
        cam, ellipse, feature_pixels, feature_directions, rim_sigma_px, feature_sigma_px
    )
    return Alignment(
        offset_mm=raw["offset_mm"].reshape(3),
        tilt_deg=np.degrees(raw["tilt_rad"].reshape(2)),
        covariance=raw["covariance"],
        K=cam.K,
        advice=list(raw["advice"]),
        rim_rms_px=raw["rim_rms_px"],
        feature_rms_px=raw["feature_rms_px"],
        usable=raw["usable"],
        message=raw["message"],
    )


def project_misplaced(cam, directions, offset_mm, tilt_rad) -> np.ndarray:
    """Pixels (N, 2) of scene directions (N, 3) for `cam` misplaced by offset_mm (3,) and
    tilt_rad (2,); NaN rows where not imaged. For synthetic tests and what-if views."""
    offset, tilt = _misplacement(offset_mm, tilt_rad)
    return _core.calib._project_misplaced(cam, directions, offset, tilt)
