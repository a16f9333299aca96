"""The HTTP API under /api. Handlers are thin: they check what the schemas cannot, call the
store, the lab or Pairs, and shape the answer. Blocking work (the lab, the store) runs in
plain ``def`` handlers, which FastAPI runs on its thread pool."""

from __future__ import annotations

import asyncio
from typing import Annotated, Literal

import numpy as np
from fastapi import APIRouter, Depends, Path, Query, Request, Response
from fastapi.responses import StreamingResponse
from fastapi.sse import EventSourceResponse, ServerSentEvent
from starlette.concurrency import run_in_threadpool

from . import calibration_view, images
from .cameras import calibration_json, camera_from_model, record_of
from .errors import Conflict, NotFound, TooLarge, Unprocessable
from .jsonable import jsonable
from .schemas import (
    CalibrationOut,
    CameraRecordModel,
    CaptureIn,
    ConicOut,
    DevicesOut,
    ErrorOut,
    FrameOut,
    JobOut,
    MoveIn,
    PairCreated,
    PairIn,
    PairOut,
    PositionIn,
    RigOut,
    SessionDetail,
    SessionIn,
    SessionOut,
)
from .store import ID_PATTERN

IdPath = Annotated[str, Path(pattern=ID_PATTERN, description="32 hex digits")]
CameraIdQuery = Annotated[
    str | None,
    Query(min_length=1, max_length=300, description="camera id (default: the lab camera)"),
]
SourceQuery = Annotated[
    str, Query(min_length=1, max_length=200, description="where it comes from (user, calib, ...)")
]
ERRORS = {code: {"model": ErrorOut} for code in (400, 401, 403, 404, 409, 413, 422, 503)}
UPLOAD_PATH_SUFFIX = "/frames"
MJPEG_BOUNDARY = "omnipolarframe"


def build_router(ctx) -> APIRouter:
    """``ctx``: the app's Context (settings, store, devices, pairs, jobs, feed, guard)."""
    api = APIRouter(prefix="/api", responses=ERRORS)
    write = [Depends(ctx.guard)]

    # --- devices -------------------------------------------------------------------------

    @api.get(
        "/devices",
        response_model=DevicesOut,
        tags=["devices"],
        summary="The camera, the rig and the calibration in use",
    )
    def devices() -> dict:
        answer = {
            "available": ctx.devices.available,
            "error": ctx.devices.error,
            "camera_id": ctx.devices.camera_id,
            "camera_uri": None,
            "rig": None,
            "calibration": None,
            "fitted_rim": ctx.feed.fitted_rim,
        }
        if ctx.devices.available:
            status = ctx.devices.lab.status()
            answer["camera_uri"] = status.get("camera_uri")
            answer["camera_stats"] = jsonable(status.get("camera_stats"))
            answer["rig"] = _rig_out(status)
        calibration = _current_calibration(ctx, None)
        if calibration is not None:
            answer["calibration"] = calibration
            rim = camera_from_model(calibration["camera"]).rim_pixels(180)
            answer["rim_px"] = rim.tolist() if len(rim) else None
        answer["image_size_px"] = ctx.devices.image_size_px
        return answer

    @api.get("/rig", response_model=RigOut, tags=["rig"], summary="Rig state and position")
    def rig_status() -> dict:
        return _rig_out(ctx.devices.lab.status())

    @api.post(
        "/rig/move",
        response_model=RigOut,
        tags=["rig"],
        dependencies=write,
        summary="Move to absolute axis targets; returns once the rig is idle",
    )
    def rig_move(body: MoveIn) -> dict:
        targets = {k: v for k, v in body.model_dump().items() if v is not None}
        ctx.devices.lab.move(**targets)
        return _rig_out(ctx.devices.lab.status())

    @api.post(
        "/rig/home",
        response_model=RigOut,
        tags=["rig"],
        dependencies=write,
        summary="Run the homing cycle",
    )
    def rig_home() -> dict:
        ctx.devices.lab.home()
        return _rig_out(ctx.devices.lab.status())

    @api.post(
        "/rig/position",
        response_model=RigOut,
        tags=["rig"],
        dependencies=write,
        summary="Say where the rig is (a rig without homing switches, at its marks)",
    )
    def rig_position(body: PositionIn) -> dict:
        ctx.devices.lab.set_position(**body.model_dump())
        return _rig_out(ctx.devices.lab.status())

    @api.post(
        "/rig/stop",
        response_model=RigOut,
        tags=["rig"],
        dependencies=write,
        summary="Stop any motion, keeping the position",
    )
    def rig_stop() -> dict:
        ctx.devices.lab.stop()
        return _rig_out(ctx.devices.lab.status())

    @api.get(
        "/live.jpg",
        tags=["devices"],
        response_class=Response,
        summary="One live frame (JPEG, stream width) with the rim drawn",
    )
    async def live_jpeg() -> Response:
        ctx.devices.lab  # 503 if there is no lab
        _, jpeg = await run_in_threadpool(ctx.feed.get, 0)
        if jpeg is None:
            raise Conflict(f"no live frame yet: {ctx.feed.error or 'the camera is starting'}")
        return Response(jpeg, media_type="image/jpeg", headers={"Cache-Control": "no-store"})

    @api.get(
        "/stream.mjpg",
        tags=["devices"],
        response_class=StreamingResponse,
        summary="The live view as MJPEG (multipart/x-mixed-replace), rim drawn",
    )
    async def stream() -> StreamingResponse:
        ctx.devices.lab

        async def parts():
            sequence = 0
            while not ctx.closing:
                sequence, jpeg = await run_in_threadpool(ctx.feed.get, sequence)
                if jpeg is None:
                    await asyncio.sleep(0.2)
                    continue
                yield (
                    (
                        f"--{MJPEG_BOUNDARY}\r\nContent-Type: image/jpeg\r\n"
                        f"Content-Length: {len(jpeg)}\r\n\r\n"
                    ).encode()
                    + jpeg
                    + b"\r\n"
                )

        return StreamingResponse(
            parts(),
            headers={"Cache-Control": "no-store"},
            media_type=f"multipart/x-mixed-replace; boundary={MJPEG_BOUNDARY}",
        )

    # --- calibration ---------------------------------------------------------------------

    @api.get(
        "/calibration",
        response_model=CalibrationOut,
        tags=["calibration"],
        summary="The calibration in use for a camera",
    )
    def get_calibration(camera_id: CameraIdQuery = None) -> dict:
        calibration = _current_calibration(ctx, camera_id)
        if calibration is None:
            raise NotFound(f"camera {camera_id or ctx.devices.camera_id!r} has no calibration")
        return calibration

    @api.put(
        "/calibration",
        response_model=CalibrationOut,
        tags=["calibration"],
        dependencies=write,
        summary="Set the calibration used by later frames and pairs: the body is a camera "
        "record (the camera.json of omnipolar calibrate)",
    )
    def put_calibration(
        body: CameraRecordModel, camera_id: CameraIdQuery = None, source: SourceQuery = "user"
    ) -> dict:
        camera_id = camera_id or ctx.devices.camera_id
        if camera_id is None:
            raise Unprocessable("no lab camera: name the camera_id this calibration is for")
        record = record_of(body.model_dump())  # ValueError (422) names a bad field
        return calibration_json(ctx.store.add_calibration(camera_id, record, source))

    @api.get(
        "/calibration/live",
        tags=["calibration"],
        summary="The calibration page's view: the pattern of the calibration in use, the "
        "rim fitted to a live frame, and the alignment numbers",
    )
    def calibration_live() -> dict:
        calibration = _current_calibration(ctx, None)
        if calibration is None:
            raise NotFound(f"camera {ctx.devices.camera_id!r} has no calibration")
        camera = camera_from_model(calibration["camera"])
        image = ctx.devices.lab.live_frame()
        model_rim = calibration_view.model_rim_circle(camera)
        fit, fit_note = calibration_view.fitted_rim(image)
        offset = None
        if fit is not None and model_rim is not None:
            du, dv = np.subtract(fit["center"], model_rim["center"])
            offset = {
                "du_px": float(du),
                "dv_px": float(dv),
                "px": float(np.hypot(du, dv)),
                "radius_px": fit["radius"] - model_rim["radius"],
            }
        aligned, align_note = calibration_view.alignment(image, camera, lab=ctx.devices.lab)
        return {
            "calibration": calibration,
            "image_size_px": [image.shape[1], image.shape[0]],
            "pattern": calibration_view.pattern(camera),
            "model_rim": model_rim,
            "fitted_rim": fit,
            "fit_note": fit_note,
            "rim_offset": offset,
            "alignment": aligned,
            "alignment_note": align_note,
        }

    # --- sessions and frames -------------------------------------------------------------

    @api.post(
        "/sessions",
        response_model=SessionOut,
        status_code=201,
        tags=["sessions"],
        dependencies=write,
        summary="Start a session",
    )
    def create_session(body: SessionIn) -> dict:
        return ctx.store.create_session(body.name)

    @api.get(
        "/sessions",
        response_model=list[SessionOut],
        tags=["sessions"],
        summary="Every session, oldest first",
    )
    def list_sessions() -> list[dict]:
        return ctx.store.list_sessions()

    @api.get(
        "/sessions/{session_id}",
        response_model=SessionDetail,
        tags=["sessions"],
        summary="A session with its frames and pairs",
    )
    def get_session(session_id: IdPath) -> dict:
        return _session(ctx, session_id)

    @api.post(
        "/sessions/{session_id}/capture",
        response_model=FrameOut,
        status_code=201,
        tags=["frames"],
        dependencies=write,
        summary="Capture a frame from the lab camera into the session",
    )
    def capture(session_id: IdPath, body: CaptureIn) -> dict:
        _session(ctx, session_id)
        lab = ctx.devices.lab
        shot = lab.capture()
        camera_id = ctx.devices.camera_id
        calibration = ctx.store.current_calibration(camera_id)
        return ctx.store.add_frame(
            session_id,
            shot.image,
            role=body.role,
            camera_id=camera_id,
            calibration_id=calibration["id"] if calibration else None,
            position=jsonable(shot.position),
            timestamp_ns=int(shot.timestamp_ns),
            source="capture",
        )

    @api.post(
        "/sessions/{session_id}/frames",
        response_model=FrameOut,
        status_code=201,
        tags=["frames"],
        dependencies=write,
        summary="Upload a frame (the request body is a PNG image)",
        openapi_extra={
            "requestBody": {
                "required": True,
                "content": {"image/png": {"schema": {"type": "string", "format": "binary"}}},
            }
        },
    )
    async def upload_frame(
        session_id: IdPath,
        request: Request,
        camera_id: Annotated[
            str, Query(min_length=1, max_length=300, description="the camera it is from")
        ],
        role: Literal["A", "B", ""] = "",
    ) -> dict:
        await run_in_threadpool(_session, ctx, session_id)
        data = await request.body()
        if len(data) > ctx.settings.max_upload_bytes:  # the middleware's limit, once more
            raise TooLarge(
                f"upload of {len(data)} bytes; the limit is {ctx.settings.max_upload_bytes}"
            )
        image = await run_in_threadpool(images.decode_png, data, ctx.settings.max_image_side_px)
        calibration = await run_in_threadpool(ctx.store.current_calibration, camera_id)
        return await run_in_threadpool(
            lambda: ctx.store.add_frame(
                session_id,
                image,
                role=role,
                camera_id=camera_id,
                calibration_id=calibration["id"] if calibration else None,
                position=None,
                timestamp_ns=None,
                source="upload",
            )
        )

    @api.get(
        "/frames/{frame_id}", response_model=FrameOut, tags=["frames"], summary="A frame's record"
    )
    def get_frame(frame_id: IdPath) -> dict:
        return _frame(ctx, frame_id)

    @api.get(
        "/frames/{frame_id}/image.png",
        tags=["frames"],
        response_class=Response,
        summary="A frame's image (8-bit greyscale PNG, lossless)",
    )
    def frame_image(frame_id: IdPath) -> Response:
        _frame(ctx, frame_id)
        return Response(
            ctx.store.frame_bytes(frame_id),
            media_type="image/png",
            headers={"Cache-Control": "private, max-age=31536000, immutable"},
        )

    # --- pairs and jobs ------------------------------------------------------------------

    @api.post(
        "/sessions/{session_id}/pairs",
        response_model=PairCreated,
        status_code=202,
        tags=["pairs"],
        dependencies=write,
        summary="Compute E, the motion and conics for two frames (a job: poll "
        "/api/jobs/{id} or follow /api/jobs/{id}/events)",
    )
    def create_pair(session_id: IdPath, body: PairIn) -> dict:
        limits = ctx.settings
        if body.points is not None and len(body.points) > limits.max_points:
            raise TooLarge(f"{len(body.points)} points; at most {limits.max_points}")
        matches = None
        if body.matches is not None:
            if len(body.matches.u_a) > limits.max_matches:
                raise TooLarge(f"{len(body.matches.u_a)} matches; at most {limits.max_matches}")
            matches = body.matches.model_dump()
        pair, job = ctx.pairs.submit(session_id, body.frame_a, body.frame_b, body.points, matches)
        return {"pair": pair, "job": job}

    @api.get(
        "/pairs/{pair_id}",
        response_model=PairOut,
        tags=["pairs"],
        summary="A pair: its state and, once done, the pipeline's result",
    )
    def get_pair(pair_id: IdPath) -> dict:
        pair = ctx.store.get_pair(pair_id)
        if pair is None:
            raise NotFound(f"no pair {pair_id}")
        return pair

    @api.get(
        "/pairs/{pair_id}/conic",
        response_model=ConicOut,
        tags=["pairs"],
        summary="Epipolar conic, physical arc and epipoles of a clicked pixel",
    )
    def pair_conic(
        pair_id: IdPath,
        u: Annotated[float, Query(allow_inf_nan=False, description="pixels, column")],
        v: Annotated[float, Query(allow_inf_nan=False, description="pixels, row")],
        source: Annotated[
            Literal["a", "b"], Query(description="image clicked; the conic lies in the other")
        ] = "a",
    ) -> dict:
        return ctx.pairs.conic(pair_id, u, v, source)

    @api.get("/jobs/{job_id}", response_model=JobOut, tags=["jobs"], summary="A job's progress")
    def get_job(job_id: IdPath) -> dict:
        job = ctx.jobs.get(job_id)
        if job is None:
            raise NotFound(f"no job {job_id}")
        return job

    @api.get(
        "/jobs/{job_id}/events",
        response_class=EventSourceResponse,
        tags=["jobs"],
        summary="A job's progress as server-sent events, until it is done or failed",
    )
    async def job_events(job_id: IdPath):
        if ctx.jobs.get(job_id) is None:
            raise NotFound(f"no job {job_id}")
        version = -1
        while not ctx.closing:
            version, job = await run_in_threadpool(ctx.jobs.wait_change, job_id, version, 5.0)
            if job is None:
                return
            yield ServerSentEvent(data=job, event="progress", id=str(version))
            if job["state"] in ("done", "failed"):
                return

    return api


def _rig_out(status: dict) -> dict:
    return {
        "url": status.get("rig_url"),
        "state": status.get("rig_state", "unknown"),
        "position_known": bool(status.get("position_known")),
        "position": jsonable(status.get("position")),
    }


def _current_calibration(ctx, camera_id: str | None) -> dict | None:
    """The calibration in use, as the API answers it (cameras.calibration_json)."""
    camera_id = camera_id or ctx.devices.camera_id
    return None if camera_id is None else calibration_json(ctx.store.current_calibration(camera_id))


def _session(ctx, session_id: str) -> dict:
    session = ctx.store.get_session(session_id)
    if session is None:
        raise NotFound(f"no session {session_id}")
    return session


def _frame(ctx, frame_id: str) -> dict:
    frame = ctx.store.get_frame(frame_id)
    if frame is None:
        raise NotFound(f"no frame {frame_id}")
    return frame
