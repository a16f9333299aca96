"""The calibration view: the pattern of Fig. 7 from the calibration in use (checked by back-
projecting it), the live rim fit, the alignment (the same numbers and advice as `omnipolar
align`) on an exact and on a misplaced sim camera, and the page in Chromium showing them and
storing the calibration used by later frames."""

from __future__ import annotations

import json
import math
import re
import shutil

import numpy as np
from service_harness import ARTIFACTS, start_server
from test_page import browser, wait_js  # noqa: F401  (the module's Chromium fixture)

from omnipolar.service.cameras import camera_from_model

# Projection then back-projection through the same model is exact to rounding.
ROUND_TRIP_DEG = 1e-6
# The sim renders with the very model in use, so a rim fit that works is within a pixel of it.
RIM_FIT_TOLERANCE_PX = 1.0
# The accuracy the assembler is promised (omnipolar.calib.alignment's tolerances).
OFFSET_TOLERANCE_MM = 0.1
TILT_TOLERANCE_DEG = 0.05
MISPLACED_URI = "sim://?scene=room&noise=1&fps=10&offset_mm=0.8,-0.6,1.5&tilt_deg=0.5,-0.3"


def test_pattern_lies_on_its_elevations_and_azimuths(client):
    view = client.get("/api/calibration/live").json()
    camera = camera_from_model(view["calibration"]["camera"])
    pattern = view["pattern"]
    assert len(pattern["elevation_circles"]) >= 5 and len(pattern["azimuth_lines"]) == 12
    for circle in pattern["elevation_circles"]:
        points = np.array([p for p in circle["points"] if p is not None])
        rays = camera.bearing(points)
        elevation = np.degrees(np.arcsin(rays[:, 2]))
        assert np.max(np.abs(elevation - circle["elevation_deg"])) < ROUND_TRIP_DEG
    for line in pattern["azimuth_lines"]:
        rays = camera.bearing(np.array([p for p in line["points"] if p is not None]))
        azimuth = np.degrees(np.arctan2(rays[:, 1], rays[:, 0])) % 360
        error = (azimuth - line["azimuth_deg"] + 180) % 360 - 180
        assert np.max(np.abs(error)) < ROUND_TRIP_DEG
    rim = view["model_rim"]
    assert np.allclose(rim["center"], [511.5, 511.5], atol=1e-6)
    assert math.isclose(
        rim["radius"], np.hypot(*np.subtract(pattern["rim"][0], rim["center"])), rel_tol=1e-9
    )


def test_live_rim_fit(client):
    view = client.get("/api/calibration/live").json()
    fit = view["fitted_rim"]
    assert fit is not None, view["fit_note"]
    assert view["rim_offset"]["px"] < RIM_FIT_TOLERANCE_PX, view["rim_offset"]
    assert abs(view["rim_offset"]["radius_px"]) < RIM_FIT_TOLERANCE_PX


def test_page_draws_the_pattern_and_stores_a_calibration(server, browser, tmp_path):  # noqa: F811
    with server.client() as c:
        before = c.get("/api/calibration").json()
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    errors = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    try:
        page.goto(server.url + "/calibration", wait_until="domcontentloaded")
        page.wait_for_selector("body[data-ready=true]", timeout=20000)
        wait_js(page, "document.getElementById('calib-live').naturalWidth > 0")
        paths = int(page.get_attribute("#calib-overlay", "data-paths"))
        assert paths >= 1 + 5 + 12  # rim, elevation circles, azimuth lines
        assert "511.50" in page.inner_text("#model-centre")
        assert page.get_attribute("body", "data-calibration-id") == before["id"]
        shot = tmp_path / "calibration.png"
        page.screenshot(path=str(shot), full_page=True)
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(shot, ARTIFACTS / "calibration.png")

        record = dict(before["camera"], rim_radius_mm=29.5)
        page.fill("#model-json", json.dumps(record))
        page.click("#save-model")
        wait_js(page, f"document.body.dataset.calibrationId !== '{before['id']}'")
        with server.client() as c:
            now = c.get("/api/calibration").json()
        assert now["source"] == "calibration page" and now["camera"]["rim_radius_mm"] == 29.5
        assert errors == []
    finally:
        page.close()
        with server.client() as c:  # the shared server's other tests expect the sim model
            c.put("/api/calibration", params={"source": before["source"]}, json=before["camera"])


def test_an_exact_sim_camera_is_shown_aligned(client):
    """The shared lab's sim camera sits exactly at the mirror's focus: aligned, nothing to move,
    every component determined by the room's boards, placed by the pose the rig reports. The
    view right after a move reads a frame rendered at the new pose (the lab waits for one)."""
    assert client.post("/api/rig/move", json={"rail_mm": 0.0, "turntable_deg": 0.0}).is_success
    view = client.get("/api/calibration/live").json()
    alignment = view["alignment"]
    assert alignment is not None, view["alignment_note"]
    assert len(alignment["boards_found"]) >= 4, (alignment["notes"], alignment["advice"])
    assert alignment["target_points"] > 150, alignment
    assert alignment["aligned"] is True, alignment
    assert alignment["determined"] == [True] * 5, alignment
    assert not [a for a in alignment["advice"] if a.startswith(("move", "tilt"))], alignment


def test_the_page_shows_a_misplaced_cameras_numbers_and_advice(browser, tmp_path):  # noqa: F811
    """A bench whose camera is off by (0.8, -0.6, 1.5) mm and (0.5, -0.3) deg: the view's numbers
    are the truth within the tolerance, and the page shows them with the moves that undo it."""
    running = start_server(tmp_path / "data", camera_uri=MISPLACED_URI)
    page = browser.new_page(viewport={"width": 1400, "height": 1100})
    errors = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    try:
        with running.client() as c:
            view = c.get("/api/calibration/live").json()
        alignment = view["alignment"]
        assert alignment is not None, view["alignment_note"]
        assert np.allclose(alignment["offset_mm"], [0.8, -0.6, 1.5], atol=OFFSET_TOLERANCE_MM)
        assert np.allclose(alignment["tilt_deg"], [0.5, -0.3], atol=TILT_TOLERANCE_DEG)
        assert alignment["determined"] == [True] * 5 and alignment["aligned"] is False

        page.goto(running.url + "/calibration", wait_until="domcontentloaded")
        page.wait_for_selector("#alignment[data-state=ready]", timeout=60000)
        text = page.inner_text("#alignment")
        assert "not determined" not in text, text
        assert int(page.get_attribute("#alignment", "data-moves")) == 5, text
        assert "along -x" in text and "along +y" in text and "away from the mirror" in text, text
        assert page.get_attribute("#alignment", "data-aligned") == "false"
        # The numbers on the page (a later frame's: its noise differs) are the truth's too.
        shown = [float(v) for v in re.findall(r"([+-]\d+\.\d{3}) ± \d+\.\d{3}", text)]
        assert len(shown) == 5, text
        assert np.allclose(shown[:3], [0.8, -0.6, 1.5], atol=OFFSET_TOLERANCE_MM), text
        assert np.allclose(shown[3:], [0.5, -0.3], atol=TILT_TOLERANCE_DEG), text
        shot = tmp_path / "calibration_misplaced.png"
        page.screenshot(path=str(shot), full_page=True)
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(shot, ARTIFACTS / "calibration_misplaced.png")
        assert errors == []
    finally:
        page.close()
        running.stop()
