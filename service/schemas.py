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


class DistortionModel(Request):
    """OpenCV's radial-tangential lens distortion on the lens's normalised coordinates
    (omnipolar.camera_record)."""

    model: Literal["radtan"]
    k1: float
    k2: float
    p1: float
    p2: float


class RimCircleModel(Request):
    center: Pixel = Field(description="centre of the rim fitted in the image, (u, v) px")
    radius: float = Field(gt=0, description="px")


class CameraRecordModel(Request):
    """The camera record (omnipolar.camera_record, the camera.json of ``omnipolar calibrate``):
    mirror model and parameters, intrinsics K (pixels), camera-to-mirror rotation Rc, lens
    distortion, mirror rim, and the image size and rim circle of the images it came from."""

    format: Literal["omnipolar-camera"]
    version: Literal[1] = Field(description="the record's version; this service reads 1")
    model: Literal[CAMERA_MODELS]
    parameters: dict[str, float] = Field(
        description="a_mm, b_mm (hyperbolic, elliptic), b_mm (parabolic) or xi (unified)"
    )
    K: Matrix3 = Field(description="intrinsics, pixels: [[fu, s, u0], [0, fv, v0], [0, 0, 1]]")
    Rc: Matrix3 = Field(description="camera-to-mirror rotation (the identity for unified)")
    distortion: DistortionModel
    rim_radius_mm: float | None = Field(gt=0, description="the mirror's rim, mm; null: none")
    image_size_px: Annotated[list[int], Field(min_length=2, max_length=2)] | None = Field(
        description="(width, height) of the calibration's images, px; null: not known"
    )
    rim_circle_px: RimCircleModel | None = Field(
        description="the rim circle fitted in the images; null: not fitted"
    )

    @model_validator(mode="before")
    @classmethod
    def _known_version(cls, data: Any) -> Any:
        # Before the fields: a record of another version may have other fields.
        if isinstance(data, dict) and "format" not in data and "version" not in data:
            raise ValueError(
                'not a camera record (no "format": "omnipolar-camera", no "version"): the body '
                "is the camera.json of omnipolar calibrate (omnipolar.save_camera); the older "
                'calibration JSON ({"model": ...}) is not read'
            )
        version = data.get("version") if isinstance(data, dict) else None
        if isinstance(data, dict) and (type(version) is not int or version != 1):
            raise ValueError(
                f"camera record version {version!r} is not supported; this service reads version 1"
            )
        return data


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
        "rows not imaged), conics ((M, 3, 3), in B's undistorted pixels), arcs (polylines of "
        "[u, v] real px, null = break), covariance (5x5), sigma_rotation_deg, "
        "sigma_translation_deg, timings_ms; and rig: the rig's motion R, t_mm, t_unit with "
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
        description="C with [u v 1] C [u v 1]^T = 0 in the target image's undistorted "
        "pixels (the real pixels when the camera has no lens distortion); symmetric, unit "
        "Frobenius norm. Draw the arc, which is in real pixels"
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


class CalibrationOut(BaseModel):
    id: str
    camera_id: str
    camera: CameraRecordModel = Field(description="the camera record, as it was PUT")
    source: str
    created_ns: int
