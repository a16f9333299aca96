"""``omnipolar rig``: drive the rig from the command line, or run an emulated controller.

``register(subparsers)`` adds the ``rig`` command to the top-level CLI's subparsers and sets
``run`` (alias ``func``) on the parsed namespace: ``args.run(args)`` returns 0, or raises
``ValueError`` (bad input) or ``OSError`` (every ``RigError``) for the caller to report:
``omnipolar.app.cli.main`` prints ``omnipolar rig: error: ...`` and exits 2 (130 on Ctrl-C).
``main(argv)`` runs it standalone (``python -m omnipolar.rig --port ... status``) and reports
the same way, since ``omnipolar.rig`` imports nothing of the application.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from collections.abc import Sequence

from .controller import axis_unit

DEFAULT_GRBL_AXES = "x=rail_mm,a=turntable_deg"
PELCO_AXES = ("pan_deg", "tilt_deg")
PORT_VARIABLE = "OMNIPOLAR_RIG_PORT"
_HELP_FORMAT = argparse.RawDescriptionHelpFormatter  # keep the examples' layout
# Emulator settings for quick demos and tests: ~1 m/s, moves of a few hundred ms.
FAST_GRBL_SETTINGS = {
    24: 30000.0,
    25: 60000.0,
    26: 0,
    110: 60000.0,
    111: 60000.0,
    112: 60000.0,
    113: 36000.0,
    120: 20000.0,
    121: 20000.0,
    122: 20000.0,
    123: 20000.0,
}

DESCRIPTION = """\
Control the capture rig: a rail (mm) and a turntable (degrees) on a GRBL 1.1 controller, or a
Pelco-D pan/tilt head (degrees). Moves are refused while the position is unknown (after a
power-up, an alarm or a reset: run 'home' on a rig with homing switches, or bring the rig to
its marks and run 'zero' on one without) and when a target lies outside the soft limits;
nothing is sent then."""

EPILOG = f"""\
units: lengths in mm, angles in degrees; each move option names its unit (--rail-mm,
  --turntable-deg). Axis names follow --axes (GRBL letter=name, the suffix _mm or _deg
  gives the unit), e.g. --axes x=slider_mm,z=turntable_deg gives --slider-mm, --turntable-deg.
  With --driver pelco-d the axes are pan_deg and tilt_deg.

examples:
  omnipolar rig emulate grbl                      # prints the port of an emulated GRBL
  omnipolar rig --port /dev/ttyUSB0 status
  omnipolar rig --port /dev/ttyUSB0 home          # a rig with homing switches
  omnipolar rig --port /dev/ttyUSB0 zero          # a rig without: it is at 0 mm, 0 deg
  omnipolar rig --port /dev/ttyUSB0 zero --turntable-deg 90
  omnipolar rig --port /dev/ttyUSB0 move --rail-mm 250 --turntable-deg 30
  omnipolar rig --port /dev/ttyUSB0 move --by --turntable-deg 15
  omnipolar rig --port /dev/ttyUSB0 stop
  omnipolar rig --driver pelco-d --port /dev/ttyUSB1 move --pan-deg 90 --tilt-deg -10

The port may also come from ${PORT_VARIABLE}; any pyserial URL works (a pty path, loop://,
rfc2217://host:port)."""


def register(subparsers: argparse._SubParsersAction, argv: Sequence[str] | None = None) -> None:
    """Add the ``rig`` command to the top-level CLI's ``subparsers``. The move options follow
    ``--axes`` / ``--driver`` as found in ``argv`` (default ``sys.argv[1:]``)."""
    parser = subparsers.add_parser(
        "rig",
        help="move the rig (GRBL rail/turntable, Pelco-D head) or emulate one",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=_HELP_FORMAT,
    )
    _configure(parser, sys.argv[1:] if argv is None else argv)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``omnipolar rig`` standalone; returns the exit status (0, 2 on an error, 130 on
    Ctrl-C), reporting as ``omnipolar.app.cli.main`` does."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(
        prog="omnipolar rig", description=DESCRIPTION, epilog=EPILOG, formatter_class=_HELP_FORMAT
    )
    _configure(parser, argv)
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (ValueError, OSError) as error:
        print(f"omnipolar rig: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("omnipolar rig: interrupted", file=sys.stderr)
        return 130


def _configure(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    parser.add_argument(
        "--port",
        default=os.environ.get(PORT_VARIABLE),
        help=f"serial port or pyserial URL (default: ${PORT_VARIABLE})",
    )
    parser.add_argument(
        "--driver",
        choices=("grbl", "pelco-d"),
        default="grbl",
        help="controller protocol (default: grbl)",
    )
    parser.add_argument(
        "--axes",
        default=DEFAULT_GRBL_AXES,
        help=f"GRBL axis letters and names (default: {DEFAULT_GRBL_AXES})",
    )
    parser.add_argument(
        "--limits",
        default="",
        help="extra soft limits, e.g. rail_mm=0:400,turntable_deg=0:180 "
        "(intersected with the controller's)",
    )
    parser.add_argument("--address", type=int, default=1, help="Pelco-D address (default: 1)")
    parser.add_argument(
        "--baudrate",
        type=int,
        default=None,
        help="baud rate (default: 115200 for GRBL, 9600 for Pelco-D)",
    )
    parser.add_argument(
        "--timeout-s", type=float, default=2.0, help="seconds any reply may take (default: 2.0)"
    )
    parser.set_defaults(run=run, func=run)
    commands = parser.add_subparsers(dest="rig_command", metavar="COMMAND", required=True)

    status = commands.add_parser("status", help="state, position, limits and alarms")
    status.add_argument("--json", action="store_true", help="print one JSON object")

    home = commands.add_parser("home", help="run the homing cycle and wait for it")
    home.add_argument(
        "--homing-timeout-s",
        type=float,
        default=120.0,
        help="bound of the homing cycle in seconds (default: 120)",
    )

    zero = commands.add_parser(
        "zero",
        help="say where the rig is (a rig without homing switches): every axis, default 0",
        description="State the rig's position: moves are then allowed, measured from it. "
        "Bring the rig to its marks first; axes not named are at 0. GRBL keeps the statement "
        "(work coordinates G55) until it is reset or powered off; a later connection finds it.",
    )
    names = _axis_names_in(argv)
    for name in names:
        unit = axis_unit(name)
        zero.add_argument(
            f"--{name.replace('_', '-')}",
            dest=name,
            type=float,
            default=0.0,
            metavar=unit.upper()[:3],
            help=f"where the {name.rsplit('_', 1)[0]} is, in {unit} (default: 0)",
        )

    move = commands.add_parser(
        "move",
        help="move to absolute targets (or by distances with --by)",
        description="Move the named axes; axes not named stay where they are. Waits until the "
        "rig is idle unless --no-wait. Ctrl-C stops the rig.",
    )
    for name in names:
        unit = axis_unit(name)
        move.add_argument(
            f"--{name.replace('_', '-')}",
            dest=name,
            type=float,
            metavar=unit.upper()[:3],
            help=f"target {name.rsplit('_', 1)[0]} position in {unit} "
            f"(with --by: distance in {unit})",
        )
    move.add_argument("--by", action="store_true", help="relative move")
    move.add_argument(
        "--feed-per-min",
        type=float,
        default=None,
        help="GRBL feed along the move in units per minute (default: the "
        "slowest max rate of the moving axes)",
    )
    move.add_argument("--no-wait", action="store_true", help="return once the move started")
    move.add_argument(
        "--wait-timeout-s",
        type=float,
        default=120.0,
        help="bound of the wait for idle in seconds (default: 120)",
    )

    commands.add_parser("stop", help="stop any motion under control, keeping the position")

    emulate = commands.add_parser(
        "emulate",
        help="run an emulated controller on a pseudo-terminal until Ctrl-C",
        description="Start an emulated GRBL 1.1 or Pelco-D controller behind a pseudo-terminal "
        "and print its port; runs until Ctrl-C.",
    )
    emulate.add_argument("kind", choices=("grbl", "pelco-d"), help="which controller")
    emulate.add_argument(
        "--link", default=None, help="also make this path a symlink to the port (a stable name)"
    )
    emulate.add_argument(
        "--grbl-axes",
        default="XYZA",
        help="axis letters of the emulated GRBL build (default: XYZA)",
    )
    emulate.add_argument(
        "--fast", action="store_true", help="fast emulated motion (~1 m/s) for demos and tests"
    )
    emulate.add_argument(
        "--reset-on-open",
        action="store_true",
        help="reset when a host opens the port, like an Arduino on DTR",
    )


def _axis_names_in(argv: Sequence[str]) -> list[str]:
    """The axis names the move options are made for, from --axes / --driver in ``argv``."""
    if _option_value(argv, "--driver") == "pelco-d":
        return list(PELCO_AXES)
    try:
        names = list(_parse_axes(_option_value(argv, "--axes") or DEFAULT_GRBL_AXES).values())
    except ValueError:
        names = list(_parse_axes(DEFAULT_GRBL_AXES).values())  # reported when the rig is made
    return names


def _option_value(argv: Sequence[str], option: str) -> str | None:
    for i, word in enumerate(argv):
        if word == option and i + 1 < len(argv):
            return argv[i + 1]
        if word.startswith(option + "="):
            return word.split("=", 1)[1]
    return None


def _parse_axes(text: str) -> dict[str, str]:
    axes = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        letter, sep, name = item.partition("=")
        if not sep:
            raise ValueError(f"--axes entry {item!r} must be LETTER=NAME, e.g. x=rail_mm")
        axis_unit(name)
        axes[letter.strip().lower()] = name.strip()
    return axes


def _parse_limits(text: str) -> dict[str, tuple[float, float]]:
    limits = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, sep, span = item.partition("=")
        low, sep2, high = span.partition(":")
        if not (sep and sep2):
            raise ValueError(f"--limits entry {item!r} must be NAME=LOW:HIGH, e.g. rail_mm=0:400")
        limits[name.strip()] = (float(low), float(high))
    return limits


def run(args: argparse.Namespace) -> int:
    """Execute a parsed ``rig`` command; returns 0, raises ``ValueError`` / ``OSError``."""
    if args.rig_command == "emulate":
        return _emulate(args)
    if not args.port:
        raise ValueError(f"give --port (or set ${PORT_VARIABLE})")
    rig = _make_rig(args)
    try:
        rig.connect()
        return _COMMANDS[args.rig_command](rig, args)
    finally:
        rig.close()


def _make_rig(args: argparse.Namespace):
    limits = _parse_limits(args.limits)
    if args.driver == "pelco-d":
        from .pelco_d import PelcoDHead

        return PelcoDHead(
            args.port,
            args.address,
            timeout_s=args.timeout_s,
            baudrate=args.baudrate or 9600,
            tilt_limits_deg=limits.get("tilt_deg", (-90.0, 90.0)),
            pan_limits_deg=limits.get("pan_deg"),
        )
    from .grbl import GrblRig

    return GrblRig(
        args.port,
        _parse_axes(args.axes),
        timeout_s=args.timeout_s,
        limits=limits or None,
        baudrate=args.baudrate or 115200,
        homing_timeout_s=getattr(args, "homing_timeout_s", 120.0),
    )


def _format_position(position: dict[str, float] | None) -> str:
    if not position:
        return "unknown"
    return ", ".join(f"{name}={value:.3f} {axis_unit(name)}" for name, value in position.items())


def _status(rig, args: argparse.Namespace) -> int:
    status = rig.status()
    limits = rig.limits
    statement = getattr(rig, "position_statement", None) if status.position else None
    if args.json:
        print(
            json.dumps(
                {
                    "port": rig.port,
                    "state": status.state.value,
                    "position": status.position,
                    "reported_position": status.reported_position,
                    "limits": limits,
                    "alarm": status.alarm,
                    "pins": sorted(status.pins),
                    "detail": status.detail,
                    "position_statement": statement.as_dict() if statement else None,
                }
            )
        )
        return 0
    print(f"port:     {rig.port}")
    print(
        f"state:    {status.state.value}"
        + (f" (controller: {status.controller_state})" if status.controller_state else "")
    )
    print(f"position: {_format_position(status.position)}")
    if status.position is None and status.reported_position:
        print(f"reported: {_format_position(status.reported_position)} (not trusted)")
    print(
        "limits:   "
        + (
            ", ".join(f"{n} [{lo:g}, {hi:g}] {axis_unit(n)}" for n, (lo, hi) in limits.items())
            or "none known"
        )
    )
    if statement is not None:
        print(f"from:     {_format_statement(statement)}")
    if status.alarm:
        print(f"alarm:    {status.alarm}")
    if status.pins:
        print(f"pins:     {''.join(sorted(status.pins))}")
    if status.detail:
        print(f"note:     {status.detail}")
    return 0


def _format_statement(statement) -> str:
    values = _format_position(statement.values) if statement.values else "values unknown"
    made = statement.as_dict()["time_utc"] or "before this connection"
    return f"{statement.method} ({values}; {made})"


def _home(rig, args: argparse.Namespace) -> int:
    print(f"homed: {_format_position(rig.home())}")
    return 0


def _zero(rig, args: argparse.Namespace) -> int:
    if args.driver == "pelco-d":
        raise ValueError(
            "a Pelco-D head knows its absolute position (it calibrates at power-up): nothing "
            "to zero; 'home' makes it recalibrate"
        )
    values = {name: getattr(args, name) for name in rig.axis_names}
    print(f"stated: {_format_position(rig.set_position(**values))}")
    return 0


def _move(rig, args: argparse.Namespace) -> int:
    targets = {
        name: getattr(args, name)
        for name in rig.axis_names
        if getattr(args, name, None) is not None
    }
    if not targets:
        options = " ".join(f"--{n.replace('_', '-')}" for n in rig.axis_names)
        raise ValueError(f"move needs at least one of {options}")
    extra = {} if args.driver == "pelco-d" else {"feed_per_min": args.feed_per_min}
    try:
        target = rig.move_by(**extra, **targets) if args.by else rig.move_to(**extra, **targets)
        if args.no_wait:
            print(f"moving to: {_format_position(target)}")
            return 0
        print(f"at: {_format_position(rig.wait_idle(timeout_s=args.wait_timeout_s))}")
        return 0
    except KeyboardInterrupt:
        rig.stop()  # the rig must not run on after Ctrl-C
        print("interrupted: rig stopped", file=sys.stderr)
        raise


def _stop(rig, args: argparse.Namespace) -> int:
    print(f"state: {rig.stop().value}")
    return 0


_COMMANDS = {"status": _status, "home": _home, "zero": _zero, "move": _move, "stop": _stop}


def _emulate(args: argparse.Namespace) -> int:
    from .emulators import GrblEmulator, PelcoDEmulator

    if args.kind == "grbl":
        emulator = GrblEmulator(
            args.grbl_axes,
            settings=FAST_GRBL_SETTINGS if args.fast else None,
            reset_on_open=args.reset_on_open,
            link_path=args.link,
        )
        label = f"GRBL 1.1 emulator (axes {emulator.axes})"
    else:
        emulator = PelcoDEmulator(
            args.address, link_path=args.link, max_speed_deg_s=360.0 if args.fast else 90.0
        )
        label = f"Pelco-D emulator (address {args.address})"
    signal.signal(signal.SIGTERM, _interrupt)  # a terminated emulator still cleans up
    with emulator:
        print(emulator.port, flush=True)  # stdout: just the port, for scripts
        print(f"{label} on {emulator.port}; Ctrl-C stops it", file=sys.stderr, flush=True)
        try:
            while True:
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("emulator stopped", file=sys.stderr)
    return 0


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt
