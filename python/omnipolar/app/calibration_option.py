"""The ``--calibration FILE`` option of the commands that run a camera (session, serve, align):
the camera record to use as the lab's camera (omnipolar.camera_record; the camera.json that
``omnipolar calibrate --out DIR`` writes). OpenCV omnidir and Kalibr YAML files are read too,
through their conversion to the record (omnipolar.calib.read_camera_file)."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = (
    "camera record to use as the camera (the camera.json of omnipolar calibrate, or an "
    "OpenCV omnidir / Kalibr YAML); the sim renders through it. Default: the paper's camera"
)


def add_calibration_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--calibration", type=Path, default=None, metavar="FILE", help=HELP)


def read_calibration(path) -> object | None:
    """The CameraRecord in `path` (None for None); ValueError / OSError name what is wrong."""
    if path is None:
        return None
    from omnipolar.calib import read_camera_file

    return read_camera_file(path)


def lab_options_of(record) -> dict:
    """open_lab's options for a CameraRecord (or None: the defaults): the camera, and the image
    size it was calibrated at when the record knows it."""
    if record is None:
        return {}
    options = {"camera": record.camera}
    if record.image_size is not None:
        options["image_size"] = tuple(record.image_size)
    return options
