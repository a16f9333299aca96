"""What every rig driver shares: the state enum, the status snapshot, the position statement,
axis names with units, soft-limit checks and bounded deadlines. The drivers are ``grbl.py``
and ``pelco_d.py``."""

from __future__ import annotations

import datetime
import enum
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field

from .errors import RigLimitError

AXIS_UNITS = {"_mm": "mm", "_deg": "degrees"}

AxisLimits = Mapping[str, tuple[float, float]]


class RigState(enum.Enum):
    """What the driver can vouch for. Moves are accepted only in ``IDLE``."""

    DISCONNECTED = "disconnected"  # no open port
    IDLE = "idle"  # stopped, position known
    MOVING = "moving"  # a move (jog, path) is executing
    HOLD = "hold"  # feed hold: stopped mid-move, can resume or be stopped
    ALARM = "alarm"  # the controller locked itself after an alarm
    HOMING = "homing"  # a homing cycle is running
    UNKNOWN = "unknown"  # connected, but state or position not confirmed (after a fault, a
    #                      reset, or an unlock without homing): home() or a status report


@dataclass(frozen=True)
class RigStatus:
    """A snapshot for display and decisions.

    ``position`` is ``None`` whenever the driver cannot vouch for it; ``reported_position`` is
    what the controller last said, trusted or not (never move on it).
    """

    state: RigState
    position: dict[str, float] | None
    reported_position: dict[str, float] | None
    pins: frozenset[str] = frozenset()
    alarm: str | None = None
    detail: str = ""
    controller_state: str | None = None
    extra: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class PositionStatement:
    """What the rig's positions rest on: how the position was last established.

    ``method``: ``"home"`` (a homing cycle on the switches) or ``"set_position"`` (the user said
    where the rig is). ``values``: the position established then (axis name -> mm / degrees),
    ``None`` when the statement was found in effect on connecting (made by an earlier session).
    ``time_unix_s``: when it was made (``time.time()``), ``None`` if found on connecting.
    ``offsets``: axis name -> machine position minus axis value (0 for ``home``).
    ``detail``: what was sent or found, for a report.
    """

    method: str
    values: dict[str, float] | None
    time_unix_s: float | None
    offsets: dict[str, float]
    detail: str = ""

    def as_dict(self) -> dict[str, object]:
        """A JSON-able record for a report (``time_utc`` in ISO 8601)."""
        when = None
        if self.time_unix_s is not None:
            when = datetime.datetime.fromtimestamp(self.time_unix_s, datetime.timezone.utc)
        return {
            "method": self.method,
            "values": dict(self.values) if self.values is not None else None,
            "time_unix_s": self.time_unix_s,
            "time_utc": when.isoformat(timespec="seconds") if when else None,
            "offsets": dict(self.offsets),
            "detail": self.detail,
        }


def axis_unit(name: str) -> str:
    """The unit an axis name carries in its suffix: ``rail_mm`` -> mm, ``turntable_deg`` ->
    degrees. Axis names must carry one, so that every number in a command says its unit."""
    for suffix, unit in AXIS_UNITS.items():
        if name.endswith(suffix) and len(name) > len(suffix) and name.isidentifier():
            return unit
    raise ValueError(
        f"axis name {name!r} must be an identifier ending in one of {sorted(AXIS_UNITS)} "
        "(e.g. 'rail_mm', 'turntable_deg')"
    )


def checked_targets(targets: Mapping[str, float], axis_names: list[str]) -> dict[str, float]:
    """Targets with known axis names and finite values, as floats (a ``ValueError`` otherwise:
    a broken call, not a rig failure)."""
    if not targets:
        raise ValueError(f"give at least one axis target, one of {axis_names}")
    checked = {}
    for name, value in targets.items():
        if name not in axis_names:
            raise ValueError(f"unknown axis {name!r}: this rig has {axis_names}")
        number = float(value)
        if not math.isfinite(number):
            raise ValueError(f"target for {name!r} must be finite, got {value!r}")
        checked[name] = number
    return checked


def check_soft_limits(targets: Mapping[str, float], limits: Mapping[str, tuple[float, float]]):
    """Raise ``RigLimitError`` naming the axis, target and range if any target is outside."""
    for name, value in targets.items():
        if name not in limits:
            raise RigLimitError(
                f"no soft limits known for {name!r}: enable the controller's soft limits or pass "
                "limits=; refusing to move an axis without them"
            )
        low, high = limits[name]
        tolerance = 1e-9 * max(1.0, abs(low), abs(high))
        if not low - tolerance <= value <= high + tolerance:
            raise RigLimitError(
                f"target {name}={value:g} is outside the soft limits [{low:g}, {high:g}] "
                f"{axis_unit(name)}; nothing was sent"
            )


def intersect_limits(*sources: AxisLimits | None) -> dict[str, tuple[float, float]]:
    """Per axis, the narrowest range any source gives (axes missing from a source are unbounded
    by it)."""
    combined: dict[str, tuple[float, float]] = {}
    for source in sources:
        for name, (low, high) in (source or {}).items():
            if low > high:
                raise ValueError(f"soft limits for {name!r} are reversed: [{low}, {high}]")
            if name in combined:
                low, high = max(low, combined[name][0]), min(high, combined[name][1])
            combined[name] = (low, high)
    return combined


class Deadline:
    """A point in monotonic time; every wait in the rig is bounded by one."""

    def __init__(self, timeout_s: float) -> None:
        if not (timeout_s >= 0 and math.isfinite(timeout_s)):
            raise ValueError(f"timeout must be a finite number of seconds >= 0, got {timeout_s!r}")
        self.timeout_s = timeout_s
        self.end = time.monotonic() + timeout_s

    def remaining(self) -> float:
        return max(0.0, self.end - time.monotonic())

    @property
    def expired(self) -> bool:
        return time.monotonic() >= self.end
