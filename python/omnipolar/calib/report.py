"""The calibration report: a self-contained folder with report.html, its PNG figures and
report.json holding the numbers the figures draw.

    from omnipolar.calib import report
    path = report.write_report("out/", result, object_points, image_points,
                               view_names=names, rim=rim, image=first_image)

Figures (matplotlib, Agg):
- residuals.png: each corner's residual (detected - reprojected) as a vector over the image,
  magnified by a stated factor, with the rim;
- coverage.png: every used corner over an image and the rim, and how the corners spread over
  the mirror's radius (a calibration only knows the part of the mirror its corners cover);
- per_view.png: the RMS reprojection error of each view, rejected views marked;
- rim.png: the fitted rim circle and the edge points the fit used, over the image.

The residuals are recomputed here from result.camera (which carries the fitted distortion) and
result.poses: u = camera.project(R X + t), the image formation of calib/calibrate_residual.h;
their per-view RMS is checked against the calibration's own and the report refuses to be written
when they disagree, so the figures cannot silently show another model's errors.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

__all__ = ["residuals", "write_report"]

# Per-view RMS recomputed here and the calibration's may differ by round-off only.
_RMS_AGREEMENT_PX = 1e-6


def residuals(result, object_points, image_points) -> list:
    """Per view: (M, 2) detected - reprojected pixels (NaN rows where a corner is missing or not
    imaged), or None for a view without a pose (not detected or rejected)."""
    if not (len(object_points) == len(image_points) == len(result.poses)):
        raise ValueError(
            f"object_points, image_points and result.poses must have one entry per "
            f"view, got {len(object_points)}, {len(image_points)} and "
            f"{len(result.poses)}"
        )
    out = []
    for board, pixels, pose in zip(object_points, image_points, result.poses):
        if pose is None or pixels is None or len(pixels) == 0:
            out.append(None)
            continue
        R, t = (np.asarray(v, dtype=np.float64) for v in pose)
        X = np.asarray(board, dtype=np.float64) @ R.T + t
        u = result.camera.project(X)
        out.append(np.asarray(pixels, dtype=np.float64) - u)
    return out


def _rms(r: np.ndarray) -> float:
    good = np.all(np.isfinite(r), axis=1)
    return float(np.sqrt(np.mean(np.sum(r[good] ** 2, axis=1)))) if good.any() else math.nan


def _num(v):
    return None if v is None or not math.isfinite(float(v)) else float(v)


def _points(a) -> list:
    return [[_num(x) for x in row] for row in np.asarray(a, dtype=np.float64)]


def _draw_rim(ax, rim, **style):
    if rim is None:
        return
    t = np.linspace(0, 2 * np.pi, 721)
    ax.plot(rim.center[0] + rim.radius * np.cos(t), rim.center[1] + rim.radius * np.sin(t), **style)


def _image_axes(ax, image, size):
    w, h = size
    if image is not None:
        ax.imshow(
            image, cmap="gray", vmin=0, vmax=255, alpha=0.45, extent=(-0.5, w - 0.5, h - 0.5, -0.5)
        )
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")


def _figure_residuals(path, plt, res, image_points, image, size, rim, view_colors):
    fig, ax = plt.subplots(figsize=(8, 8 * size[1] / size[0] + 0.6))
    _image_axes(ax, image, size)
    _draw_rim(ax, rim, color="tab:green", lw=0.8, label="rim")
    norms = np.concatenate(
        [np.linalg.norm(r[np.all(np.isfinite(r), axis=1)], axis=1) for r in res if r is not None]
        or [np.zeros(0)]
    )
    typical = float(np.percentile(norms, 90)) if norms.size else 1.0
    # Magnify so that a typical (90th percentile) residual draws ~3 % of the image width.
    scale = 0.03 * size[0] / max(typical, 1e-9)
    for i, (r, p) in enumerate(zip(res, image_points)):
        if r is None:
            continue
        p = np.asarray(p, dtype=np.float64)
        ax.quiver(
            p[:, 0],
            p[:, 1],
            r[:, 0] * scale,
            r[:, 1] * scale,
            angles="xy",
            scale_units="xy",
            scale=1.0,
            width=0.002,
            color=view_colors[i],
        )
    ax.set_title(f"residual vectors (detected - reprojected), magnified {scale:.0f}x")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return scale


def _figure_coverage(path, plt, image_points, used, image, size, rim, view_colors, names):
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(13, 6), width_ratios=(1.4, 1))
    _image_axes(ax, image, size)
    _draw_rim(ax, rim, color="tab:green", lw=1.0, label="rim")
    radii = []
    for i, p in enumerate(image_points):
        if p is None or len(p) == 0:
            continue
        p = np.asarray(p, dtype=np.float64)
        ax.scatter(
            p[:, 0],
            p[:, 1],
            s=4,
            color=view_colors[i],
            marker="o" if used[i] else "x",
            label=names[i],
        )
        if rim is not None and used[i]:
            radii.append(np.linalg.norm(p - rim.center, axis=1) / rim.radius)
    ax.set_title("corners of every view (x: view not used)")
    if len(names) <= 20:
        ax.legend(fontsize=6, markerscale=2, loc="upper right", ncol=2)
    edges = np.linspace(0.0, 1.0, 21)
    counts = np.histogram(np.concatenate(radii), bins=edges)[0] if radii else np.zeros(20, int)
    hist.bar(
        edges[:-1], counts, width=np.diff(edges), align="edge", color="tab:blue", edgecolor="white"
    )
    hist.set_xlabel("distance from the rim centre / rim radius")
    hist.set_ylabel("corners of the used views")
    hist.set_title("coverage of the mirror's radius" if rim is not None else "(no rim fitted)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return edges, counts


def _figure_per_view(path, plt, per_view, rejected, names, total_rms):
    fig, ax = plt.subplots(figsize=(max(6, 0.45 * len(names) + 2), 4))
    x = np.arange(len(names))
    values = [0.0 if v is None or not math.isfinite(v) else v for v in per_view]
    colors = ["tab:gray" if i in rejected or values[i] == 0.0 else "tab:blue" for i in x]
    ax.bar(x, values, color=colors)
    for i in x:
        if i in rejected or values[i] == 0.0:
            ax.text(i, 0.0, " not used", rotation=90, ha="center", va="bottom", fontsize=7)
    ax.axhline(total_rms, color="tab:red", lw=1, label=f"overall RMS {total_rms:.3f} px")
    ax.set_xticks(x, names, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("RMS reprojection error (px)")
    ax.set_title("error per view")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _figure_rim(path, plt, rim, image, size):
    fig, ax = plt.subplots(figsize=(8, 8 * size[1] / size[0] + 0.6))
    _image_axes(ax, image, size)
    if rim is not None:
        _draw_rim(ax, rim, color="tab:green", lw=1.0, label="fitted circle")
        ax.scatter(
            rim.points[:, 0],
            rim.points[:, 1],
            s=3,
            color="tab:red",
            label=f"edge points ({len(rim.points)})",
        )
        ax.plot(*rim.center, "+", color="tab:green", ms=14)
        su, sv = rim.center_sigma
        ax.set_title(
            f"rim: centre ({rim.center[0]:.2f}, {rim.center[1]:.2f}) "
            f"± ({su:.2f}, {sv:.2f}) px, radius {rim.radius:.2f} "
            f"± {rim.radius_sigma:.2f} px, rms {rim.rms_px:.2f} px",
            fontsize=9,
        )
        ax.legend(loc="upper right")
    else:
        ax.set_title("no rim fitted")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_report(
    out_dir,
    result,
    object_points,
    image_points,
    *,
    view_names=None,
    rim=None,
    image=None,
    detections=None,
    title="omnipolar calibration",
) -> Path:
    """Writes report.html, residuals.png, coverage.png, per_view.png, rim.png and report.json
    into out_dir (created) and returns the path of report.html.

    result: a CalibrationResult of omnipolar.calib.calibrate; object_points / image_points: the
    lists it was given (None for an undetected view). rim: a Rim of omnipolar.calib.fit_rim, or
    None. image: one (H, W) uint8 view drawn beneath the figures. detections: per view a dict
    with "method" and "reason" (as _detect_board gives), shown in the table."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(image_points)
    names = list(view_names) if view_names is not None else [f"view {i}" for i in range(n)]
    if len(names) != n:
        raise ValueError(f"view_names must have one name per view ({n}), got {len(names)}")
    if detections is not None and len(detections) != n:
        raise ValueError(f"detections must have one entry per view ({n}), got {len(detections)}")
    res = residuals(result, object_points, image_points)
    for i, r in enumerate(res):
        theirs = result.per_view_rms_px[i]
        if r is None:
            continue
        if not abs(_rms(r) - theirs) <= _RMS_AGREEMENT_PX:
            raise ValueError(
                f"view {i}: recomputed RMS {_rms(r):.6f} px differs from the "
                f"calibration's {theirs:.6f} px: camera and poses do not match"
            )
    size = tuple(int(v) for v in result.image_size)
    rejected = {int(i) for i, _ in result.rejected}
    used = [r is not None and i not in rejected for i, r in enumerate(res)]
    cmap = plt.get_cmap("tab20" if n > 10 else "tab10")
    view_colors = [cmap(i % cmap.N) for i in range(n)]

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scale = _figure_residuals(
        out / "residuals.png", plt, res, image_points, image, size, rim, view_colors
    )
    edges, counts = _figure_coverage(
        out / "coverage.png", plt, image_points, used, image, size, rim, view_colors, names
    )
    _figure_per_view(
        out / "per_view.png", plt, result.per_view_rms_px, rejected, names, result.rms_px
    )
    _figure_rim(out / "rim.png", plt, rim, image, size)

    reasons = dict((int(i), r) for i, r in result.rejected)
    views = []
    for i in range(n):
        det = detections[i] if detections is not None else {}
        p = image_points[i]
        views.append(
            {
                "name": names[i],
                "detected": p is not None and len(p) > 0,
                "detector": det.get("method") or None,
                "detection_failure": det.get("reason") or None,
                "used": used[i],
                "rejected_reason": reasons.get(i),
                "rms_px": _num(result.per_view_rms_px[i]),
                "corners_px": None if p is None or len(p) == 0 else _points(p),
                "residuals_px": None if res[i] is None else _points(res[i]),
            }
        )
    doc = {
        "title": title,
        "calibration": result.to_dict(),
        "views": views,
        "rim": None
        if rim is None
        else {
            "center_px": _points([rim.center])[0],
            "radius_px": float(rim.radius),
            "center_sigma_px": _points([rim.center_sigma])[0],
            "radius_sigma_px": float(rim.radius_sigma),
            "rms_px": float(rim.rms_px),
            "points_px": _points(rim.points),
        },
        "figures": {
            "residuals": {"file": "residuals.png", "magnification": scale},
            "coverage": {
                "file": "coverage.png",
                "radius_fraction_bin_edges": edges.tolist(),
                "corner_counts": [int(c) for c in counts],
            },
            "per_view": {
                "file": "per_view.png",
                "rms_px": [_num(v) for v in result.per_view_rms_px],
            },
            "rim": {"file": "rim.png"},
        },
    }
    (out / "report.json").write_text(json.dumps(doc, indent=1, allow_nan=False), encoding="utf-8")
    (out / "report.html").write_text(_html(doc, result), encoding="utf-8")
    return out / "report.html"


def _html(doc: dict, result) -> str:
    e = html.escape
    cal = doc["calibration"]
    K = np.asarray(cal["K"])
    sigmas = cal.get("sigmas") or {}
    params = "".join(f"<tr><td>{e(k)}</td><td>{v:.4g}</td></tr>" for k, v in sigmas.items())
    rows = []
    for i, v in enumerate(doc["views"]):
        status = (
            "used"
            if v["used"]
            else e(v["rejected_reason"] or v["detection_failure"] or "not detected")
        )
        rms = "" if v["rms_px"] is None else f"{v['rms_px']:.3f}"
        rows.append(
            f"<tr><td>{i}</td><td>{e(v['name'])}</td><td>{e(v['detector'] or '')}</td>"
            f"<td>{rms}</td><td>{status}</td></tr>"
        )
    rim = doc["rim"]
    rim_text = (
        "no rim fitted"
        if rim is None
        else f"centre ({rim['center_px'][0]:.2f}, {rim['center_px'][1]:.2f}) px, radius "
        f"{rim['radius_px']:.2f} ± {rim['radius_sigma_px']:.2f} px"
    )
    mag = doc["figures"]["residuals"]["magnification"]
    mirror = e(str([round(p, 6) for p in cal["mirror_params"]]))
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{e(doc["title"])}</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #ccc;padding:2px 8px}}
img{{max-width:100%}}</style></head><body>
<h1>{e(doc["title"])}</h1>
<p>Model <b>{e(cal["model"])}</b>, mirror parameters {mirror};
image {cal["image_size"][0]}×{cal["image_size"][1]} px.
RMS reprojection error <b>{cal["rms_px"]:.3f} px</b> over {cal["corners_used"]} corners;
{sum(v["used"] for v in doc["views"])} of {len(doc["views"])} views used.
Solver: {e(cal["solver_message"])} ({cal["iterations"]} iterations,
{"converged" if cal["converged"] else "NOT converged"}).</p>
<p>K = [[{K[0, 0]:.3f}, {K[0, 1]:.3f}, {K[0, 2]:.3f}],
[0, {K[1, 1]:.3f}, {K[1, 2]:.3f}], [0, 0, 1]];
rim: {e(rim_text)}.</p>
<h2>Parameters (1 σ)</h2><table><tr><th>parameter</th><th>σ</th></tr>{params}</table>
<h2>Residual vectors</h2><p>Detected minus reprojected corner, magnified {mag:.0f}×.</p>
<img src="residuals.png" alt="residual vectors">
<h2>Coverage of the mirror</h2><img src="coverage.png" alt="coverage">
<h2>Error per view</h2><img src="per_view.png" alt="per-view error">
<table><tr><th>#</th><th>view</th><th>detector</th><th>RMS (px)</th><th>status</th></tr>
{"".join(rows)}</table>
<h2>Rim fit</h2><img src="rim.png" alt="rim fit">
<p>The numbers of every figure are in <a href="report.json">report.json</a>.</p>
</body></html>
"""
