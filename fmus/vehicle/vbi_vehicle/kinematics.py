"""Motion of the vehicle along the path: constant acceleration from the start time, never reversing.

The one implementation of this motion: the vehicle FMU places its wheels with `centroid`, and the
scenario layer (`cosim.scenario.kinematics`) reads the same arithmetic for its checks, contact
positions, static references and plots, so both agree to the bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class PathMotion:
    """x_c(t) = start_position + speed tau + acceleration tau^2 / 2, tau = t - start_time.

    With braking (acceleration < 0) the vehicle stops when its speed reaches zero and stays there.
    """

    start_position: float
    speed: float
    acceleration: float = 0.0
    start_time: float = 0.0

    def __post_init__(self) -> None:
        for name in ("start_position", "speed", "acceleration", "start_time"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name} must be finite")
        if self.speed < 0.0:
            raise ValueError(f"speed must be >= 0 (travel is towards +x), got {self.speed}")

    @cached_property
    def stop_time(self) -> float:
        """Time at which the speed reaches zero (inf if it never does); computed once (frozen)."""
        if self.acceleration >= 0.0:
            return math.inf
        return self.start_time + self.speed / -self.acceleration

    def _elapsed(self, t: float) -> float:
        return min(max(t, self.start_time), self.stop_time) - self.start_time

    def centroid(self, t: float) -> float:
        """x_c(t): path position of the body centroid."""
        tau = self._elapsed(t)
        return self.start_position + self.speed * tau + 0.5 * self.acceleration * tau * tau

    def centroids(self, times) -> np.ndarray:
        """`centroid` at every time of an array, with the same operations (so equal to the bit)."""
        tau = np.minimum(np.maximum(np.asarray(times, dtype=float), self.start_time), self.stop_time)
        tau = tau - self.start_time
        return self.start_position + self.speed * tau + 0.5 * self.acceleration * tau * tau

    def velocity(self, t: float) -> float:
        """dx_c/dt at time t."""
        return self.speed + self.acceleration * self._elapsed(t)

    @property
    def max_distance(self) -> float:
        """Distance travelled until the vehicle stops, v^2 / (2 |a|) (inf if it never stops)."""
        if self.acceleration >= 0.0:
            return math.inf if (self.speed > 0.0 or self.acceleration > 0.0) else 0.0
        tau = self.speed / -self.acceleration
        return self.speed * tau + 0.5 * self.acceleration * tau * tau

    def time_to_travel(self, distance: float) -> float:
        """Time (absolute) at which the centroid has covered `distance` (start time if <= 0; inf if
        it never does)."""
        if distance <= 0.0:
            return self.start_time
        if distance > self.max_distance:
            return math.inf
        return self.start_time + forward_travel_time(distance, self.speed, self.acceleration)


def forward_travel_time(distance: float, speed: float, acceleration: float) -> float:
    """tau >= 0 with speed tau + acceleration tau^2 / 2 = distance on the forward branch (before
    any stop), written to avoid cancellation; in Python floats, so a creeping speed (5e-324) gives
    inf silently."""
    d, v, a = float(distance), float(speed), float(acceleration)
    if a == 0.0:
        return d / v
    return 2.0 * d / (v + math.sqrt(max(v * v + 2.0 * a * d, 0.0)))
