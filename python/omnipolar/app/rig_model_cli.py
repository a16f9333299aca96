"""`omnipolar rig-model fit DIR --out rig.toml`: the rig model from a batch's motions.

Reads the sweep in DIR and its batch table (DIR/pairs.sqlite: the camera motion of each pair,
measured from the images, beside the rig's readings at both frames) and fits the hand-eye rig
model (omnipolar.calib.fit_rig_model): the viewpoint's offset from the turntable axis (mm,
the scale taken from the rail's readings), the camera's orientation on the turntable and the
rail's direction, each with its 1-sigma. The prior model (--rig-model, else the one the sweep
was taken with) fixes what the images cannot tell: the turntable's axis and point, the
direction about the axis in which the viewpoint lies, and its height along the axis. The fitted
model is written in the rig-model TOML schema (omnipolar.rig.model), so that
`omnipolar session --rig-model rig.toml` uses it. A sweep that cannot determine a parameter
(too few poses, one axis only) is an error that names it.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from omnipolar.app.rig_model_option import rig_model_from

MIN_INLIERS = 30  # pairs with fewer inliers give motions too loose to help


def fit_from_batch(folder: Path, prior_path: Path | None = None, min_inliers: int = MIN_INLIERS):
    """(fit, prior RigModel, rail joint, turntable joint, pairs used, jackknife) for a batch
    folder; jackknife is (the 1-sigmas counted by frames, frames left out), or None when too few
    frames can be left out."""
    from omnipolar.app.batch_store import TABLE, read_pairs
    from omnipolar.app.sweep_files import read_sweep
    from omnipolar.calib.rig_model_jackknife import frame_jackknife

    sweep = read_sweep(folder)
    prior = rig_model_from(prior_path) or sweep.rig_model
    rail, turntable = _rail_and_turntable(prior)
    table = Path(folder) / TABLE
    if not table.is_file():
        raise ValueError(f"{folder} has no {TABLE}: run omnipolar batch {folder} first")
    rows = [r for r in read_pairs(table) if r["status"] == "ok" and r["num_inliers"] >= min_inliers]
    if not rows:
        raise ValueError(f"{table} has no pair with {min_inliers} inliers or more to fit")
    fit = _fit_pairs(rows, prior, rail, turntable)
    try:
        jackknife = frame_jackknife(
            lambda keep: _fit_pairs([r for r, k in zip(rows, keep) if k], prior, rail, turntable),
            [r["a"] for r in rows],
            [r["b"] for r in rows],
            fit,
            turntable.vector,
            turntable.point_mm,
        )
    except ValueError:
        jackknife = None
    return fit, prior, rail, turntable, len(rows), jackknife


def _fit_pairs(rows: list[dict], prior, rail, turntable):
    from omnipolar.calib import fit_rig_model

    axis = turntable.vector
    offset = prior.viewpoint_mm - turntable.point_mm
    return fit_rig_model(
        [_mm(r["position_a"], rail.name) for r in rows],
        [_deg(r["position_a"], turntable.name) for r in rows],
        [_mm(r["position_b"], rail.name) for r in rows],
        [_deg(r["position_b"], turntable.name) for r in rows],
        [r["R"] for r in rows],
        [r["t"] for r in rows],
        [np.asarray(r["covariance"])[:3, :3] for r in rows],
        [r["sigma_translation_deg"] for r in rows],
        turntable_axis=axis,
        turntable_point_mm=turntable.point_mm,
        viewpoint_direction=offset,
        viewpoint_height_mm=float(offset @ axis),
    )


def features_downscale(folder: Path) -> int:
    """The image reduction the batch of `folder` detected its features on (tables written before
    the option existed were computed at the pipeline's default)."""
    from omnipolar import pipeline
    from omnipolar.app.batch_store import TABLE, read_settings

    options = read_settings(Path(folder) / TABLE).get("options", {})
    return int(options.get("downscale", pipeline.PairOptions().downscale))


def rig_model_toml(fit, rail, turntable, source: str, jackknife=None) -> str:
    """The fitted rig model in omnipolar.rig.model's schema, its 1-sigmas as comments."""

    def vector(v) -> str:
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"

    s = fit.sigma
    return "\n".join(
        [
            f"# Fitted by omnipolar rig-model fit from {fit.num_pairs} pairs of {source}",
            "# (hand-eye, docs/design.md §4). 1-sigma:",
            f"#   viewpoint offset from the turntable axis "
            f"{fit.viewpoint_offset_mm:.3f} +- {s['viewpoint_offset_mm']:.3f} mm",
            f"#   camera rotation (radial, tangential, axial) +- "
            f"{s['camera_rotation_radial_deg']:.4f}, {s['camera_rotation_tangential_deg']:.4f}, "
            f"{s['camera_rotation_axial_deg']:.4f} deg",
            f"#   rail azimuth +- {s['rail_azimuth_deg']:.4f} deg, tilt +- "
            f"{s['rail_tilt_deg']:.4f} deg",
            *_frames_comment(jackknife),
            f"#   RMS residual: rotation {fit.rms_rotation_residual_deg:.4f} deg, translation "
            f"direction {fit.rms_translation_residual_deg:.4f} deg",
            "# The turntable's axis and point, the viewpoint's direction about the axis and its",
            "# height along it are the prior model's: no motion can tell them.",
            "",
            "[[joint]]",
            f'name = "{rail.name}"',
            'type = "prismatic"',
            f"direction = {vector(fit.rail_direction)}",
            "",
            "[[joint]]",
            f'name = "{turntable.name}"',
            'type = "revolute"',
            f"axis = {vector(turntable.vector)}",
            f"point_mm = {vector(turntable.point_mm)}",
            "",
            "[camera]",
            f"viewpoint_mm = {vector(fit.viewpoint_mm)}",
            f"mirror_axis = {vector(fit.camera_rotation[:, 2])}",
            f"x_axis = {vector(fit.camera_rotation[:, 0])}",
            "",
        ]
    )


def _frames_comment(jackknife) -> list[str]:
    if jackknife is None:
        return []
    s, frames = jackknife
    return [
        f"#   counted by frames (leaving out each of {frames} in turn): offset +- "
        f"{s['viewpoint_offset_mm']:.3f} mm, turn +- {s['camera_rotation_axial_deg']:.4f} deg, "
        f"rail azimuth +- {s['rail_azimuth_deg']:.4f} deg"
    ]


def summary_of(fit, prior, jackknife=None) -> dict:
    """The fit as JSON-able numbers, beside the prior's."""
    tilt = math.degrees(math.asin(np.clip(fit.rail_direction @ prior.joints[1].vector, -1, 1)))
    return {
        "viewpoint_offset_mm": fit.viewpoint_offset_mm,
        "viewpoint_mm": fit.viewpoint_mm.tolist(),
        "camera_rotation": fit.camera_rotation.tolist(),
        "rail_direction": fit.rail_direction.tolist(),
        "rail_tilt_deg": tilt,
        "sigma": fit.sigma,
        "variance_factor": fit.variance_factor,
        "rms_rotation_residual_deg": fit.rms_rotation_residual_deg,
        "rms_translation_residual_deg": fit.rms_translation_residual_deg,
        "num_pairs": fit.num_pairs,
        "sigma_by_frames": jackknife[0] if jackknife else None,
        "frames_left_out": jackknife[1] if jackknife else 0,
    }


def _rail_and_turntable(model):
    kinds = [j.kind for j in model.joints]
    if kinds != ["prismatic", "revolute"]:
        raise ValueError(
            "rig-model fit handles a rail carrying a turntable (joints prismatic then revolute), "
            f"the rig model has {kinds}"
        )
    return model.joints[0], model.joints[1]


def _mm(position: dict, name: str) -> float:
    return float(position[name])


def _deg(position: dict, name: str) -> float:
    value = float(position[name])
    return math.degrees(value) if name.endswith("_rad") else value


def register(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "rig-model",
        help="the rig model from a batch's motions (hand-eye)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    fit = actions.add_parser(
        "fit",
        help="fit the rig model to DIR's batch and write it as TOML",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example:\n  omnipolar sweep --out out/s --rail 0:200:50 --turntable 0:90:15\n"
        "  omnipolar batch out/s && omnipolar rig-model fit out/s --out rig.toml\n"
        "  omnipolar session --rig-model rig.toml",
    )
    fit.add_argument("folder", type=Path, metavar="DIR", help="a sweep folder with its batch")
    fit.add_argument("--out", type=Path, required=True, help="the fitted model (TOML)")
    fit.add_argument(
        "--rig-model",
        type=Path,
        metavar="FILE.toml",
        default=None,
        help="the prior model (turntable axis and point; default: the sweep's)",
    )
    fit.add_argument(
        "--min-inliers",
        type=int,
        default=MIN_INLIERS,
        help=f"leave out pairs with fewer inliers (default {MIN_INLIERS})",
    )

    def run(args: argparse.Namespace) -> int:
        from omnipolar.rig.model import RigModel

        result, prior, rail, turntable, used, jackknife = fit_from_batch(
            args.folder, args.rig_model, args.min_inliers
        )
        text = rig_model_toml(result, rail, turntable, str(args.folder), jackknife)
        RigModel.from_toml(text)  # what we write is what the schema reads
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text, encoding="utf-8")
        summary = summary_of(result, prior, jackknife)
        args.out.with_suffix(".json").write_text(json.dumps(summary, indent=1) + "\n")
        s = result.sigma
        print(f"omnipolar rig-model fit: {used} pairs of {args.folder}")
        reduced = features_downscale(args.folder)
        if reduced > 1:
            from omnipolar.app.batch_store import TABLE

            print(
                f"  note: the batch detected features on the image reduced {reduced} x {reduced}:"
                " its translations share an error the sigmas leave out (in the sim the camera's"
                " turn about the turntable axis came out up to 0.3 deg off, against 0.05 at full"
                f" resolution); remove {Path(args.folder) / TABLE} and run omnipolar"
                " batch again (full resolution by default)",
                file=sys.stderr,
            )
        print(
            f"  viewpoint offset from the turntable axis {result.viewpoint_offset_mm:.3f} "
            f"+- {s['viewpoint_offset_mm']:.3f} mm"
        )
        print(f"  viewpoint {np.round(result.viewpoint_mm, 3).tolist()} mm")
        print(
            f"  camera mirror axis {np.round(result.camera_rotation[:, 2], 5).tolist()} "
            f"(+- {s['camera_rotation_radial_deg']:.4f}, {s['camera_rotation_tangential_deg']:.4f}"
            f", {s['camera_rotation_axial_deg']:.4f} deg)"
        )
        print(
            f"  rail direction {np.round(result.rail_direction, 5).tolist()}, tilt "
            f"{summary['rail_tilt_deg']:.4f} +- {s['rail_tilt_deg']:.4f} deg"
        )
        print(
            f"  RMS residual: rotation {result.rms_rotation_residual_deg:.4f} deg, translation "
            f"{result.rms_translation_residual_deg:.4f} deg (variance factor "
            f"{result.variance_factor:.2f})"
        )
        if jackknife is not None:
            j, frames = jackknife
            print(
                f"  1-sigmas counted by frames (leaving out each of {frames} in turn; the pairs"
                f" share them): offset {j['viewpoint_offset_mm']:.3f} mm, camera rotation "
                f"{j['camera_rotation_radial_deg']:.4f}, {j['camera_rotation_tangential_deg']:.4f}"
                f", {j['camera_rotation_axial_deg']:.4f} deg, rail azimuth "
                f"{j['rail_azimuth_deg']:.4f}, tilt {j['rail_tilt_deg']:.4f} deg"
            )
        print(f"  wrote {args.out} and {args.out.with_suffix('.json')}")
        return 0

    fit.set_defaults(run=run)
