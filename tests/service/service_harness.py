"""What the service tests share: real uvicorn servers on 127.0.0.1 (a free port each) in
front of the real sim lab (the sim camera following a GRBL emulator on a pty), and helpers.
A module of its own name (not conftest) so that tests import it unambiguously whichever other
test folders run in the same pytest session."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
import uvicorn

from omnipolar.service import Settings, create_app
from omnipolar.service.cli import bind

TEST_WATCHDOG_S = 60.0  # a hung test fails the run instead of holding CI
START_TIMEOUT_S = 120.0  # the lab opens and homes in about a second; a bound for a busy machine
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
        ended = threading.Event()  # set once started, or once run() gave up
        original_startup = self.server.startup

        async def startup(sockets=None):
            try:
                await original_startup(sockets=sockets)
            finally:
                ended.set()

        self.server.startup = startup
        self.thread = threading.Thread(target=self._run, args=(ended,), daemon=True)
        self.thread.start()
        if not ended.wait(START_TIMEOUT_S) or not self.server.started:
            raise RuntimeError("the test server did not start")

    def _run(self, ended: threading.Event) -> None:
        try:
            self.server.run(sockets=[self.sock])
        finally:
            ended.set()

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


def follow_job(
    client: httpx.Client, job_id: str, states: tuple[str, ...], timeout_s: float = PAIR_TIMEOUT_S
) -> dict:
    """The first state of the job in ``states``, read from its server-sent events (the server
    sends one at every change, and at least every 5 s): an event, not a poll; fails past
    ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        with client.stream("GET", f"/api/jobs/{job_id}/events") as stream:
            assert stream.status_code == 200, stream.read()
            for line in stream.iter_lines():
                if line.startswith("data:"):
                    job = json.loads(line[5:])
                    if job["state"] in states:
                        return job
                if time.monotonic() > deadline:
                    pytest.fail(f"job {job_id} not {states} within {timeout_s} s: {line}")
        # The stream ends once the job is done or failed; anything else is a failure above.
        job = client.get(f"/api/jobs/{job_id}").json()
        if job["state"] in states:
            return job
        pytest.fail(f"job {job_id} ended {job['state']}, not {states}: {job['error']}")


def wait_job(client: httpx.Client, job_id: str, timeout_s: float = PAIR_TIMEOUT_S) -> dict:
    """The job once done or failed."""
    return follow_job(client, job_id, ("done", "failed"), timeout_s)


def subprocess_env() -> dict:
    """This test's environment, with its omnipolar (its sys.path) for a child Python."""
    return dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))


def start_service_process(data_dir: Path, *options: str) -> tuple[subprocess.Popen, str]:
    """``python -m omnipolar.service`` on a free port of 127.0.0.1: (process, base URL), once
    it listens (it prints its URL then)."""
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "omnipolar.service",
            "--port",
            "0",
            "--data",
            str(data_dir),
            "--camera",
            TEST_CAMERA_URI,
            "--log-level",
            "warning",
            *options,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=subprocess_env(),
    )
    url = process.stdout.readline().strip()
    if not url.startswith("http://127.0.0.1:"):
        process.kill()
        pytest.fail(f"the service did not start: {process.stderr.read()}")
    return process, url.rstrip("/")
