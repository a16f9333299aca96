"""Load on the service: requests per second and p50/p99 latency of the conic endpoint
(GET /api/pairs/{id}/conic) under 16 concurrent clients on loopback, with the live stream
running.

Ours: ``omnipolar serve`` in its own process (uvicorn, the real sim lab), a pair captured and
computed through the API (120 mm, 20 deg), one client reading the MJPEG live stream the whole
time, then 16 clients asking for the conics of the pair's inlier pixels, each a different one.
The peers, in the same run and against the same client code, each in its own uvicorn process:
a minimal FastAPI endpoint returning a constant JSON (the framework's floor), and the same
endpoint returning a constant body as large as our conic answer (the floor for that payload),
so the table separates what the framework costs from what our geometry and schema cost.

    python bench/service_load.py --seconds 10 --clients 16 --rounds 5
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time

import httpx
import numpy as np

PEER_APP = textwrap.dedent("""
    import json, sys
    from fastapi import FastAPI, Response
    import uvicorn
    sys.path.insert(0, sys.argv[3])
    from omnipolar.service.cli import bind
    payload = json.dumps({"kind": "padding", "data": "x" * int(sys.argv[2])})
    app = FastAPI()

    @app.get("/constant")
    def constant():
        return {"ok": True}

    @app.get("/sized")
    def sized():
        return Response(payload, media_type="application/json")

    sock = bind("127.0.0.1", 0)
    print(f"http://127.0.0.1:{sock.getsockname()[1]}", flush=True)
    uvicorn.Server(uvicorn.Config(app, log_level="warning")).run(sockets=[sock])
""")


FIRST_ERRORS: dict[str, str] = {}  # server -> its first failed answer, to say why


def start(command: list[str], env: dict) -> tuple[subprocess.Popen, str]:
    process = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=env
    )
    url = process.stdout.readline().strip().rstrip("/")
    if not url.startswith("http://127.0.0.1:"):
        process.kill()
        raise RuntimeError(f"{command[:3]} did not start")
    return process, url


def prepare_pair(url: str) -> tuple[str, np.ndarray]:
    """Capture A, move, capture B, compute the pair; its id and its inlier pixels in A."""
    with httpx.Client(base_url=url, timeout=120.0) as c:
        c.post("/api/rig/move", json={"rail_mm": 0.0, "turntable_deg": 0.0}).raise_for_status()
        session = c.post("/api/sessions", json={"name": "load bench"}).json()["id"]
        a = c.post(f"/api/sessions/{session}/capture", json={"role": "A"}).json()["id"]
        c.post("/api/rig/move", json={"rail_mm": 120.0, "turntable_deg": 20.0}).raise_for_status()
        b = c.post(f"/api/sessions/{session}/capture", json={"role": "B"}).json()["id"]
        created = c.post(f"/api/sessions/{session}/pairs", json={"frame_a": a, "frame_b": b})
        created.raise_for_status()
        job = created.json()["job"]["id"]
        while (state := c.get(f"/api/jobs/{job}").json())["state"] not in ("done", "failed"):
            time.sleep(0.1)
        if state["state"] != "done":
            raise RuntimeError(f"the pair failed: {state['error']}")
        pair = c.get(f"/api/pairs/{created.json()['pair']['id']}").json()
    result = pair["result"]
    u_a = np.array(result["u_a"])[np.array(result["inliers"])]
    return pair["id"], u_a


class StreamReader(threading.Thread):
    """One client reading the MJPEG live stream until told to stop; counts the frames."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url = url
        self.frames = 0
        self.stop_event = threading.Event()

    def run(self) -> None:
        with httpx.Client(timeout=30.0) as c, c.stream("GET", self.url + "/api/stream.mjpg") as s:
            for chunk in s.iter_bytes():
                self.frames += chunk.count(b"Content-Type: image/jpeg")
                if self.stop_event.is_set():
                    return


async def hammer(base: str, paths: list[str], clients: int, seconds: float) -> dict:
    """``clients`` tasks, each on its own keep-alive connection, cycling through ``paths``."""
    latencies: list[float] = []
    errors = 0
    deadline = time.perf_counter() + seconds

    async def client(index: int) -> None:
        nonlocal errors
        async with httpx.AsyncClient(
            base_url=base, timeout=30.0, limits=httpx.Limits(max_connections=1)
        ) as c:
            k = index
            while time.perf_counter() < deadline:
                start = time.perf_counter()
                try:
                    answer = await c.get(paths[k % len(paths)])
                    if answer.status_code != 200:
                        errors += 1
                        FIRST_ERRORS.setdefault(base, f"{answer.status_code} {answer.text[:200]}")
                except httpx.TransportError as error:  # counted; the client reconnects
                    errors += 1
                    FIRST_ERRORS.setdefault(base, repr(error))
                latencies.append(time.perf_counter() - start)
                k += clients

    await asyncio.gather(*(client(i) for i in range(clients)))
    return latencies, errors


def summarise(parts: list) -> dict:
    ms = np.concatenate([np.array(latencies) for latencies, _, _, _ in parts]) * 1e3
    elapsed = sum(seconds for _, _, seconds, _ in parts)
    return {
        "requests": len(ms),
        "rps": len(ms) / elapsed,
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "errors": sum(errors for _, errors, _, _ in parts),
        "stream_fps": float(np.mean([fps for _, _, _, fps in parts])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="per measurement")
    parser.add_argument("--clients", type=int, default=16)
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    args = parser.parse_args()

    here = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ)
    package_root = os.path.dirname(
        os.path.dirname(os.path.abspath(__import__("omnipolar").__file__))
    )
    env["PYTHONPATH"] = os.pathsep.join([package_root, env.get("PYTHONPATH", "")])
    processes = []
    with tempfile.TemporaryDirectory() as data:
        try:
            ours, ours_url = start(
                [
                    sys.executable,
                    "-m",
                    "omnipolar.service",
                    "--port",
                    "0",
                    "--data",
                    data,
                    "--log-level",
                    "warning",
                ],
                env,
            )
            processes.append(ours)
            pair_id, inliers = prepare_pair(ours_url)
            paths = [f"/api/pairs/{pair_id}/conic?u={u:.2f}&v={v:.2f}" for u, v in inliers[:512]]
            body_bytes = len(httpx.get(ours_url + paths[0]).content)
            peer, peer_url = start(
                [sys.executable, "-c", PEER_APP, "0", str(body_bytes), here], env
            )
            processes.append(peer)

            stream = StreamReader(ours_url)
            stream.start()
            time.sleep(1.0)  # the stream is flowing before the clock starts
            targets = [
                ("ours: conic + arc + epipoles", ours_url, paths),
                ("peer: FastAPI constant JSON", peer_url, ["/constant"]),
                (f"peer: FastAPI constant {body_bytes} B", peer_url, ["/sized"]),
            ]
            for _, base, route in targets:
                asyncio.run(hammer(base, route, args.clients, 1.0))  # warm-up
            # Interleaved rounds, so that a change in the machine's load hits all alike.
            runs: dict[str, list] = {label: [] for label, _, _ in targets}
            for _ in range(args.rounds):
                for label, base, route in targets:
                    frames_before, clock = stream.frames, time.perf_counter()
                    latencies, errors = asyncio.run(
                        hammer(base, route, args.clients, args.seconds / args.rounds)
                    )
                    fps = (stream.frames - frames_before) / (time.perf_counter() - clock)
                    runs[label].append((latencies, errors, time.perf_counter() - clock, fps))
            rows = [(label, summarise(parts)) for label, parts in runs.items()]
            stream.stop_event.set()
        finally:
            for process in processes:
                process.send_signal(signal.SIGTERM)
            for process in processes:
                try:
                    process.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    process.kill()

    print(
        f"{args.clients} concurrent clients, {args.seconds:.0f} s each in {args.rounds} "
        "interleaved rounds, loopback, "
        f"{os.cpu_count()} cores shared by servers and clients; live MJPEG stream of our "
        "server read throughout"
    )
    print(
        f"{'endpoint':36s} {'requests':>9s} {'req/s':>8s} {'p50 ms':>8s} {'p99 ms':>8s} "
        f"{'errors':>7s} {'stream fps':>10s}"
    )
    for label, row in rows:
        print(
            f"{label:36s} {row['requests']:9d} {row['rps']:8.0f} {row['p50_ms']:8.2f} "
            f"{row['p99_ms']:8.2f} {row['errors']:7d} {row['stream_fps']:10.1f}"
        )
    for base, error in FIRST_ERRORS.items():
        print(f"first error from {base}: {error}")
    print(json.dumps({label: row for label, row in rows}))


if __name__ == "__main__":
    main()
