"""The multibody vehicle FMU's parameters (names, defaults, units: docs/interface.md) and the model
and travel they give. The road-rate and contact options are the vehicle FMU's own (the same
names, defaults, descriptions and choices, taken from it, as this package shares its contact core).

`_par` is the two-line field helper each physics package declares for itself: a module shared by
all four would have to be bundled under a hashed name and imported by a rewritten name inside
packages that must stay importable as plain numpy packages, for two lines.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields

from ._vehicle import vehicle_parameters as _vehicle
from .description import VehicleDescription
from .model import build_model
from .motion import SpeedProfile

RATE_SOURCES, CONTACTS = _vehicle.RATE_SOURCES, _vehicle.CONTACTS
_VEHICLE_FIELDS = {f.name: f for f in fields(_vehicle.VehicleFmuParameters)}


def _par(default, unit: str = "", description: str = ""):
    return field(default=default, metadata={"unit": unit, "description": description})


def _vehicle_field(name: str):
    """The vehicle FMU's declaration of the parameter `name` (default, unit, description)."""
    return field(default=_VEHICLE_FIELDS[name].default, metadata=_VEHICLE_FIELDS[name].metadata)


@dataclass(frozen=True)
class MultibodyFmuParameters:
    """Every parameter of the multibody vehicle FMU with its default (its start values)."""

    description: str = _par("", "", "JSON vehicle description (bodies, stages, axles, joints, model)")
    start_position: float = _par(0.0, "m", "path position of the description's x = 0 at the start time")
    speed: float = _par(20.0, "m/s", "speed at the start time")
    acceleration: float = _par(0.0, "m/s2", "constant acceleration (used without speed_profile)")
    speed_profile: str = _par("", "", "JSON [[t, a], ...]: acceleration a from t (after the start) on")
    road_rate_source: str = _vehicle_field("road_rate_source")
    contact: str = _vehicle_field("contact")

    def vehicle(self) -> VehicleDescription:
        if not self.description:
            raise ValueError("the parameter 'description' (JSON vehicle description) is empty")
        return VehicleDescription.from_json(self.description)

    def profile(self) -> SpeedProfile:
        """The speed profile: `speed_profile` if given, else constant `acceleration` from the start."""
        if not self.speed_profile:
            return SpeedProfile(self.speed, ((0.0, self.acceleration),))
        try:
            segments = tuple(tuple(seg) for seg in json.loads(self.speed_profile))
        except (json.JSONDecodeError, TypeError) as exc:
            raise ValueError(f"speed_profile: expected JSON [[t, a], ...]: {exc}") from None
        return SpeedProfile(self.speed, segments)

    def travel(self, t0: float):
        """t -> the path position of the description's x = 0 at time t, starting at t0."""
        return self.profile().travel(self.start_position, t0)

    def model(self):
        """The model the description asks for (ValueError naming what is wrong)."""
        if self.road_rate_source not in RATE_SOURCES:
            raise ValueError(f"road_rate_source must be one of {RATE_SOURCES}, got {self.road_rate_source!r}")
        if self.contact not in CONTACTS:
            raise ValueError(f"contact must be one of {CONTACTS}, got {self.contact!r}")
        return build_model(self.vehicle(), self.road_rate_source, self.contact)


MULTIBODY_FMU_DEFAULTS = MultibodyFmuParameters()
