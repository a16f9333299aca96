"""``python -m omnipolar.service``: the same as ``omnipolar serve``."""

import sys

from .cli import main

sys.exit(main())
