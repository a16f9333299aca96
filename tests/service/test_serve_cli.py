"""``omnipolar serve``'s options, as the top-level CLI registers them, and its one error path:
``run`` raises, ``omnipolar.app.cli.main`` prints ``omnipolar serve: error: ...`` and exits 2."""

from __future__ import annotations

import argparse
import os
import socket
import sqlite3
import subprocess
import sys

from omnipolar.app.cli import main as omnipolar_main
from omnipolar.service import cli
from omnipolar.service.store import SCHEMA_VERSION, Store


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


def test_bad_settings_exit_2_with_the_reason(capsys, tmp_path, monkeypatch):
    monkeypatch.delenv(cli.TOKEN_VARIABLE, raising=False)
    code = omnipolar_main(["serve", "--host", "10.1.2.3", "--data", str(tmp_path)])
    error = capsys.readouterr().err
    assert code == 2
    assert error.startswith("omnipolar serve: error: host '10.1.2.3' is not a loopback address")
    assert error.count("error") == 1  # reported once, by the top-level CLI


def test_run_raises_value_error_naming_every_bad_setting(tmp_path):
    parser = argparse.ArgumentParser(prog="omnipolar")
    cli.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["serve", "--port", "70000", "--token", "short", "--data", "x"])
    try:
        args.run(args)
    except ValueError as error:
        assert "65535" in str(error) and "16 characters" in str(error), error
    else:
        raise AssertionError("bad settings did not raise")


def test_a_port_in_use_exits_2_naming_host_and_port(capsys, tmp_path):
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen(1)
    port = taken.getsockname()[1]
    try:
        code = omnipolar_main(["serve", "--port", str(port), "--data", str(tmp_path)])
    finally:
        taken.close()
    error = capsys.readouterr().err
    assert code == 2
    assert error.startswith(f"omnipolar serve: error: cannot listen on 127.0.0.1:{port}: "), error
    assert "in use" in error


def test_a_store_of_a_newer_schema_exits_2_naming_both_versions(tmp_path):
    Store(tmp_path).close()
    db = sqlite3.connect(tmp_path / "omnipolar.sqlite3")
    db.execute(f"PRAGMA user_version={SCHEMA_VERSION + 1}")
    db.close()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    done = subprocess.run(
        [sys.executable, "-m", "omnipolar.service", "--port", "0", "--data", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    last = done.stderr.strip().splitlines()[-1]
    assert done.returncode == 2, done.stderr
    assert last.startswith("omnipolar serve: error: the store "), done.stderr
    assert (
        f"schema version {SCHEMA_VERSION + 1}, newer than this omnipolar's {SCHEMA_VERSION}" in last
    )
    assert done.stdout == ""  # no URL: it never served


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
        "docs.html",
        "docs.js",
    ):
        assert (app.STATIC_DIR / name).is_file(), app.STATIC_DIR / name
    for name in app.SWAGGER_UI_FILES:  # /docs's Swagger UI, from its package
        assert (app.SWAGGER_UI_DIR / name).is_file(), app.SWAGGER_UI_DIR / name


def test_the_listening_socket_says_tcp_so_responses_are_not_delayed():
    """asyncio sets TCP_NODELAY on accepted connections only when the listening socket's
    proto is IPPROTO_TCP; with proto 0 every response waited ~40 ms for a delayed ACK."""
    import socket

    sock = cli.bind("127.0.0.1", 0)
    try:
        assert sock.proto == socket.IPPROTO_TCP
    finally:
        sock.close()
