"""The pages in headless Chromium (Debian's, driven by Playwright) against a real server and the
sim lab. The pair page: load, capture A, move the rig, capture B, compute the pair, click a
point in A and see its epipolar conic drawn in B with both epipoles (a screenshot goes to the
test's folder and to out/test-artifacts/page.png). The API page (/docs): Swagger UI renders
every operation with no request leaving this server. Chromium and Playwright are installed by
scripts/setup.sh: a missing one fails these tests."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest
from playwright.sync_api import sync_playwright
from service_harness import ARTIFACTS, PAIR_TIMEOUT_S

import omnipolar as op

CHROMIUM = Path(shutil.which("chromium") or "/usr/bin/chromium")
# Chromium's own traffic off (component updates, safe browsing, metrics, field trials), so that
# every request the tests see is the page's.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-domain-reliability",
    "--disable-client-side-phishing-detection",
    "--disable-sync",
    "--disable-default-apps",
    "--no-first-run",
    "--no-default-browser-check",
    "--metrics-recording-only",
    "--disable-field-trial-config",
]


def wait_js(page, expression: str, timeout_ms: float = 20000) -> None:
    """Poll ``expression`` until truthy. (Playwright's wait_for_function compiles its predicate
    with eval, which the page's Content-Security-Policy rightly forbids.)"""
    deadline = time.monotonic() + timeout_ms / 1000
    while not page.evaluate(f"() => Boolean({expression})"):
        if time.monotonic() > deadline:
            pytest.fail(f"not true within {timeout_ms} ms: {expression}")
        page.wait_for_timeout(50)


@pytest.fixture(scope="module")
def browser():
    if not CHROMIUM.is_file():
        pytest.fail(f"no Chromium at {CHROMIUM}: scripts/setup.sh installs it (Debian's chromium)")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS)
        yield browser
        browser.close()


def test_capture_compute_and_click_draws_the_conic(server, browser, tmp_path):
    page = browser.new_page(viewport={"width": 1400, "height": 1500})
    errors = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(server.url + "/", wait_until="domcontentloaded")
    page.wait_for_selector("body[data-ready=true]", timeout=20000)
    # The live view streams: the <img> has decoded a frame.
    wait_js(page, "document.getElementById('live').naturalWidth > 0", timeout_ms=20000)

    page.fill("#rail-mm", "0")
    page.fill("#turntable-deg", "0")
    page.click("#move")
    wait_js(page, "!document.getElementById('move').disabled", timeout_ms=20000)
    page.click("#capture-a")
    wait_js(page, "document.getElementById('image-a').naturalWidth === 1024", timeout_ms=20000)
    page.fill("#rail-mm", "120")
    page.fill("#turntable-deg", "20")
    page.click("#move")
    wait_js(
        page,
        "document.getElementById('rig-position').textContent.includes('rail_mm = 120.00')",
        timeout_ms=20000,
    )
    page.click("#capture-b")
    wait_js(page, "document.getElementById('image-b').naturalWidth === 1024", timeout_ms=20000)
    page.click("#compute")
    page.wait_for_selector("body[data-pair-id]", timeout=PAIR_TIMEOUT_S * 1000)
    pair_id = page.get_attribute("body", "data-pair-id")
    assert int(page.get_attribute("#histogram", "data-count")) > 50  # inlier residuals drawn
    assert page.locator("#overlay-a circle.match.inlier").count() > 50
    assert page.inner_text("#err-rot") not in ("–", "n/a")

    # Click an inlier of A, at its place on screen.
    with server.client() as c:
        result = c.get(f"/api/pairs/{pair_id}").json()["result"]
    k = int(np.flatnonzero(result["inliers"])[len(result["u_a"]) // 4 % sum(result["inliers"])])
    u, v = result["u_a"][k]
    box = page.locator("#overlay-a").bounding_box()
    page.mouse.click(
        box["x"] + (u + 0.5) * box["width"] / 1024, box["y"] + (v + 0.5) * box["height"] / 1024
    )
    page.wait_for_selector("#conic-b", timeout=10000)

    path = page.locator("#conic-b")
    assert path.get_attribute("data-kind") in {"ellipse", "hyperbola", "parabola", "lines"}
    assert int(path.get_attribute("data-points")) > 10
    # The drawn path is the conic of the clicked pixel, and passes by its match in B.
    clicked = np.array([float(x) for x in path.get_attribute("data-source").split(",")])
    # The screen -> pixel mapping is good to the click's quantum: Chromium delivers clientX/Y in
    # whole CSS pixels, each 1024 / width image pixels (2.005 px seen at this layout, loaded).
    css_px = 1024 / box["width"]
    assert np.hypot(*(clicked - (u, v))) < np.hypot(css_px, css_px) + 0.01, (clicked, (u, v))
    d = path.get_attribute("d")
    points = np.array(
        [[float(x) for x in p.split(",")] for p in d.replace("M", " ").replace("L", " ").split()]
    )
    with server.client() as c:
        conic = np.array(
            c.get(f"/api/pairs/{pair_id}/conic", params={"u": clicked[0], "v": clicked[1]}).json()[
                "conic"
            ]
        )
    assert np.max(np.abs(op.conic_distance(conic, points))) < 0.05  # 2-decimal path coords
    gap = np.min(np.hypot(*(points - np.array(result["u_b"][k])).T))
    assert gap < 10.0, gap  # the arc passes by u_b (sampled every few px)
    assert int(page.get_attribute("#overlay-b g.epipoles", "data-count")) >= 1
    assert int(page.get_attribute("#overlay-a g.epipoles", "data-count")) >= 1
    assert errors == []

    shot = tmp_path / "page.png"
    page.screenshot(path=str(shot), full_page=True)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(shot, ARTIFACTS / "page.png")
    assert shot.stat().st_size > 50000
    page.close()


def test_docs_render_every_operation_offline(server, browser):
    """/docs is Swagger UI with its files served by the app: it renders the API's operations
    under the pages' Content-Security-Policy, and no request goes anywhere but this server."""
    here = urlsplit(server.url).netloc
    context = browser.new_context()
    requested: list[str] = []
    elsewhere: list[str] = []

    def route(request_route) -> None:
        url = request_route.request.url
        requested.append(url)
        if urlsplit(url).scheme in ("http", "https", "ws", "wss") and urlsplit(url).netloc != here:
            elsewhere.append(url)
            request_route.abort()  # recorded and refused: the test fails below
        else:
            request_route.continue_()

    context.route("**/*", route)
    page = context.new_page()
    problems: list[str] = []
    page.on("pageerror", lambda error: problems.append(f"page error: {error}"))
    page.on(
        "console",
        lambda message: (
            problems.append(f"console: {message.text}")
            if message.type == "error"  # a CSP violation is reported here too
            else None
        ),
    )
    try:
        page.goto(server.url + "/docs", wait_until="domcontentloaded")
        page.wait_for_selector("body[data-ready=true]", timeout=20000)
        page.wait_for_selector(".opblock", timeout=20000)
        with server.client() as c:
            spec = c.get("/openapi.json").json()
        operations = sum(
            1
            for path in spec["paths"].values()
            for method in path
            if method in ("get", "post", "put")
        )
        assert page.locator(".opblock").count() == operations > 15
        shown = page.locator(".opblock-summary-path").all_inner_texts()
        assert "/api/pairs/{pair_id}/conic" in [t.replace("\u200b", "") for t in shown]
        # Open one operation: its parameters come from the schema.
        page.locator("#operations-pairs-pair_conic_api_pairs__pair_id__conic_get").click()
        page.wait_for_selector(".parameters", timeout=10000)
        names = page.locator(".parameters .parameter__name").all_inner_texts()
        assert {n.split()[0].strip("*") for n in names} >= {"pair_id", "u", "v", "source"}
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "docs.png"))
    finally:
        context.close()
    assert elsewhere == [], elsewhere
    assert problems == [], problems
    assert any(u.endswith("/docs/swagger-ui-bundle.js") for u in requested), requested
    assert any(u.endswith("/openapi.json") for u in requested), json.dumps(requested)


def test_set_position_button_states_where_the_rig_is(server, browser):
    page = browser.new_page()
    page.goto(server.url + "/", wait_until="domcontentloaded")
    page.wait_for_selector("body[data-ready=true]", timeout=20000)
    page.fill("#rail-mm", "100")
    page.fill("#turntable-deg", "10")
    try:
        page.click("#zero")
        wait_js(
            page,
            "document.getElementById('rig-position').textContent"
            " === 'rail_mm = 100.00, turntable_deg = 10.00'",
        )
    finally:
        with server.client() as c:  # the shared lab back in machine coordinates
            assert c.post("/api/rig/home").status_code == 200
