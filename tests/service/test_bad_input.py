"""Bad input against a real server: every row gets its 4xx and a message naming the problem,
never a 500, and the server keeps serving afterwards. One table, one request a row."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from PIL import Image

MISSING = "0123456789abcdef0123456789abcdef"  # a well-formed id no row has


def png_bytes(side: int, value: int = 128) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(np.full((side, side), value, np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


@pytest.fixture(scope="module")
def ids(server, computed_pair) -> dict:
    """Real ids to aim the bad requests at: a session with two frames of the lab camera, one
    uploaded frame of a camera without calibration, a done pair, a session elsewhere."""
    with server.client() as c:
        session = computed_pair["session"]["id"]
        foreign = c.post(
            f"/api/sessions/{session}/frames",
            params={"camera_id": "uncalibrated"},
            content=png_bytes(1024),
            headers={"Content-Type": "image/png"},
        )
        assert foreign.status_code == 201, foreign.text
        other_session = c.post("/api/sessions", json={"name": "other"}).json()["id"]
        stranger = c.post(
            f"/api/sessions/{other_session}/frames",
            params={"camera_id": "uncalibrated"},
            content=png_bytes(64),
            headers={"Content-Type": "image/png"},
        ).json()["id"]
    return {
        "session": session,
        "a": computed_pair["frame_a"]["id"],
        "b": computed_pair["frame_b"]["id"],
        "foreign": foreign.json()["id"],
        "pair": computed_pair["pair"]["id"],
        "stranger": stranger,
    }


JSON = {"Content-Type": "application/json"}
# A valid camera record (omnipolar.camera_record) the calibration rows spoil one field of.
RECORD = {
    "format": "omnipolar-camera",
    "version": 1,
    "model": "hyperbolic",
    "parameters": {"a_mm": 28.1, "b_mm": 23.4},
    "K": [[900.0, 0.0, 512.0], [0.0, 900.0, 512.0], [0.0, 0.0, 1.0]],
    "Rc": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    "distortion": {"model": "radtan", "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0},
    "rim_radius_mm": 30.0,
    "image_size_px": [1024, 1024],
    "rim_circle_px": None,
}

# (name, method, path, options, expected status, words the message must contain)
CASES = [
    (
        "malformed json",
        "POST",
        "/api/sessions",
        {"content": b'{"name": ', "headers": JSON},
        422,
        "json",
    ),
    ("json of the wrong type", "POST", "/api/sessions", {"json": ["a", "list"]}, 422, "body"),
    ("unknown field", "POST", "/api/sessions", {"json": {"name": "x", "colour": 1}}, 422, "extra"),
    (
        "not json content type",
        "POST",
        "/api/sessions",
        {"content": b'{"name": "x"}', "headers": {"Content-Type": "text/plain"}},
        422,
        "body",
    ),
    ("empty name", "POST", "/api/sessions", {"json": {"name": ""}}, 422, "name"),
    (
        "NaN in a move",
        "POST",
        "/api/rig/move",
        {"content": b'{"rail_mm": NaN}', "headers": JSON},
        422,
        "finite",
    ),
    (
        "Infinity in a move",
        "POST",
        "/api/rig/move",
        {"content": b'{"turntable_deg": Infinity}', "headers": JSON},
        422,
        "finite",
    ),
    ("move without an axis", "POST", "/api/rig/move", {"json": {}}, 422, "rail_mm"),
    ("move to an unknown axis", "POST", "/api/rig/move", {"json": {"tilt_deg": 3}}, 422, "extra"),
    (
        "move past the soft limits",
        "POST",
        "/api/rig/move",
        {"json": {"rail_mm": 1e6}},
        422,
        "limit",
    ),
    ("unknown session", "GET", f"/api/sessions/{MISSING}", {}, 404, "no session"),
    ("session id with a path", "GET", "/api/sessions/..%2F..%2Fetc%2Fpasswd", {}, 404, "not found"),
    ("malformed session id", "GET", "/api/sessions/0123-not-hex", {}, 422, "session_id"),
    ("unknown frame", "GET", f"/api/frames/{MISSING}", {}, 404, "no frame"),
    ("unknown frame image", "GET", f"/api/frames/{MISSING}/image.png", {}, 404, "no frame"),
    ("frame id with a path", "GET", "/api/frames/%2Fetc%2Fpasswd/image.png", {}, 404, "not found"),
    ("frame id with dots", "GET", "/api/frames/..%2E/image.png", {}, 422, "frame_id"),
    ("upper-case id", "GET", f"/api/frames/{MISSING.upper()}", {}, 422, "frame_id"),
    ("unknown pair", "GET", f"/api/pairs/{MISSING}", {}, 404, "no pair"),
    ("unknown job", "GET", f"/api/jobs/{MISSING}", {}, 404, "no job"),
    (
        "capture into an unknown session",
        "POST",
        f"/api/sessions/{MISSING}/capture",
        {"json": {"role": "A"}},
        404,
        "no session",
    ),
    (
        "capture with a bad role",
        "POST",
        "/api/sessions/{session}/capture",
        {"json": {"role": "C"}},
        422,
        "role",
    ),
    (
        "pair of unknown frames",
        "POST",
        "/api/sessions/{session}/pairs",
        {"json": {"frame_a": MISSING, "frame_b": "{b}"}},
        404,
        "no frame",
    ),
    (
        "pair of one frame twice",
        "POST",
        "/api/sessions/{session}/pairs",
        {"json": {"frame_a": "{a}", "frame_b": "{a}"}},
        422,
        "two different frames",
    ),
    (
        "pair with a frame of another session",
        "POST",
        "/api/sessions/{session}/pairs",
        {"json": {"frame_a": "{a}", "frame_b": "{stranger}"}},
        422,
        "another session",
    ),
    (
        "pair of two cameras, one uncalibrated",
        "POST",
        "/api/sessions/{session}/pairs",
        {"json": {"frame_a": "{a}", "frame_b": "{foreign}"}},
        409,
        "different cameras",
    ),
    (
        "points of the wrong shape",
        "POST",
        "/api/sessions/{session}/pairs",
        {"json": {"frame_a": "{a}", "frame_b": "{b}", "points": [[1.0, 2.0, 3.0]]}},
        422,
        "points",
    ),
    (
        "a point that is not a pair",
        "POST",
        "/api/sessions/{session}/pairs",
        {"json": {"frame_a": "{a}", "frame_b": "{b}", "points": [5.0, 6.0]}},
        422,
        "points",
    ),
    (
        "NaN point",
        "POST",
        "/api/sessions/{session}/pairs",
        {
            "content": b'{"frame_a": "{a}", "frame_b": "{b}", "points": [[NaN, 1.0]]}',
            "headers": JSON,
        },
        422,
        "finite",
    ),
    (
        "point outside the frame",
        "POST",
        "/api/sessions/{session}/pairs",
        {"json": {"frame_a": "{a}", "frame_b": "{b}", "points": [[5000.0, 1.0]]}},
        422,
        "outside",
    ),
    (
        "matches that do not pair up",
        "POST",
        "/api/sessions/{session}/pairs",
        {
            "json": {
                "frame_a": "{a}",
                "frame_b": "{b}",
                "matches": {"u_a": [[1.0, 2.0]] * 9, "u_b": [[1.0, 2.0]] * 8},
            }
        },
        422,
        "pair up",
    ),
    (
        "too many points",
        "POST",
        "/api/sessions/{session}/pairs",
        {"json": {"frame_a": "{a}", "frame_b": "{b}", "points": [[10.0, 10.0]] * 300}},
        413,
        "at most",
    ),
    ("conic of an unknown pair", "GET", f"/api/pairs/{MISSING}/conic?u=1&v=2", {}, 404, "no pair"),
    ("conic at NaN", "GET", "/api/pairs/{pair}/conic?u=nan&v=2", {}, 422, "finite"),
    ("conic at infinity", "GET", "/api/pairs/{pair}/conic?u=inf&v=2", {}, 422, "finite"),
    ("conic without v", "GET", "/api/pairs/{pair}/conic?u=3", {}, 422, "v"),
    ("conic of a text pixel", "GET", "/api/pairs/{pair}/conic?u=abc&v=2", {}, 422, "u"),
    ("conic outside the image", "GET", "/api/pairs/{pair}/conic?u=-5&v=2", {}, 422, "outside"),
    ("conic outside the mirror", "GET", "/api/pairs/{pair}/conic?u=2&v=2", {}, 422, "not imaged"),
    (
        "conic from an unknown image",
        "GET",
        "/api/pairs/{pair}/conic?u=500&v=300&source=c",
        {},
        422,
        "source",
    ),
    (
        "upload that is not a PNG",
        "POST",
        "/api/sessions/{session}/frames?camera_id=x",
        {"content": b"GIF89a not at all", "headers": {"Content-Type": "image/png"}},
        422,
        "not a readable png",
    ),
    (
        "upload of a truncated PNG",
        "POST",
        "/api/sessions/{session}/frames?camera_id=x",
        {"content": png_bytes(256, 7)[:300], "headers": {"Content-Type": "image/png"}},
        422,
        "png",
    ),
    (
        "upload of a tiny image",
        "POST",
        "/api/sessions/{session}/frames?camera_id=x",
        {"content": png_bytes(8), "headers": {"Content-Type": "image/png"}},
        422,
        "16 px",
    ),
    (
        "upload without a camera",
        "POST",
        "/api/sessions/{session}/frames",
        {"content": png_bytes(64), "headers": {"Content-Type": "image/png"}},
        422,
        "camera_id",
    ),
    (
        "calibration with a 2x2 K",
        "PUT",
        "/api/calibration?camera_id=x",
        {"json": dict(RECORD, K=[[1, 0], [0, 1]])},
        422,
        "K",
    ),
    (
        "calibration of an unknown model",
        "PUT",
        "/api/calibration",
        {"json": dict(RECORD, model="fisheye")},
        422,
        "model",
    ),
    (
        "calibration with a negative mirror",
        "PUT",
        "/api/calibration?camera_id=x",
        {"json": dict(RECORD, parameters={"a_mm": -1.0, "b_mm": 2.0})},
        422,
        "must be a finite number > 0",
    ),
    (
        "calibration with too few parameters",
        "PUT",
        "/api/calibration?camera_id=x",
        {"json": dict(RECORD, parameters={"a_mm": 1.0})},
        422,
        "b_mm",
    ),
    (
        "calibration in the format before the camera record",
        "PUT",
        "/api/calibration?camera_id=x",
        {"json": {"model": "unified", "mirror_params": [1.0], "K": RECORD["K"]}},
        422,
        "not a camera record",
    ),
    (
        "calibration from a future version",
        "PUT",
        "/api/calibration?camera_id=x",
        {"json": dict(RECORD, version=2, lens={"model": "kannala-brandt"})},
        422,
        "camera record version 2 is not supported",
    ),
    (
        "calibration with a non-rotation Rc",
        "PUT",
        "/api/calibration?camera_id=x",
        {"json": dict(RECORD, Rc=[[1, 0.1, 0], [0, 1, 0], [0, 0, 1]])},
        422,
        "rotation",
    ),
    (
        "calibration with a NaN distortion",
        "PUT",
        "/api/calibration?camera_id=x",
        {
            "content": json.dumps(
                dict(RECORD, distortion=dict(RECORD["distortion"], k1=float("nan")))
            ),
            "headers": JSON,
        },
        422,
        "k1",
    ),
    (
        "calibration of an unknown camera",
        "GET",
        "/api/calibration?camera_id=nobody",
        {},
        404,
        "no calibration",
    ),
    ("wrong method", "DELETE", "/api/sessions", {}, 405, "method"),
    ("unknown route", "GET", "/api/nothing", {}, 404, "not found"),
    ("static path escape", "GET", "/static/..%2F..%2Fstore.py", {}, 404, "not found"),
    (
        "json body over the limit",
        "POST",
        "/api/sessions",
        {"content": b'{"name": "' + b"x" * (2 << 20) + b'"}', "headers": JSON},
        413,
        "too large",
    ),
    (
        "upload over the limit",
        "POST",
        "/api/sessions/{session}/frames?camera_id=x",
        {"content": b"\0" * ((32 << 20) + 1), "headers": {"Content-Type": "image/png"}},
        413,
        "too large",
    ),
]


def _fill(value, ids):
    if isinstance(value, str):
        for key, item in ids.items():
            value = value.replace("{" + key + "}", item)
        return value
    if isinstance(value, bytes):
        return _fill(value.decode("latin-1"), ids).encode("latin-1")
    if isinstance(value, dict):
        return {k: _fill(v, ids) for k, v in value.items()}
    if isinstance(value, list):
        return [_fill(v, ids) for v in value]
    return value


@pytest.mark.parametrize(
    "name,method,path,options,status,words", CASES, ids=[case[0] for case in CASES]
)
def test_bad_input_gets_a_4xx_with_a_message(
    client, ids, name, method, path, options, status, words
):
    answer = client.request(method, _fill(path, ids), **_fill(options, ids))
    assert answer.status_code == status, f"{name}: {answer.status_code} {answer.text[:300]}"
    detail = answer.json()["detail"]
    assert isinstance(detail, str) and words.lower() in detail.lower(), detail
    assert client.get("/api/devices").status_code == 200  # still serving


def test_a_lying_content_length_is_caught_while_reading(server):
    """A client that announces a small body and streams a big one still gets 413."""

    def chunks():
        for _ in range(40):
            yield b"x" * 65536

    with server.client() as c:
        answer = c.post("/api/sessions", content=chunks(), headers=JSON)
    assert answer.status_code == 413


def test_conic_of_a_pair_that_is_not_done_is_a_conflict(client, ids):
    created = client.post(
        f"/api/sessions/{ids['session']}/pairs",
        json={
            "frame_a": ids["a"],
            "frame_b": ids["b"],
            "matches": {"u_a": [[500.0, 300.0]] * 3, "u_b": [[501.0, 300.0]] * 3},
        },
    )
    assert created.status_code == 202, created.text
    from service_harness import wait_job

    job = wait_job(client, created.json()["job"]["id"])
    assert job["state"] == "failed" and "at least" in job["error"]  # 3 matches are too few
    pair_id = created.json()["pair"]["id"]
    assert client.get(f"/api/pairs/{pair_id}").json()["error"] == job["error"]
    answer = client.get(f"/api/pairs/{pair_id}/conic", params={"u": 500, "v": 300})
    assert answer.status_code == 409 and "failed" in answer.json()["detail"]
