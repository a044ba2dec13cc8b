"""Travel along the path: a speed profile of piecewise constant acceleration, never reversing.

`segments` are (time after the start, acceleration) breakpoints: acceleration a_k holds from t_k
to t_{k+1} (the last one for ever); a constant speed is a segment with a = 0. When braking brings
the speed to zero the vehicle stands until a later segment accelerates it again.

`ProfileMotion` is the travel of the FMU's reference point (path position at time t); it has the
interface of the vehicle core's `PathMotion`, so the scenario layer reads either the same way.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._vehicle import forward_travel_time


@dataclass(frozen=True)
class SpeedProfile:
    speed: float
    segments: tuple[tuple[float, float], ...] = ((0.0, 0.0),)

    def __post_init__(self) -> None:
        segs = tuple((float(t), float(a)) for t, a in self.segments)
        object.__setattr__(self, "segments", segs)
        if not math.isfinite(self.speed) or self.speed < 0.0:
            raise ValueError(f"speed must be finite and >= 0, got {self.speed}")
        if not segs or segs[0][0] != 0.0:
            raise ValueError("speed profile: the first segment must start at time 0")
        if any(b[0] <= a[0] for a, b in zip(segs, segs[1:])):
            raise ValueError("speed profile: segment start times must increase")
        if not all(math.isfinite(t) and math.isfinite(a) for t, a in segs):
            raise ValueError("speed profile: times and accelerations must be finite")

    def state(self, tau: float) -> tuple[float, float]:
        """(distance travelled, speed) at time tau after the start (tau <= 0: at the start)."""
        s, v = 0.0, self.speed
        if tau <= 0.0:
            return 0.0, v
        for k, (t0, a) in enumerate(self.segments):
            t1 = self.segments[k + 1][0] if k + 1 < len(self.segments) else math.inf
            dt = min(tau, t1) - t0
            if a < 0.0 and v > 0.0:
                dt_stop = v / -a
                run = min(dt, dt_stop)
                s += v * run + 0.5 * a * run * run
                v = max(v + a * run, 0.0) if run < dt_stop else 0.0
            elif a > 0.0 or v > 0.0:
                s += v * dt + 0.5 * a * dt * dt
                v += a * dt
            if tau <= t1:
                break
        return s, v

    def distance(self, tau: float) -> float:
        return self.state(tau)[0]

    def travel(self, start: float, t0: float) -> Callable[[float], float]:
        """t -> start + distance(t - t0): the path position of a point at `start` at time t0.

        At constant speed (one segment, a = 0, v > 0) `state` sums 0.0 + (v τ + 0.5·0·τ·τ), which
        is v τ exactly (NaN for a NaN τ); the closure computes that without the segment loop.
        """
        if self.segments == ((0.0, 0.0),) and self.speed > 0.0:
            v = self.speed
            return lambda t: start + (0.0 if t - t0 <= 0.0 else v * (t - t0))
        return lambda t: start + self.distance(t - t0)

    def velocity(self, tau: float) -> float:
        return self.state(tau)[1]

    @property
    def stop_after(self) -> float:
        """Time after the start from which the vehicle stands for good (inf if it never does)."""
        last_t, last_a = self.segments[-1]
        _, v = self.state(last_t)
        if last_a < 0.0:
            return last_t + v / -last_a
        return last_t if (last_a == 0.0 and v == 0.0) else math.inf

    @property
    def max_distance(self) -> float:
        """Distance travelled until it stands for good (inf if it never does)."""
        tau = self.stop_after
        return math.inf if math.isinf(tau) else self.distance(tau)

    def time_to_travel(self, distance: float) -> float:
        """Time after the start at which `distance` is covered (0 if <= 0, inf if never): in the
        segment that covers it, the root of a/2 tau^2 + v tau = d on the forward branch."""
        if distance <= 0.0:
            return 0.0
        if distance > self.max_distance:
            return math.inf
        for k, (t_k, a) in enumerate(self.segments):
            if k + 1 < len(self.segments) and self.distance(self.segments[k + 1][0]) < distance:
                continue
            s_k, v_k = self.state(t_k)
            return t_k + forward_travel_time(distance - s_k, v_k, a)
        return math.inf


@dataclass(frozen=True)
class ProfileMotion:
    """x_c(t) = start_position + profile.distance(t - start_time): the path position of the
    multibody FMU's reference point (the interface of the vehicle core's `PathMotion`)."""

    start_position: float
    profile: SpeedProfile
    start_time: float = 0.0

    def centroid(self, t: float) -> float:
        return self.start_position + self.profile.distance(t - self.start_time)

    def centroids(self, times) -> np.ndarray:
        """`centroid` at every time of an array."""
        times = np.asarray(times, dtype=float)
        return np.array([self.centroid(float(t)) for t in times.ravel()]).reshape(times.shape)

    @property
    def stop_time(self) -> float:
        """Time from which the vehicle stands for good (inf if it never does)."""
        return self.start_time + self.profile.stop_after

    @property
    def max_distance(self) -> float:
        return self.profile.max_distance

    def time_to_travel(self, distance: float) -> float:
        """Time (absolute) at which `distance` is covered (start time if <= 0; inf if never)."""
        return self.start_time + self.profile.time_to_travel(distance)
