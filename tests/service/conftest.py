"""Fixtures for the service tests (the servers and helpers are in service_harness.py).

One server (``server``) is shared by the tests that only add sessions and frames of their
own; tests that need other settings start their own with ``start_server``.
"""

from __future__ import annotations

import faulthandler
from collections.abc import Iterator

import httpx
import pytest
from service_harness import TEST_WATCHDOG_S, RunningServer, start_server, wait_job


def pytest_configure(config) -> None:
    config.addinivalue_line(
        "markers", "watchdog(seconds): this test's bound instead of TEST_WATCHDOG_S"
    )


@pytest.fixture(autouse=True)
def watchdog(request) -> Iterator[None]:
    """A hung test fails the run (with every thread's traceback) instead of holding CI."""
    marker = request.node.get_closest_marker("watchdog")
    faulthandler.dump_traceback_later(marker.args[0] if marker else TEST_WATCHDOG_S, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


@pytest.fixture(scope="session")
def server(tmp_path_factory) -> Iterator[RunningServer]:
    running = start_server(tmp_path_factory.mktemp("service-data"))
    yield running
    running.stop()


@pytest.fixture
def client(server) -> Iterator[httpx.Client]:
    with server.client() as c:
        yield c


@pytest.fixture(scope="session")
def computed_pair(server) -> dict:
    """A session with frames A and B captured by the lab 120 mm and 20 degrees apart, and
    their pair computed: {"session", "frame_a", "frame_b", "pair"}."""
    with server.client() as c:
        assert (
            c.post("/api/rig/move", json={"rail_mm": 0.0, "turntable_deg": 0.0}).status_code == 200
        )
        session = c.post("/api/sessions", json={"name": "pair fixture"}).json()
        frame_a = c.post(f"/api/sessions/{session['id']}/capture", json={"role": "A"}).json()
        moved = c.post("/api/rig/move", json={"rail_mm": 120.0, "turntable_deg": 20.0})
        assert moved.status_code == 200, moved.text
        frame_b = c.post(f"/api/sessions/{session['id']}/capture", json={"role": "B"}).json()
        created = c.post(
            f"/api/sessions/{session['id']}/pairs",
            json={
                "frame_a": frame_a["id"],
                "frame_b": frame_b["id"],
                "points": [[300.0, 420.0], [700.0, 650.0]],
            },
        )
        assert created.status_code == 202, created.text
        job = wait_job(c, created.json()["job"]["id"])
        assert job["state"] == "done", job["error"]
        pair = c.get(f"/api/pairs/{created.json()['pair']['id']}").json()
    return {"session": session, "frame_a": frame_a, "frame_b": frame_b, "pair": pair}
