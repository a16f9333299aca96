"""Preload for a test's ``dask worker --preload``: when the worker starts executing its Nth task
(env OMNIPOLAR_GATE_AFTER, default 2) it writes the file named by OMNIPOLAR_GATE_MARKER and
stops there, its event loop held, so that the test can kill it with a task in hand: the kill
then happens mid-batch by construction, not by timing."""

from __future__ import annotations

import os
import time
from pathlib import Path


class Gate:
    def __init__(self, marker: Path, after: int) -> None:
        self.marker, self.after, self.started = marker, after, 0

    def transition(self, key, start, finish, *args, **kwargs) -> None:
        if finish != "executing":
            return
        self.started += 1
        if self.started == self.after:
            self.marker.write_text(str(key))
            while True:  # held until the test's SIGKILL
                time.sleep(1.0)


def dask_setup(worker) -> None:
    gate = Gate(
        Path(os.environ["OMNIPOLAR_GATE_MARKER"]), int(os.environ.get("OMNIPOLAR_GATE_AFTER", "2"))
    )
    worker.plugins["omnipolar-test-gate"] = gate
