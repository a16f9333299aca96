"""What the service tests share: real uvicorn servers on 127.0.0.1 (a free port each) in
front of the real sim lab (the sim camera following a GRBL emulator on a pty), and helpers.
A module of its own name (not conftest) so that tests import it unambiguously whichever other
test folders run in the same pytest session."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import httpx
import pytest
import uvicorn

from omnipolar.service import Settings, create_app
from omnipolar.service.cli import bind

TEST_WATCHDOG_S = 60.0  # a hung test fails the run instead of holding CI
START_TIMEOUT_S = 30.0  # the lab opens and homes in about a second; CI can be slow
PAIR_TIMEOUT_S = 60.0  # one 1024 px pair takes well under a second here
# The lab's sim camera at 10 Hz rather than its default 60: an idle lab then costs ~6 % of a
# core instead of ~30 %, which the rest of the suite (and CI's other jobs) gets back.
TEST_CAMERA_URI = "sim://?scene=room&noise=1&fps=10"
REPO = Path(__file__).resolve().parents[2]
ARTIFACTS = REPO / "out" / "test-artifacts"


class RunningServer:
    """uvicorn serving ``create_app(settings)`` on a thread, on a socket bound here."""

    def __init__(self, settings: Settings, lab=None) -> None:
        self.settings = settings
        self.app = create_app(settings, lab=lab)
        self.sock = bind(settings.host, 0)
        host, port = self.sock.getsockname()[:2]
        self.url = f"http://{host}:{port}"
        config = uvicorn.Config(
            self.app, log_level="warning", timeout_graceful_shutdown=1, lifespan="on"
        )
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.sock]}, daemon=True
        )
        self.thread.start()
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the test server did not start")
            time.sleep(0.02)

    @property
    def ctx(self):
        return self.app.state.ctx

    def client(self, **options) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=30.0, **options)

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=15)
        self.sock.close()


def start_server(data_dir: Path, lab=None, **settings) -> RunningServer:
    settings.setdefault("camera_uri", TEST_CAMERA_URI)
    return RunningServer(Settings(data_dir=data_dir, **settings), lab=lab)


def wait_job(client: httpx.Client, job_id: str, timeout_s: float = PAIR_TIMEOUT_S) -> dict:
    deadline = time.monotonic() + timeout_s
    while True:
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["state"] in ("done", "failed"):
            return job
        if time.monotonic() > deadline:
            pytest.fail(f"job {job_id} not finished within {timeout_s} s: {job}")
        time.sleep(0.05)
