"""Security defaults, as tests: loopback by default, a token required off loopback and then
checked on every state-changing request, DNS-rebinding and cross-site writes refused."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import httpx
import numpy as np
import pytest
from pydantic import ValidationError
from service_harness import TEST_CAMERA_URI, start_server

import omnipolar as op
from omnipolar.camera_record import camera_record_to_dict
from omnipolar.service import Settings
from omnipolar.service.store import Store

TOKEN = "a-test-token-0123456789"


def test_settings_default_to_loopback():
    assert Settings().host == "127.0.0.1"


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "192.168.1.10", "example.org"])
def test_a_non_loopback_host_needs_a_token(host):
    with pytest.raises(ValidationError, match="not a loopback address"):
        Settings(host=host)
    assert Settings(host=host, token=TOKEN).token == TOKEN


def test_a_short_token_is_refused():
    with pytest.raises(ValidationError, match="16 characters"):
        Settings(host="0.0.0.0", token="short")


def test_serve_refuses_to_start_off_loopback_without_a_token(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "OMNIPOLAR_TOKEN"}
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "omnipolar.service",
            "--host",
            "0.0.0.0",
            "--port",
            "0",
            "--data",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert done.returncode == 2
    assert "not a loopback address" in done.stderr and "token" in done.stderr
    assert not (tmp_path / "omnipolar.sqlite3").exists()  # refused before anything opened


@pytest.fixture(scope="module")
def guarded(tmp_path_factory):
    """A server with a token (on loopback, so the test can reach it; the checks are the same
    as off loopback, where the token is mandatory)."""
    running = start_server(tmp_path_factory.mktemp("guarded"), token=TOKEN)
    yield running
    running.stop()


WRITES = [
    ("POST", "/api/sessions", {"name": "x"}),
    ("POST", "/api/rig/move", {"rail_mm": 10.0}),
    ("POST", "/api/rig/home", None),
    ("POST", "/api/rig/stop", None),
    (
        "PUT",
        "/api/calibration?camera_id=x",
        camera_record_to_dict(
            op.ParabolicCamera(20.0, np.array([[9.0, 0, 5], [0, 9, 5], [0, 0, 1]]))
        ),
    ),
]


@pytest.mark.parametrize("method,path,body", WRITES, ids=[f"{m} {p}" for m, p, _ in WRITES])
def test_every_write_needs_the_token(guarded, method, path, body):
    with guarded.client() as c:
        before = c.get("/api/rig").json()
        missing = c.request(method, path, json=body)
        wrong = c.request(
            method, path, json=body, headers={"Authorization": "Bearer " + "x" * len(TOKEN)}
        )
        assert missing.status_code == 401 and "Bearer" in missing.json()["detail"]
        assert wrong.status_code == 401 and "not the service's" in wrong.json()["detail"]
        assert c.get("/api/rig").json() == before  # nothing moved
        right = c.request(method, path, json=body, headers={"Authorization": f"Bearer {TOKEN}"})
        assert right.status_code in (200, 201), right.text


def test_reads_need_no_token(guarded):
    with guarded.client() as c:
        for path in ("/api/devices", "/api/sessions", "/api/rig", "/", "/openapi.json"):
            assert c.get(path).status_code == 200, path


def test_capture_and_pairs_need_the_token(guarded):
    auth = {"Authorization": f"Bearer {TOKEN}"}
    with guarded.client() as c:
        session = c.post("/api/sessions", json={"name": "s"}, headers=auth).json()["id"]
        assert c.post(f"/api/sessions/{session}/capture", json={}).status_code == 401
        assert (
            c.post(
                f"/api/sessions/{session}/frames?camera_id=x",
                content=b"x",
                headers={"Content-Type": "image/png"},
            ).status_code
            == 401
        )
        assert (
            c.post(
                f"/api/sessions/{session}/pairs", json={"frame_a": "0" * 32, "frame_b": "1" * 32}
            ).status_code
            == 401
        )
        assert c.post(f"/api/sessions/{session}/capture", json={}, headers=auth).status_code == 201


def test_a_rebound_host_name_is_refused(server):
    with server.client(headers={"Host": "attacker.example:8000"}) as c:
        answer = c.get("/api/devices")
    assert answer.status_code == 421 and "not this loopback server" in answer.json()["detail"]


def test_cross_site_writes_are_refused_and_same_origin_ones_pass(server):
    with server.client() as c:
        evil = c.post("/api/rig/stop", headers={"Origin": "http://attacker.example"})
        opaque = c.post("/api/rig/stop", headers={"Origin": "null"})
        own = c.post("/api/rig/stop", headers={"Origin": server.url})
        read = c.get("/api/devices", headers={"Origin": "http://attacker.example"})
    assert evil.status_code == 403 and "cross-origin" in evil.json()["detail"]
    assert opaque.status_code == 403
    assert own.status_code == 200
    assert read.status_code == 200 and "access-control-allow-origin" not in read.headers


@pytest.mark.parametrize("path", ["/", "/calibration", "/docs"])
def test_the_pages_load_nothing_from_elsewhere(server, path):
    with server.client() as c:
        page = c.get(path)
        assert page.status_code == 200
        policy = page.headers["content-security-policy"]
        assert "default-src 'self'" in policy and "script-src 'self'" in policy
        assert "http" not in page.text.replace('"http://www.w3.org', "")
        if path == "/docs":  # Swagger UI's own files come from here, under the same policy
            for name in ("swagger-ui-bundle.js", "swagger-ui.css"):
                asset = c.get(f"/docs/{name}")
                assert asset.status_code == 200 and len(asset.content) > 100_000, name
                assert asset.headers["content-security-policy"] == policy
            assert c.get("/docs/redoc.standalone.js").status_code == 404  # only what it uses


def test_serve_binds_loopback_by_default_and_stops_cleanly(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "omnipolar.service",
            "--port",
            "0",
            "--data",
            str(tmp_path),
            "--camera",
            TEST_CAMERA_URI,
            "--log-level",
            "warning",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        url = process.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/"), process.stderr.read()
        assert httpx.get(url + "api/devices", timeout=10).json()["available"]
    finally:
        process.terminate()
        # uvicorn shuts down gracefully, then re-raises the SIGTERM it caught.
        assert process.wait(timeout=20) in (0, -signal.SIGTERM)
    store = Store(tmp_path)  # the data folder's lock was released, the store is sound
    assert store.verify() == [] and store.recovered["temp_files"] == 0
    store.close()
