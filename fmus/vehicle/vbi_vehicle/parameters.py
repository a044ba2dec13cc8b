"""Validated, immutable description of one vehicle (docs/interface.md, vehicle FMU parameters)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

MAX_AXLES = 8
MODELS = ("moving_vehicle", "moving_mass", "moving_force")
RATE_SOURCES = ("newmark", "input")
AXLE_FIELDS = (
    "axle_offset", "suspension_stiffness", "suspension_damping",
    "wheel_mass", "tyre_stiffness", "tyre_damping",
)


def _floats(values, name: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name} must be finite, got {out}")
    return out


@dataclass(frozen=True)
class VehicleParameters:
    """One vehicle: body, axles (index 0 = front), suspension, wheels, optional tyres.

    Per-axle fields are tuples of length n_axles. Zero tyre stiffness means rigid wheel-road contact.
    """

    body_mass: float
    axle_offset: tuple[float, ...]
    suspension_stiffness: tuple[float, ...]
    suspension_damping: tuple[float, ...]
    wheel_mass: tuple[float, ...]
    body_pitch_inertia: float = 0.0
    tyre_stiffness: tuple[float, ...] | None = None
    tyre_damping: tuple[float, ...] | None = None
    model: str = "moving_vehicle"
    gravity: float = 9.81
    road_rate_source: str = "newmark"
    n_axles: int = field(init=False)

    def __post_init__(self) -> None:
        n = len(self.axle_offset)
        object.__setattr__(self, "n_axles", n)
        if not 1 <= n <= MAX_AXLES:
            raise ValueError(f"n_axles must be 1..{MAX_AXLES}, got {n}")
        for name in AXLE_FIELDS:
            values = getattr(self, name)
            if values is None:
                values = (0.0,) * n
            values = _floats(values, name)
            if len(values) != n:
                raise ValueError(f"{name} has {len(values)} entries, expected n_axles = {n}")
            if name != "axle_offset" and min(values) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {values}")
            object.__setattr__(self, name, values)
        for name in ("body_mass", "body_pitch_inertia", "gravity"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
            object.__setattr__(self, name, value)
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {self.model!r}")
        if self.road_rate_source not in RATE_SOURCES:
            raise ValueError(f"road_rate_source must be one of {RATE_SOURCES}, got {self.road_rate_source!r}")
        if self.body_mass <= 0.0:
            raise ValueError("body_mass must be > 0")
        if any(b > a for a, b in zip(self.axle_offset, self.axle_offset[1:])):
            raise ValueError(f"axle_offset must not increase from front (axle 0) to rear, got {self.axle_offset}")
        if self.model == "moving_vehicle" and n > 1 and self.body_pitch_inertia <= 0.0:
            raise ValueError("body_pitch_inertia must be > 0 for a moving vehicle with more than one axle")
        if self.model == "moving_mass" and self.gravity <= 0.0:
            raise ValueError("the moving-mass model needs gravity > 0 (axle masses are static loads / g)")
        for i, (kt, ct) in enumerate(zip(self.tyre_stiffness, self.tyre_damping)):
            if kt == 0.0 and ct > 0.0:
                raise ValueError(f"axle {i}: tyre_damping > 0 needs tyre_stiffness > 0 (0 means rigid contact)")

    @property
    def has_pitch(self) -> bool:
        """The body has a pitch DOF (more than one axle)."""
        return self.n_axles > 1

    @property
    def rigid_contact(self) -> tuple[bool, ...]:
        """Per axle: wheel in rigid contact with the road (no tyre spring)."""
        return tuple(kt == 0.0 for kt in self.tyre_stiffness)
