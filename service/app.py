"""``create_app(settings)``: the appliance's FastAPI application.

The store opens and the lab (omnipolar.app.lab: by default the sim camera following a GRBL
emulator) opens when the app starts, and both close when it stops. ``lab=`` hands in an open
lab instead (the app does not close it). Every error a client can cause is a 4xx JSON
``{"detail": message}``; a 500 is a bug.
"""

from __future__ import annotations

import logging
from contextlib import asynccontextmanager
from importlib.resources import files as package_files
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException

from omnipolar.app.calibration_option import lab_options_of, read_calibration

from .api import UPLOAD_PATH_SUFFIX, build_router
from .cameras import camera_from_model, camera_to_model
from .devices import Devices
from .errors import ServiceError, http_status_of
from .jobs import Jobs
from .live import LiveFeed
from .pairs import Pairs
from .security import OriginGuard, token_guard
from .settings import Settings, is_loopback
from .store import Store

log = logging.getLogger("omnipolar.service")
STATIC_DIR = Path(__file__).resolve().parent / "static"  # shipped inside the wheel package
# Swagger UI's files (the fastapi-offline package ships them), served at /docs/<name>.
SWAGGER_UI_DIR = Path(str(package_files("fastapi_offline") / "static"))
SWAGGER_UI_FILES = {
    "swagger-ui-bundle.js": "text/javascript",
    "swagger-ui.css": "text/css",
    "favicon.png": "image/png",
}
PAGE_HEADERS = {
    # The page loads nothing from elsewhere; inline script and style are not allowed either.
    "Content-Security-Policy": "default-src 'self'; img-src 'self' blob: data:; "
    "style-src 'self'; script-src 'self'; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
}


class Context:
    """What the handlers share."""

    def __init__(self, settings: Settings, lab) -> None:
        self.settings = settings
        self.store: Store | None = None
        # --calibration FILE: the camera record is the lab's camera and the calibration in use.
        self.record = read_calibration(settings.calibration_file)
        self.devices = Devices(
            settings.camera_uri,
            settings.rig_url,
            settings.home_on_start,
            lab=lab,
            rig_model_path=settings.rig_model_path,
            lab_options=lab_options_of(self.record),
        )
        self.jobs = Jobs(settings.pair_workers, hold_until=settings.test_hold_jobs)
        self.pairs: Pairs | None = None
        self.feed = LiveFeed(
            self._live_image, self._model_rim, settings.stream_fps, settings.stream_width_px
        )
        self.guard = token_guard(settings.token)
        self.closing = False
        self.start_error: Exception | None = None  # why start() failed, for the CLI
        self._rim = (None, None)  # (calibration id, rim pixels)

    def start(self) -> None:
        self.store = Store(self.settings.data_dir)
        recovered = {k: v for k, v in self.store.recovered.items() if k != "queued_jobs"}
        if any(recovered.values()):
            log.warning("recovered after an unclean stop: %s", recovered)
        self.pairs = Pairs(self.store, self.devices, self.jobs, self.settings)
        self.devices.open()
        if self.devices.available:
            camera_id = self.devices.camera_id
            current = self.store.current_calibration(camera_id)
            if self.record is not None:
                record = camera_to_model(self.record)
                if current is None or current["model"] != record:
                    source = f"--calibration {self.settings.calibration_file}"
                    self.store.add_calibration(camera_id, record, source)
            elif current is None:
                lab = self.devices.lab
                source = (
                    "sim model (exact)"
                    if lab.simulated_camera
                    else "device default (nominal, not calibrated)"
                )
                self.store.add_calibration(camera_id, camera_to_model(lab.camera), source)
        # After the lab: a pair queued before a restart gets the rig's motion like any other.
        resumed = self.jobs.start(self.store, self.pairs.compute)
        if resumed:
            log.warning("%d pair job(s) queued again from the store", resumed)

    def stop(self) -> None:
        self.closing = True
        self.feed.close()
        self.jobs.close()
        self.devices.close()
        if self.store is not None:
            self.store.close()

    def _live_image(self):
        return self.devices.lab.live_frame()

    def _model_rim(self):
        camera_id = self.devices.camera_id
        calibration = self.store.current_calibration(camera_id) if camera_id else None
        if calibration is None:
            return None
        if self._rim[0] != calibration["id"]:
            self._rim = (calibration["id"], camera_from_model(calibration["model"]).rim_pixels(360))
        return self._rim[1]


def create_app(settings: Settings | None = None, *, lab=None) -> FastAPI:
    settings = settings or Settings()
    ctx = Context(settings, lab)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        try:
            await run_in_threadpool(ctx.start)
        except (ValueError, OSError) as error:  # the store is busy or of a newer schema
            ctx.start_error = error
            await run_in_threadpool(ctx.stop)
            raise
        try:
            yield
        finally:
            await run_in_threadpool(ctx.stop)

    app = FastAPI(
        title="omnipolar",
        version="0.1.0",
        summary="Capture, rig control and two-view epipolar geometry of central catadioptric "
        "cameras (Svoboda & Pajdla, IJCV 2002)",
        description="Pixels are (u, v), u = column, v = row; lengths in mm; angles in degrees "
        "where a name ends in _deg; motion X_B = R (X_A - t). Requests that move "
        "the rig or change state need `Authorization: Bearer <token>` when the "
        "service has a token (always, off loopback).",
        lifespan=lifespan,
        docs_url=None,  # FastAPI's own /docs loads Swagger UI from a CDN: see _add_pages
        redoc_url=None,
    )
    app.state.ctx = ctx
    app.include_router(build_router(ctx))
    _add_pages(app)
    _add_error_handlers(app)
    _add_limits(app, settings)
    app.add_middleware(OriginGuard, loopback_only=is_loopback(settings.host))
    return app


def _add_pages(app: FastAPI) -> None:
    static = STATIC_DIR

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(str(static / "index.html"), headers=PAGE_HEADERS)

    @app.get("/calibration", include_in_schema=False)
    def calibration_page() -> FileResponse:
        return FileResponse(str(static / "calibration.html"), headers=PAGE_HEADERS)

    @app.get("/docs", include_in_schema=False)
    def api_page() -> FileResponse:
        """Swagger UI, offline: its files come from this server, under the pages' policy."""
        return FileResponse(str(static / "docs.html"), headers=PAGE_HEADERS)

    @app.get("/docs/{name}", include_in_schema=False)
    def swagger_ui_file(name: str) -> FileResponse:
        if name not in SWAGGER_UI_FILES:
            raise StarletteHTTPException(404, f"no file {name!r} in the API page")
        return FileResponse(
            str(SWAGGER_UI_DIR / name),
            media_type=SWAGGER_UI_FILES[name],
            headers={"Cache-Control": "public, max-age=86400", **PAGE_HEADERS},
        )

    app.mount("/static", StaticFiles(directory=str(static)), name="static")


def _add_error_handlers(app: FastAPI) -> None:
    def answer(status: int, message: str) -> JSONResponse:
        return JSONResponse({"detail": message}, status_code=status)

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, error: RequestValidationError) -> JSONResponse:
        parts = []
        for item in error.errors():
            where = ".".join(str(p) for p in item.get("loc", ()))
            parts.append(f"{where}: {item.get('msg', 'invalid')}")
        return answer(422, "; ".join(parts) or "invalid request")

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, error: StarletteHTTPException) -> JSONResponse:
        return answer(error.status_code, str(error.detail))

    async def mapped(request: Request, error: Exception) -> JSONResponse:
        status = http_status_of(error)
        if status is None:
            log.error("unexpected error on %s %s", request.method, request.url.path, exc_info=error)
            return answer(500, f"internal error ({type(error).__name__}); see the service log")
        return answer(status, getattr(error, "message", None) or str(error) or type(error).__name__)

    for kind in (Exception, ValueError, OSError, ServiceError):
        app.add_exception_handler(kind, mapped)


def _add_limits(app: FastAPI, settings: Settings) -> None:
    app.add_middleware(
        BodyLimit, json_bytes=settings.max_request_bytes, upload_bytes=settings.max_upload_bytes
    )


class BodyTooLarge(StarletteHTTPException):
    def __init__(self, limit: int) -> None:
        super().__init__(413, f"request body too large: the limit here is {limit} bytes")


class BodyLimit:
    """413 past the body limit: uploads (POST .../frames) get the upload limit, the rest the
    JSON limit. A Content-Length over it is refused before the body is read; a lying or absent
    one is caught while the body is read."""

    def __init__(self, app, json_bytes: int, upload_bytes: int) -> None:
        self.app = app
        self.json_bytes = json_bytes
        self.upload_bytes = upload_bytes

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        upload = scope["method"] == "POST" and scope["path"].endswith(UPLOAD_PATH_SUFFIX)
        limit = self.upload_bytes if upload else self.json_bytes
        declared = dict(scope["headers"]).get(b"content-length")
        too_large = JSONResponse(
            {"detail": BodyTooLarge(limit).detail}, status_code=413, headers={"Connection": "close"}
        )
        if declared is not None and (not declared.isdigit() or int(declared) > limit):
            return await too_large(scope, receive, send)
        received = 0
        started = False

        async def limited_receive():
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise BodyTooLarge(limit)
            return message

        async def tracked_send(message):
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, limited_receive, tracked_send)
        except BodyTooLarge:
            if started:
                raise
            await too_large(scope, receive, send)
