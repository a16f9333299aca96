"""`omnipolar demo`: the paper's Fig. 8 on a synthetic scene.

The paper's hyperbolic camera (a = 28.1 mm, b = 23.4 mm, 1024 x 1024) sees a room from two rig
positions (a rail translation and a turntable rotation). E is estimated from noisy
correspondences, and the epipolar conics of three points are drawn in image 2 with both
epipoles and the mirror rim. Writes fig8.png and fig8.json and prints a short table.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import omnipolar as op
from omnipolar.cameras import paper_camera
from omnipolar.metrics import angle_deg, rotation_error_deg

IMAGE_SIZE_PX = 1024


def rig_motion(rail_mm: float, turntable_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Motion from rig position 0 to (rail_mm along x, turntable_deg about z): X2 = R (X1 - t)."""
    angle = math.radians(turntable_deg)
    c, s = math.cos(angle), math.sin(angle)
    camera2_in_1 = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return camera2_in_1.T, np.array([rail_mm, 0.0, 0.0])


def spread_indices(u: np.ndarray, centre: np.ndarray, count: int) -> list[int]:
    """`count` points spread in azimuth around the image centre."""
    azimuth = np.arctan2(u[:, 1] - centre[1], u[:, 0] - centre[0])
    order = np.argsort(azimuth)
    return [int(order[k * len(order) // count]) for k in range(count)]


def run_demo(
    out_dir: Path, seed: int, noise_px: float, num_points: int, rail_mm: float, turntable_deg: float
) -> dict:
    cam = paper_camera()
    R, t = rig_motion(rail_mm, turntable_deg)
    scene = op.synthetic_scene(cam, cam, R, t, num_points=num_points, noise_px=noise_px, seed=seed)
    u1, u2 = scene["u1"], scene["u2"]

    start = time.perf_counter()
    x1, x2 = cam.bearing(u1), cam.bearing(u2)
    E = op.estimate_essential(x1, x2)
    R_est, t_est, votes = op.select_motion(E, x1, x2)
    estimate_ms = 1e3 * (time.perf_counter() - start)
    E_true = op.essential_from_motion(R, t)
    E_true /= np.linalg.norm(E_true)
    sign = 1.0 if np.sum(E * E_true) >= 0 else -1.0

    chosen = spread_indices(u1, cam.K[:2, 2], 3)
    conics = op.epipolar_conic(E, u1[chosen], cam, cam)
    e1, e2 = op.epipoles(E, cam, cam)
    points = []
    for k, i in enumerate(chosen):
        points.append(
            {
                "u1_px": u1[i].tolist(),
                "u2_px": u2[i].tolist(),
                "conic": conics[k].tolist(),
                "kind": op.conic_kind(conics[k]),
                # The conic is in undistorted pixels (the real ones for an undistorted lens).
                "u2_distance_px": float(op.conic_distance(conics[k], cam.undistort_pixels(u2[i]))),
                "arc_px": op.epipolar_arc(E, u1[i], cam, cam, R=R_est, t=t_est).tolist(),
                "whole_conic_px": op.epipolar_arc(E, u1[i], cam, cam, samples=720).tolist(),
            }
        )

    result = {
        "camera": {
            "model": cam.model,
            "a_mm": cam.a,
            "b_mm": cam.b,
            "K": cam.K.tolist(),
            "rim_radius_mm": cam.rim_radius,
            "image_size_px": IMAGE_SIZE_PX,
        },
        "rig": {"rail_mm": rail_mm, "turntable_deg": turntable_deg},
        "scene": {"num_points": num_points, "noise_px": noise_px, "seed": seed},
        "motion_true": {"R": R.tolist(), "t_mm": t.tolist()},
        "motion_estimated": {"R": R_est.tolist(), "t_unit": t_est.tolist(), "votes": votes},
        "E_true": E_true.tolist(),
        "E_estimated": (sign * E).tolist(),
        "E_error_frobenius": float(np.linalg.norm(sign * E - E_true)),
        "rotation_error_deg": rotation_error_deg(R_est, R),
        "translation_direction_error_deg": angle_deg(t_est, t),
        "estimate_ms": estimate_ms,
        "epipoles_image1_px": e1.tolist(),
        "epipoles_image2_px": e2.tolist(),
        "points": points,
        "rim_image2_px": cam.rim_pixels(360).tolist(),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "fig8.json").write_text(json.dumps(result, indent=1, allow_nan=True))
    draw_figure(result, scene, render_views(cam, R, t), out_dir / "fig8.png")
    return result


def render_views(cam: op.HyperbolicCamera, R: np.ndarray, t: np.ndarray) -> list[np.ndarray]:
    """The two views as the sim camera renders them (a textured room), as backgrounds."""
    from omnipolar import capture

    views = []
    for pose in ((np.eye(3), np.zeros(3)), (R, t)):
        with capture.open(
            "sim://?noise=0", camera=cam, pose=pose, width=IMAGE_SIZE_PX, height=IMAGE_SIZE_PX
        ) as sim:
            views.append(sim.next_frame(timeout_ms=5000).array.copy())
    return views


def draw_figure(result: dict, scene: dict, views: list[np.ndarray], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rim = np.array(result["rim_image2_px"])
    colours = ["tab:red", "tab:green", "tab:blue"]
    fig, axes = plt.subplots(1, 2, figsize=(13, 6.8))
    for ax, image in zip(axes, (1, 2)):
        ax.imshow(
            views[image - 1],
            cmap="gray",
            vmin=0,
            vmax=255,
            alpha=0.55,
            zorder=0,
            extent=(-0.5, IMAGE_SIZE_PX - 0.5, IMAGE_SIZE_PX - 0.5, -0.5),
        )
        ax.plot(
            np.append(rim[:, 0], rim[0, 0]),
            np.append(rim[:, 1], rim[0, 1]),
            color="0.35",
            lw=1.2,
            label="mirror rim",
        )
        u = scene[f"u{image}"]
        ax.plot(
            u[:, 0], u[:, 1], ".", color="yellow", mec="k", mew=0.3, ms=5, label="correspondences"
        )
        ax.set_xlim(0, IMAGE_SIZE_PX)
        ax.set_ylim(IMAGE_SIZE_PX, 0)
        ax.set_aspect("equal")
        ax.set_xlabel("u (px)")
        ax.set_ylabel("v (px)")
    for k, point in enumerate(result["points"]):
        u1, u2 = point["u1_px"], point["u2_px"]
        axes[0].plot(*u1, "o", color=colours[k], ms=8, mfc="none", mew=2)
        whole = np.array(point["whole_conic_px"], dtype=float).reshape(-1, 2)
        arc = np.array(point["arc_px"], dtype=float).reshape(-1, 2)
        axes[1].plot(whole[:, 0], whole[:, 1], "--", color=colours[k], lw=0.9)
        axes[1].plot(
            arc[:, 0],
            arc[:, 1],
            "-",
            color=colours[k],
            lw=2.2,
            label=f"{point['kind']}, match {point['u2_distance_px']:.2f} px off",
        )
        axes[1].plot(*u2, "o", color=colours[k], ms=8, mfc="none", mew=2)
    for image, key in ((0, "epipoles_image1_px"), (1, "epipoles_image2_px")):
        e = np.array(result[key], dtype=float)
        axes[image].plot(e[:, 0], e[:, 1], "*", color="gold", mec="k", ms=16, label="epipoles")
    axes[0].set_title("image 1: three points")
    axes[1].set_title("image 2: their epipolar conics (solid: physical arc)")
    axes[1].legend(loc="lower left", fontsize=8, framealpha=0.85)
    fig.suptitle(
        f"Hyperbolic mirror a = 28.1 mm, b = 23.4 mm; rig move {result['rig']['rail_mm']:.0f} mm, "
        f"{result['rig']['turntable_deg']:.0f} deg; E from {result['scene']['num_points']} pairs "
        f"at {result['scene']['noise_px']} px noise: rotation error "
        f"{result['rotation_error_deg']:.2f} deg, baseline direction error "
        f"{result['translation_direction_error_deg']:.2f} deg",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def print_table(result: dict, out_dir: Path) -> None:
    print(
        f"omnipolar demo: {result['scene']['num_points']} correspondences at "
        f"{result['scene']['noise_px']} px noise, seed {result['scene']['seed']}"
    )
    print(
        f"  E estimated in {result['estimate_ms']:.3f} ms, |E - E_true| = "
        f"{result['E_error_frobenius']:.2e}"
    )
    print(
        f"  rotation error {result['rotation_error_deg']:.3f} deg, baseline direction error "
        f"{result['translation_direction_error_deg']:.3f} deg, "
        f"{result['motion_estimated']['votes']} of {result['scene']['num_points']} in front"
    )
    print(f"  {'point':>5}  {'u1 (px)':>18}  {'u2 (px)':>18}  {'conic':>9}  {'u2 off (px)':>11}")
    for k, p in enumerate(result["points"]):
        u1 = "({:.1f}, {:.1f})".format(*p["u1_px"])
        u2 = "({:.1f}, {:.1f})".format(*p["u2_px"])
        print(f"  {k + 1:>5}  {u1:>18}  {u2:>18}  {p['kind']:>9}  {p['u2_distance_px']:>11.3f}")
    for key, name in (("epipoles_image1_px", "image 1"), ("epipoles_image2_px", "image 2")):
        rows = ", ".join(
            "({:.1f}, {:.1f})".format(*e) if all(map(math.isfinite, e)) else "not imaged"
            for e in result[key]
        )
        print(f"  epipoles of {name}: {rows}")
    print(f"  wrote {out_dir / 'fig8.png'} and {out_dir / 'fig8.json'}")


def register(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "demo",
        help="the paper's Fig. 8 on a synthetic scene (PNG + JSON)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--out", type=Path, default=Path("out/demo"), help="output folder (default: out/demo)"
    )
    parser.add_argument("--seed", type=int, default=8, help="random seed of the scene")
    parser.add_argument(
        "--noise-px",
        type=float,
        default=0.5,
        help="pixel noise, standard deviation (default 0.5 px)",
    )
    parser.add_argument(
        "--points", type=int, default=30, help="number of correspondences (>= 8, default 30)"
    )
    parser.add_argument(
        "--rail-mm",
        type=float,
        default=300.0,
        help="rail translation between the two views (default 300 mm)",
    )
    parser.add_argument(
        "--turntable-deg",
        type=float,
        default=20.0,
        help="turntable rotation between the two views (default 20 deg)",
    )
    parser.set_defaults(
        run=lambda args: print_table(
            run_demo(
                args.out, args.seed, args.noise_px, args.points, args.rail_mm, args.turntable_deg
            ),
            args.out,
        )
    )
