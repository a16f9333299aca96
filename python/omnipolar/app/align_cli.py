"""`omnipolar align`: the camera's misplacement against its mirror, live (the paper's Fig. 7).

    omnipolar align                           # the lab's sim, its room's boards; Ctrl-C stops
    omnipolar align --once --json                    # one estimate as JSON
    omnipolar align --camera aravis://10.0.0.7 --target lab_target.toml
    omnipolar align --calibration out/calib/camera.json   # believe a calibrated lens
    omnipolar align --fit-distortion --once --json --save-camera camera.json   # an unknown lens

The live loop prints one line per frame: the estimated offset (mm) and tilt (deg) with their
sigmas, and the advice, which names a move only for what the frame determines. ``--once --json``
prints one object: offset_mm [3], tilt_deg [2], sigma_offset_mm [3], sigma_tilt_deg [2],
determined [5 bools], advice [strings], aligned (bool), in the sim's convention
(omnipolar.calib.alignment). A sim:// camera's target defaults to its room's boards, placed by
the frame's pose; another camera's target is a file (omnipolar.calib.target) in the mirror
frame, and without one only the rim and the camera's reflection are used.

--fit-distortion estimates the lens's distortion with the misplacement from the target's corners
(a lens no one has calibrated; the JSON then also has distortion [4] and sigma_distortion [4]),
and --save-camera FILE writes the camera believed with that lens as a camera record, for
`omnipolar session --calibration FILE` (README "A lab's day", docs/design.md §7).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

DEFAULT_CAMERA = "sim://?scene=room&noise=1"
SUMMARY_EVERY_S = 5.0


def _sim_scene(uri: str) -> str | None:
    """The scene of a sim:// URI, or None for another camera."""
    parts = urlsplit(uri)
    if parts.scheme != "sim":
        return None
    return parse_qs(parts.query).get("scene", ["room"])[-1]


def _believed_camera(args: argparse.Namespace):
    """The camera model the software believes in, and the lens distortion to give align_to_target
    (None: the camera's own). --calibration's record is believed as it is, distortion included;
    a second distortion on top of a calibrated one would be a guess about which is right."""
    from omnipolar.cameras import paper_camera

    if args.calibration is None:
        return paper_camera(), args.distortion
    from omnipolar.app.calibration_option import read_calibration

    camera = read_calibration(args.calibration).camera
    if camera.model not in ("hyperbolic", "elliptic") or camera.rim_radius is None:
        raise ValueError(
            f"--calibration {args.calibration}: alignment needs a hyperbolic or elliptic camera "
            f"with its rim (rim_radius_mm), got a {camera.model} camera"
            + (" without a rim" if camera.model in ("hyperbolic", "elliptic") else "")
            + " (omnipolar calibrate --model hyperbolic --mirror-scale-mm A --rim-radius-mm R)"
        )
    if args.distortion is not None and any(v != 0.0 for v in camera.distortion):
        raise ValueError(
            f"--calibration {args.calibration} already has a lens distortion "
            f"{[float(v) for v in camera.distortion]}, and --distortion "
            f"{list(args.distortion)} was given too: give one of them"
        )
    return camera, args.distortion


def _distortion(text: str):
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 4 or not all(v == v and abs(v) != float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"expected k1,k2,p1,p2 (4 finite numbers), got {text!r}")
    return values


def _line(report) -> str:
    def pm(values, sigmas):
        return ", ".join(
            f"{v:+.3f}±{s:.3f}" if s < 1e3 else f"{v:+.3f}±inf" for v, s in zip(values, sigmas)
        )

    return (
        f"offset ({pm(report.offset_mm, report.sigma_offset_mm)}) mm · tilt "
        f"({pm(report.tilt_deg, report.sigma_tilt_deg)}) deg · "
        + ("ALIGNED" if report.aligned else "; ".join(report.advice))
    )


def _run(args: argparse.Namespace) -> int:
    from omnipolar import calib, capture

    camera, distortion = _believed_camera(args)
    scene = _sim_scene(args.camera)
    if args.target is not None:
        target = calib.load_target(args.target)
    elif scene is not None:
        target = calib.sim_target(scene)
    else:
        target = None
    if args.count < 0:
        raise ValueError(f"--count must be >= 0, got {args.count}")
    # The sim renders a frame when asked (a software trigger): free-running it would spend the
    # cores on frames the loop never reads. A real camera free-runs; the loop takes its latest.
    settings = {"camera": camera, "trigger": "software"} if scene is not None else {}
    if args.save_camera is not None and not args.once:
        raise ValueError("--save-camera needs --once (the camera of one estimate)")
    with capture.open(args.camera, **settings) as device:
        shape = []

        def estimate(previous):
            if scene is not None:
                device.trigger()
            frame = device.next_frame(timeout_ms=args.timeout_ms)
            shape[:] = frame.array.shape[:2]
            pose = None
            if scene is not None and target is not None and args.target is None:
                meta = device.frame_meta(frame.sequence)
                if meta is None:
                    raise OSError(f"sim frame {frame.sequence} has no pose any more")
                pose = (meta["R"], meta["t"])
            return calib.align_to_target(
                camera,
                frame.array,
                target,
                pose=pose,
                distortion=distortion,
                previous=previous,
                fit_distortion=args.fit_distortion,
            )

        if args.once:
            report = estimate(None)
            _save_camera(args, camera, report, image_size=(shape[1], shape[0]))
            if args.json:
                print(json.dumps(report.to_json()))
            else:
                print(_line(report))
                for note in report.notes:
                    print(f"  note: {note}")
            return 0
        return _live(args, estimate)


def _save_camera(args: argparse.Namespace, camera, report, image_size) -> None:
    """--save-camera FILE: the believed camera with the lens this estimate fitted (or the one it
    believed), as a camera record: what the lab knows of its camera after aligning."""
    if args.save_camera is None:
        return
    from omnipolar.camera_record import save_camera
    from omnipolar.cameras import with_lens_and_rim

    lens = report.distortion if report.distortion is not None else camera.distortion
    if report.distortion is None and args.distortion is not None:
        lens = args.distortion
    believed = with_lens_and_rim(camera, distortion=lens)
    save_camera(believed, args.save_camera, image_size=image_size)


def _live(args: argparse.Namespace, estimate) -> int:
    """Prints an estimate per frame until Ctrl-C (or --count), with the rate now and then."""
    report = None
    frames = 0
    started = last_summary = time.monotonic()
    try:
        while args.count == 0 or frames < args.count:
            report = estimate(report)
            frames += 1
            if args.json:
                print(json.dumps(report.to_json()), flush=True)
            else:
                print(_line(report), flush=True)
            now = time.monotonic()
            if not args.json and now - last_summary > SUMMARY_EVERY_S:
                print(f"# {frames / (now - started):.1f} estimates/s", flush=True)
                last_summary = now
    except KeyboardInterrupt:
        pass
    elapsed = max(time.monotonic() - started, 1e-9)
    print(
        f"# stopped after {frames} estimates, {frames / elapsed:.1f} estimates/s", file=sys.stderr
    )
    return 0


def register(commands: argparse._SubParsersAction) -> None:
    align = commands.add_parser(
        "align",
        help="the camera's misplacement against its mirror, and what to do about it",
        description="Estimates where the camera sits against its mirror (offset from the "
        "mirror's focus, mm, and tilt, deg) from the rim, the camera's own reflection and an "
        "alignment target in each frame, and advises the moves the frame determines.",
        epilog="example: omnipolar align --camera 'sim://?offset_mm=0.8,-0.6,1.5&tilt_deg=0.5,-0.3'"
        " --once --json",
    )
    align.add_argument(
        "--camera", default=DEFAULT_CAMERA, help=f"device URI (default {DEFAULT_CAMERA})"
    )
    align.add_argument(
        "--target",
        help="alignment target file (TOML, omnipolar.calib.target; default for sim://: the "
        "room's boards)",
    )
    align.add_argument(
        "--calibration",
        type=Path,
        metavar="FILE",
        help="the camera record (the camera.json of omnipolar calibrate, or an OpenCV omnidir / "
        "Kalibr YAML) the software believes in, its lens distortion included (default: the "
        "paper's camera)",
    )
    align.add_argument(
        "--distortion",
        type=_distortion,
        help="the lens's known distortion k1,k2,p1,p2 (OpenCV radial-tangential)",
    )
    align.add_argument(
        "--fit-distortion",
        action="store_true",
        help="estimate the lens's distortion with the misplacement, from the target's features "
        "(a lens not yet calibrated; starts from --distortion or the calibration's lens)",
    )
    align.add_argument(
        "--save-camera",
        type=Path,
        metavar="FILE",
        help="with --once: write the believed camera, with the lens fitted (--fit-distortion) or "
        "given, as a camera record",
    )
    align.add_argument("--once", action="store_true", help="one estimate, then exit")
    align.add_argument("--json", action="store_true", help="print JSON objects")
    align.add_argument(
        "--count", type=int, default=0, help="stop the live loop after N estimates (0: Ctrl-C)"
    )
    align.add_argument(
        "--timeout-ms", type=int, default=5000, help="longest wait for a frame (default 5000 ms)"
    )
    align.set_defaults(run=_run)
