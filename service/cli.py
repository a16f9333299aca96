"""``omnipolar serve``: run the appliance (web page + API) until Ctrl-C.

``register(subparsers)`` adds the command to the top-level CLI (``omnipolar.app.cli``, which
``python -m omnipolar.service`` runs too) and sets ``run`` (alias ``func``) on the parsed
namespace. ``run`` raises ValueError (bad settings) or OSError (the port, the data folder); the
top-level CLI reports them and exits with 2.
"""

from __future__ import annotations

import argparse
import os
import socket
import sys

from omnipolar.app.rig_model_option import add_rig_model_argument, rig_model_from

TOKEN_VARIABLE = "OMNIPOLAR_TOKEN"
DESCRIPTION = """\
Serve the omnipolar appliance: the live view with the mirror rim, capture of frames A and B,
rig moves, frame pairs with E, the motion and the epipolar conics, and the calibration in use.
By default it drives the sim:// camera following a GRBL emulator, binds 127.0.0.1 and keeps its
data in $XDG_DATA_HOME/omnipolar (~/.local/share/omnipolar). Bound to any other address it
refuses to start without a token, which every request that moves the rig or changes state must
then carry (Authorization: Bearer TOKEN); the printed URL carries it for the page."""

EPILOG = f"""\
examples:
  omnipolar serve                                   # http://127.0.0.1:8000/
  omnipolar serve --port 0 --data /tmp/lab          # any free port, a scratch data folder
  omnipolar serve --camera aravis://192.168.1.20 --rig /dev/ttyUSB0 \\
      --calibration out/calib/camera.json          # the camera record of omnipolar calibrate
  {TOKEN_VARIABLE}=$(openssl rand -hex 16) omnipolar serve --host 0.0.0.0

The token may also come from ${TOKEN_VARIABLE} (keeps it out of the process list)."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``serve`` command to the top-level CLI's ``subparsers``."""
    parser = subparsers.add_parser(
        "serve",
        help="run the web appliance (page + API)",
        description=DESCRIPTION,
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _configure(parser)


def _configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to bind (default: 127.0.0.1; others need a token)",
    )
    parser.add_argument("--port", type=int, default=8000, help="TCP port (0: any free one)")
    parser.add_argument(
        "--data",
        default=None,
        metavar="DIR",
        help="data folder (default: $OMNIPOLAR_DATA, $XDG_DATA_HOME/omnipolar "
        "or ~/.local/share/omnipolar)",
    )
    parser.add_argument(
        "--camera",
        default=None,
        metavar="URI",
        help="capture URI (default: the sim:// camera following the rig)",
    )
    parser.add_argument(
        "--rig",
        default=None,
        metavar="URL",
        help="rig serial port or pyserial URL (default: a GRBL emulator)",
    )
    add_rig_model_argument(parser)
    parser.add_argument(
        "--calibration",
        default=None,
        metavar="FILE",
        help="camera record to use as the camera and the calibration in use (the camera.json "
        "of omnipolar calibrate; default: the sim's camera, the paper's)",
    )
    parser.add_argument(
        "--token",
        default=os.environ.get(TOKEN_VARIABLE),
        help=f"bearer token, 16+ characters (default: ${TOKEN_VARIABLE})",
    )
    parser.add_argument(
        "--no-home",
        action="store_true",
        help="do not home the rig at start (an emulated rig homes by default)",
    )
    parser.add_argument(
        "--log-level", default="info", choices=("critical", "error", "warning", "info", "debug")
    )
    # Test only (tests/service/test_job_restart.py): hold every job at "computing" until FILE
    # exists, so that a test can kill the service at a known point. Not in --help.
    parser.add_argument("--test-hold-jobs", default=None, metavar="FILE", help=argparse.SUPPRESS)
    parser.set_defaults(run=run, func=run)


def run(args: argparse.Namespace) -> int:
    """Serve until stopped. Bad settings raise ValueError with every reason; a port that cannot
    be bound, or a store that cannot be opened, raises OSError naming it
    (``omnipolar.app.cli.main`` reports both)."""
    from pydantic import ValidationError

    from .settings import Settings

    options = {
        "host": args.host,
        "port": args.port,
        "token": args.token or None,
        "camera_uri": args.camera,
        "rig_url": args.rig,
    }
    if args.rig_model is not None:
        try:  # a bad file stops the start, rather than leaving the lab unavailable later
            rig_model_from(args.rig_model)
        except (ValueError, OSError) as error:
            print(f"omnipolar serve: error: {error}", file=sys.stderr)
            return 2
        options["rig_model_path"] = args.rig_model
    if args.data:
        options["data_dir"] = args.data
    if args.calibration:
        options["calibration_file"] = args.calibration
    if args.no_home:
        options["home_on_start"] = False
    if args.test_hold_jobs:
        options["test_hold_jobs"] = args.test_hold_jobs
    try:
        settings = Settings(**options)
    except ValidationError as error:
        reasons = "; ".join(e["msg"].removeprefix("Value error, ") for e in error.errors())
        raise ValueError(reasons) from None
    try:
        sock = bind(settings.host, settings.port)
    except OSError as error:
        raise OSError(
            f"cannot listen on {settings.host}:{settings.port}: {error.strerror or error}"
        ) from None
    serve(settings, sock, log_level=args.log_level)
    return 0


def bind(host: str, port: int) -> socket.socket:
    """A listening socket (bound before uvicorn starts, so port 0's choice is known)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    # proto=IPPROTO_TCP, not 0: asyncio sets TCP_NODELAY only on sockets that say they are
    # TCP, and without it Nagle's algorithm and delayed ACKs add ~40 ms to every response.
    sock = socket.socket(family, socket.SOCK_STREAM, socket.IPPROTO_TCP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host.strip("[]"), port))
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def url_of(settings, sock: socket.socket) -> str:
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    if host in ("0.0.0.0", "::"):
        shown = socket.gethostname()
    fragment = f"#token={settings.token}" if settings.token else ""
    return f"http://{shown}:{port}/{fragment}"


def serve(settings, sock: socket.socket, log_level: str = "info") -> None:
    """Run uvicorn on ``sock`` until Ctrl-C / SIGTERM; prints the URL once it listens. If the
    app does not start (the store is busy or of a newer schema), raises that error."""
    import uvicorn

    from .app import create_app

    app = create_app(settings)
    config = uvicorn.Config(
        app, log_level=log_level, timeout_graceful_shutdown=3, access_log=log_level == "debug"
    )
    server = uvicorn.Server(config)
    print(f"omnipolar serve: data in {settings.data_dir}", file=sys.stderr, flush=True)
    original_startup = server.startup

    async def startup(sockets=None):
        await original_startup(sockets=sockets)
        if not server.should_exit:
            print(url_of(settings, sock), flush=True)  # stdout: just the URL, for scripts

    server.startup = startup
    try:
        server.run(sockets=[sock])
    except SystemExit:  # uvicorn exits (status 3) when the app's startup failed
        if app.state.ctx.start_error is None:
            raise
    if app.state.ctx.start_error is not None:
        raise app.state.ctx.start_error
