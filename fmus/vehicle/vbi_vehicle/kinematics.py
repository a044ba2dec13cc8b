"""Motion of the vehicle along the path: constant acceleration from the start time, never reversing."""

from __future__ import annotations

import math
from dataclasses import dataclass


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

    @property
    def stop_time(self) -> float:
        """Time at which the speed reaches zero (inf if it never does)."""
        if self.acceleration >= 0.0:
            return math.inf
        return self.start_time + self.speed / -self.acceleration

    def _elapsed(self, t: float) -> float:
        return min(max(t, self.start_time), self.stop_time) - self.start_time

    def centroid(self, t: float) -> float:
        """x_c(t): path position of the body centroid."""
        tau = self._elapsed(t)
        return self.start_position + self.speed * tau + 0.5 * self.acceleration * tau * tau

    def velocity(self, t: float) -> float:
        """dx_c/dt at time t."""
        return self.speed + self.acceleration * self._elapsed(t)
