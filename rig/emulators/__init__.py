"""Emulated rig controllers behind real pseudo-terminals, with fault injection.

They are the drivers' test peers, written from the protocols' documentation: nothing here
imports the drivers or ``rig/protocol.py``.
"""

from .grbl_emulator import GrblEmulator, default_settings
from .pelco_d_emulator import PelcoDEmulator
from .pty_device import PtyDevice

__all__ = ["GrblEmulator", "PelcoDEmulator", "PtyDevice", "default_settings"]
