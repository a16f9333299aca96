"""The calibration view: the pattern of Fig. 7 from the calibration in use (checked by back-
projecting it), the live rim fit when omnipolar.calib has one, and the page in Chromium
storing the calibration used by later frames."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest
from service_harness import ARTIFACTS
from test_page import browser, wait_js  # noqa: F401  (the module's Chromium fixture)

from omnipolar.service.cameras import camera_from_model

# Projection then back-projection through the same model is exact to rounding.
ROUND_TRIP_DEG = 1e-6
# The sim renders with the very model in use, so a rim fit that works is within a pixel of it.
RIM_FIT_TOLERANCE_PX = 1.0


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


def test_live_rim_fit_when_calib_has_one(client):
    try:
        from omnipolar import calib
    except ImportError:  # the calib package is there but its C++ part is not built in
        calib = None
    view = client.get("/api/calibration/live").json()
    if not hasattr(calib, "fit_rim"):
        assert view["fitted_rim"] is None and "calib" in view["fit_note"]
        pytest.skip(f"no calib.fit_rim here ({view['fit_note']}): only its absence is checked")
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


def test_alignment_numbers_when_calib_can_align(client):
    """The sim camera sits exactly at the mirror's focus, so the misplacement the page shows
    must be zero within the uncertainty it shows beside it (4 sigma: a rim alone pins the
    offset to about half a millimetre; the accuracy itself is calib's to test)."""
    try:
        from omnipolar import _core, calib
    except ImportError:
        pytest.skip("omnipolar.calib is not importable here")
    if not (hasattr(calib, "align") and hasattr(getattr(_core, "calib", None), "_align")):
        pytest.skip("no calib.align here: only that the view does not fail is checked")
    view = client.get("/api/calibration/live").json()
    alignment = view["alignment"]
    assert alignment is not None, view["alignment_note"]
    assert isinstance(alignment["advice"], list) and isinstance(alignment["usable"], bool)
    for value, sigma in [("offset_mm", "offset_sigma_mm"), ("tilt_deg", "tilt_sigma_deg")]:
        estimate, spread = np.array(alignment[value]), np.array(alignment[sigma])
        assert np.all(np.isfinite(spread)) and np.all(spread > 0), alignment
        assert np.all(np.abs(estimate) <= 4.0 * spread), (value, estimate, spread)
