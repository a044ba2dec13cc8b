"""The vehicle FMU's parameters (names, defaults, units: docs/interface.md) and the validated,
immutable description of one vehicle they give."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .kinematics import PathMotion

MAX_AXLES = 8
MODELS = ("moving_vehicle", "moving_mass", "moving_force")
RATE_SOURCES = ("backward", "newmark", "input")
CONTACTS = ("unilateral", "bilateral")
CONTACT_LAWS = ("linear", "hertz")
AXLE_FIELDS = (
    "axle_offset",
    "suspension_stiffness",
    "suspension_damping",
    "wheel_mass",
    "tyre_stiffness",
    "tyre_damping",
    "hertz_constant",
)


# the scalar fields VehicleFmuParameters passes on to VehicleParameters as they are
VEHICLE_FIELDS = (
    "model",
    "road_rate_source",
    "contact",
    "contact_law",
    "body_mass",
    "body_pitch_inertia",
    "gravity",
)


def _floats(values, name: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name} must be finite, got {out}")
    return out


@dataclass(frozen=True)
class VehicleParameters:
    """One vehicle: body, axles (index 0 = front), suspension, wheels, optional tyres.

    Per-axle fields are tuples of length n_axles. Zero tyre stiffness means rigid wheel-road contact
    (with the linear contact law). contact = "unilateral": a wheel that would pull lifts off;
    contact_law = "hertz": the wheel rests on a Hertz spring F = C_H delta^(3/2) (hertz_constant,
    N/m^1.5) instead of the linear tyre (tyre_damping still acts while in contact).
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
    road_rate_source: str = "backward"
    contact: str = "unilateral"
    contact_law: str = "linear"
    hertz_constant: tuple[float, ...] | None = None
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
        if self.contact not in CONTACTS:
            raise ValueError(f"contact must be one of {CONTACTS}, got {self.contact!r}")
        if self.contact_law not in CONTACT_LAWS:
            raise ValueError(f"contact_law must be one of {CONTACT_LAWS}, got {self.contact_law!r}")
        if self.contact_law == "hertz" and self.contact != "unilateral":
            raise ValueError("contact_law = 'hertz' is unilateral by nature: needs contact = 'unilateral'")
        if self.contact_law == "hertz" and self.model == "moving_vehicle":
            hertz = self.axle_values("hertz_constant")
            if min(hertz) <= 0.0:
                raise ValueError(f"contact_law = 'hertz' needs hertz_constant > 0 on every axle, got {hertz}")
        if self.body_mass <= 0.0:
            raise ValueError("body_mass must be > 0")
        if any(b > a for a, b in zip(self.axle_offset, self.axle_offset[1:])):
            raise ValueError(
                f"axle_offset must not increase from front (axle 0) to rear, got {self.axle_offset}"
            )
        if self.model == "moving_vehicle" and n > 1 and self.body_pitch_inertia <= 0.0:
            raise ValueError("body_pitch_inertia must be > 0 for a moving vehicle with more than one axle")
        if self.model == "moving_mass" and self.gravity <= 0.0:
            raise ValueError("the moving-mass model needs gravity > 0 (axle masses are static loads / g)")
        tyres = zip(self.axle_values("tyre_stiffness"), self.axle_values("tyre_damping"))
        for i, (kt, ct) in enumerate(tyres):
            if kt == 0.0 and ct > 0.0 and self.contact_law == "linear":
                raise ValueError(
                    f"axle {i}: tyre_damping > 0 needs tyre_stiffness > 0 (0 means rigid contact)"
                )

    def axle_values(self, name: str) -> tuple[float, ...]:
        """A per-axle field as validated: n_axles floats (an optional one given as None is zeros)."""
        values = getattr(self, name)
        if values is None:  # only before __post_init__ has replaced it
            raise ValueError(f"{name} is not set")
        return values

    @property
    def has_pitch(self) -> bool:
        """The body has a pitch DOF (more than one axle)."""
        return self.n_axles > 1

    @property
    def rigid_contact(self) -> tuple[bool, ...]:
        """Per axle: wheel in rigid contact with the road (linear law without a tyre spring)."""
        if self.contact_law == "hertz":
            return (False,) * self.n_axles
        return tuple(kt == 0.0 for kt in self.axle_values("tyre_stiffness"))

    @property
    def unilateral(self) -> bool:
        """Contact forces cannot pull: a wheel lifts off instead."""
        return self.contact == "unilateral"


def _par(default, unit: str = "", description: str = ""):
    return field(default=default, metadata={"unit": unit, "description": description})


def _axles(value: float) -> tuple[float, ...]:
    return (value,) * MAX_AXLES


@dataclass(frozen=True)
class VehicleFmuParameters:
    """Every parameter of the vehicle FMU with its default (the FMU's start values: the one place
    they are stated); tuple fields are the FMU arrays `name[i]`, of which the first n_axles count."""

    model: str = _par("moving_vehicle", "", '"moving_vehicle", "moving_mass" or "moving_force"')
    n_axles: int = _par(2, "", f"axles used, 1…{MAX_AXLES}")
    body_mass: float = _par(1.0e4, "kg", "body mass m_c")
    body_pitch_inertia: float = _par(1.0e5, "kg.m2", "body pitch inertia J_c (unused for one axle)")
    axle_offset: tuple[float, ...] = _par(
        tuple(2.0 - 4.0 * i for i in range(MAX_AXLES)), "m", "x_i - x_c, positive ahead; axle 0 in front"
    )
    suspension_stiffness: tuple[float, ...] = _par(_axles(5.0e5), "N/m", "suspension stiffness k_i")
    suspension_damping: tuple[float, ...] = _par(_axles(1.0e4), "N.s/m", "suspension damping c_i")
    wheel_mass: tuple[float, ...] = _par(_axles(0.0), "kg", "wheel mass m_w,i")
    tyre_stiffness: tuple[float, ...] = _par(_axles(0.0), "N/m", "tyre stiffness (0: rigid contact)")
    tyre_damping: tuple[float, ...] = _par(_axles(0.0), "N.s/m", "tyre damping (with a tyre spring)")
    hertz_constant: tuple[float, ...] = _par(_axles(0.0), "N/m1.5", 'C_H of contact_law = "hertz"')
    start_position: float = _par(0.0, "m", "x_c at the start time")
    speed: float = _par(20.0, "m/s", "forward speed at the start time")
    acceleration: float = _par(0.0, "m/s2", "constant acceleration (negative: braking to a stop)")
    gravity: float = _par(9.81, "m/s2", "gravitational acceleration")
    road_rate_source: str = _par("backward", "", '"backward", "newmark" or "input"')
    contact: str = _par("unilateral", "", '"unilateral" (lift-off) or "bilateral"')
    contact_law: str = _par("linear", "", '"linear" or "hertz"')

    def vehicle(self) -> VehicleParameters:
        """The vehicle the first n_axles entries describe (ValueError naming what is wrong)."""
        n = self.n_axles
        if not 1 <= n <= MAX_AXLES:
            raise ValueError(f"n_axles must be 1..{MAX_AXLES}, got {n}")
        return VehicleParameters(
            **{name: getattr(self, name) for name in VEHICLE_FIELDS},
            **{name: getattr(self, name)[:n] for name in AXLE_FIELDS},
        )

    def motion(self, start_time: float) -> PathMotion:
        """The body centroid's travel from `start_time`."""
        return PathMotion(self.start_position, self.speed, self.acceleration, start_time)


VEHICLE_FMU_DEFAULTS = VehicleFmuParameters()
