"""The HTML report of a two-view session: figures after the paper's Figs. 8 and 9 and a table.

fig8.png: frame A with the chosen points and the inlier / outlier matches; frame B with those
points' epipolar conics (dashed: the whole imaged conic; solid: the physical arc) and both
epipoles. fig9.png: a few inlier matches with their conics in both frames (the conic of u_a
passes through u_b in B and the conic of u_b through u_a in A). residuals.png: the histogram
of the pixel residuals. report.html ties them to the numbers of report.json.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

import omnipolar as op
from omnipolar.app.demo import spread_indices

COLOURS = ["tab:red", "tab:green", "tab:blue", "tab:orange", "tab:purple", "tab:cyan"]


def write_html(
    out_dir: Path, report: dict, result, image_a: np.ndarray, image_b: np.ndarray, cam
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _figure_8(plt, result, image_a, image_b, cam, out_dir / "fig8.png")
    _figure_9(plt, result, image_a, image_b, cam, out_dir / "fig9.png")
    _residuals(plt, result, report, out_dir / "residuals.png")
    (out_dir / "report.html").write_text(_page(report))


def _frame_axes(ax, image: np.ndarray, cam, title: str) -> None:
    height, width = image.shape[:2]
    ax.imshow(
        image,
        cmap="gray",
        vmin=0,
        vmax=255,
        alpha=0.6,
        extent=(-0.5, width - 0.5, height - 0.5, -0.5),
    )
    rim = cam.rim_pixels(360)
    if len(rim):
        ax.plot(
            np.append(rim[:, 0], rim[0, 0]), np.append(rim[:, 1], rim[0, 1]), color="0.3", lw=1.0
        )
    ax.set_xlim(0, width)
    ax.set_ylim(height, 0)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")


def _epipoles(ax, epipoles: np.ndarray) -> None:
    e = np.asarray(epipoles, dtype=float)
    ax.plot(e[:, 0], e[:, 1], "*", color="gold", mec="k", ms=15, label="epipoles")


def _figure_8(plt, result, image_a, image_b, cam, path: Path) -> None:
    fig, (ax_a, ax_b) = plt.subplots(1, 2, figsize=(13, 6.8))
    _frame_axes(
        ax_a,
        image_a,
        cam,
        f"frame A: {result.num_inliers} inliers (green) of "
        f"{len(result.u_a)} matches (red: outliers)",
    )
    _frame_axes(
        ax_b, image_b, cam, "frame B: epipolar conics of the circled points (solid: physical arc)"
    )
    inl = result.inliers
    ax_a.plot(result.u_a[inl, 0], result.u_a[inl, 1], ".", color="lime", ms=2.5)
    ax_a.plot(result.u_a[~inl, 0], result.u_a[~inl, 1], "x", color="red", ms=3)
    for k, (point, arc, kind) in enumerate(zip(result.points, result.arcs, result.conic_kinds)):
        colour = COLOURS[k % len(COLOURS)]
        ax_a.plot(*point, "o", color=colour, ms=10, mfc="none", mew=2)
        whole = op.epipolar_arc(result.E, point, cam, cam)
        ax_b.plot(whole[:, 0], whole[:, 1], "--", color=colour, lw=0.9)
        ax_b.plot(arc[:, 0], arc[:, 1], "-", color=colour, lw=2.2, label=kind)
    _epipoles(ax_a, result.epipoles_a)
    _epipoles(ax_b, result.epipoles_b)
    ax_b.legend(loc="lower left", fontsize=8, framealpha=0.85)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _figure_9(plt, result, image_a, image_b, cam, path: Path) -> None:
    fig, (ax_a, ax_b) = plt.subplots(1, 2, figsize=(13, 6.8))
    _frame_axes(ax_a, image_a, cam, "frame A: conics of the matches' points in B")
    _frame_axes(ax_b, image_b, cam, "frame B: conics of the matches' points in A")
    chosen = _spread(result.u_a, np.flatnonzero(result.inliers), len(COLOURS))
    for k, index in enumerate(chosen):
        colour = COLOURS[k]
        u_a, u_b = result.u_a[index], result.u_b[index]
        in_b = op.epipolar_arc(result.E, u_a, cam, cam, R=result.R, t=result.t)
        in_a = op.epipolar_arc(result.E.T, u_b, cam, cam)
        ax_b.plot(in_b[:, 0], in_b[:, 1], "-", color=colour, lw=1.6)
        ax_a.plot(in_a[:, 0], in_a[:, 1], "-", color=colour, lw=1.6)
        ax_a.plot(*u_a, "o", color=colour, ms=8, mfc="none", mew=2)
        ax_b.plot(*u_b, "o", color=colour, ms=8, mfc="none", mew=2)
    _epipoles(ax_a, result.epipoles_a)
    _epipoles(ax_b, result.epipoles_b)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _spread(u: np.ndarray, candidates: np.ndarray, count: int) -> list[int]:
    """`count` of the candidate rows spread in azimuth about their centre."""
    if len(candidates) == 0:
        return []
    picked = spread_indices(u[candidates], u[candidates].mean(axis=0), min(count, len(candidates)))
    return [int(candidates[k]) for k in picked]


def _residuals(plt, result, report: dict, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    finite = result.residuals_px[np.isfinite(result.residuals_px)]
    ax.hist(np.clip(finite, 0, 10), bins=50, color="tab:blue")
    ax.axvline(
        report["median_residual_px"],
        color="k",
        ls="--",
        label=f"median of inliers {report['median_residual_px']:.2f} px",
    )
    ax.set_xlabel("distance from the epipolar conics (px, clipped at 10)")
    ax.set_ylabel("matches")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _matrix_html(rows) -> str:
    body = "".join("<tr>" + "".join(f"<td>{v:+.5f}</td>" for v in row) + "</tr>" for row in rows)
    return f"<table class='m'>{body}</table>"


def _number(value, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "undefined"
    return f"{value:.{digits}f}"


def _position_basis(statements: list) -> str:
    """What the rig's positions rest on: its homing, or a position statement (values, time)."""
    said = []
    for statement in statements:
        if statement is None:
            text = "nothing stated (an unchecked position)"
        elif statement["method"] == "home":
            text = f"homing at {statement.get('time_utc') or 'an unknown time'}"
        else:
            values = ", ".join(f"{k} = {v:g}" for k, v in (statement.get("values") or {}).items())
            text = f"the statement {values} at {statement.get('time_utc') or 'an unknown time'}"
        if text not in said:
            said.append(text)
    return "; ".join(said) or "nothing stated"


def _page(report: dict) -> str:
    timings = "".join(
        f"<tr><td>{html.escape(k)}</td><td>{v:.1f} ms</td></tr>"
        for k, v in report["timings_ms"].items()
    )
    frames = ", ".join(f'<a href="{html.escape(f)}">{html.escape(f)}</a>' for f in report["frames"])
    positions = " &rarr; ".join(
        html.escape(", ".join(f"{k} = {v:g}" for k, v in p.items()))
        for p in report["rig_positions"]
    )
    basis = html.escape(_position_basis(report.get("position_statements") or []))
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>omnipolar session</title>
<style>body{{font-family:sans-serif;max-width:1320px;margin:1em auto;}}
table.m td{{font-family:monospace;padding:0 .6em;}} img{{max-width:100%;}}
td,th{{text-align:left;padding:.1em .6em;}}</style></head><body>
<h1>Two-view session</h1>
<p>Camera <code>{html.escape(report["camera_uri"])}</code>, rig
<code>{html.escape(report["rig_url"])}</code>: {positions}
(baseline {report["rig_baseline_mm"]:.1f} mm). Positions rest on {basis}.</p>
<table>
<tr><th>matches</th><td>{report["matches"]}</td></tr>
<tr><th>inliers</th><td>{report["inliers"]}</td></tr>
<tr><th>median residual of inliers</th><td>{report["median_residual_px"]:.3f} px</td></tr>
<tr><th>rotation error vs the rig</th><td>{_number(report["rotation_error_deg"])} deg
 (1-sigma {report["sigma_rotation_deg"]:.3f} deg)</td></tr>
<tr><th>translation direction error vs the rig</th>
 <td>{_number(report["translation_error_deg"])} deg
 (1-sigma {report["sigma_translation_deg"]:.3f} deg)</td></tr>
</table>
<h2>Estimated motion beside the rig's</h2>
<table><tr><th></th><th>estimated</th><th>rig</th></tr>
<tr><th>R</th><td>{_matrix_html(report["R"])}</td><td>{_matrix_html(report["rig_R"])}</td></tr>
<tr><th>t (unit)</th><td>{_matrix_html([report["t"]])}</td>
 <td>{_matrix_html([report["rig_t"]])}</td></tr>
<tr><th>E</th><td>{_matrix_html(report["E"])}</td><td></td></tr></table>
<h2>Fig. 8: epipolar conics</h2><img src="fig8.png" alt="epipolar conics in frame B">
<h2>Fig. 9: conics of matches in both frames</h2><img src="fig9.png" alt="conics in both frames">
<h2>Residuals</h2><img src="residuals.png" alt="residual histogram">
<h2>Time per stage</h2><table>{timings}</table>
<p>Frames: {frames};
numbers: <a href="report.json">report.json</a>.</p>
</body></html>
"""
