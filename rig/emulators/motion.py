"""Kinematics of the emulated machines: moves take time, limited by speed and acceleration.

``VectorMove`` is one straight multi-axis move with a trapezoidal speed profile that can be
held (decelerate to rest) and resumed; ``Axis1D`` is one axis that follows a velocity or a
position target (a Pelco-D pan or tilt motor). Both integrate wall-clock time steps.
"""

from __future__ import annotations

import math


class VectorMove:
    """Straight line from ``start`` to ``target``; speed along the line in units/s."""

    def __init__(
        self, start: tuple[float, ...], target: tuple[float, ...], speed: float, accel: float
    ) -> None:
        self.start = start
        self.target = target
        self.delta = tuple(t - s for s, t in zip(start, target, strict=True))
        self.length = math.sqrt(sum(d * d for d in self.delta))
        self.speed = speed
        self.accel = accel
        self.travelled = 0.0
        self.velocity = 0.0

    @property
    def done(self) -> bool:
        return self.travelled >= self.length

    @property
    def position(self) -> tuple[float, ...]:
        if self.length == 0.0:
            return self.target
        fraction = min(1.0, self.travelled / self.length)
        return tuple(s + d * fraction for s, d in zip(self.start, self.delta, strict=True))

    def advance(self, dt: float, holding: bool) -> float:
        """Move on by ``dt`` seconds (decelerating to rest while ``holding``); return the time
        left over if the move ended within the step."""
        remaining = self.length - self.travelled
        if remaining <= 0.0:
            return dt
        if holding:
            new_velocity = max(0.0, self.velocity - self.accel * dt)
            step = 0.5 * (self.velocity + new_velocity) * dt
            self.travelled = min(self.length, self.travelled + step)
            self.velocity = new_velocity
            return 0.0
        # Fastest speed from which the move can still stop at its end.
        stop_limit = math.sqrt(2.0 * self.accel * remaining)
        new_velocity = min(self.speed, self.velocity + self.accel * dt, stop_limit)
        step = 0.5 * (self.velocity + new_velocity) * dt
        if step >= remaining or remaining < 1e-9:
            # The end falls within this step (the stop limit guarantees it does, eventually).
            used = dt * remaining / step if step > 0 else dt
            self.travelled = self.length
            self.velocity = 0.0
            return max(0.0, dt - used)
        self.travelled += step
        self.velocity = new_velocity
        return 0.0

    def stopping_distance(self) -> float:
        return self.velocity * self.velocity / (2.0 * self.accel)


class Axis1D:
    """One motor axis following a velocity or a position target (units/s, units/s^2).

    ``wrap`` (e.g. 360.0) makes the axis continuous: positions are kept in [0, wrap) and
    position targets are reached by the shorter way round. ``low`` / ``high`` are mechanical
    end stops of a non-wrapping axis: motion stops there.
    """

    def __init__(
        self,
        position: float,
        max_speed: float,
        accel: float,
        *,
        wrap: float | None = None,
        low: float = -math.inf,
        high: float = math.inf,
    ):
        self.position = position
        self.velocity = 0.0
        self.max_speed = max_speed
        self.accel = accel
        self.wrap = wrap
        self.low = low
        self.high = high
        self.target_velocity = 0.0
        self.target_position: float | None = None
        self.positioning_speed = max_speed

    def set_velocity(self, velocity: float) -> None:
        self.target_position = None
        self.target_velocity = max(-self.max_speed, min(self.max_speed, velocity))

    def set_position(self, position: float, speed: float | None = None) -> None:
        self.target_position = position % self.wrap if self.wrap else position
        self.positioning_speed = min(self.max_speed, speed or self.max_speed)

    def stop(self) -> None:
        self.set_velocity(0.0)

    @property
    def moving(self) -> bool:
        return self.velocity != 0.0 or self.target_position is not None

    def _distance_to(self, target: float) -> float:
        distance = target - self.position
        if self.wrap:
            distance = (distance + self.wrap / 2.0) % self.wrap - self.wrap / 2.0
        return distance

    def advance(self, dt: float) -> None:
        if self.target_position is not None:
            distance = self._distance_to(self.target_position)
            if abs(distance) < 1e-6 and abs(self.velocity) < self.accel * dt:
                self.position, self.velocity = self.target_position, 0.0
                self.target_position = None
                return
            reachable = math.sqrt(2.0 * self.accel * abs(distance))
            desired = math.copysign(min(self.positioning_speed, reachable), distance)
        else:
            desired = self.target_velocity
        change = max(-self.accel * dt, min(self.accel * dt, desired - self.velocity))
        new_velocity = self.velocity + change
        step = 0.5 * (self.velocity + new_velocity) * dt
        if self.target_position is not None and abs(step) >= abs(distance):
            self.position, self.velocity = self.target_position, 0.0
            self.target_position = None
            return
        self.velocity = new_velocity
        self.position += step
        if self.wrap:
            self.position %= self.wrap
        elif not self.low <= self.position <= self.high:
            self.position = min(self.high, max(self.low, self.position))
            self.velocity = 0.0  # against the end stop
            self.target_velocity = 0.0
