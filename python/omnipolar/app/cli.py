"""The `omnipolar` command: one sub-command per job of the appliance."""

from __future__ import annotations

import argparse
import sys


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="omnipolar",
        description="Capture, calibration and epipolar geometry for central catadioptric "
        "cameras (Svoboda & Pajdla, IJCV 2002).",
        epilog="Run 'omnipolar COMMAND --help' for the options of one command.",
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    from omnipolar import capture_cli, demo, session

    session.register(commands)
    demo.register(commands)
    capture_cli.register(commands)
    from omnipolar.calib import cli as calib_cli

    calib_cli.register(commands)
    try:
        from omnipolar.rig import cli as rig_cli
    except ImportError:  # the rig layer needs pyserial
        rig_cli = None
    if rig_cli is not None:
        rig_cli.register(commands, argv)
    try:
        from omnipolar.service import cli as service_cli
    except ImportError:  # the service needs FastAPI and uvicorn
        service_cli = None
    if service_cli is not None:
        service_cli.register(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser(argv).parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (ValueError, OSError) as error:
        print(f"omnipolar {args.command}: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
