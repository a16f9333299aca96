"""The `omnipolar` command: one sub-command per job of the appliance.

This is the composition root (docs/design.md §1): the one module that gathers the commands of
the application, the rig and the service. Every sub-command reports failure the same way: its
``run`` raises ``ValueError`` (bad input) or ``OSError`` (a device, a file, the network; the rig's
and the capture's errors are ``OSError``s), and ``main`` prints ``omnipolar COMMAND: error: ...``
and exits with 2; Ctrl-C exits with 130.
"""

from __future__ import annotations

import argparse
import sys

from omnipolar.app import (
    align_cli,
    batch,
    calibrate_cli,
    capture_cli,
    demo,
    rig_model_cli,
    session,
    sweep,
)
from omnipolar.app.image_buffers import keep_image_buffers
from omnipolar.rig import cli as rig_cli
from omnipolar.service import cli as service_cli


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="omnipolar",
        description="Capture, calibration and epipolar geometry for central catadioptric "
        "cameras (Svoboda & Pajdla, IJCV 2002).",
        epilog="Run 'omnipolar COMMAND --help' for the options of one command.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    session.register(commands)
    demo.register(commands)
    capture_cli.register(commands)
    calibrate_cli.register(commands)
    sweep.register(commands)
    batch.register(commands)
    rig_model_cli.register(commands)
    align_cli.register(commands)
    rig_cli.register(commands, argv)
    service_cli.register(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser(argv).parse_args(argv)
    keep_image_buffers()  # without it a pair at full resolution cost 13-15 % more CPU
    try:
        return int(args.run(args) or 0)
    except (ValueError, OSError) as error:
        print(f"omnipolar {args.command}: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"omnipolar {args.command}: interrupted", file=sys.stderr)
        return 130
