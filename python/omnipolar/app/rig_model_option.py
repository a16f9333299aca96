"""The ``--rig-model FILE.toml`` option that every command driving the bench shares."""

from __future__ import annotations

import argparse
from pathlib import Path

from omnipolar.rig.model import RigModel, load_rig_model

HELP = (
    "the rig model the software uses for the rig's motions (TOML, see omnipolar.rig.model; "
    "default: the built-in bench, the viewpoint 60 mm off the turntable axis). The sim renders "
    "with sim://?rig_model=FILE.toml, by default the same model"
)


def add_rig_model_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--rig-model", metavar="FILE.toml", type=Path, default=None, help=HELP)


def rig_model_from(path: Path | None) -> RigModel | None:
    """The model of ``--rig-model`` (None: the lab's default); ValueError / OSError name the
    file and what is wrong with it."""
    if path is None:
        return None
    try:
        return load_rig_model(path)
    except ValueError as error:
        raise ValueError(f"--rig-model {path}: {error}") from error
