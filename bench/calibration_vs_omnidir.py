"""Checkerboard calibration: omnipolar.calib.calibrate beside cv2.omnidir.calibrate on the SAME
stored corners of the real sets in /work/shared/data (read each folder's SOURCE.md).

Both RMS figures are computed here the same way, sqrt(mean |u - u_hat|^2) over corners (the 2-D
residual norm), OpenCV's by reprojecting its own result with cv2.omnidir.projectPoints over the
views it kept. Configurations compared like for like: the Mei model with OpenCV's
radial-tangential distortion, and without distortion (OpenCV's K1, K2, P1, P2 fixed at 0). Our
physical mirror models are listed beside them. Time: one call each, single core.

    PYTHONPATH=... .venv/bin/python bench/calibration_vs_omnidir.py
"""

from __future__ import annotations

import os
import sys
import time
from collections import OrderedDict
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_common import pin_to_one_core  # noqa: E402
from omnipolar import calib  # noqa: E402

# ../shared/data beside the repository, or $OMNIPOLAR_SHARED_DATA.
DATA = Path(
    os.environ.get("OMNIPOLAR_SHARED_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")
)


def load_corner_text(path: Path):
    """The derived_corners_*.txt files: `image index u v X Y Z`, 0-based pixels, mm."""
    views: OrderedDict[str, list] = OrderedDict()
    for line in path.read_text().splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        name, _, u, v, X, Y, Z = line.split()
        views.setdefault(name, []).append([float(u), float(v), float(X), float(Y), float(Z)])
    names = list(views)
    rows = [np.array(views[n]) for n in names]
    return names, [r[:, 2:5] for r in rows], [r[:, 0:2] for r in rows]


def load_gsoc(path: Path):
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    img_node, obj_node = fs.getNode("imagePoints"), fs.getNode("objectPoints")
    image = [img_node.at(i).mat().reshape(-1, 2).astype(np.float64) for i in range(img_node.size())]
    obj = [obj_node.at(i).mat().reshape(-1, 3).astype(np.float64) for i in range(obj_node.size())]
    size = fs.getNode("imageSize")
    w, h = int(size.at(0).real()), int(size.at(1).real())
    fs.release()
    return [f"view{i:02d}" for i in range(len(image))], obj, image, (w, h)


SETS = {
    "mei_paracatadioptric": lambda: (
        *load_corner_text(DATA / "mei_paracatadioptric/derived_corners_calibDataMEI.txt"),
        (1280, 1024),
    ),
    "ocamcalib_vmr": lambda: (
        *load_corner_text(DATA / "ocamcalib_vmr/derived_corners_VMRImagePts.txt"),
        (1024, 768),
    ),
    "opencv_omnidir_gsoc": lambda: load_gsoc(DATA / "opencv_omnidir_gsoc/omni_calib_data.xml"),
}
# The physical model fitted per set: the Mei set is paracatadioptric (SOURCE.md); the others'
# mirrors are undocumented, so the hyperbolic one (the paper's) is tried.
MIRROR_MODEL = {
    "mei_paracatadioptric": "parabolic",
    "ocamcalib_vmr": "hyperbolic",
    "opencv_omnidir_gsoc": "hyperbolic",
}


def opencv_calibrate(obj, img, size, distortion: bool):
    flags = (
        0
        if distortion
        else (
            cv2.omnidir.CALIB_FIX_K1
            | cv2.omnidir.CALIB_FIX_K2
            | cv2.omnidir.CALIB_FIX_P1
            | cv2.omnidir.CALIB_FIX_P2
        )
    )
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-8)
    o = [p.reshape(1, -1, 3) for p in obj]
    i = [p.reshape(1, -1, 2) for p in img]
    D0 = np.zeros((1, 4))
    start = time.perf_counter()
    rms, K, xi, D, rvecs, tvecs, idx = cv2.omnidir.calibrate(
        o, i, size, None, None, D0, flags, criteria
    )
    elapsed = time.perf_counter() - start
    used = [int(v) for v in np.asarray(idx).ravel()]
    sq, n, per_view = 0.0, 0, {}
    for k, v in enumerate(used):
        proj, _ = cv2.omnidir.projectPoints(o[v], rvecs[k], tvecs[k], K, float(np.ravel(xi)[0]), D)
        e2 = np.sum((proj.reshape(-1, 2) - img[v]) ** 2, axis=1)
        per_view[v] = float(np.sqrt(e2.mean()))
        sq += e2.sum()
        n += e2.size
    return dict(
        rms=float(np.sqrt(sq / n)),
        returned_rms=float(rms),
        used=used,
        per_view=per_view,
        time_s=elapsed,
        K=K,
        xi=float(np.ravel(xi)[0]),
        D=np.ravel(D),
    )


def ours(obj, img, size, model, distortion, loss="squared"):
    start = time.perf_counter()
    r = calib.calibrate(
        obj,
        img,
        model=model,
        image_size=size,
        loss=loss,
        distortion="radtan" if distortion else "none",
    )
    return r, time.perf_counter() - start


def main() -> None:
    pin_to_one_core()
    print(f"cv2 {cv2.__version__}; single core; RMS = sqrt(mean |residual|^2) px over corners\n")
    header = (
        f"{'set':22} {'config':16} {'views':>7} {'ours rms':>9} {'(on cv)':>8} "
        f"{'cv rms':>8} {'ours s':>7} {'cv s':>7}  notes"
    )
    print(header)
    print("-" * len(header))
    for name, load in SETS.items():
        names, obj, img, size = load()
        for distortion in (True, False):
            cv = opencv_calibrate(obj, img, size, distortion)
            r, t = ours(obj, img, size, "unified", distortion)
            # Like for like: our fit on exactly the views OpenCV kept.
            same = ours(
                [obj[v] for v in cv["used"]],
                [img[v] for v in cv["used"]],
                size,
                "unified",
                distortion,
            )[0]
            rejected_by_cv = [names[v] for v in range(len(names)) if v not in cv["used"]]
            kept = len(names) - len(r.rejected)
            cfg = "unified+radtan" if distortion else "unified"
            note = f"cv dropped {rejected_by_cv}" if rejected_by_cv else ""
            if r.rejected:
                note += f"; ours rejected {r.rejected}"
            print(
                f"{name:22} {cfg:16} {kept:>3}/{len(cv['used']):<3} {r.rms_px:9.5f} "
                f"{same.rms_px:8.5f} {cv['rms']:8.5f} {t:7.2f} "
                f"{cv['time_s']:7.2f}  xi {r.camera.xi:.4f}/{cv['xi']:.4f} "
                f"fx {r.camera.K[0, 0]:.2f}/{cv['K'][0, 0]:.2f} {note}"
            )
        model = MIRROR_MODEL[name]
        for loss in ("squared", "huber"):
            r, t = ours(obj, img, size, model, False, loss)
            print(
                f"{name:22} {model + '/' + loss:16} {len(names) - len(r.rejected):>3}/"
                f"{'-':<3} {r.rms_px:9.4f} {'':8} {'':8} {t:7.2f} {'':7}  "
                f"params {np.round(r.camera.mirror_params, 4).tolist()} "
                f"Rc tilt {np.degrees(np.arccos(min(1.0, r.camera.Rc[2, 2]))):.3f} deg"
            )
    print(
        "\n(ours / cv) columns: views kept by us / by OpenCV; '(on cv)' is our fit "
        "refitted on OpenCV's kept views only (like for like with 'cv rms')."
    )


if __name__ == "__main__":
    main()
