"""Where the real catadioptric images of ../shared/data are: $OMNIPOLAR_SHARED_DATA, else the
folder beside the repository (../shared/data), else /work/shared/data (the development
machine's). A missing folder is an error, not a skip: these tests need the real images."""

from __future__ import annotations

import os
from pathlib import Path

_CANDIDATES = [
    os.environ.get("OMNIPOLAR_SHARED_DATA"),
    Path(__file__).resolve().parents[3] / "shared" / "data",
    "/work/shared/data",
]


def _find() -> Path:
    for candidate in _CANDIDATES:
        if candidate and (Path(candidate) / "mei_paracatadioptric").is_dir():
            return Path(candidate)
    raise FileNotFoundError(
        f"the real image sets are not in any of {[str(c) for c in _CANDIDATES if c]}; "
        "set OMNIPOLAR_SHARED_DATA to the shared/data folder"
    )


DATA = _find()
