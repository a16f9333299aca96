"""`omnipolar devices` and `omnipolar capture`: list cameras, record frames to a folder."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _devices(args: argparse.Namespace) -> int:
    from omnipolar import capture

    found = capture.devices()
    if args.json:
        print(json.dumps(found, indent=1))
        return 0
    print("compiled backends: " + ", ".join(f"{s}://" for s, _ in capture.backends()))
    if not found:
        print("no devices found (sim:// and replay://<folder> need no hardware)")
    for device in found:
        print(f"  {device['uri']:<40} {device['backend']:<10} {device['model']}")
    return 0


def _settings(args: argparse.Namespace) -> dict:
    names = ("width", "height", "pixel_format", "frame_rate_hz", "exposure_us", "gain_db")
    return {name: getattr(args, name) for name in names if getattr(args, name) is not None}


def _capture(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from omnipolar import capture, files

    if args.count < 1:
        raise ValueError(f"--count must be >= 1, got {args.count}")
    args.out.mkdir(parents=True, exist_ok=True)
    written = 0
    with capture.open(args.device, **_settings(args)) as cam:
        files.write_atomic(
            args.out / "recording.json",
            json.dumps(
                {
                    "device": args.device,
                    "backend": cam.backend,
                    "model": cam.model,
                    "config": cam.config,
                },
                indent=1,
            ).encode(),
        )
        with tqdm(total=args.count, unit="frame", desc="capture", disable=args.quiet) as bar:
            while written < args.count:
                frame = cam.next_frame(timeout_ms=args.timeout_ms)
                if not frame.complete:
                    continue
                capture.save_frame(frame, str(args.out), written)
                written += 1
                bar.update(1)
        stats = cam.stats()
    print(
        f"wrote {written} frames to {args.out} (replay with replay://{args.out.resolve()}); "
        f"stats {stats}",
        file=sys.stderr if args.quiet else sys.stdout,
    )
    return 0


def register(commands: argparse._SubParsersAction) -> None:
    devices = commands.add_parser(
        "devices",
        help="list the cameras every backend sees",
        description="Lists the compiled capture backends and the devices they see now.",
    )
    devices.add_argument("--json", action="store_true", help="print JSON")
    devices.set_defaults(run=_devices)

    rec = commands.add_parser(
        "capture",
        help="record frames from a camera to a folder",
        description="Records N frames as lossless PNG files with a JSON sidecar each "
        "(timestamp, sequence, device, exposure, gain); replay://DIR plays them back bit-exact.",
        epilog="example: omnipolar capture --device sim:// --count 10 --out /tmp/run1",
    )
    rec.add_argument(
        "--device",
        required=True,
        help="device URI: sim://, aravis://<id-or-ip>, v4l2:///dev/videoN, "
        "libcamera://<id>, replay://<folder>",
    )
    rec.add_argument("--count", type=int, required=True, help="number of frames to record")
    rec.add_argument("--out", type=Path, required=True, help="output folder (created)")
    rec.add_argument("--width", type=int, help="pixels")
    rec.add_argument("--height", type=int, help="pixels")
    rec.add_argument(
        "--pixel-format", dest="pixel_format", choices=["Mono8", "Mono16", "RGB8", "BayerRG8"]
    )
    rec.add_argument("--fps", dest="frame_rate_hz", type=float, help="frame rate, Hz")
    rec.add_argument("--exposure-us", dest="exposure_us", type=float, help="exposure, us")
    rec.add_argument("--gain-db", dest="gain_db", type=float, help="gain, dB")
    rec.add_argument(
        "--timeout-ms", type=int, default=2000, help="longest wait for one frame (default 2000 ms)"
    )
    rec.add_argument("--quiet", action="store_true", help="no progress bar")
    rec.set_defaults(run=_capture)
