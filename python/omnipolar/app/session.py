"""`omnipolar session`: one two-view session on the bench, end to end.

Opens the camera and the rig (by default the simulated camera following an emulated GRBL rail
and turntable on a pseudo-terminal), homes, captures frame A, moves the rig (a rail translation
and a turntable rotation), captures frame B, runs the pipeline (features -> robust E -> Ceres
refinement -> conics), prints E, R, t beside the motion the rig reports, and writes to the
output folder: frame_a.png, frame_b.png, report.json, report.html (the paper's Figs. 8 and 9:
both frames, the inlier matches, the epipolar conics of a few points with their physical arcs
and both epipoles, the residual histogram).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from omnipolar import pipeline
from omnipolar.app.calibration_option import (
    add_calibration_option,
    lab_options_of,
    read_calibration,
)
from omnipolar.app.downscale_option import add_downscale_option
from omnipolar.app.lab import open_lab
from omnipolar.app.rig_model_option import add_rig_model_argument, rig_model_from
from omnipolar.camera_record import camera_record_to_dict
from omnipolar.metrics import angle_deg, rotation_error_deg

CONIC_POINTS = 4


def run_session(
    out_dir: Path,
    camera_uri: str | None,
    rig_url: str | None,
    start: dict[str, float],
    move: dict[str, float],
    options: pipeline.PairOptions,
    rig_model=None,
    calibration=None,
) -> dict:
    """``calibration``: a CameraRecord (--calibration FILE) to use as the lab's camera, which
    the sim then renders through; None: the sim's camera (the paper's)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    steps = tqdm(total=6, desc="session", unit="step", leave=False)
    with open_lab(camera_uri, rig_url, rig_model=rig_model, **lab_options_of(calibration)) as lab:
        steps.set_postfix_str("homing")
        lab.home()
        lab.move(**start)
        steps.update()
        steps.set_postfix_str("frame A")
        shot_a = lab.capture()
        steps.update()
        steps.set_postfix_str("moving")
        lab.move(**{axis: start[axis] + move[axis] for axis in move})
        steps.update()
        steps.set_postfix_str("frame B")
        shot_b = lab.capture()
        steps.update()
        cam = lab.camera
        rig_R, rig_t = lab.rig_motion(shot_a.position, shot_b.position)
        camera_uri = lab.camera_uri
    steps.set_postfix_str("pipeline")
    points = conic_points(cam, shot_a.image.shape)
    result = pipeline.estimate_pair(
        shot_a.image,
        shot_b.image,
        cam,
        cam,
        points=points,
        options=options,
        progress=lambda stage, _: steps.set_postfix_str(stage),
    )
    steps.update()
    frames = []
    for name, shot in (("frame_a.png", shot_a), ("frame_b.png", shot_b)):
        Image.fromarray(shot.image).save(out_dir / name)  # lossless PNG
        frames.append(name)
    report = build_report(result, rig_R, rig_t, shot_a, shot_b, frames, camera_uri, rig_url)
    # The camera E was computed with, as a camera record of the frames' size.
    height, width = shot_a.image.shape[:2]
    report["camera"] = camera_record_to_dict(cam, image_size=(width, height))
    (out_dir / "report.json").write_text(json.dumps(report, indent=1))
    from omnipolar.app.session_report import write_html

    write_html(out_dir, report, result, shot_a.image, shot_b.image, cam)
    steps.update()
    steps.close()
    return report


def conic_points(cam, shape: tuple[int, ...]) -> np.ndarray:
    """A few pixels of frame A spread around the annulus, at mid elevation (70 % of the rim's
    radius; a camera without a rim, as the unified model and any record without rim_radius_mm,
    is taken to fill the smaller side of the image)."""
    height, width = shape[:2]
    rim = cam.rim_pixels(360)
    if len(rim):
        centre = rim.mean(axis=0)
        radius = 0.7 * np.median(np.linalg.norm(rim - centre, axis=1))
    else:
        centre = np.asarray(cam.K)[:2, 2]
        radius = 0.7 * 0.5 * min(width, height)
    azimuths = np.linspace(0.0, 2.0 * math.pi, CONIC_POINTS, endpoint=False) + 0.4
    points = centre + radius * np.stack([np.cos(azimuths), np.sin(azimuths)], axis=1)
    return np.clip(points, 0.0, [width - 1.0, height - 1.0])


def build_report(
    result: pipeline.PairResult,
    rig_R: np.ndarray,
    rig_t: np.ndarray,
    shot_a,
    shot_b,
    frames: list[str],
    camera_uri: str,
    rig_url: str | None,
) -> dict:
    report = result.to_dict()
    baseline_mm = float(np.linalg.norm(rig_t))
    report.update(
        {
            "rig_R": rig_R.tolist(),
            "rig_t": (rig_t / baseline_mm).tolist() if baseline_mm > 0 else rig_t.tolist(),
            "rig_baseline_mm": baseline_mm,
            "rig_positions": [shot_a.position, shot_b.position],
            "position_statements": [shot_a.position_statement, shot_b.position_statement],
            "rotation_error_deg": rotation_error_deg(result.R, rig_R),
            "translation_error_deg": angle_deg(result.t, rig_t) if baseline_mm > 0 else None,
            "inliers": result.num_inliers,
            "inlier_mask": report.pop("inliers"),
            "frames": frames,
            "camera_uri": camera_uri,
            "rig_url": rig_url or "emulated GRBL on a pty",
        }
    )
    return report


def print_summary(report: dict, out_dir: Path) -> None:
    def matrix(name: str, rows) -> None:
        for k, row in enumerate(rows):
            label = name if k == 1 else ""
            print(f"  {label:>6} [" + "  ".join(f"{v:+.5f}" for v in row) + "]")

    print(
        f"omnipolar session: {report['matches']} matches, {report['inliers']} inliers, "
        f"median residual {report['median_residual_px']:.3f} px"
    )
    matrix("E", report["E"])
    print("  estimated motion                      rig's motion")
    for k in range(3):
        est = "  ".join(f"{v:+.5f}" for v in report["R"][k])
        rig = "  ".join(f"{v:+.5f}" for v in report["rig_R"][k])
        print(f"  {'R' if k == 1 else ' '} [{est}]   [{rig}]")
    est_t = "  ".join(f"{v:+.5f}" for v in report["t"])
    rig_t = "  ".join(f"{v:+.5f}" for v in report["rig_t"])
    print(f"  t [{est_t}]   [{rig_t}]  (rig baseline {report['rig_baseline_mm']:.1f} mm)")
    trans = report["translation_error_deg"]
    print(
        f"  rotation error {report['rotation_error_deg']:.3f} deg "
        f"(sigma {report['sigma_rotation_deg']:.3f}), translation direction error "
        + (
            f"{trans:.3f} deg (sigma {report['sigma_translation_deg']:.3f})"
            if trans is not None
            else "undefined (no baseline)"
        )
    )
    timings = ", ".join(f"{k} {v:.1f} ms" for k, v in report["timings_ms"].items())
    print(f"  time: {timings}")
    print(f"  wrote {out_dir / 'report.html'} and {out_dir / 'report.json'}")


def _axis_values(text: str, what: str) -> dict[str, float]:
    values = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, _, value = item.partition("=")
        try:
            values[name.strip()] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{what} must look like rail_mm=150,turntable_deg=15, got {text!r}"
            ) from None
        if not math.isfinite(values[name.strip()]):
            raise argparse.ArgumentTypeError(f"{what}: {name} must be finite")
    return values


def register(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "session",
        help="a two-view session: capture, move the rig, capture, E and conics",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n  omnipolar session                       # sim camera + emulated rig\n"
        "  omnipolar session --camera aravis://192.168.1.20 --rig /dev/ttyUSB0 \\\n"
        "      --calibration out/calib/camera.json   # the camera omnipolar calibrate wrote\n"
        "  omnipolar session --move rail_mm=200,turntable_deg=-10 --out out/s2",
    )
    parser.add_argument(
        "--camera",
        metavar="URI",
        default=None,
        help="camera URI (default: the simulator, following the rig)",
    )
    parser.add_argument(
        "--rig",
        metavar="URL",
        default=None,
        help="GRBL serial port or pyserial URL (default: an emulator on a pty)",
    )
    add_rig_model_argument(parser)
    parser.add_argument(
        "--start",
        type=lambda s: _axis_values(s, "--start"),
        default={"rail_mm": 100.0, "turntable_deg": 10.0},
        help="rig position of frame A (default rail_mm=100,turntable_deg=10)",
    )
    parser.add_argument(
        "--move",
        type=lambda s: _axis_values(s, "--move"),
        default={"rail_mm": 150.0, "turntable_deg": 15.0},
        help="rig move from A to B (default rail_mm=150,turntable_deg=15)",
    )
    parser.add_argument(
        "--detector",
        choices=("akaze", "sift"),
        default="akaze",
        help="feature detector (default akaze)",
    )
    parser.add_argument(
        "--threshold-px",
        type=float,
        default=2.0,
        help="inlier distance from the epipolar conics (default 2 px)",
    )
    add_downscale_option(parser, default=2)
    parser.add_argument(
        "--out", type=Path, default=Path("out/session"), help="output folder (default out/session)"
    )

    add_calibration_option(parser)

    def run(args: argparse.Namespace) -> int:
        options = pipeline.PairOptions(
            detector=args.detector, threshold_px=args.threshold_px, downscale=args.downscale
        )
        report = run_session(
            args.out,
            args.camera,
            args.rig,
            args.start,
            args.move,
            options,
            rig_model=rig_model_from(args.rig_model),
            calibration=read_calibration(args.calibration),
        )
        print_summary(report, args.out)
        return 0

    parser.set_defaults(run=run)
