"""What a GRBL controller's ``$$`` settings imply for the driver: its soft limits, the feed of a
move and a bound on the time to stop. Pure functions of the settings (number -> value)."""

from __future__ import annotations

from collections.abc import Mapping

from .errors import RigProtocolError
from .grbl_protocol import AXIS_LETTERS


def controller_limits(
    settings: Mapping[int, float], options: str, letters: Mapping[str, str]
) -> dict[str, tuple[float, float]]:
    """Soft limits GRBL itself enforces ($20=1), in machine coordinates, per axis name: travel
    [-max, 0], or [0, max] for an axis homing towards negative with HOMING_FORCE_SET_ORIGIN
    ('Z' in [OPT:]). ``letters``: axis name -> GRBL letter."""
    if settings.get(20) != 1:
        return {}
    limits = {}
    mask = int(settings.get(23, 0))
    force_origin = "Z" in options.split(",")[0]
    for name, letter in letters.items():
        index = AXIS_LETTERS.index(letter)
        travel = settings.get(130 + index)
        if travel is None:
            continue
        if force_origin and mask & (1 << index):
            limits[name] = (0.0, float(travel))
        else:
            limits[name] = (-float(travel), 0.0)
    return limits


def default_feed(settings: Mapping[int, float], moving_letters: list[str]) -> float:
    """The slowest max rate ($11x) of the moving axes, units per minute."""
    rates = [settings.get(110 + AXIS_LETTERS.index(letter)) for letter in moving_letters]
    if any(rate is None for rate in rates):
        raise RigProtocolError("no max rate ($11x) known for the moving axes; pass feed_per_min")
    return float(min(rates))  # type: ignore[type-var]


def stopping_time_s(
    settings: Mapping[int, float], letters: list[str], status_interval_s: float
) -> float:
    """A generous bound on the time to decelerate from max rate ($11x, $12x)."""
    times = []
    for letter in letters:
        index = AXIS_LETTERS.index(letter)
        rate, accel = settings.get(110 + index), settings.get(120 + index)
        if rate and accel:
            times.append(rate / 60.0 / accel)
    return 2.0 * max(times, default=1.0) + 2 * status_interval_s
