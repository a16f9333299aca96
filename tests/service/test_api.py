"""The API end to end against a real server and the real sim lab: devices, capture, rig moves,
sessions, pairs (E against the rig's motion), the conic of a clicked point, job progress,
calibrations and uploads with manual correspondences."""

from __future__ import annotations

import io
import json
import math

import numpy as np
from PIL import Image
from service_harness import wait_job

import omnipolar as op
from omnipolar.service.cameras import camera_from_model, camera_to_model

# The pipeline's inlier threshold: an inlier's u_b lies within this distance of the conic of
# its u_a, so the conic endpoint must reproduce that for every inlier.
INLIER_THRESHOLD_PX = 2.0
# The sim pair (120 mm, 20 deg, ~800 inlier matches at ~0.13 px median residual) gives the
# motion to ~0.005 deg in rotation and ~0.06 deg in direction, with the pipeline's own sigmas
# 0.004 and 0.07 deg. The bounds are ~20x that: loose enough for another render or feature
# set, tight enough to catch a wrong convention or rig model (tens of degrees) or a poor
# estimate (tenths of a degree).
ROTATION_TOLERANCE_DEG = 0.1
TRANSLATION_TOLERANCE_DEG = 1.0


def test_devices_report_camera_rig_and_calibration(client):
    devices = client.get("/api/devices").json()
    assert devices["available"] and devices["error"] is None
    assert devices["camera_id"].startswith("sim://")
    assert devices["rig"]["position_known"] and devices["rig"]["state"] == "idle"
    assert devices["calibration"]["source"] == "sim model (exact)"
    assert devices["image_size_px"] == [1024, 1024]
    rim = np.array(devices["rim_px"])
    # The paper's mirror fills the frame: the rim is a circle of ~474 px about the centre.
    radii = np.hypot(rim[:, 0] - 511.5, rim[:, 1] - 511.5)
    assert rim.shape == (180, 2) and np.ptp(radii) < 1e-6 and 400 < radii[0] < 512


def test_move_reports_where_the_rig_is(client):
    answer = client.post("/api/rig/move", json={"rail_mm": 40.0, "turntable_deg": 5.0})
    assert answer.status_code == 200, answer.text
    assert answer.json()["position"] == {"rail_mm": 40.0, "turntable_deg": 5.0}
    assert client.get("/api/rig").json()["position"] == {"rail_mm": 40.0, "turntable_deg": 5.0}
    assert client.post("/api/rig/stop").json()["state"] == "idle"


def test_capture_stores_the_frame_with_its_rig_position(client, computed_pair):
    frame = computed_pair["frame_b"]
    assert frame["position"] == {"rail_mm": 120.0, "turntable_deg": 20.0}
    assert frame["role"] == "B" and frame["source"] == "capture"
    png = client.get(f"/api/frames/{frame['id']}/image.png")
    assert png.headers["content-type"] == "image/png"
    image = np.asarray(Image.open(io.BytesIO(png.content)))
    assert image.shape == (1024, 1024) and image.dtype == np.uint8 and image.std() > 10
    session = client.get(f"/api/sessions/{computed_pair['session']['id']}").json()
    assert [f["role"] for f in session["frames"][:2]] == ["A", "B"]
    listed = {s["id"]: s for s in client.get("/api/sessions").json()}
    assert listed[session["id"]]["frames"] >= 2 and listed[session["id"]]["pairs"] >= 1


def test_pair_motion_agrees_with_the_rig(computed_pair):
    result = computed_pair["pair"]["result"]
    rig = result["rig"]
    assert rig is not None, "both frames came from the lab: the rig's motion must be there"
    assert result["num_inliers"] >= 50, result["num_inliers"]
    assert rig["rotation_error_deg"] < ROTATION_TOLERANCE_DEG, rig
    assert rig["translation_error_deg"] < TRANSLATION_TOLERANCE_DEG, rig
    assert abs(rig["rotation_deg"] - 20.0) < 1e-6  # the turntable turned 20 degrees
    assert len(result["conics"]) == 2 and len(result["arcs"]) == 2


def test_conic_of_an_inlier_passes_through_its_match(client, computed_pair):
    pair = computed_pair["pair"]
    result = pair["result"]
    u_a, u_b = np.array(result["u_a"]), np.array(result["u_b"])
    inliers = np.flatnonzero(result["inliers"])
    for k in inliers[:: max(1, len(inliers) // 12)]:
        answer = client.get(
            f"/api/pairs/{pair['id']}/conic", params={"u": u_a[k, 0], "v": u_a[k, 1]}
        )
        assert answer.status_code == 200, answer.text
        conic = answer.json()
        C = np.array(conic["conic"])
        assert op.conic_distance(C, u_b[k][None])[0] < INLIER_THRESHOLD_PX
        assert conic["kind"] in {"ellipse", "hyperbola", "parabola", "lines"}
        arc = np.array([p for p in conic["arc"] if p is not None])
        assert len(arc) > 10
        # The arc is a piece of that conic, inside image B.
        assert np.max(np.abs(op.conic_distance(C, arc))) < 1e-3
        assert arc.min() >= -1 and arc.max() <= 1024
        assert conic["epipoles_target"] == result["epipoles_b"]
        assert conic["epipoles_source"] == result["epipoles_a"]
        back = client.get(
            f"/api/pairs/{pair['id']}/conic", params={"u": u_b[k, 0], "v": u_b[k, 1], "source": "b"}
        ).json()
        assert back["target"] == "a"
        assert op.conic_distance(np.array(back["conic"]), u_a[k][None])[0] < INLIER_THRESHOLD_PX


def test_conic_endpoint_matches_the_pairs_own_conics(client, computed_pair):
    pair = computed_pair["pair"]
    for point, expected in zip(pair["request"]["points"], pair["result"]["conics"]):
        conic = client.get(
            f"/api/pairs/{pair['id']}/conic", params={"u": point[0], "v": point[1]}
        ).json()["conic"]
        C, D = np.array(conic), np.array(expected)
        assert min(np.abs(C - D).max(), np.abs(C + D).max()) < 1e-9  # same up to sign


def test_job_progress_events_rise_to_done(server, computed_pair):
    with server.client() as c:
        created = c.post(
            f"/api/sessions/{computed_pair['session']['id']}/pairs",
            json={
                "frame_a": computed_pair["frame_a"]["id"],
                "frame_b": computed_pair["frame_b"]["id"],
            },
        ).json()
        events = []
        with c.stream("GET", f"/api/jobs/{created['job']['id']}/events") as stream:
            assert stream.headers["content-type"].startswith("text/event-stream")
            for line in stream.iter_lines():
                if line.startswith("data:"):
                    events.append(json.loads(line[5:]))
        progress = [e["progress"] for e in events]
        assert events[-1]["state"] == "done" and progress[-1] == 1.0
        assert progress == sorted(progress) and len(set(e["stage"] for e in events)) >= 3
        assert c.get(f"/api/pairs/{created['pair']['id']}").json()["state"] == "done"


def _png(image: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    return buffer.getvalue()


def test_uploads_with_manual_matches_use_the_calibration_put_for_their_camera(client):
    """A camera the service has never seen: its frames are uploaded, a pair is refused until
    a calibration is PUT for it, then manual correspondences of a synthetic scene with a known
    motion give that motion back."""
    from omnipolar.app.demo import rig_motion
    from omnipolar.cameras import paper_camera

    camera = paper_camera()
    R, t = rig_motion(150.0, 25.0)
    scene = op.synthetic_scene(camera, camera, R, t, num_points=80, noise_px=0.3, seed=11)
    session = client.post("/api/sessions", json={"name": "uploads"}).json()["id"]
    frames = []
    for k in range(2):
        image = np.random.default_rng(k).integers(0, 255, (1024, 1024), dtype=np.uint8)
        answer = client.post(
            f"/api/sessions/{session}/frames",
            params={"camera_id": "bench-2", "role": "AB"[k]},
            content=_png(image),
            headers={"Content-Type": "image/png"},
        )
        assert answer.status_code == 201, answer.text
        frames.append(answer.json()["id"])
        stored = client.get(f"/api/frames/{frames[-1]}/image.png").content
        np.testing.assert_array_equal(np.asarray(Image.open(io.BytesIO(stored))), image)
    body = {
        "frame_a": frames[0],
        "frame_b": frames[1],
        "matches": {"u_a": scene["u1"].tolist(), "u_b": scene["u2"].tolist()},
    }
    refused = client.post(f"/api/sessions/{session}/pairs", json=body)
    assert refused.status_code == 409 and "bench-2" in refused.json()["detail"]

    record = camera_to_model(camera)  # the camera record, as omnipolar.save_camera writes it
    put = client.put("/api/calibration", params={"camera_id": "bench-2"}, json=record)
    assert put.status_code == 200, put.text
    got = client.get("/api/calibration", params={"camera_id": "bench-2"}).json()
    assert got["id"] == put.json()["id"] and got["camera"] == record
    assert camera_from_model(got["camera"]).mirror_params == camera.mirror_params

    created = client.post(f"/api/sessions/{session}/pairs", json=body)
    assert created.status_code == 202, created.text
    job = wait_job(client, created.json()["job"]["id"])
    assert job["state"] == "done", job["error"]
    result = client.get(f"/api/pairs/{created.json()['pair']['id']}").json()["result"]
    assert result["rig"] is None  # uploads have no rig position
    R_est, t_est = np.array(result["R"]), np.array(result["t"])
    # 80 pairs at 0.3 px through a 1300 px lens: the motion is good to ~0.1 degree.
    cosine = (np.trace(R_est.T @ R) - 1) / 2
    assert math.degrees(math.acos(min(1.0, cosine))) < 0.3
    t_unit = t / np.linalg.norm(t)
    assert math.degrees(math.acos(min(1.0, float(t_est @ t_unit)))) < 1.5


def test_calibration_in_use_is_the_newest_and_frames_keep_theirs(client):
    devices = client.get("/api/devices").json()
    camera_id = devices["camera_id"]
    before = client.get("/api/calibration").json()
    assert before["camera_id"] == camera_id
    changed = dict(before["camera"], rim_radius_mm=29.0)
    put = client.put("/api/calibration", params={"source": "test"}, json=changed).json()
    try:
        assert client.get("/api/calibration").json()["id"] == put["id"]
        session = client.post("/api/sessions", json={"name": "calib"}).json()["id"]
        frame = client.post(f"/api/sessions/{session}/capture", json={}).json()
        assert frame["calibration_id"] == put["id"]
    finally:  # the shared server's other tests expect the exact sim model
        client.put("/api/calibration", params={"source": before["source"]}, json=before["camera"])
    assert client.get("/api/calibration").json()["camera"] == before["camera"]


def test_openapi_documents_units_and_shapes(client):
    spec = client.get("/openapi.json").json()
    for path in (
        "/api/devices",
        "/api/rig/move",
        "/api/sessions/{session_id}/capture",
        "/api/sessions/{session_id}/pairs",
        "/api/pairs/{pair_id}/conic",
        "/api/jobs/{job_id}/events",
        "/api/calibration",
        "/api/stream.mjpg",
    ):
        assert path in spec["paths"], path
    text = json.dumps(spec)
    assert "pixels, (u, v), u = column" in text
    assert "rail target, mm" in text and "turntable target, degrees" in text
    conic = spec["paths"]["/api/pairs/{pair_id}/conic"]["get"]
    assert {p["name"] for p in conic["parameters"]} == {"pair_id", "u", "v", "source"}
