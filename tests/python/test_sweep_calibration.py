"""`omnipolar sweep --calibration FILE`: the lab's camera record is the sweep's camera, at the
image size it was calibrated at; the sim renders through it, sweep.json keeps it and
`omnipolar batch` sends it with every pair."""

from __future__ import annotations

import json
import sqlite3

import pytest
from sweep_helpers import omnipolar

import omnipolar as op
from omnipolar.app.batch import batch_tasks
from omnipolar.app.camera_payload import camera_payload, scaled_camera
from omnipolar.app.sweep_files import read_sweep
from omnipolar.camera_record import camera_record_from_dict
from omnipolar.cameras import paper_camera

# A lens the paper's camera does not have, at half the paper's size and cropped to 4:3.
LENS = (-0.05, 0.01, 0.001, -0.001)
SIZE = (512, 384)
GRID = ["--rail", "0:100:100", "--turntable", "0:15:15"]  # 2 x 2 poses
RAIL_PAIRS = [(0, 2), (0, 3), (1, 2), (1, 3)]  # the others only turn: no baseline to estimate


@pytest.fixture(scope="module")
def lens_record(tmp_path_factory):
    paper = camera_payload(paper_camera())
    paper["distortion"] = dict(zip(("model", "k1", "k2", "p1", "p2"), ("radtan", *LENS)))
    camera = scaled_camera(camera_record_from_dict(paper).camera, 0.5)
    path = tmp_path_factory.mktemp("camera") / "camera.json"
    op.save_camera(camera, path, image_size=SIZE)
    return path


def test_the_sweep_keeps_the_calibrated_camera_and_the_batch_sends_it(tmp_path, lens_record):
    out = tmp_path / "sweep"
    omnipolar("sweep", "--out", str(out), *GRID, "--calibration", str(lens_record), "--quiet")
    manifest = json.loads((out / "sweep.json").read_text())
    believed = op.load_camera(lens_record)
    assert manifest["camera"] == camera_payload(believed, image_size=SIZE)
    assert manifest["devices"]["image_size_px"] == list(SIZE)
    for sidecar in sorted(out.glob("frame_*.json")):
        meta = json.loads(sidecar.read_text())
        assert (meta["width"], meta["height"]) == SIZE

    sweep = read_sweep(out)
    task = batch_tasks(sweep, RAIL_PAIRS[:1], {})[0]
    assert task["camera"] == manifest["camera"]  # what each pair's worker rebuilds
    omnipolar("batch", str(out), "--workers", "1", "--quiet")
    with sqlite3.connect(out / "pairs.sqlite") as db:
        done = db.execute("SELECT a, b FROM pairs WHERE status = 'ok' ORDER BY a, b").fetchall()
    assert done == RAIL_PAIRS


def test_a_size_other_than_the_calibrations_is_refused(tmp_path, lens_record):
    run = omnipolar(
        "sweep", "--out", str(tmp_path / "s"), *GRID, "--calibration", str(lens_record),
        "--size", "1024", check=False,
    )  # fmt: skip
    assert run.returncode == 2
    assert "calibrated at 512x384 px" in run.stderr, run.stderr
    assert not (tmp_path / "s" / "sweep.json").exists()


def test_resuming_with_another_camera_is_refused(tmp_path, lens_record):
    out = tmp_path / "sweep"
    plan = ["--rail", "0", "--turntable", "0"]  # one pose
    omnipolar("sweep", "--out", str(out), *plan, "--calibration", str(lens_record), "--quiet")
    run = omnipolar("sweep", "--out", str(out), *plan, "--size", "512", "--quiet", check=False)
    assert run.returncode == 2 and "its camera differ" in run.stderr, run.stderr
