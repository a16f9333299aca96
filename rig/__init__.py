"""``omnipolar.rig``: serial rig control - a rail and a turntable on GRBL 1.1, a Pelco-D
pan/tilt head - with units in every name, soft limits checked before sending, and a driver
that never moves on a position it cannot vouch for.

```python
from omnipolar.rig import GrblRig, RigState
rig = GrblRig("/dev/ttyUSB0", axes={"x": "rail_mm", "a": "turntable_deg"}, timeout_s=2.0)
rig.connect(); rig.home()
rig.move_to(rail_mm=250.0, turntable_deg=30.0); rig.wait_idle(timeout_s=30)
rig.position()   # {"rail_mm": 250.0, "turntable_deg": 30.0}
rig.close()
```

The rig layer does not import the geometry core; ``RigModel`` turns two rig positions into
the camera motion (R, t) of the project's convention X2 = R (X1 - t).
"""

from .controller import RigState, RigStatus
from .errors import (
    RigAlarm,
    RigDisconnected,
    RigError,
    RigLimitError,
    RigPositionUnknown,
    RigProtocolError,
    RigTimeout,
)
from .grbl import GrblRig
from .model import RigModel, load_rig_model
from .pelco_d import PelcoDHead

__all__ = [
    "GrblRig",
    "PelcoDHead",
    "RigAlarm",
    "RigDisconnected",
    "RigError",
    "RigLimitError",
    "RigModel",
    "RigPositionUnknown",
    "RigProtocolError",
    "RigState",
    "RigStatus",
    "RigTimeout",
    "load_rig_model",
]
