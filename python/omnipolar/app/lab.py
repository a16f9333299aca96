"""The devices of a lab bench: a camera on a rig, with the rig model that says where it is.

    from omnipolar.app.lab import open_lab
    with open_lab() as lab:                 # sim camera following a GRBL emulator on a pty
        lab.home()
        a = lab.capture()                   # Shot: image, position, timestamp_ns
        lab.move(rail_mm=150, turntable_deg=15)
        b = lab.capture()
        R, t = lab.rig_motion(a.position, b.position)   # X2 = R (X1 - t), t in mm

``camera=`` is the camera model (a calibration: omnipolar.load_camera of the camera.json of
``omnipolar calibrate``; default the paper's camera): the sim renders through it, distortion
included, and the pipeline uses it for the frames of any camera.

By default (no URIs) the camera is the simulator, the rig a GRBL 1.1 emulator on a real
pseudo-terminal driven through the real GrblRig driver, and the simulator's pose follows the
position the rig *reports*, through the rig model: the pair then has a known ground-truth
motion, and everything between the user and the rig is the code a real bench runs. With a real
camera (``camera_uri``) the frames come from it and the rig model still gives the motion the
rig reports. Moves block until the rig is idle; a live view and stop() work during a move.

Two rig models: ``rig_model`` is what the software believes (the motions it reports), and
``sim://?rig_model=FILE.toml`` the geometry the sim renders with (by default the same), so a
bench whose camera is not where the software thinks can be simulated.
"""

from __future__ import annotations

import threading
import time
import urllib.parse
from dataclasses import dataclass, field

import numpy as np

from omnipolar import capture
from omnipolar.cameras import paper_camera
from omnipolar.rig.grbl import GrblRig
from omnipolar.rig.model import RigModel, load_rig_model

IMAGE_SIZE_PX = 1024
SIM_URI = "sim://?scene=room&noise=1&fps=30"  # 30 Hz: a live view needs no more
RIG_AXES = {"x": "rail_mm", "a": "turntable_deg"}

# The bench: a rail along the room's x axis carrying a turntable about the vertical, the
# camera's viewpoint 60 mm off the turntable axis with its mirror axis up. Sim world frame =
# rig base frame.
DEFAULT_RIG_MODEL = """
[[joint]]
name = "rail_mm"
type = "prismatic"
direction = [1.0, 0.0, 0.0]

[[joint]]
name = "turntable_deg"
type = "revolute"
axis = [0.0, 0.0, 1.0]
point_mm = [0.0, 0.0, 0.0]

[camera]
viewpoint_mm = [60.0, 0.0, 0.0]
mirror_axis = [0.0, 0.0, 1.0]
x_axis = [1.0, 0.0, 0.0]
"""
# Emulator settings: fast moves (~0.5 m/s, 180 deg/s); X and A home towards their minimum
# ($23 = 9), so the rail spans 0..600 mm and the turntable 0..360 deg.
_EMULATOR_SETTINGS = {
    22: 1,
    23: 9,
    24: 6000.0,
    25: 30000.0,
    110: 30000.0,
    113: 10800.0,
    120: 5000.0,
    123: 5000.0,
    130: 600.0,
    133: 360.0,
}


@dataclass(frozen=True)
class Shot:
    """One captured frame and where the rig was when it was taken."""

    image: np.ndarray  # (H, W) uint8
    position: dict[str, float]  # rig axis values, mm / degrees as their names say
    timestamp_ns: int  # CLOCK_MONOTONIC of the exposure
    sequence: int = 0
    meta: dict = field(default_factory=dict)
    frame: object = None  # the capture.Frame itself, for capture.save_frame
    # How the position was established (homing or a position statement: its values and time);
    # every report that uses the position carries it (docs/design.md §8).
    position_statement: dict | None = None


class Lab:
    """A camera (a capture Device), a rig (GrblRig) and the rig model linking them."""

    def __init__(
        self,
        camera_uri: str | None = None,
        rig_url: str | None = None,
        *,
        camera=None,
        rig_model: RigModel | None = None,
        image_size: tuple[int, int] = (IMAGE_SIZE_PX, IMAGE_SIZE_PX),
    ) -> None:
        self.camera = camera if camera is not None else paper_camera()
        self.model = rig_model or RigModel.from_toml(DEFAULT_RIG_MODEL)
        self.camera_uri = camera_uri or SIM_URI
        self.simulated_camera = self.camera_uri.startswith("sim:")
        # sim://?rig_model=FILE is the geometry the sim renders with, a rig the software's model
        # (self.model, from --rig-model) may get wrong; the C++ sim never sees the parameter.
        device_uri, truth_path = split_sim_rig_model(self.camera_uri)
        self.sim_model = load_rig_model(truth_path) if truth_path else self.model
        # Moves are serialised by one lock and frames by another, so that a live view keeps
        # streaming and stop() gets through while a move is under way (GrblRig's status and
        # realtime commands are thread-safe).
        self._motion_lock = threading.Lock()
        self._camera_lock = threading.Lock()
        self._emulator = None
        self._device = None
        self._rig = None
        try:
            if rig_url is None:
                from omnipolar.rig.emulators import GrblEmulator

                self._emulator = GrblEmulator("XYZA", settings=_EMULATOR_SETTINGS).start()
                rig_url = self._emulator.port
            self.rig_url = rig_url
            self._rig = GrblRig(rig_url, RIG_AXES, homing_timeout_s=30.0)
            self._rig.connect()
            width, height = image_size
            # The sim renders through the camera model (with its distortion); a real camera
            # only has its model here, for the pipeline.
            model = {"camera": self.camera} if self.simulated_camera else {}
            self._device = capture.open(device_uri, width=width, height=height, **model)
        except BaseException:
            self.close()
            raise

    # --- rig ---------------------------------------------------------------------------------

    def home(self) -> dict[str, float]:
        with self._motion_lock:
            return self._rig.home()

    def set_position(self, **axes: float) -> dict[str, float]:
        """Say where the rig is, every axis (e.g. rail_mm=0, turntable_deg=0): a rig without
        homing switches, brought to its marks. Returns the position; see GrblRig.set_position
        (the statement is in ``rig.position_statement``)."""
        with self._motion_lock:
            return self._rig.set_position(**axes)

    def position_statement(self) -> dict | None:
        """How the rig's position was established (``GrblRig.position_statement``), or None."""
        statement = self._rig.position_statement
        return statement.as_dict() if statement is not None else None

    def move(self, **targets: float) -> dict[str, float]:
        """Move to absolute axis values (e.g. rail_mm=150, turntable_deg=15); blocks until idle
        and returns the position the rig reports."""
        with self._motion_lock:
            self._rig.move_to(**targets)
            return self._rig.wait_idle()

    def stop(self) -> str:
        return self._rig.stop().value

    def position(self) -> dict[str, float]:
        return self._rig.position()

    def rig_motion(
        self, position_a: dict[str, float], position_b: dict[str, float]
    ) -> tuple[np.ndarray, np.ndarray]:
        """The motion (R, t mm) from rig position a to b: X_b = R (X_a - t)."""
        return self.model.motion(position_a, position_b)

    # --- camera ------------------------------------------------------------------------------

    def capture(self, timeout_ms: int = 5000) -> Shot:
        """A frame taken after the rig reports where it is (the sim renders from that pose)."""
        with self._motion_lock, self._camera_lock:  # not while the rig moves
            position = self._rig.position()
            if self.simulated_camera:
                pose = self._sim_pose(position)
                self._device.set_pose(*pose)
                frame = self._frame_at_pose(pose, timeout_ms)
            else:
                frame = self._fresh_frame(timeout_ms)
            return Shot(
                image=frame.array.copy(),
                position=position,
                timestamp_ns=frame.timestamp_ns,
                sequence=frame.sequence,
                frame=frame,
                position_statement=self.position_statement(),
            )

    def live_frame(self, timeout_ms: int = 5000) -> np.ndarray:
        """The latest frame (for a live view), from the current rig pose: for the sim the first
        frame rendered there, since frames queued before may show the last pose (the alignment
        places its target by the pose the rig reports)."""
        with self._camera_lock:
            if self.simulated_camera and self._rig.position_known:
                pose = self._sim_pose(self._rig.position())
                self._device.set_pose(*pose)
                return self._frame_at_pose(pose, timeout_ms).array.copy()
            return self._device.next_frame(timeout_ms=timeout_ms).array.copy()

    def status(self) -> dict:
        with self._camera_lock:
            state = self._rig.state
            return {
                "camera_uri": self.camera_uri,
                "rig_url": self.rig_url,
                "rig_state": state.value,
                "position_known": self._rig.position_known,
                "position": self._rig.position() if self._rig.position_known else None,
                "position_statement": self.position_statement(),
                "camera_stats": dict(self._device.stats()) if self._device else None,
            }

    def camera_description(self) -> dict:
        """URI, backend, model and negotiated configuration: a recording's recording.json."""
        device = self._device
        return {
            "device": self.camera_uri,
            "backend": device.backend,
            "model": device.model,
            "config": device.config,
        }

    def _sim_pose(self, position: dict[str, float]) -> tuple[np.ndarray, np.ndarray]:
        # The sim wants X_cam = R (X_world - t); the model gives X_base = R_bc X_cam + F.
        R_base_from_camera, viewpoint = self.sim_model.camera_pose(position)
        return R_base_from_camera.T, viewpoint

    def _fresh_frame(self, timeout_ms: int):
        """A frame exposed after now: frames already queued were taken before the move."""
        after = time.monotonic_ns()
        return self._next_frame_where(lambda frame: frame.timestamp_ns >= after, timeout_ms)

    def _frame_at_pose(self, pose, timeout_ms: int):
        """The first sim frame rendered at `pose` (the sim renders ahead of its timestamps)."""
        R, t = pose

        def rendered_there(frame) -> bool:
            seen = self._device.frame_pose(frame.sequence)
            return seen is not None and np.allclose(seen[0], R) and np.allclose(seen[1], t)

        return self._next_frame_where(rendered_there, timeout_ms)

    def _next_frame_where(self, wanted, timeout_ms: int):
        deadline = time.monotonic() + timeout_ms / 1000.0
        while True:
            left_ms = max(1, int((deadline - time.monotonic()) * 1000))
            frame = self._device.next_frame(timeout_ms=left_ms)
            if wanted(frame):
                return frame
            if time.monotonic() > deadline:
                raise capture.CaptureTimeout(f"no frame of the new pose within {timeout_ms} ms")

    # --- lifetime ----------------------------------------------------------------------------

    def close(self) -> None:
        for part in ("_device", "_rig", "_emulator"):
            thing = getattr(self, part, None)
            if thing is not None:
                try:
                    thing.close()
                finally:
                    setattr(self, part, None)

    def __enter__(self) -> Lab:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def split_sim_rig_model(uri: str) -> tuple[str, str | None]:
    """(the URI without its rig_model parameter, that parameter's file or None); only sim://
    URIs carry one."""
    if not uri.startswith("sim:") or "?" not in uri:
        return uri, None
    head, _, query = uri.partition("?")
    kept, path = [], None
    for item in query.split("&"):
        key, _, value = item.partition("=")
        if key == "rig_model":
            if not value:
                raise ValueError("sim:// parameter rig_model needs a file (rig_model=FILE.toml)")
            path = urllib.parse.unquote(value)
        elif item:
            kept.append(item)
    return (head + "?" + "&".join(kept) if kept else head), path


def open_lab(camera_uri: str | None = None, rig_url: str | None = None, **options) -> Lab:
    """A Lab on the named devices; by default the sim camera and an emulated GRBL rig."""
    return Lab(camera_uri, rig_url, **options)
