"""`omnipolar sweep`: move the rig over a grid of rail and turntable positions (or a list of
positions) and record one frame per pose, with the rig's reported position and the time in
each frame's sidecar (docs/design.md §4).

The camera is the paper's (scaled to --size) or, with --calibration FILE, the lab's camera
record at the image size it was calibrated at; sweep.json keeps it, and `omnipolar batch`
computes every pair with it.

A sweep killed at any moment (even kill -9) and run again with the same command continues
where it stopped: each pose's frame is frame_<pose index>, recorded whole or not at all, and
the poses already recorded are skipped. A rig fault stops the sweep: the error names the pose
and the reason, and the frames recorded so far stay valid.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from omnipolar.app.calibration_option import add_calibration_option, read_calibration
from omnipolar.app.rig_model_option import add_rig_model_argument

DEFAULT_SIZE_PX = 1024


class SweepStopped(OSError):
    """The rig or the camera failed at a pose; the frames recorded before it are kept."""


def run_sweep(
    out_dir: Path,
    plan,
    *,
    camera_uri: str | None = None,
    rig_url: str | None = None,
    rig_model_path: Path | None = None,
    size_px: int | None = None,
    calibration=None,
    quiet: bool = False,
) -> dict:
    """Record every pose of ``plan`` not yet recorded in ``out_dir``; returns a summary.
    ``calibration``: a CameraRecord to use as the camera (default: the paper's camera at
    ``size_px``, default 1024 px)."""
    from tqdm import tqdm

    from omnipolar.app.camera_payload import camera_payload
    from omnipolar.app.lab import DEFAULT_RIG_MODEL, open_lab
    from omnipolar.app.sweep_files import commit_frame, open_sweep, write_recording_description
    from omnipolar.rig.model import RigModel

    camera, image_size = _sweep_camera(calibration, size_px)
    rig_model_toml = (
        Path(rig_model_path).read_text(encoding="utf-8") if rig_model_path else DEFAULT_RIG_MODEL
    )
    try:
        rig_model = RigModel.from_toml(rig_model_toml)
    except ValueError as error:
        raise ValueError(f"--rig-model {rig_model_path}: {error}") from error
    missing = {axis for pose in plan for axis in pose.target} - set(rig_model.axis_names)
    if missing:
        raise ValueError(
            f"the poses move axes {sorted(missing)} that the rig model does not have "
            f"(it has {rig_model.axis_names})"
        )
    devices = {"camera_uri": camera_uri, "rig_url": rig_url, "image_size_px": list(image_size)}
    sweep = open_sweep(
        out_dir, plan, rig_model_toml, camera_payload(camera, image_size=image_size), devices
    )
    done = set(sweep.frames())
    todo = [pose for pose in plan if pose.index not in done]
    summary = {"poses": len(plan), "already_recorded": len(done), "recorded": 0}
    if not todo:
        return summary
    with open_lab(
        camera_uri, rig_url, camera=camera, rig_model=rig_model, image_size=image_size
    ) as lab:
        write_recording_description(out_dir, lab.camera_description())
        lab.home()
        with tqdm(
            total=len(plan), initial=len(done), unit="pose", desc="sweep", disable=quiet
        ) as bar:
            for pose in todo:
                bar.set_postfix_str(", ".join(f"{k}={v:g}" for k, v in pose.target.items()))
                try:
                    lab.move(**pose.target)
                    shot = lab.capture()
                except OSError as error:  # RigError, CaptureError: the device failed
                    recorded = len(done) + summary["recorded"]
                    raise SweepStopped(
                        f"stopped at {pose.describe()}: {type(error).__name__}: {error}. "
                        f"{recorded} of {len(plan)} frames are recorded in {out_dir} and stay "
                        "valid; run the same command again to continue"
                    ) from error
                commit_frame(sweep, pose, shot)
                summary["recorded"] += 1
                bar.update(1)
    return summary


def _sweep_camera(calibration, size_px: int | None):
    """(camera, (width, height)): the record's camera at its own image size, or the paper's
    camera scaled to size_px (default DEFAULT_SIZE_PX)."""
    from omnipolar.app.camera_payload import scaled_camera
    from omnipolar.app.lab import IMAGE_SIZE_PX
    from omnipolar.cameras import paper_camera

    if size_px is not None and size_px < 64:
        raise ValueError(f"--size must be >= 64 px, got {size_px}")
    if calibration is None:
        size = size_px or DEFAULT_SIZE_PX
        return scaled_camera(paper_camera(), size / IMAGE_SIZE_PX), (size, size)
    if calibration.image_size is None:
        size = size_px or DEFAULT_SIZE_PX
        return calibration.camera, (size, size)
    if size_px is not None and (size_px, size_px) != tuple(calibration.image_size):
        width, height = calibration.image_size
        raise ValueError(
            f"--size {size_px}: the --calibration camera was calibrated at {width}x{height} px "
            "and is used at that size (leave out --size)"
        )
    return calibration.camera, tuple(calibration.image_size)


def _plan_from(args: argparse.Namespace):
    from omnipolar.app.sweep_plan import grid_plan, list_plan, parse_range, read_pose_list

    if args.poses is not None:
        if args.rail is not None or args.turntable is not None:
            raise ValueError("give either --poses FILE or --rail/--turntable, not both")
        return list_plan(read_pose_list(args.poses), args.repeat)
    if args.rail is None or args.turntable is None:
        raise ValueError("a grid sweep needs both --rail START:STOP:STEP and --turntable ...")
    return grid_plan(
        parse_range(args.rail, "--rail"), parse_range(args.turntable, "--turntable"), args.repeat
    )


def register(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "sweep",
        help="record one frame per pose over a grid of rail and turntable positions",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n"
        "  omnipolar sweep --out out/sweep --rail 0:300:50 --turntable 0:90:15\n"
        "  omnipolar sweep --out out/rep --rail 0:200:100 --turntable 0:30:15 --repeat 3\n"
        "  omnipolar sweep --out out/list --poses poses.csv   # header: rail_mm,turntable_deg",
    )
    parser.add_argument("--out", type=Path, required=True, help="sweep folder (created)")
    parser.add_argument("--rail", metavar="START:STOP:STEP", help="rail positions, mm")
    parser.add_argument("--turntable", metavar="START:STOP:STEP", help="turntable angles, deg")
    parser.add_argument(
        "--poses", type=Path, metavar="FILE", help="a CSV list of positions instead of a grid"
    )
    parser.add_argument(
        "--repeat", type=int, default=1, help="passes over the poses (repeatability; default 1)"
    )
    parser.add_argument("--camera", metavar="URI", default=None, help="camera URI (default: sim)")
    parser.add_argument(
        "--rig", metavar="URL", default=None, help="GRBL port or pyserial URL (default: emulator)"
    )
    add_rig_model_argument(parser)
    add_calibration_option(parser)
    parser.add_argument(
        "--size",
        type=int,
        default=None,
        metavar="PX",
        help=f"frame width and height, the paper's camera scaled to it (default "
        f"{DEFAULT_SIZE_PX}; with --calibration the record's image size)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")

    def run(args: argparse.Namespace) -> int:
        plan = _plan_from(args)
        summary = run_sweep(
            args.out,
            plan,
            camera_uri=args.camera,
            rig_url=args.rig,
            rig_model_path=args.rig_model,
            size_px=args.size,
            calibration=read_calibration(args.calibration),
            quiet=args.quiet,
        )
        print(
            f"omnipolar sweep: {summary['poses']} poses, {summary['already_recorded']} recorded "
            f"before, {summary['recorded']} now, in {args.out}",
            file=sys.stderr if args.quiet else sys.stdout,
        )
        return 0

    parser.set_defaults(run=run)
