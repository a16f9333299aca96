"""Batched epipolar_conic in conics per second on one core, beside a vectorised numpy
implementation of the same derivation (docs/design.md §2: back-project u1, n = E x1,
A2 = K^-T Rc M^T Q M Rc^T K^-1) measured in the same run; the two must agree.

    .venv/bin/python bench/epipolar_conics.py [--points 1000000]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import omnipolar as op
from bench_common import pin_to_one_core
from omnipolar.cameras import paper_camera


def numpy_conics(E: np.ndarray, u1: np.ndarray, cam: op.HyperbolicCamera) -> np.ndarray:
    """The peer: the hyperbolic model's conics with numpy, (N,3,3) at unit Frobenius norm."""
    a, b = cam.a, cam.b
    e = math.hypot(a, b)
    H = cam.Rc.T @ np.linalg.inv(cam.K)
    v = np.column_stack([u1, np.ones(len(u1))]) @ H.T
    # Upper sheet: mu = b^2 (e v_z + a |v|) / (b^2 v_z^2 - a^2 rho^2).
    rho2 = v[:, 0] ** 2 + v[:, 1] ** 2
    norm = np.linalg.norm(v, axis=1)
    mu = b * b * (e * v[:, 2] + a * norm) / (b * b * v[:, 2] ** 2 - a * a * rho2)
    m = mu[:, None] * v
    m[:, 2] -= 2 * e
    n = m @ E.T
    F = np.array([0.0, 0.0, -2 * e])
    M = np.empty((len(n), 4, 3))
    M[:, :3, :] = F[None, :, None] * n[:, None, :] - (n @ F)[:, None, None] * np.eye(3)
    M[:, 3, :] = n
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = -a * a
    Q[2, 2] = b * b
    Q[2, 3] = Q[3, 2] = e * b * b
    Q[3, 3] = b**4
    A = np.einsum("ji,nkj,kl,nlm,mo->nio", H, M, Q, M, H, optimize=True)
    return A / np.linalg.norm(A, axis=(1, 2))[:, None, None]


def best_time_s(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--points", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    pin_to_one_core()

    cam = paper_camera()
    R = np.array([[math.cos(0.3), -math.sin(0.3), 0], [math.sin(0.3), math.cos(0.3), 0], [0, 0, 1]])
    E = op.essential_from_motion(R, np.array([300.0, 50.0, 20.0]))
    rng = np.random.default_rng(0)
    # Pixels uniformly inside the rim's image (every one is on the mirror).
    radius = 470.0 * np.sqrt(rng.uniform(size=args.points))
    angle = rng.uniform(0, 2 * np.pi, size=args.points)
    u1 = np.column_stack([511.5 + radius * np.cos(angle), 511.5 + radius * np.sin(angle)])

    ours = op.epipolar_conic(E, u1, cam, cam)
    peer_sample = numpy_conics(E, u1[:100_000], cam)
    signs = np.sign(np.sum(ours[:100_000] * peer_sample, axis=(1, 2)))
    disagreement = np.abs(ours[:100_000] - signs[:, None, None] * peer_sample).max()

    ours_s = best_time_s(lambda: op.epipolar_conic(E, u1, cam, cam), args.repeats)
    peer_points = min(args.points, 200_000)
    peer_s = best_time_s(lambda: numpy_conics(E, u1[:peer_points], cam), args.repeats)
    ours_rate = args.points / ours_s
    peer_rate = peer_points / peer_s
    print(f"epipolar_conic, hyperbolic -> hyperbolic, one core, {args.points} pixels a batch")
    print(
        f"  omnipolar   {ours_rate / 1e6:8.1f} M conics/s  ({ours_s * 1e9 / args.points:.1f} ns "
        "a conic)"
    )
    print(f"  numpy peer  {peer_rate / 1e6:8.1f} M conics/s  (same derivation, vectorised)")
    print(f"  ratio {ours_rate / peer_rate:.1f}x; largest entry difference {disagreement:.1e}")
    print(f"  target >= 20 M conics/s: {'met' if ours_rate >= 20e6 else 'NOT met'}")


if __name__ == "__main__":
    main()
