"""The service's settings: where it keeps its data, where it listens, which devices it drives,
and the limits it puts on clients. Every size names its unit."""

from __future__ import annotations

import ipaddress
import os
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, model_validator


def default_data_dir() -> Path:
    """$OMNIPOLAR_DATA, else $XDG_DATA_HOME/omnipolar, else ~/.local/share/omnipolar."""
    if os.environ.get("OMNIPOLAR_DATA"):
        return Path(os.environ["OMNIPOLAR_DATA"])
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "omnipolar"


def is_loopback(host: str) -> bool:
    """True for 127.0.0.0/8, ::1 and 'localhost'; a name that is not an address is not trusted."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


class Settings(BaseModel):
    """What ``create_app`` needs. A non-loopback ``host`` without a ``token`` is refused: the
    service moves hardware, and anyone on the network could otherwise drive it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    data_dir: Path = Field(
        default_factory=default_data_dir,
        description="folder of the SQLite database and the frame files",
    )
    host: str = Field("127.0.0.1", description="address the server binds")
    port: int = Field(8000, ge=0, le=65535, description="TCP port (0: any free port)")
    token: str | None = Field(
        None,
        min_length=16,
        description="bearer token required by every request that moves "
        "the rig or changes state (required off loopback)",
    )
    camera_uri: str | None = Field(None, description="capture URI; None: the sim:// camera")
    rig_url: str | None = Field(
        None, description="rig serial port / pyserial URL; None: a GRBL emulator on a pty"
    )
    rig_model_path: Path | None = Field(
        None, description="rig model TOML for the rig's motions; None: the built-in bench"
    )
    calibration_file: Path | None = Field(
        None,
        description="a camera record (omnipolar calibrate's camera.json) to use as the lab "
        "camera and the calibration in use; None: the sim's camera (the paper's)",
    )
    home_on_start: bool | None = Field(
        None, description="home the rig when the lab opens; None: only an emulated rig"
    )
    max_request_bytes: int = Field(1 << 20, gt=0, description="largest JSON body, bytes")
    max_upload_bytes: int = Field(32 << 20, gt=0, description="largest uploaded frame, bytes")
    max_image_side_px: int = Field(4096, gt=0, description="largest frame width or height, px")
    max_points: int = Field(256, gt=0, description="most query points in one pair request")
    max_matches: int = Field(20000, gt=0, description="most manual correspondences in one pair")
    stream_fps: float = Field(10.0, gt=0, le=60, description="live stream frames per second")
    stream_width_px: int = Field(512, ge=64, le=4096, description="width of live stream frames")
    pair_workers: int = Field(1, ge=1, le=8, description="threads computing frame pairs")
    test_hold_jobs: Path | None = Field(
        None,
        description="test only: every job, once computing, waits until this file exists "
        "(so that a test can kill the service at that point)",
    )

    @model_validator(mode="after")
    def _calibration_readable(self) -> Settings:
        if self.calibration_file is not None:
            from omnipolar.app.calibration_option import read_calibration

            try:
                read_calibration(self.calibration_file)
            except OSError as error:
                raise ValueError(
                    f"--calibration: cannot read {self.calibration_file}: {error}"
                ) from None
        return self

    @model_validator(mode="after")
    def _token_off_loopback(self) -> Settings:
        if not is_loopback(self.host) and not self.token:
            raise ValueError(
                f"host {self.host!r} is not a loopback address: give a token "
                "(--token, at least 16 characters) so that only its holder can "
                "move the rig or change state"
            )
        return self
