"""DIR/report.html of a batch: how the estimate's error grows with the baseline and the
turntable angle, the inlier counts, and how repeatable the rig is.

errors_vs_baseline.png  rotation and translation-direction error against the rig's baseline,
                        coloured by the pair's turntable angle
errors_vs_angle.png     the same against the turntable angle, coloured by the baseline
inliers.png             inlier counts against the baseline, and their histogram
repeatability.png       (sweeps with --repeat) for each pair of poses measured in several
                        passes, the scatter of the estimated motion between passes beside
                        the pipeline's own 1-sigma: a repeatable rig shows no more scatter than
                        the estimator's noise; and the spread of the rig's reported positions
"""

from __future__ import annotations

import html
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from omnipolar.metrics import angle_deg, rotation_error_deg


def write_report(folder: Path, sweep) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from omnipolar.app.batch_store import TABLE, read_pairs

    rows = read_pairs(folder / TABLE)
    ok = [r for r in rows if r["status"] == "ok"]
    repeats = repeatability(ok)
    spread = position_spread(sweep.frames())
    figures = []
    if ok:
        _errors_against(
            plt,
            ok,
            "rig_baseline_mm",
            "rig baseline (mm)",
            "rig_rotation_deg",
            "turntable angle (deg)",
            folder / "errors_vs_baseline.png",
        )
        _errors_against(
            plt,
            ok,
            "rig_rotation_deg",
            "rig rotation (deg)",
            "rig_baseline_mm",
            "baseline (mm)",
            folder / "errors_vs_angle.png",
        )
        _inliers(plt, ok, folder / "inliers.png")
        figures += [
            ("Error against the baseline", "errors_vs_baseline.png"),
            ("Error against the turntable angle", "errors_vs_angle.png"),
            ("Inliers", "inliers.png"),
        ]
    if repeats:
        _repeatability(plt, repeats, folder / "repeatability.png")
        figures.append(("Repeatability", "repeatability.png"))
    summary = _summary(rows, ok, repeats, spread)
    (folder / "report.json").write_text(json.dumps(summary, indent=1) + "\n")
    path = folder / "report.html"
    path.write_text(_page(summary, figures, sweep))
    return path


def repeatability(ok_rows: list[dict]) -> list[dict]:
    """Pairs of the same two poses measured in more than one pass: the RMS angle of the
    estimated rotations about their mean, and of the translation directions about theirs."""
    groups = defaultdict(list)
    for row in ok_rows:
        key = (json.dumps(_nominal(row, "a")), json.dumps(_nominal(row, "b")))
        groups[key].append(row)
    found = []
    for (pose_a, pose_b), members in sorted(groups.items()):
        if len(members) < 2:
            continue
        rotations = [np.array(r["R"]) for r in members]
        U, _, Vt = np.linalg.svd(sum(rotations))  # the chordal mean, projected onto SO(3)
        mean_R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
        directions = np.array([r["t"] for r in members])
        mean_t = directions.sum(axis=0)
        found.append(
            {
                "pose_a": json.loads(pose_a),
                "pose_b": json.loads(pose_b),
                "passes": len(members),
                "rotation_scatter_deg": _rms([rotation_error_deg(R, mean_R) for R in rotations]),
                "translation_scatter_deg": _rms([angle_deg(t, mean_t) for t in directions]),
                "sigma_rotation_deg": _rms([r["sigma_rotation_deg"] for r in members]),
                "sigma_translation_deg": _rms([r["sigma_translation_deg"] for r in members]),
                "rig_baseline_mm": float(np.mean([r["rig_baseline_mm"] for r in members])),
            }
        )
    return found


def position_spread(frames: dict) -> dict[str, float]:
    """The largest spread (max - min) of each reported axis over the visits of one pose."""
    visits = defaultdict(list)
    for frame in frames.values():
        visits[json.dumps(frame.pose.target, sort_keys=True)].append(frame.position)
    spread: dict[str, float] = {}
    for positions in visits.values():
        if len(positions) < 2:
            continue
        for axis in positions[0]:
            values = [p[axis] for p in positions]
            spread[axis] = max(spread.get(axis, 0.0), max(values) - min(values))
    return spread


def _nominal(row: dict, end: str) -> dict:
    # The pose a frame was meant to be at: its reported position rounded to the rig's 1 um.
    return {k: round(v, 3) for k, v in sorted(row[f"position_{end}"].items())}


def _rms(values) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values**2))) if values.size else float("nan")


def _errors_against(plt, rows, x_key, x_label, colour_key, colour_label, path: Path) -> None:
    from matplotlib.colors import Normalize

    x = np.array([r[x_key] for r in rows])
    colour = np.array([r[colour_key] for r in rows])
    low, high = float(colour.min()), float(colour.max())
    norm = Normalize(low, high if high > low else low + 1.0)  # one value: still one colour
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    for ax, key, sigma, title in (
        (axes[0], "rotation_error_deg", "sigma_rotation_deg", "rotation error"),
        (axes[1], "translation_error_deg", "sigma_translation_deg", "translation direction error"),
    ):
        y = np.array([np.nan if r[key] is None else r[key] for r in rows], dtype=float)
        s = np.array([r[sigma] for r in rows])
        ax.errorbar(x, y, yerr=s, fmt="none", ecolor="0.75", lw=0.8, zorder=1)
        dots = ax.scatter(x, y, c=colour, cmap="viridis", norm=norm, s=22, zorder=2)
        ax.set_xlabel(x_label)
        ax.set_ylabel(f"{title} (deg)")
        ax.set_title(title, fontsize=10)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    fig.suptitle(
        "estimate against the rig's motion (grey bars: the pipeline's 1-sigma)", fontsize=11
    )
    fig.colorbar(dots, ax=axes, label=colour_label, shrink=0.9)
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)


def _inliers(plt, rows, path: Path) -> None:
    baseline = np.array([r["rig_baseline_mm"] for r in rows])
    inliers = np.array([r["num_inliers"] for r in rows])
    matches = np.array([r["num_matches"] for r in rows])
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(12, 4.4))
    ax.scatter(baseline, matches, s=16, color="0.6", label="matches")
    ax.scatter(baseline, inliers, s=16, color="tab:green", label="inliers")
    ax.set_xlabel("rig baseline (mm)")
    ax.set_ylabel("count")
    ax.set_ylim(bottom=0)
    ax.legend()
    ax.grid(alpha=0.3)
    ax.set_title("inliers and matches per pair", fontsize=10)
    hist.hist(inliers, bins=min(30, max(5, len(rows) // 3)), color="tab:green")
    hist.set_xlabel("inliers per pair")
    hist.set_ylabel("pairs")
    hist.set_title(f"{len(rows)} pairs, median {np.median(inliers):.0f} inliers", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _repeatability(plt, repeats, path: Path) -> None:
    order = np.argsort([r["rig_baseline_mm"] for r in repeats])
    k = np.arange(len(repeats))
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.4))
    for ax, key, sigma, title in (
        (axes[0], "rotation_scatter_deg", "sigma_rotation_deg", "rotation"),
        (axes[1], "translation_scatter_deg", "sigma_translation_deg", "translation direction"),
    ):
        ax.bar(
            k, [repeats[i][key] for i in order], color="tab:blue", label="scatter between passes"
        )
        ax.plot(
            k,
            [repeats[i][sigma] for i in order],
            "o",
            color="tab:red",
            ms=5,
            label="the pipeline's 1-sigma",
        )
        ax.set_xlabel("pair of poses (sorted by baseline)")
        ax.set_ylabel(f"{title} (deg, RMS)")
        ax.set_title(f"{title}: repeated pairs", fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _summary(rows, ok, repeats, spread) -> dict:
    def median(key):
        values = [r[key] for r in ok if r[key] is not None]
        return float(np.median(values)) if values else None

    stages = defaultdict(list)
    for row in ok:
        for stage, ms in (row["timings_ms"] or {}).items():
            stages[stage].append(ms)
    return {
        "pairs": len(rows),
        "ok": len(ok),
        "failed": len(rows) - len(ok),
        "failures": [
            {"a": r["a"], "b": r["b"], "error": r["error"]} for r in rows if r["status"] != "ok"
        ][:20],
        "median_rotation_error_deg": median("rotation_error_deg"),
        "median_translation_error_deg": median("translation_error_deg"),
        "median_inliers": median("num_inliers"),
        "median_stage_ms": {k: float(np.median(v)) for k, v in stages.items()},
        "repeated_pairs": len(repeats),
        "rotation_scatter_deg": _rms([r["rotation_scatter_deg"] for r in repeats])
        if repeats
        else None,
        "translation_scatter_deg": _rms([r["translation_scatter_deg"] for r in repeats])
        if repeats
        else None,
        "reported_position_spread": spread,
    }


def _page(summary: dict, figures, sweep) -> str:
    def number(value, digits=3):
        return "&ndash;" if value is None else f"{value:.{digits}f}"

    stages = "".join(
        f"<tr><td>{html.escape(k)}</td><td>{v:.1f} ms</td></tr>"
        for k, v in summary["median_stage_ms"].items()
    )
    failures = "".join(
        f"<li>{f['a']} &ndash; {f['b']}: {html.escape(f['error'] or '')}</li>"
        for f in summary["failures"]
    )
    spread = (
        ", ".join(
            f"{html.escape(k)} {v:.4f}" for k, v in summary["reported_position_spread"].items()
        )
        or "no pose visited twice"
    )
    repeat_note = (
        f"{summary['repeated_pairs']} pairs of poses measured in several passes: the estimated "
        f"rotation scatters by {number(summary['rotation_scatter_deg'])} deg RMS and the "
        f"translation direction by {number(summary['translation_scatter_deg'])} deg RMS "
        "between passes."
        if summary["repeated_pairs"]
        else "No pair of poses was measured twice: sweep with --repeat 2 or more."
    )
    images = "".join(
        f'<h2>{html.escape(title)}</h2><img src="{name}" alt="{html.escape(title)}">'
        for title, name in figures
    )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>omnipolar batch</title>
<style>body{{font-family:sans-serif;max-width:1320px;margin:1em auto;}} img{{max-width:100%;}}
td,th{{text-align:left;padding:.1em .6em;}}</style></head><body>
<h1>Batch of {summary["pairs"]} pairs</h1>
<p>Sweep of {len(sweep.plan)} poses, camera <code>{
        html.escape(str(sweep.devices.get("camera_uri") or "sim"))
    }</code>; table <a href="pairs.sqlite">pairs.sqlite</a>, numbers
<a href="report.json">report.json</a>.</p>
<table>
<tr><th>pairs computed</th><td>{summary["ok"]} (refused by the pipeline: {
        summary["failed"]
    })</td></tr>
<tr><th>median rotation error vs the rig</th><td>{
        number(summary["median_rotation_error_deg"])
    } deg</td></tr>
<tr><th>median translation direction error vs the rig</th>
 <td>{number(summary["median_translation_error_deg"])} deg</td></tr>
<tr><th>median inliers</th><td>{number(summary["median_inliers"], 0)}</td></tr>
<tr><th>largest spread of a reported position over visits</th><td>{spread}</td></tr>
</table>
<p>{repeat_note}</p>
{images}
<h2>Median time per stage (per pair, on its worker)</h2><table>{stages}</table>
{f"<h2>Pairs the pipeline refused</h2><ul>{failures}</ul>" if failures else ""}
</body></html>
"""
