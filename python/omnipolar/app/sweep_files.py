"""A sweep's folder: the recording format of ``omnipolar capture`` (frame_<index>.png +
frame_<index>.json, recording.json) with the pose, the rig's reported position and the time in
each sidecar, and sweep.json, the plan and what the frames were taken with.

    DIR/sweep.json           plan (every pose), rig model (TOML text), camera (payload), devices
    DIR/recording.json       device, backend, model, config (as ``omnipolar capture`` writes it)
    DIR/frame_000012.png     the frame of pose 12, lossless
    DIR/frame_000012.json    the capture sidecar + sweep_pose, sweep_pass, grid_rail,
                             grid_turntable, target_<axis>, rig_<axis> (reported), time_unix_s

The sidecar stays one flat JSON object (replay:// reads these folders). A frame is recorded
when its sidecar exists: the PNG is written first (by capture.save_frame into .staging/, then
renamed), the sidecar last, each through a temporary file, fsync and rename, so a sweep killed
at any instant leaves only whole frames and a pose without a sidecar is simply taken again.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from omnipolar import files
from omnipolar.app.sweep_plan import Pose
from omnipolar.rig.model import RigModel

MANIFEST = "sweep.json"
RECORDING = "recording.json"
STAGING = ".staging"
FORMAT_VERSION = 1


@dataclass(frozen=True)
class RecordedFrame:
    index: int
    png: Path
    pose: Pose
    position: dict[str, float]  # the rig's reported position, axis -> mm / deg
    time_unix_s: float
    timestamp_ns: int  # the exposure, CLOCK_MONOTONIC of the capturing machine


@dataclass
class Sweep:
    folder: Path
    plan: list[Pose]
    rig_model_toml: str  # what the software believed when the frames were taken
    camera: dict  # omnipolar.app.camera_payload form
    devices: dict  # camera URI, rig URL, image size

    @property
    def rig_model(self) -> RigModel:
        return RigModel.from_toml(self.rig_model_toml)

    def frames(self) -> dict[int, RecordedFrame]:
        """The recorded frames by index; ValueError for a sidecar that is no pose of the plan."""
        frames = {}
        for sidecar in sorted(self.folder.glob("frame_*.json")):
            meta = _read_json(sidecar)
            if "sweep_pose" not in meta:
                raise ValueError(f"{sidecar} is not a frame of this sweep (no sweep_pose)")
            index = int(meta["sweep_pose"])
            if not 0 <= index < len(self.plan) or sidecar.stem != _stem(index):
                raise ValueError(f"{sidecar}: sweep_pose {index} is not this file's pose")
            png = sidecar.with_suffix(".png")
            if not png.is_file():
                raise ValueError(f"{sidecar} has no image {png.name}")
            pose = self.plan[index]
            frames[index] = RecordedFrame(
                index=index,
                png=png,
                pose=pose,
                position={axis: float(meta[f"rig_{axis}"]) for axis in pose.target},
                time_unix_s=float(meta["time_unix_s"]),
                timestamp_ns=int(meta.get("timestamp_ns", 0)),
            )
        return frames


def open_sweep(
    folder: Path, plan: list[Pose], rig_model_toml: str, camera: dict, devices: dict
) -> Sweep:
    """The sweep in ``folder``: created, or resumed when it holds the same plan, rig model and
    camera (ValueError when it holds another sweep). Leftovers of a killed run are removed."""
    folder.mkdir(parents=True, exist_ok=True)
    wanted = Sweep(folder, plan, rig_model_toml, camera, devices)
    if (folder / MANIFEST).exists():
        held = read_sweep(folder)
        for what, mine, theirs in (
            ("poses", [p.to_json() for p in plan], [p.to_json() for p in held.plan]),
            ("rig model", rig_model_toml, held.rig_model_toml),
            ("camera", camera, held.camera),
        ):
            if mine != theirs:
                raise ValueError(
                    f"{folder} holds another sweep (its {what} differ from this command's); "
                    "run the command it was started with, or choose another --out"
                )
        wanted.devices = held.devices
    else:
        if any(folder.glob("frame_*.json")):
            raise ValueError(f"{folder} holds frames but no {MANIFEST}: choose another --out")
        manifest = {
            "format": "omnipolar sweep",
            "version": FORMAT_VERSION,
            "plan": [p.to_json() for p in plan],
            "rig_model_toml": rig_model_toml,
            "camera": camera,
            "devices": devices,
        }
        files.write_atomic(folder / MANIFEST, (json.dumps(manifest, indent=1) + "\n").encode())
    shutil.rmtree(folder / STAGING, ignore_errors=True)
    return wanted


def read_sweep(folder: Path) -> Sweep:
    """A sweep folder written by ``omnipolar sweep``; ValueError / OSError say what is wrong."""
    path = Path(folder) / MANIFEST
    if not path.is_file():
        raise ValueError(
            f"{folder} is not a sweep folder: no {MANIFEST} (omnipolar sweep writes it)"
        )
    manifest = _read_json(path)
    if manifest.get("format") != "omnipolar sweep" or manifest.get("version") != FORMAT_VERSION:
        raise ValueError(
            f"{path}: expected an omnipolar sweep of version {FORMAT_VERSION}, got "
            f"{manifest.get('format')!r} version {manifest.get('version')!r}"
        )
    return Sweep(
        folder=Path(folder),
        plan=[Pose.from_json(p) for p in manifest["plan"]],
        rig_model_toml=manifest["rig_model_toml"],
        camera=manifest["camera"],
        devices=manifest.get("devices", {}),
    )


def write_recording_description(folder: Path, description: dict) -> None:
    files.write_atomic(folder / RECORDING, (json.dumps(description, indent=1) + "\n").encode())


def commit_frame(sweep: Sweep, pose: Pose, shot) -> RecordedFrame:
    """Record ``shot`` (a Lab Shot) as the frame of ``pose``, whole or not at all."""
    from omnipolar import capture

    staging = sweep.folder / STAGING
    staging.mkdir(exist_ok=True)
    capture.save_frame(shot.frame, str(staging), pose.index)
    stem = _stem(pose.index)
    meta = _read_json(staging / f"{stem}.json")
    now = time.time()
    meta.update(
        {
            "sweep_pose": pose.index,
            "sweep_pass": pose.pass_index,
            **({"grid_rail": pose.grid[0], "grid_turntable": pose.grid[1]} if pose.grid else {}),
            **{f"target_{axis}": float(value) for axis, value in pose.target.items()},
            **{f"rig_{axis}": float(value) for axis, value in shot.position.items()},
            **_statement_fields(shot.position_statement),
            "time_unix_s": now,
            "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(now)),
        }
    )
    png = sweep.folder / f"{stem}.png"
    os.replace(staging / f"{stem}.png", png)  # save_frame fsynced it
    # The sidecar last: its presence is what marks the frame as recorded (and the folder's fsync
    # after it makes the image's rename durable too).
    files.write_atomic(sweep.folder / f"{stem}.json", (json.dumps(meta) + "\n").encode())
    (staging / f"{stem}.json").unlink()
    return RecordedFrame(
        index=pose.index,
        png=png,
        pose=pose,
        position={axis: float(v) for axis, v in shot.position.items()},
        time_unix_s=now,
        timestamp_ns=int(meta.get("timestamp_ns", 0)),
    )


def _statement_fields(statement: dict | None) -> dict:
    """How the position was established, as flat sidecar keys (replay:// reads flat objects)."""
    if statement is None:
        return {}
    fields = {"position_method": statement["method"]}
    if statement.get("time_unix_s") is not None:
        fields["position_stated_unix_s"] = statement["time_unix_s"]
    for axis, value in (statement.get("values") or {}).items():
        fields[f"position_stated_{axis}"] = float(value)
    return fields


def _stem(index: int) -> str:
    return f"frame_{index:06d}"


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as error:
        raise ValueError(f"{path} is not valid JSON: {error}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} must hold a JSON object")
    return data
