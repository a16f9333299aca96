"""The emulated GRBL's limit switches and homing cycle ($H), after the firmware's limits.c.

Every axis seeks its switch at the seek rate ($25), pulls off ($27), locates the switch again at
the feed rate ($24) and pulls off once more; the switch debounce ($26) separates the phases. A
switch not found within 1.5 x the axis' travel ($13x) fails the cycle (ALARM:9, the caller's
business). Positions are the machine's true (physical) ones, in mm / degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

SEARCH_TRAVEL_FACTOR = 1.5  # limits.c: the seek phase travels at most 1.5 x max travel


def homes_negative(settings: dict[int, float], index: int) -> bool:
    """$23 bit set: the axis homes towards its negative end."""
    return bool(int(settings[23]) & (1 << index))


def switch_position(settings: dict[int, float], index: int, force_origin: bool) -> float:
    """Where the axis' limit switch is, in true coordinates: homing leaves the machine at 0
    with HOMING_FORCE_SET_ORIGIN, else at the end of travel ([-max, 0])."""
    negative = homes_negative(settings, index)
    pulloff = settings[27]
    if force_origin:
        return -pulloff if negative else pulloff
    return -settings[130 + index] if negative else 0.0


def closed_switches(
    settings: dict[int, float],
    axes: str,
    physical: list[float],
    force_origin: bool,
    broken: set[str],
) -> set[str]:
    """The letters of the axes whose switch the carriage presses (a broken switch never closes)."""
    closed = set()
    for index, letter in enumerate(axes):
        if letter in broken:
            continue
        switch = switch_position(settings, index, force_origin)
        position = physical[index]
        if homes_negative(settings, index):
            pressed = position <= switch + 1e-9
        else:
            pressed = position >= switch - 1e-9
        if pressed:
            closed.add(letter)
    return closed


@dataclass
class HomingCycle:
    """One $H cycle: per axis a list of segments (t0, t1, p0, p1), times from ``started_at``."""

    started_at: float
    segments: list[list[tuple[float, float, float, float]]]
    fail_at: float | None  # seconds after the start at which a switch was not found
    end_positions: list[float]

    @classmethod
    def plan(
        cls,
        settings: dict[int, float],
        axes: str,
        physical: list[float],
        force_origin: bool,
        broken: set[str],
        now: float,
    ) -> HomingCycle:
        seek = settings[25] / 60.0
        locate = settings[24] / 60.0
        pulloff = settings[27]
        debounce = settings[26] / 1000.0
        segments, ends, fail_at = [], [], None
        for index, letter in enumerate(axes):
            direction = -1.0 if homes_negative(settings, index) else 1.0
            switch = switch_position(settings, index, force_origin)
            start = physical[index]
            search = max(0.0, (switch - start) * direction)
            limit = SEARCH_TRAVEL_FACTOR * settings[130 + index]
            if letter in broken or search > limit:
                fail = limit / seek
                fail_at = fail if fail_at is None else min(fail_at, fail)
                segments.append([(0.0, fail, start, start + direction * limit)])
                ends.append(start)
                continue
            clear = switch - direction * pulloff
            t, plan = 0.0, []
            for target, rate, pause in (
                (switch, seek, debounce),
                (clear, locate, 0.0),
                (switch, locate, debounce),
                (clear, locate, 0.0),
            ):
                position = plan[-1][3] if plan else start
                duration = abs(target - position) / rate
                plan.append((t, t + duration, position, target))
                t += duration + pause
            segments.append(plan)
            ends.append(clear)
        return cls(now, segments, fail_at, ends)

    def positions(self, now: float) -> tuple[list[float], bool]:
        """Where each axis is at ``now``, and whether every axis has finished."""
        elapsed = now - self.started_at
        done = True
        positions = []
        for plan in self.segments:
            position = plan[-1][3]
            for t0, t1, p0, p1 in plan:
                if elapsed < t1:
                    position = (
                        p0 + (p1 - p0) * max(0.0, elapsed - t0) / (t1 - t0) if elapsed >= t0 else p0
                    )
                    done = False
                    break
            positions.append(position)
        return positions, done

    def failed(self, now: float) -> bool:
        return self.fail_at is not None and now - self.started_at >= self.fail_at
