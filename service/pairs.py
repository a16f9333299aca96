"""Frame pairs: checking a request, computing E and the conics (omnipolar.pipeline) on a job,
and the epipolar conic and arc of a clicked pixel. The geometry is the library's; this module
only finds the frames, the cameras and the rig's motion that go with a pair. A pair is
computed from what the store holds (its request, its frames, their calibrations), so a job
queued again after a restart computes the same pair."""

from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

import omnipolar as op
from omnipolar import pipeline
from omnipolar.metrics import angle_deg as direction_error_deg
from omnipolar.metrics import rotation_error_deg

from .cameras import camera_from_model
from .errors import Conflict, NotFound, Unprocessable
from .jsonable import jsonable, polyline_json

CACHE_PAIRS = 64


@dataclass
class _PairGeometry:
    E: np.ndarray
    R: np.ndarray
    t: np.ndarray
    cameras: tuple  # (camera A, camera B)
    sizes: tuple  # ((W, H) of A, (W, H) of B)
    epipoles: tuple  # ((2,2) in A, (2,2) in B)


class Pairs:
    def __init__(self, store, devices, jobs, settings) -> None:
        self._store = store
        self._devices = devices
        self._jobs = jobs
        self._settings = settings
        self._cache: OrderedDict[str, _PairGeometry] = OrderedDict()
        self._cache_lock = threading.Lock()

    # --- cameras of frames ---------------------------------------------------------------

    def camera_of(self, frame: dict):
        """The camera model a frame is computed with: the calibration recorded with it, else
        the one in use for its camera now; None when its camera has none."""
        calibration = None
        if frame["calibration_id"]:
            calibration = self._store.get_calibration(frame["calibration_id"])
        if calibration is None:
            calibration = self._store.current_calibration(frame["camera_id"])
        return None if calibration is None else camera_from_model(calibration["model"])

    # --- submitting ----------------------------------------------------------------------

    def submit(
        self,
        session_id: str,
        frame_a_id: str,
        frame_b_id: str,
        points: list | None,
        matches: dict | None,
    ) -> tuple[dict, dict]:
        """Check the request, record the pair (queued) and start its job: (pair, job)."""
        if self._store.get_session(session_id) is None:
            raise NotFound(f"no session {session_id}")
        if frame_a_id == frame_b_id:
            raise Unprocessable("a pair needs two different frames; frame_a == frame_b")
        frames = []
        for label, frame_id in (("frame_a", frame_a_id), ("frame_b", frame_b_id)):
            frame = self._store.get_frame(frame_id)
            if frame is None:
                raise NotFound(f"{label}: no frame {frame_id}")
            if frame["session_id"] != session_id:
                raise Unprocessable(f"{label}: frame {frame_id} belongs to another session")
            frames.append(frame)
        frame_a, frame_b = frames
        cameras = [self.camera_of(f) for f in frames]
        missing = [f["camera_id"] for f, c in zip(frames, cameras) if c is None]
        if missing:
            if frame_a["camera_id"] != frame_b["camera_id"]:
                raise Conflict(
                    f"the frames come from two different cameras ({frame_a['camera_id']!r}, "
                    f"{frame_b['camera_id']!r}) and {missing[0]!r} has no calibration: "
                    "PUT /api/calibration for it first"
                )
            raise Conflict(f"camera {missing[0]!r} has no calibration: PUT /api/calibration")
        if points is not None:
            _check_inside(np.asarray(points, dtype=float), frame_a, "points")
        if matches is not None:
            u_a = np.asarray(matches["u_a"], dtype=float)
            u_b = np.asarray(matches["u_b"], dtype=float)
            if u_a.shape != u_b.shape:
                raise Unprocessable(
                    f"matches: u_a has {len(u_a)} pixels, u_b {len(u_b)}; they must pair up"
                )
            _check_inside(u_a, frame_a, "matches.u_a")
            _check_inside(u_b, frame_b, "matches.u_b")
        request = {
            "frame_a": frame_a_id,
            "frame_b": frame_b_id,
            "points": points,
            "matches": matches,
        }
        pair, job = self._store.create_pair(session_id, frame_a_id, frame_b_id, request)
        self._jobs.submit(job["id"])
        return pair, job

    def compute(self, job: dict, report) -> dict:
        """The job's pair, computed from its stored request and frames: the result to store.
        ``report(stage, progress)`` follows the pipeline's stages."""
        pair = self._store.get_pair(job["subject_id"])
        request = pair["request"]
        frames = [self._store.get_frame(pair["frame_a"]), self._store.get_frame(pair["frame_b"])]
        cameras = [self.camera_of(f) for f in frames]
        for frame, camera in zip(frames, cameras):
            if camera is None:
                raise ValueError(f"camera {frame['camera_id']!r} has no calibration any more")
        report("loading frames", 0.05)
        image_a = self._store.frame_image(frames[0]["id"])
        image_b = self._store.frame_image(frames[1]["id"])
        report("features", 0.15)
        matches, points = request.get("matches"), request.get("points")
        manual = None
        if matches is not None:
            manual = (
                np.asarray(matches["u_a"], dtype=float),
                np.asarray(matches["u_b"], dtype=float),
            )
        result = pipeline.estimate_pair(
            image_a,
            image_b,
            cameras[0],
            cameras[1],
            matches=manual,
            points=None if points is None else np.asarray(points, dtype=float),
            progress=lambda stage, fraction: report(stage, 0.15 + 0.7 * fraction),
        ).to_dict()
        report("storing", 0.9)
        result = jsonable(result)
        result["rig"] = self._rig_truth(frames[0], frames[1], result)
        return result

    def _rig_truth(self, frame_a: dict, frame_b: dict, result: dict) -> dict | None:
        """The motion the rig reports between the two frames, and the estimate's errors."""
        if not (
            frame_a["position"]
            and frame_b["position"]
            and frame_a["camera_id"] == frame_b["camera_id"] == self._devices.camera_id
            and self._devices.available
        ):
            return None
        R, t = self._devices.lab.rig_motion(frame_a["position"], frame_b["position"])
        R, t = np.asarray(R, dtype=float), np.asarray(t, dtype=float)
        truth = {
            "R": R.tolist(),
            "t_mm": t.tolist(),
            "t_unit": (t / np.linalg.norm(t)).tolist() if np.linalg.norm(t) else None,
            "rotation_deg": rotation_error_deg(R, np.eye(3)),
        }
        if result.get("R") is not None and result.get("t") is not None:
            R_est, t_est = np.asarray(result["R"], float), np.asarray(result["t"], float)
            truth["rotation_error_deg"] = rotation_error_deg(R_est, R)
            truth["translation_error_deg"] = direction_error_deg(t_est, t)
        return jsonable(truth)

    # --- the conic of a clicked pixel ----------------------------------------------------

    def conic(self, pair_id: str, u: float, v: float, source: str) -> dict:
        """The epipolar conic, its kind and the physical arc in the other image of pixel
        (u, v) of image ``source`` ('a' or 'b'), and the epipoles of both images."""
        geometry = self._geometry(pair_id)
        index = 0 if source == "a" else 1
        width, height = geometry.sizes[index]
        if not (0.0 <= u <= width - 1 and 0.0 <= v <= height - 1):
            raise Unprocessable(
                f"pixel ({u}, {v}) lies outside image {source.upper()} ({width}x{height} px)"
            )
        if index == 0:
            E, R, t = geometry.E, geometry.R, geometry.t
            cam_from, cam_to = geometry.cameras
        else:  # X1 = R^T (X2 - (-R t)): the same pair seen from B
            E, R, t = geometry.E.T, geometry.R.T, -geometry.R @ geometry.t
            cam_to, cam_from = geometry.cameras
        pixel = np.array([u, v], dtype=float)
        conic = op.epipolar_conic(E, pixel, cam_from, cam_to)
        if not np.all(np.isfinite(conic)):
            raise Unprocessable(
                f"pixel ({u}, {v}) is not imaged by camera {source.upper()} "
                "(outside its mirror): it has no epipolar conic"
            )
        arc = op.epipolar_arc(E, pixel, cam_from, cam_to, R=R, t=t)
        target = "b" if index == 0 else "a"
        return {
            "pair_id": pair_id,
            "source": source,
            "target": target,
            "u": [u, v],
            "conic": conic.tolist(),
            "kind": op.conic_kind(conic),
            "arc": polyline_json(arc),
            "epipoles_source": jsonable(geometry.epipoles[index]),
            "epipoles_target": jsonable(geometry.epipoles[1 - index]),
        }

    def _geometry(self, pair_id: str) -> _PairGeometry:
        with self._cache_lock:
            if pair_id in self._cache:
                self._cache.move_to_end(pair_id)
                return self._cache[pair_id]
        pair = self._store.get_pair(pair_id)
        if pair is None:
            raise NotFound(f"no pair {pair_id}")
        if pair["state"] != "done":
            detail = f": {pair['error']}" if pair["error"] else ""
            raise Conflict(f"pair {pair_id} is {pair['state']}{detail}; conics need a done pair")
        result = pair["result"] or {}
        if any(result.get(key) is None for key in ("E", "R", "t")):
            raise Conflict(f"pair {pair_id} has no complete motion (E, R, t) in its result")
        frames = [self._store.get_frame(pair["frame_a"]), self._store.get_frame(pair["frame_b"])]
        cameras = tuple(self.camera_of(f) for f in frames)
        E = np.asarray(result["E"], dtype=float)
        geometry = _PairGeometry(
            E=E,
            R=np.asarray(result["R"], dtype=float),
            t=np.asarray(result["t"], dtype=float),
            cameras=cameras,
            sizes=tuple((f["width"], f["height"]) for f in frames),
            epipoles=op.epipoles(E, *cameras),
        )
        with self._cache_lock:
            self._cache[pair_id] = geometry
            while len(self._cache) > CACHE_PAIRS:
                self._cache.popitem(last=False)
        return geometry


def _check_inside(pixels: np.ndarray, frame: dict, label: str) -> None:
    if pixels.size == 0:
        return
    width, height = frame["width"], frame["height"]
    outside = ~(
        (pixels[:, 0] >= 0)
        & (pixels[:, 0] <= width - 1)
        & (pixels[:, 1] >= 0)
        & (pixels[:, 1] <= height - 1)
    )
    if outside.any():
        k = int(np.flatnonzero(outside)[0])
        raise Unprocessable(
            f"{label}[{k}] = {pixels[k].tolist()} lies outside the "
            f"{width}x{height} px frame {frame['id']}"
        )
