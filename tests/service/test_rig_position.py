"""The page's "Set position" (POST /api/rig/position): the lab's rig takes a position statement
under the motion lock, moves are measured from it, and homing returns to machine coordinates.
Against the shared real server and its sim lab (a GRBL emulator on a pty)."""

from __future__ import annotations


def test_a_position_statement_then_moves_measured_from_it(client):
    stated = client.post("/api/rig/position", json={"rail_mm": 100.0, "turntable_deg": 10.0})
    try:
        assert stated.status_code == 200, stated.text
        assert stated.json()["state"] == "idle"
        assert stated.json()["position"] == {"rail_mm": 100.0, "turntable_deg": 10.0}
        assert client.get("/api/rig").json()["position"] == stated.json()["position"]
        moved = client.post("/api/rig/move", json={"rail_mm": 130.0})
        assert moved.status_code == 200, moved.text
        assert moved.json()["position"] == {"rail_mm": 130.0, "turntable_deg": 10.0}
    finally:
        # The shared lab goes back to machine coordinates for the other tests.
        assert client.post("/api/rig/home").status_code == 200
    assert client.get("/api/rig").json()["position"] == {"rail_mm": 0.0, "turntable_deg": 0.0}


def test_a_position_statement_defaults_to_zero_and_refuses_unknown_axes(client):
    try:
        zeroed = client.post("/api/rig/position", json={})
        assert zeroed.status_code == 200, zeroed.text
        assert zeroed.json()["position"] == {"rail_mm": 0.0, "turntable_deg": 0.0}
    finally:
        assert client.post("/api/rig/home").status_code == 200
    refused = client.post("/api/rig/position", json={"tilt_deg": 3.0})
    assert refused.status_code == 422 and "tilt_deg" in refused.text
