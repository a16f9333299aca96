"""``python -m omnipolar.service``: the same as ``omnipolar serve``."""

import sys

from omnipolar.app.cli import main

sys.exit(main(["serve", *sys.argv[1:]]))
