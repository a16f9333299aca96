"""Alignment accuracy on a wrong bench: calib.align_to_target beside the rim-only calib.align.

50 random misplacements of the sim's camera (uniform in +-2 mm lateral, +-3 mm axial, +-1 deg
tilt; seed printed), each rendered by the non-central sim with sensor noise 1 grey level (the
lab's), at the default pose. For each frame both estimates run on the same image:
  ours: calib.align_to_target(paper_camera(), frame, calib.sim_target("room")) - the rim, the
        camera's reflection and the room's boards, from scratch (detection included);
  peer: calib.align(paper_camera(), frame) - the rim-only estimate the page used before.
The table gives the error of each component against the sim's truth (median, 95th percentile
and max of |estimate - truth|), and the time per frame of each (median, one core); ours also
as a live loop follows its features from the last frame (the same frame again: the time of the
work, not of the camera). Targets: every component within 0.1 mm and 0.05 deg; >= 5 estimates
per second live.

    PYTHONPATH=... python bench/align_accuracy.py [--count 50] [--seed 1]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bench_common import pin_to_one_core
from omnipolar import calib, capture
from omnipolar.cameras import paper_camera

COMPONENTS = ("offset x mm", "offset y mm", "offset z mm", "tilt x deg", "tilt y deg")
LATERAL_MM, AXIAL_MM, TILT_DEG = 2.0, 3.0, 1.0


def misplacements(count: int, seed: int):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        offset = rng.uniform(
            [-LATERAL_MM, -LATERAL_MM, -AXIAL_MM], [LATERAL_MM, LATERAL_MM, AXIAL_MM]
        )
        tilt = rng.uniform(-TILT_DEG, TILT_DEG, 2)
        yield offset, tilt


def frame_of(offset, tilt) -> tuple[np.ndarray, np.ndarray]:
    uri = (
        "sim://?noise=1&fps=0&offset_mm="
        + ",".join(f"{v:.4f}" for v in offset)
        + "&tilt_deg="
        + ",".join(f"{v:.4f}" for v in tilt)
    )
    with capture.open(uri, camera=paper_camera(), trigger="software") as device:
        device.trigger()
        frame = device.next_frame(timeout_ms=30000)
        meta = device.frame_meta(frame.sequence)
        truth = np.concatenate([meta["offset_mm"], meta["tilt_deg"]])
        return frame.array.copy(), truth


def table(name: str, errors: np.ndarray) -> None:
    print(f"{name}")
    print(f"  {'component':<14} {'median':>9} {'p95':>9} {'max':>9}")
    for k, component in enumerate(COMPONENTS):
        e = np.abs(errors[:, k])
        print(f"  {component:<14} {np.median(e):9.4f} {np.percentile(e, 95):9.4f} {np.max(e):9.4f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=50)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    pin_to_one_core()
    camera = paper_camera()
    target = calib.sim_target("room")
    ours, peer, determined, aligned_exact = [], [], [], None
    t_ours, t_live, t_peer = [], [], []
    for offset, tilt in misplacements(args.count, args.seed):
        image, truth = frame_of(offset, tilt)
        start = time.perf_counter()
        report = calib.align_to_target(camera, image, target)
        t_ours.append(time.perf_counter() - start)
        start = time.perf_counter()
        calib.align_to_target(camera, image, target, previous=report)
        t_live.append(time.perf_counter() - start)
        start = time.perf_counter()
        old = calib.align(camera, image)
        t_peer.append(time.perf_counter() - start)
        ours.append(np.concatenate([report.offset_mm, report.tilt_deg]) - truth)
        peer.append(np.concatenate([old.offset_mm, old.tilt_deg]) - truth)
        determined.append(all(report.determined))
    exact_image, _ = frame_of(np.zeros(3), np.zeros(2))
    aligned_exact = calib.align_to_target(camera, exact_image, target)

    print(
        f"alignment on {args.count} random misplacements (seed {args.seed}: +-{LATERAL_MM} mm "
        f"lateral, +-{AXIAL_MM} mm axial, +-{TILT_DEG} deg tilt), sim noise 1 grey level, "
        "1024 x 1024, one core\n"
    )
    table(
        "ours: calib.align_to_target (rim + camera's reflection + the room's boards)",
        np.array(ours),
    )
    print(f"  every component determined: {sum(determined)} of {len(determined)} frames")
    table("peer: calib.align (rim only, the page's estimate before)", np.array(peer))
    worst = np.max(np.abs(np.array(ours)), axis=0)
    within = bool(np.all(worst[:3] <= 0.1) and np.all(worst[3:] <= 0.05))
    print(f"\nours within 0.1 mm and 0.05 deg on every frame and component: {within}")
    print(
        f"exact camera: aligned={aligned_exact.aligned}, advice={aligned_exact.advice}, "
        f"offset {np.round(aligned_exact.offset_mm, 4)} mm, tilt "
        f"{np.round(aligned_exact.tilt_deg, 4)} deg"
    )
    print("\ntime per frame (median)")
    print(f"  ours, from scratch (boards detected): {1e3 * np.median(t_ours):7.1f} ms")
    print(
        f"  ours, live (features followed):       {1e3 * np.median(t_live):7.1f} ms "
        f"= {1 / np.median(t_live):.1f} estimates/s"
    )
    print(f"  peer, rim only:                       {1e3 * np.median(t_peer):7.1f} ms")


if __name__ == "__main__":
    main()
