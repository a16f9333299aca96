"""The camera record end to end: `omnipolar calibrate` on a real set writes camera.json, a real
server takes it as it is (PUT /api/calibration) and gives it back equal (GET), and
`omnipolar serve --calibration camera.json` runs its lab on that camera."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from service_harness import start_server

import omnipolar as op
from omnipolar.app.cli import main as omnipolar_main

# The real sets are found by the one module that knows where they are (tests/python).
_spec = importlib.util.spec_from_file_location(
    "shared_data", Path(__file__).resolve().parents[1] / "python" / "shared_data.py"
)
_shared = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_shared)
VMR = _shared.DATA / "ocamcalib_vmr"


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory) -> Path:
    """camera.json of `omnipolar calibrate` on the VMR set: unified model with the radial-
    tangential distortion fitted (the case whose report.json the service used to refuse)."""
    out = tmp_path_factory.mktemp("vmr")
    code = omnipolar_main(
        [
            "calibrate",
            str(VMR),
            "--board",
            "6x7",
            "--square-mm",
            "30",
            "--model",
            "unified",
            "--distortion",
            "radtan",
            "--out",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    return out / "camera.json"


def test_calibrate_writes_the_record_with_its_lens_size_and_rim(calibrated):
    record = op.load_camera_record(calibrated)
    assert record.camera.model == "unified"
    assert record.image_size == (1024, 768)
    assert any(abs(k) > 1e-4 for k in record.camera.distortion), record.camera.distortion
    assert record.rim is not None and record.rim.radius > 100
    report = json.loads((calibrated.parent / "report.json").read_text())
    np.testing.assert_array_equal(record.camera.K, report["calibration"]["K"])
    assert list(record.camera.distortion) == report["calibration"]["distortion"]


def test_put_takes_the_calibrated_record_and_get_gives_it_back_equal(calibrated, tmp_path):
    server = start_server(tmp_path / "data")
    try:
        text = calibrated.read_text()
        with server.client() as c:
            put = c.put(
                "/api/calibration",
                params={"camera_id": "vmr-bench", "source": "omnipolar calibrate"},
                content=text,
                headers={"Content-Type": "application/json"},
            )
            assert put.status_code == 200, put.text
            got = c.get("/api/calibration", params={"camera_id": "vmr-bench"}).json()
        assert got["id"] == put.json()["id"] and got["source"] == "omnipolar calibrate"
        assert got["camera"] == json.loads(text)
    finally:
        server.stop()
    # The store kept it: a new server on the same data folder serves the same record.
    again = start_server(tmp_path / "data")
    try:
        with again.client() as c:
            kept = c.get("/api/calibration", params={"camera_id": "vmr-bench"}).json()
        assert kept["camera"] == json.loads(text)
    finally:
        again.stop()


def test_serve_with_calibration_runs_the_lab_on_that_camera(calibrated, tmp_path):
    server = start_server(tmp_path / "data", calibration_file=calibrated)
    try:
        with server.client() as c:
            devices = c.get("/api/devices").json()
            in_use = c.get("/api/calibration").json()
        assert in_use["camera"] == json.loads(calibrated.read_text())
        assert in_use["source"] == f"--calibration {calibrated}"
        assert devices["image_size_px"] == [1024, 768]  # the sim renders at the record's size
        lab_camera = server.ctx.devices.lab.camera
        assert lab_camera.distortion == op.load_camera(calibrated).distortion
    finally:
        server.stop()


def test_serve_refuses_a_bad_calibration_file(tmp_path, capsys):
    bad = tmp_path / "camera.json"
    bad.write_text(json.dumps({"format": "omnipolar-camera", "version": 7}))
    code = omnipolar_main(["serve", "--data", str(tmp_path), "--calibration", str(bad)])
    assert code == 2
    assert "version 7 is not supported" in capsys.readouterr().err


def test_a_calibration_stored_before_the_record_is_served_as_one(tmp_path):
    """A data folder written before the camera record holds the older calibration JSON; it is
    served as a record (without distortion) with the same camera."""
    from omnipolar.service.store import Store

    K = [[1300.0, 0.0, 511.5], [0.0, 1300.0, 511.5], [0.0, 0.0, 1.0]]
    older = {
        "model": "hyperbolic",
        "mirror_params": [28.1, 23.4],
        "K": K,
        "Rc": None,
        "rim_radius_mm": 30.0,
    }
    store = Store(tmp_path / "data")
    store.add_calibration("old-bench", older, "before the record")
    store.close()
    server = start_server(tmp_path / "data")
    try:
        with server.client() as c:
            got = c.get("/api/calibration", params={"camera_id": "old-bench"}).json()
    finally:
        server.stop()
    record = got["camera"]
    assert record["format"] == "omnipolar-camera" and record["version"] == 1
    assert record["parameters"] == {"a_mm": 28.1, "b_mm": 23.4} and record["K"] == K
    assert record["distortion"] == {"model": "radtan", "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0}
    assert record["rim_radius_mm"] == 30.0 and record["image_size_px"] is None
