"""``omnipolar serve``'s options, as the top-level CLI registers them."""

from __future__ import annotations

import argparse

from omnipolar.service import cli


def test_register_adds_serve_with_its_options(tmp_path):
    parser = argparse.ArgumentParser(prog="omnipolar")
    cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(
        [
            "serve",
            "--port",
            "0",
            "--data",
            str(tmp_path),
            "--camera",
            "sim://",
            "--rig",
            "/dev/ttyUSB0",
            "--token",
            "t" * 16,
        ]
    )
    assert args.run is cli.run and args.func is cli.run
    assert (args.host, args.port, args.data) == ("127.0.0.1", 0, str(tmp_path))
    assert (args.camera, args.rig, args.token) == ("sim://", "/dev/ttyUSB0", "t" * 16)


def test_bad_settings_exit_2_with_the_reason(capsys, tmp_path):
    parser = argparse.ArgumentParser(prog="omnipolar")
    cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["serve", "--host", "10.1.2.3", "--data", str(tmp_path)])
    args.token = None
    assert args.run(args) == 2
    assert "not a loopback address" in capsys.readouterr().err


def test_url_carries_the_token_for_the_page():
    class Settings:
        token = "s" * 20

    sock = cli.bind("127.0.0.1", 0)
    try:
        url = cli.url_of(Settings(), sock)
    finally:
        sock.close()
    assert url.startswith("http://127.0.0.1:") and url.endswith("/#token=" + "s" * 20)


def test_the_page_ships_inside_the_package():
    """The wheel maps service/ to omnipolar/service: its static/ folder must come along."""
    import omnipolar.service.app as app

    for name in (
        "index.html",
        "app.js",
        "common.js",
        "style.css",
        "calibration.html",
        "calibration.js",
    ):
        assert (app.STATIC_DIR / name).is_file(), app.STATIC_DIR / name


def test_the_listening_socket_says_tcp_so_responses_are_not_delayed():
    """asyncio sets TCP_NODELAY on accepted connections only when the listening socket's
    proto is IPPROTO_TCP; with proto 0 every response waited ~40 ms for a delayed ACK."""
    import socket

    sock = cli.bind("127.0.0.1", 0)
    try:
        assert sock.proto == socket.IPPROTO_TCP
    finally:
        sock.close()
