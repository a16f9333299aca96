"""The lab bench behind the service: opened once, shared by every request.

A lab that fails to open leaves the service running (sessions, stored frames and pairs still
work) and every device request answers 503 with the reason. The lab serialises its own calls;
this wrapper adds nothing but the opening and the errors' translation.
"""

from __future__ import annotations

import logging
import threading

from .errors import DeviceUnavailable

log = logging.getLogger("omnipolar.service")


class Devices:
    """Owns the Lab (omnipolar.app.lab) or the reason it could not be opened."""

    def __init__(
        self,
        camera_uri: str | None,
        rig_url: str | None,
        home_on_start: bool | None,
        lab=None,
        rig_model_path=None,
        lab_options: dict | None = None,
    ) -> None:
        self._camera_uri = camera_uri
        self._rig_model_path = rig_model_path
        # open_lab's options beyond the devices: camera (the model; None: the sim's default),
        # image_size.
        self._lab_options = dict(lab_options or {})
        self._rig_url = rig_url
        self._home_on_start = rig_url is None if home_on_start is None else home_on_start
        self._lab = lab
        self._owns_lab = lab is None
        self.error: str | None = None
        self.image_size_px: list[int] | None = None  # (width, height) of the camera's frames
        self._open_lock = threading.Lock()
        if lab is not None:
            height, width = lab.live_frame().shape
            self.image_size_px = [int(width), int(height)]

    def open(self) -> None:
        with self._open_lock:
            if self._lab is not None:
                return
            try:
                from omnipolar.app.lab import open_lab
                from omnipolar.app.rig_model_option import rig_model_from

                self._lab = open_lab(
                    camera_uri=self._camera_uri,
                    rig_url=self._rig_url,
                    rig_model=rig_model_from(self._rig_model_path),
                    **self._lab_options,
                )
                if self._home_on_start:
                    self._lab.home()
                height, width = self._lab.live_frame().shape
                self.image_size_px = [int(width), int(height)]
                self.error = None
            except Exception as error:  # any device failure: report it, keep serving
                log.exception("the lab did not open")
                self.error = f"{type(error).__name__}: {error}"
                if self._lab is not None:
                    self._lab.close()
                    self._lab = None

    @property
    def lab(self):
        """The open Lab; DeviceUnavailable (503) when there is none."""
        if self._lab is None:
            raise DeviceUnavailable(f"the lab is not available: {self.error or 'not opened'}")
        return self._lab

    @property
    def available(self) -> bool:
        return self._lab is not None

    @property
    def camera_id(self) -> str | None:
        """The id under which the lab camera's frames and calibrations are recorded."""
        return self._lab.camera_uri if self._lab is not None else self._camera_uri

    def close(self) -> None:
        with self._open_lock:
            if self._lab is not None and self._owns_lab:
                self._lab.close()
            self._lab = None
