"""``python -m omnipolar.rig``: the ``omnipolar rig`` command on its own (see ``cli.py``)."""

import sys

from .cli import main

sys.exit(main())
