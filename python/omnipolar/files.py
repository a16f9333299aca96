"""Crash-safe files: a file appears under its final name only once it is complete on disk (the
store's frames, recordings, sweeps: every file omnipolar writes that a reader may open).

The bytes go to a hidden temporary name in the same folder, are flushed with fsync, renamed over
the final name (atomic on POSIX), and the folder is fsynced so the rename itself survives a
power cut. A process killed at any moment leaves either nothing, a ``.tmp-*`` file (which no
reader opens and the store sweeps), or the complete file.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

TEMP_PREFIX = ".tmp-"


def write_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` so that ``path`` is either absent or complete."""
    temp = path.parent / f"{TEMP_PREFIX}{uuid.uuid4().hex}-{path.name}"
    fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        view = memoryview(data)
        while view:
            written = os.write(fd, view)
            view = view[written:]
        os.fsync(fd)
    except BaseException:
        os.close(fd)
        temp.unlink(missing_ok=True)
        raise
    os.close(fd)
    os.replace(temp, path)
    fsync_dir(path.parent)


def fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def is_temp(path: Path) -> bool:
    return path.name.startswith(TEMP_PREFIX)
