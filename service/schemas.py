"""Request and response bodies. Conventions (those of omnipolar): pixels are (u, v) with
u = column and v = row, from the top-left pixel's centre; lengths in mm, angles in degrees where
a name says _deg; motion X_B = R (X_A - t) (t = camera B's centre in camera A's frame); ids are
32 hex digits. Requests refuse unknown fields, NaN and infinities."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from omnipolar.cameras import CAMERA_MODELS

from .store import ID_PATTERN

# A pair's and its job's state: queued (waiting for a worker, also after a restart),
# computing, done, failed.
JobState = Literal["queued", "computing", "done", "failed"]
Id = Annotated[str, Field(pattern=ID_PATTERN, description="an id: 32 lowercase hex digits")]
Pixel = Annotated[
    list[float],
    Field(min_length=2, max_length=2, description="pixels, (u, v), u = column, v = row"),
]
Row3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Matrix3 = Annotated[list[Row3], Field(min_length=3, max_length=3, description="3x3, row-major")]
Vector3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class Request(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class ErrorOut(BaseModel):
    detail: str = Field(description="what was wrong, in words")


# --- devices ---------------------------------------------------------------------------------


class CameraModel(Request):
    """A camera: mirror, intrinsics K (pixels), camera-to-mirror rotation Rc and mirror rim."""

    model: Literal[CAMERA_MODELS]
    mirror_params: list[float] = Field(
        min_length=1,
        max_length=2,
        description="(a, b) mm for hyperbolic / elliptic, (b,) mm for parabolic, (xi,) unified",
    )
    K: Matrix3 = Field(description="intrinsics, pixels: [[fu, s, u0], [0, fv, v0], [0, 0, 1]]")
    Rc: Matrix3 | None = Field(
        None, description="camera-to-mirror rotation (None: identity; must be None for unified)"
    )
    rim_radius_mm: float | None = Field(None, gt=0, description="radius of the mirror rim, mm")


class RigOut(BaseModel):
    url: str | None = Field(description="serial port or pyserial URL of the rig")
    state: str = Field(description="idle, moving, homing, alarm, unknown, ...")
    position_known: bool
    position: dict[str, float] | None = Field(
        description="axis values, unit in the name: rail_mm (mm), turntable_deg (degrees)"
    )


class DevicesOut(BaseModel):
    available: bool = Field(description="false when the lab failed to open (see error)")
    error: str | None
    camera_id: str | None = Field(description="id the camera's frames and calibrations use")
    camera_uri: str | None
    camera_stats: dict[str, Any] | None = None
    rig: RigOut | None
    calibration: dict[str, Any] | None = Field(description="the calibration in use, if any")
    rim_px: list[Pixel] | None = Field(
        None, description="the mirror rim of the calibration in use, pixels (u, v) of a full frame"
    )
    fitted_rim: dict[str, Any] | None = Field(
        None,
        description="the rim fitted to the live image (omnipolar.calib): center (u, v) px, "
        "radius px, sigmas; None when calib has no fit_rim",
    )
    image_size_px: list[int] | None = Field(None, description="(width, height) of a frame")


class MoveIn(Request):
    rail_mm: float | None = Field(None, description="rail target, mm (absolute)")
    turntable_deg: float | None = Field(None, description="turntable target, degrees (absolute)")

    @model_validator(mode="after")
    def _some_axis(self) -> MoveIn:
        if self.rail_mm is None and self.turntable_deg is None:
            raise ValueError("give rail_mm and/or turntable_deg")
        return self


class PositionIn(Request):
    rail_mm: float = Field(0.0, description="where the rail is, mm (default 0)")
    turntable_deg: float = Field(0.0, description="where the turntable is, degrees (default 0)")


# --- sessions and frames ---------------------------------------------------------------------


class SessionIn(Request):
    name: str = Field("session", min_length=1, max_length=200, description="a label")


class FrameOut(BaseModel):
    id: str
    session_id: str
    role: str = Field(description="'A', 'B' or '' (none)")
    camera_id: str
    calibration_id: str | None = Field(description="the calibration in use when it was taken")
    width: int = Field(description="pixels")
    height: int = Field(description="pixels")
    file_bytes: int = Field(description="size of its PNG file, bytes")
    position: dict[str, float] | None = Field(
        description="rig position when it was taken (rail_mm, turntable_deg)"
    )
    timestamp_ns: int | None = Field(description="exposure time, CLOCK_MONOTONIC ns")
    source: str = Field(description="'capture' (the lab camera) or 'upload'")
    created_ns: int = Field(description="when it was stored, Unix time ns")


class SessionOut(BaseModel):
    id: str
    name: str
    created_ns: int = Field(description="Unix time ns")
    frames: int | None = Field(None, description="number of frames")
    pairs: int | None = Field(None, description="number of pairs")


class PairSummary(BaseModel):
    id: str
    job_id: str = Field(description="the job computing it (GET /api/jobs/{job_id})")
    frame_a: str
    frame_b: str
    state: JobState
    error: str | None
    created_ns: int
    finished_ns: int | None


class SessionDetail(BaseModel):
    id: str
    name: str
    created_ns: int
    frames: list[FrameOut]
    pairs: list[PairSummary]


class CaptureIn(Request):
    role: Literal["A", "B", ""] = Field("", description="which frame of a pair this is meant to be")


# --- pairs -----------------------------------------------------------------------------------


class MatchesIn(Request):
    u_a: list[Pixel] = Field(description="(N, 2) pixels (u, v) in image A")
    u_b: list[Pixel] = Field(description="(N, 2) pixels (u, v) in image B, paired with u_a")


class PairIn(Request):
    frame_a: Id
    frame_b: Id
    points: list[Pixel] | None = Field(
        None, description="(M, 2) pixels (u, v) of image A whose conics and arcs in B to return"
    )
    matches: MatchesIn | None = Field(
        None, description="manual correspondences; skips feature matching"
    )


class JobOut(BaseModel):
    id: str
    kind: str = Field(description="'pair'")
    subject_id: str = Field(description="the pair this job computes")
    state: JobState
    stage: str = Field(description="what it is doing now")
    progress: float = Field(
        ge=0, le=1, description="fraction done, 0..1 (never decreases within an attempt)"
    )
    attempts: int = Field(
        ge=0,
        description="attempts started; a job computing when the service stopped is queued "
        "again at the next start and computed anew",
    )
    error: str | None
    created_ns: int
    started_ns: int | None = Field(description="when the current attempt started, ns")
    finished_ns: int | None


class PairCreated(BaseModel):
    pair: PairSummary
    job: JobOut


class PairOut(BaseModel):
    id: str
    job_id: str = Field(description="the job computing it (GET /api/jobs/{job_id})")
    session_id: str
    frame_a: str
    frame_b: str
    state: JobState
    error: str | None
    request: dict[str, Any]
    result: dict[str, Any] | None = Field(
        description="the pipeline's result: E, R (3x3), t (unit 3-vector, X_B = R (X_A - t)), "
        "inliers (N booleans), matches, num_inliers, u_a, u_b ((N, 2) px), "
        "residuals_px, median_residual_px, epipoles_a, epipoles_b ((2, 2) px, null "
        "rows not imaged), conics ((M, 3, 3)), arcs (polylines of [u, v] px, null "
        "= break), covariance (5x5), sigma_rotation_deg, sigma_translation_deg, "
        "timings_ms; and rig: the rig's motion R, t_mm, t_unit with "
        "rotation_error_deg and translation_error_deg of the estimate (null when "
        "the frames were not both taken by the lab)"
    )
    created_ns: int
    finished_ns: int | None


class ConicOut(BaseModel):
    pair_id: str
    source: Literal["a", "b"] = Field(description="image the pixel was clicked in")
    target: Literal["a", "b"] = Field(description="image the conic lies in")
    u: Pixel
    conic: Matrix3 = Field(
        description="C with [u v 1] C [u v 1]^T = 0 in the target image, "
        "pixels; symmetric, unit Frobenius norm"
    )
    kind: str = Field(description="ellipse, hyperbola, parabola, lines, empty, ...")
    arc: list[Pixel | None] = Field(
        description="the physical arc (positive depth in both cameras) in the target image: "
        "pixels (u, v); null marks a break"
    )
    epipoles_source: list[Pixel | None] = Field(
        description="(2, 2) epipoles in the source image, pixels; null: not imaged"
    )
    epipoles_target: list[Pixel | None] = Field(
        description="(2, 2) epipoles in the target image, pixels; null: not imaged"
    )


# --- calibration -----------------------------------------------------------------------------


class CalibrationIn(Request):
    camera_id: str | None = Field(
        None,
        min_length=1,
        max_length=300,
        description="the camera it is for (default: the lab camera)",
    )
    model: CameraModel
    source: str = Field(
        "user", min_length=1, max_length=200, description="where it comes from (user, calib, ...)"
    )


class CalibrationOut(BaseModel):
    id: str
    camera_id: str
    model: CameraModel
    source: str
    created_ns: int
