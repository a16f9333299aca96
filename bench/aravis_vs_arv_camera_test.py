"""The aravis:// backend against Aravis' own arv-camera-test-0.8, on the same arv-fake-gv-camera-0.8
at 1024x1024 Mono8, inside a network namespace this script makes (only `lo`, up), same run.

    sudo python3 bench/aravis_vs_arv_camera_test.py [--seconds 5] [--fps 60] [--repeats 3]
                                                     [--probe PATH] [--build DIR]

Both clients run unprivileged (setpriv --reuid=65534), so both use the standard UDP socket (the
packet socket needs CAP_NET_RAW and sees no loopback traffic). Ours is capture/aravis/testing/
aravis_stream_probe (AravisBackend, socket buffer fixed at 4 MiB); the peer is arv-camera-test-0.8
with -a (its automatic socket buffer, sized to the payload: without it nearly every 1 MiB frame
fails, which would not be a fair peer), under stdbuf -oL for its per-second lines. The two
alternate, `--repeats` times, and the medians are printed:
  - free-run: both ask for the fake camera's highest rate (1000 Hz); sustained frames/s, ratio
    ours / peer (target >= 0.95);
  - at --fps (a rate both sustain): frames lost over the whole run, first frame included
    (failures + frames never received; target 0);
  - pixel copies per frame between the socket and the frame buffer (target <= 1);
  - the client's CPU time per frame (both share 2 cores with the fake camera, which is itself
    CPU-bound when free-running, so free-run rates vary from run to run).
Needs root (ip netns), iproute2, setpriv, stdbuf and aravis-tools; stdlib only.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import secrets
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
NOBODY = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]
GVCP_PORT_HEX = ":0F74"  # 3956
SIZE = 1024


def find_probe(explicit: str | None, build: str | None) -> Path:
    candidates = []
    if explicit:
        candidates.append(Path(explicit))
    for base in [build, os.environ.get("OMNIPOLAR_BUILD_DIR"), REPO / "build", "/tmp/build-aravis"]:
        if base:
            candidates.append(Path(base) / "capture" / "aravis" / "aravis_stream_probe")
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    raise SystemExit(
        "aravis_stream_probe not found (looked in: "
        + ", ".join(str(c) for c in candidates)
        + "); build it: ninja -C <build> aravis_stream_probe, or pass --probe"
    )


class Namespace:
    """`ip netns add omnipolar-bench-<random>` with lo up; deleted on exit, whatever happens."""

    def __init__(self) -> None:
        self.name = "omnipolar-bench-" + secrets.token_hex(4)

    def __enter__(self) -> "Namespace":
        subprocess.run(["ip", "netns", "add", self.name], check=True)
        try:
            subprocess.run(["ip", "-n", self.name, "link", "set", "lo", "up"], check=True)
        except BaseException:
            subprocess.run(["ip", "netns", "del", self.name], check=False)
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        subprocess.run(["ip", "netns", "del", self.name], check=False)

    def cmd(self, *argv: str) -> list[str]:
        return ["ip", "netns", "exec", self.name, *argv]

    def gvcp_bound(self) -> bool:
        udp = subprocess.run(
            self.cmd("cat", "/proc/net/udp"), capture_output=True, text=True
        ).stdout
        return any(
            line.split()[1].endswith(GVCP_PORT_HEX)
            for line in udp.splitlines()[1:]
            if len(line.split()) > 1
        )


class FakeCamera:
    def __init__(self, ns: Namespace) -> None:
        self.ns = ns
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> "FakeCamera":
        self.proc = subprocess.Popen(
            self.ns.cmd("arv-fake-gv-camera-0.8", "-i", "127.0.0.1"),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 5
        while not self.ns.gvcp_bound():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.__exit__()
                raise SystemExit("arv-fake-gv-camera-0.8 did not start on 127.0.0.1")
            time.sleep(0.02)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(3)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run_ours(ns: Namespace, probe: Path, seconds: float, fps: float) -> dict:
    cpu = children_cpu_s()
    out = subprocess.run(
        ns.cmd(
            *NOBODY,
            str(probe),
            "--uri",
            "aravis://127.0.0.1",
            "--seconds",
            str(seconds),
            "--fps",
            str(fps),
            "--width",
            str(SIZE),
            "--height",
            str(SIZE),
            "--format",
            "Mono8",
            "--warmup",
            "1",
        ),
        capture_output=True,
        text=True,
        timeout=seconds + 30,
    )
    try:
        result = json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        raise SystemExit(f"aravis_stream_probe failed: {out.stdout}{out.stderr}")
    if "error" in result:
        raise SystemExit(f"aravis_stream_probe: {result['error']}")
    cpu = children_cpu_s() - cpu
    return {
        "cpu_ms_per_frame": 1e3 * cpu / max(1, result["run_frames"]),
        "fps": result["frames_per_s"],
        "lost": result["run_failures"] + result["run_sequence_gaps"],
        "failures": result["run_failures"],
        "missing_packets": result["run_missing_packets"],
        "copies": result["copies_per_frame"] + result["aravis_copies_per_frame"],
    }


PER_SECOND = re.compile(r"^\s*(\d+) frames/s")
STAT = re.compile(r"^(n_\w+)\s*=\s*(\d+)")


def run_peer(ns: Namespace, seconds: float, fps: float) -> dict:
    # One warm-up second, as the probe has; the first per-second line is dropped.
    duration = int(round(seconds)) + 1
    frequency = fps if fps > 0 else 1000.0
    cpu = children_cpu_s()
    out = subprocess.run(
        ns.cmd(
            *NOBODY,
            "stdbuf",
            "-oL",
            "arv-camera-test-0.8",
            "-n",
            "127.0.0.1",
            "-w",
            str(SIZE),
            "-h",
            str(SIZE),
            "-a",
            "-f",
            str(frequency),
            "--duration",
            str(duration),
        ),
        capture_output=True,
        text=True,
        timeout=duration + 30,
    )
    lines = out.stdout.splitlines()
    rates = [int(m.group(1)) for m in map(PER_SECOND.match, lines) if m]
    stats = {m.group(1): int(m.group(2)) for m in map(STAT.match, lines) if m}
    if len(rates) < 2 or "n_completed_buffers" not in stats:
        raise SystemExit(f"arv-camera-test-0.8 gave no figures:\n{out.stdout}{out.stderr}")
    cpu = children_cpu_s() - cpu
    return {
        "cpu_ms_per_frame": 1e3 * cpu / max(1, stats["n_completed_buffers"]),
        "fps": statistics.fmean(rates[1:]),
        "lost": stats.get("n_failures", 0) + stats.get("n_missing_frames", 0),
        "failures": stats.get("n_failures", 0),
        "missing_packets": stats.get("n_missing_packets", 0),
        # Aravis' stream thread copies each packet into the ArvBuffer; the tool reads it in place.
        "copies": 1.0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seconds", type=float, default=5.0, help="measured seconds per run")
    parser.add_argument(
        "--fps", type=float, default=60.0, help="the fixed rate of the loss comparison (Hz)"
    )
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs of each client")
    parser.add_argument("--probe", help="path of aravis_stream_probe")
    parser.add_argument("--build", help="the CMake build directory holding the probe")
    args = parser.parse_args()
    if os.geteuid() != 0:
        raise SystemExit("needs root: it makes a network namespace (ip netns add)")
    for tool in ["ip", "setpriv", "stdbuf", "arv-fake-gv-camera-0.8", "arv-camera-test-0.8"]:
        if shutil.which(tool) is None:
            raise SystemExit(f"missing tool: {tool}")
    probe = find_probe(args.probe, args.build)

    results: dict[tuple[str, str], list[dict]] = {}
    with Namespace() as ns, FakeCamera(ns):
        for repeat in range(args.repeats):
            for mode, fps in [("free-run", 0.0), (f"{args.fps:g} fps", args.fps)]:
                for name, run in [
                    ("ours", lambda: run_ours(ns, probe, args.seconds, fps)),
                    ("peer", lambda: run_peer(ns, args.seconds, fps)),
                ]:
                    r = run()
                    results.setdefault((mode, name), []).append(r)
                    print(
                        f"  run {repeat + 1} {mode:>9} {name}: {r['fps']:7.1f} frames/s, "
                        f"{r['lost']} lost ({r['failures']} failures, "
                        f"{r['missing_packets']} missing packets), "
                        f"{r['cpu_ms_per_frame']:.2f} CPU ms/frame",
                        file=sys.stderr,
                    )

    def median(mode: str, name: str, key: str) -> float:
        return statistics.median(r[key] for r in results[(mode, name)])

    print(
        f"aravis:// (AravisBackend) vs arv-camera-test-0.8 -a, arv-fake-gv-camera-0.8 "
        f"{SIZE}x{SIZE} Mono8 on lo in a namespace, both unprivileged (standard socket), "
        f"{args.seconds:g} s per run, median of {args.repeats}"
    )
    print(
        f"{'':>10} {'ours f/s':>9} {'peer f/s':>9} {'ratio':>6} {'ours lost':>10} "
        f"{'peer lost':>10} {'ours copies':>12} {'peer copies':>12} {'ours cpu ms':>12} "
        f"{'peer cpu ms':>12}"
    )
    for mode in ["free-run", f"{args.fps:g} fps"]:
        ours, peer = median(mode, "ours", "fps"), median(mode, "peer", "fps")
        print(
            f"{mode:>10} {ours:>9.1f} {peer:>9.1f} {ours / peer:>6.3f} "
            f"{median(mode, 'ours', 'lost'):>10.0f} {median(mode, 'peer', 'lost'):>10.0f} "
            f"{median(mode, 'ours', 'copies'):>12.0f} {median(mode, 'peer', 'copies'):>12.0f} "
            f"{median(mode, 'ours', 'cpu_ms_per_frame'):>12.2f} "
            f"{median(mode, 'peer', 'cpu_ms_per_frame'):>12.2f}"
        )
    print(
        "ratio = ours / peer sustained frames/s (target >= 0.95); lost = failed + never-received "
        "frames over the whole run, first frame included (target 0 at a rate both sustain); "
        "copies = pixel copies per frame between the socket and the frame buffer: Aravis' one "
        "packet -> ArvBuffer copy, which AravisBackend hands over without another (target <= 1); "
        "cpu ms = the client's user + system CPU time per received frame"
    )


if __name__ == "__main__":
    main()
