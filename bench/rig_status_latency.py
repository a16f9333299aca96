"""Round-trip latency of a GRBL status query over a pseudo-terminal.

Ours: ``GrblRig.status()`` against the GRBL 1.1 emulator - the driver writes ``?``, the
emulator's thread answers ``<Idle|MPos:...>``, the driver's reader thread parses it and wakes
the caller. The peer, measured in the same run and interleaved with ours: one byte through a
pty and back, echoed by a minimal thread, read with pyserial - the floor any serial driver on
this machine stands on. The difference is the driver's and the emulator's overhead.

    python bench/rig_status_latency.py --count 2000
"""

from __future__ import annotations

import argparse
import os
import threading
import time
import tty

import numpy as np
import serial

from omnipolar.rig import GrblRig
from omnipolar.rig.emulators import GrblEmulator

FAST_SETTINGS = {24: 30000.0, 25: 60000.0, 26: 0}  # homing in milliseconds
BATCH = 50  # queries per alternation between ours and the peer


class EchoPeer:
    """A pty whose master side echoes every byte from a thread."""

    def __init__(self) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        os.close(slave)
        self.port = serial.Serial(self.path, 115200, timeout=1.0)
        self.thread = threading.Thread(target=self._echo, daemon=True)
        self.thread.start()

    def _echo(self) -> None:
        while True:
            try:
                data = os.read(self.master, 64)
            except OSError:
                return  # closed
            if not data:
                return
            os.write(self.master, data)

    def round_trip_s(self) -> float:
        start = time.perf_counter()
        self.port.write(b"?")
        if self.port.read(1) != b"?":
            raise RuntimeError("echo peer lost a byte")
        return time.perf_counter() - start

    def close(self) -> None:
        self.port.close()
        os.close(self.master)


def status_round_trip_s(rig: GrblRig) -> float:
    start = time.perf_counter()
    rig.status()
    return time.perf_counter() - start


def summary(samples_s: list[float]) -> tuple[float, float]:
    milliseconds = np.asarray(samples_s) * 1e3
    return float(np.median(milliseconds)), float(np.percentile(milliseconds, 99))


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--count",
        type=int,
        default=1000,
        help="status queries to time, and as many peer echoes (default 1000)",
    )
    parser.add_argument(
        "--warmup", type=int, default=50, help="untimed queries before measuring (default 50)"
    )
    args = parser.parse_args()
    if args.count < 1:
        parser.error("--count must be >= 1")

    emulator = GrblEmulator(settings=FAST_SETTINGS).start()
    rig = GrblRig(emulator.port, timeout_s=2.0)
    peer = EchoPeer()
    try:
        rig.connect()
        rig.home()
        for _ in range(args.warmup):
            status_round_trip_s(rig)
            peer.round_trip_s()
        ours: list[float] = []
        theirs: list[float] = []
        while len(ours) < args.count:
            batch = min(BATCH, args.count - len(ours))
            ours += [status_round_trip_s(rig) for _ in range(batch)]
            theirs += [peer.round_trip_s() for _ in range(batch)]
    finally:
        peer.close()
        rig.close()
        emulator.close()

    our_median, our_p99 = summary(ours)
    peer_median, peer_p99 = summary(theirs)
    print(
        f"GRBL status query round trip over a pty, {args.count} queries, "
        f"{os.cpu_count()} CPUs, pyserial {serial.VERSION}"
    )
    print(
        f"  omnipolar GrblRig.status() vs emulator  median {our_median:7.3f} ms   "
        f"p99 {our_p99:7.3f} ms"
    )
    print(
        f"  peer: 1-byte pty echo thread (pyserial)  median {peer_median:7.3f} ms   "
        f"p99 {peer_p99:7.3f} ms"
    )
    print(
        f"  driver + emulator overhead: {our_median - peer_median:.3f} ms at the median "
        f"({our_median / peer_median:.1f}x the raw round trip)"
    )


if __name__ == "__main__":
    main()
