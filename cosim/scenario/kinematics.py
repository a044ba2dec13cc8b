"""Axle positions of a scenario's vehicle: a view over the travel its FMU core computes.

The arithmetic of the travel is the FMU cores' own (`vbi_vehicle.PathMotion` for the vehicle FMU
and vehicles from a file, `vbi_multibody.ProfileMotion` for the multibody FMU), and the axle
positions are formed as the FMUs form `wheel_x` (offset + reference position), so the scenario's
checks, contact positions, static references and plots place every axle where the FMU does, to
the bit. (The scenario layer's own arithmetic before, (x_c0 + a_i) + s(t), differed from the FMUs'
by rounding only: at most 1.4e-14 m over every step of the bundled scenarios, with the arrival,
exit and support-crossing times, the end time and the static references bit-identical; a multibody
vehicle's constant acceleration followed the vehicle core's formula instead of its own FMU's.)
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class Travel(Protocol):
    """What the FMU cores' motions offer (`PathMotion`, `ProfileMotion`)."""

    start_position: float
    start_time: float

    def centroid(self, t: float) -> float: ...
    def centroids(self, times) -> np.ndarray: ...
    @property
    def stop_time(self) -> float: ...
    @property
    def max_distance(self) -> float: ...
    def time_to_travel(self, distance: float) -> float: ...


class AxleKinematics:
    """x_i(t) = a_i + x_c(t): axle offsets `a_i` from the reference point, whose path position x_c
    follows `travel`."""

    def __init__(self, travel: Travel, axle_offsets):
        self.travel = travel
        self.axle_offsets = np.asarray(axle_offsets, dtype=float)
        self.stop_time = travel.stop_time  # from which it stands still for good (inf if never)
        self.max_distance = travel.max_distance  # travelled until then (inf if it never stops)

    def positions(self, t: float) -> np.ndarray:
        """Path coordinates of every axle at time t."""
        return self.axle_offsets + self.travel.centroid(t)

    def positions_at(self, times) -> np.ndarray:
        """Path coordinates (n_times, n_axles) of every axle at every time of a 1-D array."""
        return self.axle_offsets[None, :] + self.travel.centroids(times)[:, None]

    def time_to_travel(self, distance: float) -> float:
        """Time (absolute) at which the vehicle has covered `distance` (>= 0); inf if it never does."""
        return self.travel.time_to_travel(distance)

    def time_axle_at(self, axle: int, x: float) -> float:
        """Time at which axle `axle` reaches path coordinate x (start time if already past)."""
        start = self.travel.start_position + self.axle_offsets[axle]
        return self.travel.time_to_travel(x - start)


def constant_acceleration(
    centroid_start: float, axle_offsets, speed: float, acceleration: float, start_time: float = 0.0
) -> AxleKinematics:
    """The vehicle FMU's travel: constant acceleration from `start_time`, stopping rather than reversing."""
    from vbi_fmus.vehicle.vbi_vehicle.kinematics import PathMotion

    return AxleKinematics(PathMotion(centroid_start, speed, acceleration, start_time), axle_offsets)


def profile_kinematics(
    centroid_start: float, axle_offsets, speed: float, segments, start_time: float = 0.0
) -> AxleKinematics:
    """The multibody FMU's travel: `segments` are (time after the start, acceleration) breakpoints
    of its `speed_profile` (`vbi_multibody.motion.SpeedProfile`)."""
    from vbi_fmus.multibody_vehicle.vbi_multibody.motion import ProfileMotion, SpeedProfile

    profile = SpeedProfile(float(speed), tuple(tuple(s) for s in segments))
    return AxleKinematics(ProfileMotion(float(centroid_start), profile, float(start_time)), axle_offsets)
