"""``python -m omnipolar``: the same as the ``omnipolar`` command."""

import sys

from omnipolar.app.cli import main

sys.exit(main())
