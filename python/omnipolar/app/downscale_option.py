"""The ``--downscale N`` option of the commands that match features (session, batch): the image
reduction the features are detected on, a trade of time for accuracy (docs/design.md §11)."""

from __future__ import annotations

import argparse


def add_downscale_option(parser: argparse.ArgumentParser, default: int) -> None:
    parser.add_argument(
        "--downscale",
        type=int,
        choices=(1, 2, 3, 4),
        default=default,
        metavar="N",
        help=f"detect features on the image reduced N x N (1..4, default {default}); 1, full "
        "resolution, takes ~4.5x the time of 2 for 2.5x smaller motion errors",
    )
