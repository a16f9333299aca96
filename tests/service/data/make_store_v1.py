"""Makes store_v1/: a data folder written by the store of schema version 1 (the code of commit
V1_COMMIT, taken out of git, not today's), for test_store_migration.py. Run from the
repository root with an installed omnipolar (for the pipeline and the paper camera):

    .venv/bin/python tests/service/data/make_store_v1.py

It holds one session, three uploaded frames (smooth 1024 px images: small files; the pairs use
manual matches, so the pixels need no texture), the paper camera's calibration, and a pair in
every state the v1 code leaves: done (a real pipeline result), queued (submitted, not
started), running (the service killed mid-pair, before any restart), failed by the pipeline
(too few matches), and failed as "interrupted" (what v1's restart made of a running pair).
store_v1.json names them and the motion each pair's matches were made with.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

V1_COMMIT = "fa5ba9e"  # the last commit whose store wrote schema version 1
V1_MODULES = ("store", "files", "images", "cameras", "jsonable")
HERE = Path(__file__).resolve().parent
REPO = HERE.parents[2]
OUT = HERE / "store_v1"
CAMERA_ID = "bench-v1"
# Motions (X_B = R (X_A - t)) of the pairs' synthetic scenes: rail mm, turntable degrees.
MOTIONS = {
    "done": (150.0, 25.0),
    "queued": (100.0, 10.0),
    "running": (200.0, 30.0),
    "interrupted": (120.0, 20.0),
    "failed": (80.0, 5.0),
}
POINTS = 60
NOISE_PX = 0.3


def load_v1_package(folder: Path):
    package = folder / "store_v1"
    package.mkdir()
    (package / "__init__.py").write_text("")
    for name in V1_MODULES:
        source = subprocess.run(
            ["git", "-C", str(REPO), "show", f"{V1_COMMIT}:service/{name}.py"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout
        (package / f"{name}.py").write_text(source)
    sys.path.insert(0, str(folder))
    import store_v1.cameras
    import store_v1.jsonable
    import store_v1.store

    assert store_v1.store.SCHEMA_VERSION == 1
    return store_v1


def smooth_frame(seed: int) -> np.ndarray:
    v, u = np.mgrid[0:1024, 0:1024]
    return ((u * (1 + seed) // 8 + v // 4) % 256).astype(np.uint8)


def main() -> None:
    import omnipolar as op
    from omnipolar import pipeline
    from omnipolar.app.demo import rig_motion
    from omnipolar.cameras import paper_camera

    with tempfile.TemporaryDirectory() as temp:
        v1 = load_v1_package(Path(temp))
        if OUT.exists():
            shutil.rmtree(OUT)
        camera = paper_camera()
        scenes = {}
        for k, (name, (rail, turn)) in enumerate(MOTIONS.items()):
            R, t = rig_motion(rail, turn)
            count = 5 if name == "failed" else POINTS
            scene = op.synthetic_scene(
                camera, camera, R, t, num_points=count, noise_px=NOISE_PX, seed=100 + k
            )
            scenes[name] = {
                "R": R.tolist(),
                "t_mm": t.tolist(),
                "matches": {"u_a": scene["u1"].tolist(), "u_b": scene["u2"].tolist()},
            }

        def request(frame_a, frame_b, name):
            return {
                "frame_a": frame_a,
                "frame_b": frame_b,
                "points": [[300.0, 420.0]],
                "matches": scenes[name]["matches"],
            }

        store = v1.store.Store(OUT)
        calibration = store.add_calibration(
            CAMERA_ID, v1.cameras.camera_to_model(camera), "paper camera (v1 fixture)"
        )
        session = store.create_session("made by the v1 store")
        frames = [
            store.add_frame(
                session["id"],
                smooth_frame(k),
                role="AB "[k].strip(),
                camera_id=CAMERA_ID,
                calibration_id=calibration["id"],
                position=None,
                timestamp_ns=None,
                source="upload",
            )["id"]
            for k in range(3)
        ]
        pairs = {}
        # Interrupted: running when v1 stopped, then failed by v1's own restart (recover()).
        pairs["interrupted"] = store.create_pair(
            session["id"], frames[1], frames[2], request(frames[1], frames[2], "interrupted")
        )["id"]
        store.set_pair_state(pairs["interrupted"], "running")
        store.close()
        store = v1.store.Store(OUT)
        assert store.recovered["interrupted_pairs"] == 1
        for name, (a, b) in {
            "done": (0, 1),
            "failed": (0, 1),
            "queued": (0, 2),
            "running": (1, 2),
        }.items():
            pairs[name] = store.create_pair(
                session["id"], frames[a], frames[b], request(frames[a], frames[b], name)
            )["id"]
        for name in ("done", "failed"):  # what v1's Pairs._compute did
            pair = store.get_pair(pairs[name])
            store.set_pair_state(pair["id"], "running")
            matches = pair["request"]["matches"]
            try:
                result = pipeline.estimate_pair(
                    store.frame_image(pair["frame_a"]),
                    store.frame_image(pair["frame_b"]),
                    camera,
                    camera,
                    matches=(np.array(matches["u_a"]), np.array(matches["u_b"])),
                    points=np.array(pair["request"]["points"]),
                ).to_dict()
            except ValueError as error:
                store.set_pair_state(pair["id"], "failed", error=str(error))
                continue
            result = v1.jsonable.jsonable(result)
            result["rig"] = None
            store.set_pair_state(pair["id"], "done", result=result)
        store.set_pair_state(pairs["running"], "running")  # and then kill -9
        states = {name: store.get_pair(pair_id)["state"] for name, pair_id in pairs.items()}
        assert states == {
            "interrupted": "failed",
            "done": "done",
            "failed": "failed",
            "queued": "queued",
            "running": "running",
        }, states
        store.close()
    (OUT / "lock").unlink()
    manifest = {
        "made_by": f"tests/service/data/make_store_v1.py with service/store.py of {V1_COMMIT}",
        "schema_version": 1,
        "session": session["id"],
        "calibration": calibration["id"],
        "frames": frames,
        "pairs": pairs,
        "motions": {name: {"R": s["R"], "t_mm": s["t_mm"]} for name, s in scenes.items()},
    }
    (HERE / "store_v1.json").write_text(json.dumps(manifest, indent=1) + "\n")
    print(f"wrote {OUT}: {sorted(p.name for p in OUT.rglob('*'))}")


if __name__ == "__main__":
    main()
