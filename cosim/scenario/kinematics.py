"""Axle positions of a vehicle moving at constant acceleration that stops rather than reverses."""

from __future__ import annotations

import math

import numpy as np


class AxleKinematics:
    """x_i(t) = x_c0 + a_i + s(t − t0), s the distance travelled: v t + a t²/2 until v + a t = 0."""

    def __init__(self, centroid_start: float, axle_offsets, speed: float, acceleration: float,
                 start_time: float = 0.0):
        self.centroid_start = float(centroid_start)
        self.axle_offsets = np.asarray(axle_offsets, dtype=float)
        self.speed = float(speed)
        self.acceleration = float(acceleration)
        self.start_time = float(start_time)

    @property
    def stop_after(self) -> float:
        """Time from the start after which the vehicle stands still (inf if it never stops)."""
        if self.acceleration < 0.0:
            return self.speed / -self.acceleration
        return math.inf if (self.speed > 0.0 or self.acceleration > 0.0) else 0.0

    @property
    def max_distance(self) -> float:
        """Distance travelled until it stops (inf if it never stops)."""
        tau = self.stop_after
        if math.isinf(tau):
            return math.inf
        return self.speed * tau + 0.5 * self.acceleration * tau * tau

    def distance(self, t: float) -> float:
        tau = min(max(t - self.start_time, 0.0), self.stop_after)
        return self.speed * tau + 0.5 * self.acceleration * tau * tau

    def positions(self, t: float) -> np.ndarray:
        """Path coordinates of every axle at time t."""
        return self.centroid_start + self.axle_offsets + self.distance(t)

    def time_to_travel(self, distance: float) -> float:
        """Time (absolute) at which the vehicle has covered `distance` (>= 0); inf if it never does."""
        if distance <= 0.0:
            return self.start_time
        if distance > self.max_distance:
            return math.inf
        v, a = self.speed, self.acceleration
        if a == 0.0:
            tau = distance / v
        else:
            # root of a/2 τ² + v τ − d = 0 on the forward branch, written to avoid cancellation
            tau = 2.0 * distance / (v + math.sqrt(max(v * v + 2.0 * a * distance, 0.0)))
        return self.start_time + tau

    def time_axle_at(self, axle: int, x: float) -> float:
        """Time at which axle `axle` reaches path coordinate x (start time if already past)."""
        start = self.centroid_start + self.axle_offsets[axle]
        return self.time_to_travel(x - start)
