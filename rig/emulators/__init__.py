"""Emulated rig controllers behind real pseudo-terminals, with fault injection.

They are the drivers' test peers, written from the firmware and the protocols' documentation:
nothing here imports the drivers or their protocol modules (``grbl_protocol.py``,
``pelco_d_protocol.py``), so that a misreading shared by both cannot hide.
"""

from .grbl_emulator import GrblEmulator, default_settings
from .pelco_d_emulator import PelcoDEmulator
from .pty_device import PtyDevice

__all__ = ["GrblEmulator", "PelcoDEmulator", "PtyDevice", "default_settings"]
