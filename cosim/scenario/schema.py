"""Typed, frozen model of a scenario document (docs/scenario-format.md), `schema_version = 1`.

Everything that can be checked without opening an FMU is checked here: types, ranges, unknown
keys, the time grid, and that every vehicle reaches (and, if asked, leaves) the bridge. Checks
that need an FMU's model description (ports, units, contact count) are in `cosim.scenario.ports`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Annotated, Any, ClassVar, Final, Literal, get_args

from pydantic import (
    BeforeValidator,
    Discriminator,
    Field,
    PrivateAttr,
    Tag,
    field_validator,
    model_validator,
)
from vbi_fmus.bridge.vbi_bridge.parameters import (  # capacities of our FMUs: their cores say
    MAX_CONTACTS,
    MAX_ENVELOPE,
    MAX_SENSORS,
    MAX_SPANS,
    MAX_SUPPORTS,
)
from vbi_fmus.vehicle.vbi_vehicle import AXLE_FIELDS, MAX_AXLES

from cosim.documents import SCHEMA_VERSION, Strict
from cosim.scenario.kinematics import AxleKinematics, constant_acceleration, profile_kinematics

BUILTIN_BRIDGE: Final = "builtin:bridge"
BUILTIN_MODAL_BRIDGE: Final = "builtin:modal_bridge"
BUILTIN_VEHICLE: Final = "builtin:vehicle"
STEP_TOLERANCE = 1e-9  # relative slack when checking that a duration is a whole number of steps
# Sizes beyond which a run cannot finish or the machine cannot hold it (docs/scenario-format.md,
# "Limits"). 10⁸ steps take a day or more at the master's 0.1–1 ms per step. 2·10⁵ elements are
# 4·10⁵ DOFs, banded matrices of 22 MB each; finer meshes are refused before any allocation (the
# mesh guard refuses meshes unsound for dt long before that).
MAX_STEPS = 10**8
MAX_ELEMENTS = 200_000

Identifier = Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")]
PositiveFloat = Annotated[float, Field(gt=0.0)]
NonNegativeFloat = Annotated[float, Field(ge=0.0)]


def _listify(value: Any) -> Any:
    return [value] if isinstance(value, (int, float)) and not isinstance(value, bool) else value


# one number for all spans/axles, or a list with one entry each (a 1-entry list also broadcasts)
PositiveValues = Annotated[list[PositiveFloat], BeforeValidator(_listify), Field(min_length=1)]
NonNegativeValues = Annotated[list[NonNegativeFloat], BeforeValidator(_listify), Field(min_length=1)]


# ---------------------------------------------------------------------------------------------
# ports


def _port_from_toml(value: Any) -> Any:
    """A role is a variable name, a table, or `false` (role not used)."""
    if isinstance(value, str):
        return {"variable": value}
    if value is False:
        return {"disabled": True}
    return value


class Port(Strict):
    """One role mapped to an FMU variable: `convention = scale · fmu + offset`."""

    variable: Annotated[str, Field(min_length=1)] | None = None
    scale: float | None = None
    offset: float = 0.0
    unit: str | None = None
    disabled: bool = False

    @field_validator("scale")
    @classmethod
    def _nonzero(cls, v: float | None) -> float | None:
        if v is not None and v == 0.0:
            raise ValueError("expected a non-zero number")
        return v

    @model_validator(mode="after")
    def _named(self) -> Port:
        if self.variable is None and not self.disabled:
            raise ValueError("variable: required (the FMU variable this role maps to), or give false")
        return self


PortSpec = Annotated[Port, BeforeValidator(_port_from_toml)]


class VehiclePorts(Strict):
    position: PortSpec | None = None
    force: PortSpec | None = None
    road_displacement: PortSpec | None = None
    road_rate: PortSpec | None = None
    wheel_displacement: PortSpec | None = None
    body_z: PortSpec | None = None
    body_zdot: PortSpec | None = None
    body_zddot: PortSpec | None = None
    body_pitch: PortSpec | None = None
    body_pitch_rate: PortSpec | None = None
    body_pitch_acc: PortSpec | None = None


class BridgePorts(Strict):
    position: PortSpec | None = None
    force: PortSpec | None = None
    surface_displacement: PortSpec | None = None
    surface_rate: PortSpec | None = None
    midspan_displacement: PortSpec | None = None
    midspan_velocity: PortSpec | None = None
    midspan_acceleration: PortSpec | None = None
    midspan_moment: PortSpec | None = None


# ---------------------------------------------------------------------------------------------
# simulation


class Simulation(Strict):
    dt: PositiveFloat
    start_time: float = 0.0
    end_time: float | None = None
    end: Literal["last_axle_off_bridge"] | None = None
    free_vibration: NonNegativeFloat = 0.0

    @model_validator(mode="after")
    def _one_end(self) -> Simulation:
        if (self.end_time is None) == (self.end is None):
            raise ValueError("give exactly one of 'end_time' and 'end = \"last_axle_off_bridge\"'")
        if self.end_time is not None:
            if self.end_time <= self.start_time:
                raise ValueError(
                    f"end_time: expected a time > start_time = {self.start_time}, got {self.end_time}"
                )
            n = (self.end_time - self.start_time) / self.dt
            check_steps(n, "end_time")
            if abs(n - round(n)) > STEP_TOLERANCE * max(n, 1.0):
                raise ValueError(
                    f"end_time: end_time − start_time = {self.end_time - self.start_time} "
                    f"is not a whole number of steps dt = {self.dt}"
                )
            if "free_vibration" in self.model_fields_set:
                raise ValueError('free_vibration: only used with end = "last_axle_off_bridge"')
        return self


def check_steps(n: float, key: str) -> None:
    """Refuse a time grid of more than MAX_STEPS steps (or one that overflows)."""
    if not math.isfinite(n) or n > MAX_STEPS:
        shown = f"{n:.3g}" if math.isfinite(n) else "infinitely many"
        raise ValueError(
            f"{key}: the run would take {shown} steps of dt; at most {MAX_STEPS:.0e} are "
            f"allowed (a larger dt or a shorter run)"
        )


# ---------------------------------------------------------------------------------------------
# bridge and track


def broadcast(
    values: Sequence[float], n: int, key: str, per: str = "span", counted_by: str = "span_length"
) -> list[float]:
    """One entry each for `n` spans or axles, or a single one for all (the scenario's per-span and
    per-axle values); ValueError naming `key` for any other length."""
    if len(values) == 1:
        return [float(values[0])] * n
    if len(values) != n:
        counted = f"{n}, as {counted_by}" if counted_by else f"{n}"
        raise ValueError(
            f"{key}: expected one entry per {per} ({counted}) or a single one, got {len(values)}"
        )
    return [float(v) for v in values]


class BuiltinBridgeParameters(Strict):
    """Parameters of our bridge FMU that a scenario may set (interface.md)."""

    span_length: Annotated[list[PositiveFloat], Field(min_length=1, max_length=MAX_SPANS)]
    EI: PositiveValues
    mass_per_length: PositiveValues
    # defaults stated here (and always passed) so a scenario never depends on the FMU's start values
    n_elements: Annotated[int, Field(ge=2, le=MAX_ELEMENTS)] = 20
    mesh_file: str | None = None
    damping_ratio: Annotated[list[NonNegativeFloat], Field(min_length=2, max_length=2)] = [0.0, 0.0]
    damping_mode: Annotated[list[Annotated[int, Field(ge=1)]], Field(min_length=2, max_length=2)] = [1, 2]
    initial_state: Literal["rest", "static"] = "rest"
    time_integration: Literal["average_acceleration", "generalized_alpha"] = "average_acceleration"
    rho_infinity: Annotated[float, Field(ge=0.0, le=1.0)] = 0.8

    @model_validator(mode="after")
    def _spans(self) -> BuiltinBridgeParameters:
        n = len(self.span_length)
        broadcast(self.EI, n, "EI")
        broadcast(self.mass_per_length, n, "mass_per_length")
        if self.mesh_file is None and (self.n_elements < 2 * n or self.n_elements % 2):
            raise ValueError(
                f"n_elements: expected an even number, at least 2 per span ({2 * n}), so that "
                f"every mid-span is a node; got {self.n_elements}"
            )
        return self

    @property
    def n_spans(self) -> int:
        return len(self.span_length)

    @property
    def length(self) -> float:
        return float(sum(self.span_length))

    def fmu_parameters(self) -> dict[str, Any]:
        """Scalar FMU parameters by name, arrays expanded to `name[i]`."""
        n = self.n_spans
        out: dict[str, Any] = {"n_spans": n}
        for key, values in (
            ("span_length", self.span_length),
            ("EI", broadcast(self.EI, n, "EI")),
            ("mass_per_length", broadcast(self.mass_per_length, n, "mass_per_length")),
        ):
            out.update({f"{key}[{s}]": float(v) for s, v in enumerate(values)})
        out["n_elements"] = self.n_elements
        if self.mesh_file is not None:
            out["mesh_file"] = self.mesh_file
        for key in ("damping_ratio", "damping_mode"):
            out.update({f"{key}[{j}]": v for j, v in enumerate(getattr(self, key))})
        out["initial_state"] = self.initial_state
        if {"time_integration", "rho_infinity"} & self.model_fields_set:  # the FMU's defaults otherwise
            out["time_integration"] = self.time_integration
            out["rho_infinity"] = self.rho_infinity
        return out


def _check_free_parameters(value: Any) -> Any:
    if not isinstance(value, dict):
        return value
    for key, v in value.items():
        items = v if isinstance(v, list) else [v]
        if not items or not all(isinstance(x, (bool, int, float, str)) for x in items):
            raise ValueError(
                f"{key}: expected a number, string, boolean or a non-empty array of them, got {_short(v)}"
            )
        if any(isinstance(x, float) and not math.isfinite(x) for x in items):
            raise ValueError(f"{key}: expected a finite number, got {_short(v)}")
    return value


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


FreeParameters = Annotated[dict[str, Any], BeforeValidator(_check_free_parameters)]


def _fmu_tag(value: Any, builtin: str, others: dict[str, str] | None = None) -> str:
    """The member of a tagged union a table (or model) is, by its `fmu`: "builtin" for `builtin`
    (also when `fmu` is absent), `others[fmu]` for another builtin FMU, else "file"."""
    fmu = value.get("fmu", builtin) if isinstance(value, dict) else getattr(value, "fmu", builtin)
    for name, tag in (others or {}).items():  # by ==, not a lookup: `fmu` may be any (unhashable) value
        if fmu == name:
            return tag
    return "builtin" if fmu == builtin else "file"


def _fmu_tagger(builtin: str, others: dict[str, str]) -> Callable[[Any], str]:
    """`_fmu_tag` for one union, as a named function (pydantic's Discriminator wants a __name__)."""

    def fmu_tag(value: Any) -> str:
        return _fmu_tag(value, builtin, others)

    return fmu_tag


SENSOR_QUANTITIES = ("displacement", "velocity", "acceleration", "moment", "shear")


class BridgeSupport(Strict):
    """One `[[bridge.support]]`: a support anywhere on the deck (docs/bridge-models.md)."""

    x: float
    kind: Literal["free", "pinned", "fixed", "elastic"] = "pinned"
    kv: NonNegativeFloat | None = None  # N/m
    kr: NonNegativeFloat | None = None  # N m/rad

    @model_validator(mode="after")
    def _springs(self) -> BridgeSupport:
        if self.kind == "elastic":
            if not (self.kv or self.kr):
                raise ValueError("kv: an elastic support needs kv > 0 or kr > 0 (else use kind = 'free')")
        elif self.kv is not None or self.kr is not None:
            raise ValueError(f"kv: only used by kind = 'elastic', not {self.kind!r}")
        return self


class BridgeSection(Strict):
    """`[bridge.section]`: EI(x), m(x) from a CSV `x,EI,mass_per_length`."""

    file: Annotated[str, Field(min_length=1)]


class BridgeSensor(Strict):
    """One `[[bridge.sensor]]`: a named point whose displacement, velocity, acceleration, moment
    and shear are recorded. For a third-party bridge, each quantity names the FMU variable."""

    name: Identifier
    x: float | None = None
    displacement: str | None = None
    velocity: str | None = None
    acceleration: str | None = None
    moment: str | None = None
    shear: str | None = None

    def variables(self) -> dict[str, str]:
        """The FMU variables a third-party bridge provides, by quantity."""
        return {q: getattr(self, q) for q in SENSOR_QUANTITIES if getattr(self, q) is not None}


def _check_sensor_names(sensors: list[BridgeSensor]) -> None:
    names = [s.name for s in sensors]
    for k, name in enumerate(names):
        if name in names[:k]:
            raise ValueError(f"sensor[{k}].name: {name!r} is used by another sensor")


class BuiltinBridgeResponse(Strict):
    """Supports, section, sensors, reactions and envelope of our bridge (additive to parameters)."""

    supports: Annotated[list[BridgeSupport], Field(alias="support", max_length=MAX_SUPPORTS)] = []
    section: BridgeSection | None = None
    sensors: Annotated[list[BridgeSensor], Field(alias="sensor", max_length=MAX_SENSORS)] = []
    reactions: bool = False
    envelope: Annotated[int, Field(ge=0, le=MAX_ENVELOPE)] = 0

    def check_response(self, length: float) -> None:
        _check_response(self, length)

    def response_parameters(self) -> dict[str, Any]:
        """FMU parameters of the supports, section, sensors, reactions and envelope (none if unused)."""
        return _response_parameters(self)


def _check_response(self: Any, length: float) -> None:
    """Supports, sensors and envelope of our bridges (FE or modal) against the deck length."""
    for k, sup in enumerate(self.supports):
        if not -1e-9 * length <= sup.x <= length * (1 + 1e-9):
            raise ValueError(f"support[{k}].x: {sup.x} m is off the deck 0 … {length} m")
    xs = sorted(sup.x for sup in self.supports)
    if any(b - a <= 1e-9 * length for a, b in zip(xs, xs[1:])):
        raise ValueError(f"support: two supports at the same x ({xs})")
    _check_sensor_names(self.sensors)
    for k, sensor in enumerate(self.sensors):
        if sensor.x is None:
            raise ValueError(f"sensor[{k}].x: required (the sensor's position on the deck, m)")
        if sensor.variables():
            raise ValueError(
                f"sensor[{k}].{next(iter(sensor.variables()))}: FMU variables are only named "
                f"for a third-party bridge; ours computes every quantity"
            )
        if not 0.0 <= sensor.x <= length:
            raise ValueError(f"sensor[{k}].x: {sensor.x} m is off the deck 0 … {length} m")
    if self.envelope == 1:
        raise ValueError("envelope: expected 0 (none) or 2 … 101 points")


def _response_parameters(self: Any) -> dict[str, Any]:
    """FMU parameters of the supports, section, sensors, reactions and envelope (none if unused)."""
    out: dict[str, Any] = {}
    if self.supports:
        out["n_supports"] = len(self.supports)
        for j, sup in enumerate(self.supports):
            out.update(
                {
                    f"support_x[{j}]": float(sup.x),
                    f"support_kind[{j}]": sup.kind,
                    f"support_kv[{j}]": float(sup.kv or 0.0),
                    f"support_kr[{j}]": float(sup.kr or 0.0),
                }
            )
    if self.section is not None:
        out["section_file"] = self.section.file
    if self.sensors:
        out["n_sensors"] = len(self.sensors)
        for k, sensor in enumerate(self.sensors):
            assert sensor.x is not None  # _check_response requires it of our bridges
            out[f"sensor_x[{k}]"] = float(sensor.x)
    if self.reactions:
        out["support_reactions"] = 1
    if self.envelope:
        out["n_envelope"] = self.envelope
    return out


class BuiltinBridge(BuiltinBridgeResponse):
    fmu: Literal["builtin:bridge"] = BUILTIN_BRIDGE
    length: PositiveFloat | None = None
    parameters: BuiltinBridgeParameters
    ports: BridgePorts = BridgePorts()

    @model_validator(mode="after")
    def _length(self) -> BuiltinBridge:
        if self.length is not None and not math.isclose(self.length, self.parameters.length, rel_tol=1e-12):
            raise ValueError(
                f"length: {self.length} m differs from sum(parameters.span_length) = "
                f"{self.parameters.length} m; omit it for the builtin bridge"
            )
        self.check_response(self.parameters.length)
        return self

    builtin_kind: ClassVar[str | None] = "bridge"  # the FMU of cosim.build

    # read-only accessors of this table (`duplicates` pairs their shape with cosim/fmu.py's
    # FmuInstance properties: a shape only, the two share no logic to put in one place)
    @property
    def n_reactions(self) -> int:
        """Supports whose reaction is reported: the listed ones, else one per span end."""
        return len(self.supports) if self.supports else self.parameters.n_spans + 1

    @property
    def total_length(self) -> float:
        return self.parameters.length

    @property
    def n_spans(self) -> int:
        return self.parameters.n_spans

    @property
    def builtin(self) -> bool:
        return True


class FileBridge(Strict):
    fmu: Annotated[str, Field(min_length=1)]
    builtin_kind: ClassVar[str | None] = None
    length: PositiveFloat = Field(description="total bridge length; required for a third-party bridge")
    # mid-span roles are read for this many spans (default: every index the FMU offers)
    spans: Annotated[int, Field(ge=1, le=MAX_SPANS)] | None = None
    parameters: FreeParameters = {}
    ports: BridgePorts = BridgePorts()
    # outputs anywhere that a third-party bridge provides, mapped by FMU variable name
    sensors: Annotated[list[BridgeSensor], Field(alias="sensor", max_length=MAX_SENSORS)] = []
    reactions: list[Annotated[str, Field(min_length=1)]] = []

    @model_validator(mode="after")
    def _sensors(self) -> FileBridge:
        _check_sensor_names(self.sensors)
        for k, sensor in enumerate(self.sensors):
            if not sensor.variables():
                raise ValueError(
                    f"sensor[{k}]: name the FMU variable of at least one of {', '.join(SENSOR_QUANTITIES)}"
                )
        return self

    @property
    def total_length(self) -> float:
        return self.length

    @property
    def builtin(self) -> bool:
        return False


class ModalBridgeParameters(Strict):
    """Parameters of our modal bridge FMU that a scenario may set (docs/bridge-models.md)."""

    modes_file: Annotated[str, Field(min_length=1)]
    n_modes: Annotated[int, Field(ge=0)] = 0
    damping_ratio: NonNegativeFloat | None = None
    static_correction: bool = False
    initial_state: Literal["rest", "static"] = "rest"

    def fmu_parameters(self) -> dict[str, Any]:
        return {
            "modes_file": self.modes_file,
            "n_modes": self.n_modes,
            "damping_ratio": -1.0 if self.damping_ratio is None else self.damping_ratio,
            "static_correction": int(self.static_correction),
            "initial_state": self.initial_state,
        }


class BuiltinModalBridge(Strict):
    """`fmu = "builtin:modal_bridge"`: our modal bridge FMU, from a modes file of any FE program."""

    fmu: Literal["builtin:modal_bridge"] = BUILTIN_MODAL_BRIDGE
    length: PositiveFloat | None = None
    parameters: ModalBridgeParameters
    ports: BridgePorts = BridgePorts()
    sensors: Annotated[list[BridgeSensor], Field(alias="sensor", max_length=MAX_SENSORS)] = []
    envelope: Annotated[int, Field(ge=0, le=MAX_ENVELOPE)] = 0
    _deck: tuple[float, int] = PrivateAttr(default=(0.0, 0))  # (length, spans) from the modes file

    @model_validator(mode="after")
    def _modes(self) -> BuiltinModalBridge:
        from vbi_fmus.modal_bridge.vbi_modal_bridge.modes import read_modes

        try:
            modes = read_modes(self.parameters.modes_file)
        except ValueError as err:
            raise ValueError(f"parameters.{err}") from None
        if self.parameters.n_modes > modes.n_modes:
            raise ValueError(
                f"parameters.n_modes: the modes file holds {modes.n_modes} modes, asked for "
                f"{self.parameters.n_modes}"
            )
        if self.parameters.static_correction and modes.flexibility is None:
            raise ValueError("parameters.static_correction: the modes file has no flexibility matrix")
        spans = 1 if modes.span_length is None else len(modes.span_length)
        if spans > MAX_SPANS:
            raise ValueError(f"parameters.modes_file: {spans} spans, at most {MAX_SPANS}")
        if self.length is not None and not math.isclose(self.length, modes.length, rel_tol=1e-9):
            raise ValueError(
                f"length: {self.length} m differs from the modes file's last x = {modes.length} m"
            )
        self._deck = (modes.length, spans)
        _check_response(self, modes.length)  # sensors and envelope
        return self

    supports: ClassVar[list] = []
    section: ClassVar[None] = None
    reactions: ClassVar[bool] = False
    n_reactions: ClassVar[int] = 0
    builtin_kind: ClassVar[str | None] = "modal_bridge"

    def response_parameters(self) -> dict[str, Any]:
        return _response_parameters(self)

    @property
    def total_length(self) -> float:
        return self._deck[0]

    @property
    def n_spans(self) -> int:
        return self._deck[1]

    @property
    def builtin(self) -> bool:
        return True


Bridge = Annotated[
    Annotated[BuiltinBridge, Tag("builtin")]
    | Annotated[FileBridge, Tag("file")]
    | Annotated[BuiltinModalBridge, Tag("modal")],
    Discriminator(_fmu_tagger(BUILTIN_BRIDGE, {BUILTIN_MODAL_BRIDGE: "modal"})),
]


class Irregularity(Strict):
    kind: Literal["none", "harmonic", "table", "iso8608"] = "none"
    amplitude: NonNegativeFloat | None = None
    wavelength: PositiveFloat | None = None
    file: str | None = None
    road_class: Literal["A", "B", "C", "D", "E", "F", "G", "H"] | None = None
    seed: Annotated[int, Field(ge=0)] | None = None
    wavelength_min: PositiveFloat | None = None
    wavelength_max: PositiveFloat | None = None

    KEYS: ClassVar[dict] = {
        "none": ((), ()),
        "harmonic": (("amplitude", "wavelength"), ()),
        "table": (("file",), ()),
        "iso8608": (("road_class",), ("seed", "wavelength_min", "wavelength_max")),
    }

    @model_validator(mode="after")
    def _keys_of_kind(self) -> Irregularity:
        _check_kind_keys(self, self.KEYS)
        if (
            self.wavelength_min is not None
            and self.wavelength_max is not None
            and self.wavelength_min >= self.wavelength_max
        ):
            raise ValueError("wavelength_min: expected a value below wavelength_max")
        return self

    def fmu_parameters(self) -> dict[str, Any]:
        out: dict[str, Any] = {"irregularity": self.kind}
        names = {
            "amplitude": "irregularity_amplitude",
            "wavelength": "irregularity_wavelength",
            "file": "irregularity_file",
            "road_class": "iso8608_class",
            "seed": "iso8608_seed",
            "wavelength_min": "iso8608_wavelength_min",
            "wavelength_max": "iso8608_wavelength_max",
        }
        for key, name in names.items():
            value = getattr(self, key)
            if value is not None:
                out[name] = value
        if self.kind == "iso8608":  # the documented defaults, passed explicitly
            out.setdefault("iso8608_seed", 0)
            out.setdefault("iso8608_wavelength_min", 0.5)
            out.setdefault("iso8608_wavelength_max", 50.0)
        return out


class Ballast(Strict):
    kind: Literal["rigid", "constant", "table"] = "rigid"
    stiffness: PositiveFloat | None = None
    file: str | None = None

    KEYS: ClassVar[dict] = {"rigid": ((), ()), "constant": (("stiffness",), ()), "table": (("file",), ())}

    @model_validator(mode="after")
    def _keys_of_kind(self) -> Ballast:
        _check_kind_keys(self, self.KEYS)
        return self

    def fmu_parameters(self) -> dict[str, Any]:
        out: dict[str, Any] = {"ballast": self.kind}
        if self.stiffness is not None:
            out["ballast_stiffness"] = self.stiffness
        if self.file is not None:
            out["ballast_file"] = self.file
        return out


def _check_kind_keys(model: Irregularity | Ballast, table: dict) -> None:
    required, optional = table[model.kind]
    for key in required:
        if getattr(model, key) is None:
            raise ValueError(f"{key}: required for kind = {model.kind!r}")
    allowed = {"kind", *required, *optional}
    for key in model.model_fields_set - allowed:
        raise ValueError(
            f"{key}: not used by kind = {model.kind!r} (keys of this kind: {', '.join(sorted(allowed))})"
        )


class Track(Strict):
    approach_length: NonNegativeFloat = 50.0
    exit_length: NonNegativeFloat = 50.0
    irregularity: Irregularity = Irregularity()
    ballast: Ballast = Ballast()

    def fmu_parameters(self) -> dict[str, Any]:
        out: dict[str, Any] = {"approach_length": self.approach_length, "exit_length": self.exit_length}
        out.update(self.irregularity.fmu_parameters())
        out.update(self.ballast.fmu_parameters())
        return out


# ---------------------------------------------------------------------------------------------
# vehicles

PER_AXLE = tuple(name for name in AXLE_FIELDS if name != "axle_offset")  # the vehicle core's


class BuiltinVehicleParameters(Strict):
    """Parameters of our vehicle FMU that a scenario may set (interface.md); kinematics excluded."""

    model: Literal["moving_vehicle", "moving_mass", "moving_force"] = "moving_vehicle"
    body_mass: PositiveFloat
    body_pitch_inertia: PositiveFloat | None = None
    suspension_stiffness: PositiveValues | None = None
    # defaults stated here (and always passed) so a scenario never depends on the FMU's start values
    suspension_damping: NonNegativeValues = [0.0]
    wheel_mass: NonNegativeValues = [0.0]
    tyre_stiffness: NonNegativeValues = [0.0]
    tyre_damping: NonNegativeValues = [0.0]
    gravity: PositiveFloat = 9.81
    road_rate_source: Literal["backward", "newmark", "input"] = "backward"
    # None: unilateral where every wheel rests on a tyre or a Hertz spring, else bilateral. Rigid
    # contact of a mass that may leave a FE beam chatters (measured: Example 1's moving mass bounced
    # 97 times at dt = 5e-5; the train's 1500 kg wheels on ballast did not converge at t = 0.038 s)
    contact: Literal["unilateral", "bilateral"] | None = None
    contact_law: Literal["linear", "hertz"] = "linear"
    hertz_constant: PositiveValues | None = None

    def check_axles(self, n_axles: int) -> None:
        for key in PER_AXLE:
            value = getattr(self, key)
            if value is not None:
                broadcast(value, n_axles, f"parameters.{key}", "axle", "axle_offsets")
        if self.suspension_stiffness is None and (self.model == "moving_vehicle" or n_axles > 2):
            raise ValueError(
                f"parameters.suspension_stiffness: required for model = {self.model!r} with {n_axles} axle(s)"
            )
        if self.contact_law == "hertz" and (self.hertz_constant is None or self.contact_mode != "unilateral"):
            raise ValueError(
                "parameters.contact_law = 'hertz': needs parameters.hertz_constant (N/m^1.5) "
                "and contact = 'unilateral'"
            )
        if self.model == "moving_vehicle" and n_axles >= 2 and self.body_pitch_inertia is None:
            raise ValueError(
                "parameters.body_pitch_inertia: required for model = 'moving_vehicle' with two or more axles"
            )

    def fmu_parameters(self, n_axles: int) -> dict[str, Any]:
        out: dict[str, Any] = {
            "model": self.model,
            "body_mass": self.body_mass,
            "gravity": self.gravity,
            "road_rate_source": self.road_rate_source,
            "contact": self.contact_mode,
            "contact_law": self.contact_law,
        }
        for key in ("body_pitch_inertia",):
            value = getattr(self, key)
            if value is not None:
                out[key] = value
        for key in PER_AXLE:
            values = self.per_axle(key, n_axles)
            if values is not None:
                out.update({f"{key}[{i}]": v for i, v in enumerate(values)})
        return out

    @property
    def contact_mode(self) -> str:
        """`contact` with its model-dependent default filled in."""
        if self.contact is not None:
            return self.contact
        tyred = self.contact_law == "hertz" or min(self.tyre_stiffness) > 0.0
        return "unilateral" if self.model == "moving_vehicle" and tyred else "bilateral"

    def per_axle(self, key: str, n_axles: int) -> list[float] | None:
        """A per-axle parameter for each of `n_axles` axles (a single entry applies to all)."""
        value = getattr(self, key)
        return (
            None if value is None else broadcast(value, n_axles, f"parameters.{key}", "axle", "axle_offsets")
        )


class VehicleBase(Strict):
    name: Identifier
    front_axle_start: float
    speed: NonNegativeFloat
    acceleration: float = 0.0
    axle_offsets: Annotated[list[float], Field(min_length=1, max_length=MAX_CONTACTS)]
    ports: VehiclePorts = VehiclePorts()
    # "reverse": the vehicle travels from the right end of the bridge to the left; its own path
    # coordinate (front_axle_start, wheel positions) runs from the right end, bridge x = L − x
    direction: Literal["forward", "reverse"] = "forward"

    @field_validator("axle_offsets")
    @classmethod
    def _decreasing(cls, v: list[float]) -> list[float]:
        if any(b >= a for a, b in zip(v, v[1:])):
            raise ValueError(f"expected strictly decreasing offsets (front axle first), got {v}")
        return v

    @model_validator(mode="after")
    def _moves(self):
        if self.speed == 0.0 and self.acceleration <= 0.0:
            raise ValueError("speed: the vehicle never moves (speed = 0 and acceleration <= 0)")
        return self

    @property
    def n_axles(self) -> int:
        return len(self.axle_offsets)

    @property
    def centroid_start(self) -> float:
        return self.front_axle_start - self.axle_offsets[0]

    def kinematics(self, start_time: float) -> AxleKinematics:
        """Axle positions as the vehicle FMU computes them (for vehicles from a file: the contact
        positions the scenario feeds the bridge)."""
        return constant_acceleration(
            self.centroid_start, self.axle_offsets, self.speed, self.acceleration, start_time
        )


class BuiltinVehicle(VehicleBase):
    fmu: Literal["builtin:vehicle"] = BUILTIN_VEHICLE
    axle_offsets: Annotated[list[float], Field(min_length=1, max_length=MAX_AXLES)]
    parameters: BuiltinVehicleParameters
    builtin_kind: ClassVar[str | None] = "vehicle"

    @model_validator(mode="after")
    def _axles(self) -> BuiltinVehicle:
        self.parameters.check_axles(self.n_axles)
        return self

    @property
    def builtin(self) -> bool:
        return True

    def fmu_parameters(self) -> dict[str, Any]:
        out = {
            "n_axles": self.n_axles,
            "start_position": self.centroid_start,
            "speed": self.speed,
            "acceleration": self.acceleration,
        }
        out.update({f"axle_offset[{i}]": float(a) for i, a in enumerate(self.axle_offsets)})
        out.update(self.parameters.fmu_parameters(self.n_axles))
        return out


class FileVehicle(VehicleBase):
    fmu: Annotated[str, Field(min_length=1)]
    builtin_kind: ClassVar[str | None] = None
    parameters: FreeParameters = {}
    # static axle loads (N) for the start-up check; without them the FMU is asked (flat ground)
    static_axle_loads: PositiveValues | None = None

    @model_validator(mode="after")
    def _loads(self) -> FileVehicle:
        self.axle_loads()
        return self

    def axle_loads(self) -> list[float] | None:
        """The given static axle loads, one per axle (N), or None."""
        loads = self.static_axle_loads
        return None if loads is None else broadcast(loads, self.n_axles, "static_axle_loads", "axle", "")

    @property
    def builtin(self) -> bool:
        return False


# multibody vehicles and trains from a description (fmus/multibody_vehicle; docs/design-checks.md)
BUILTIN_MULTIBODY: Final = "builtin:multibody_vehicle"
MultibodyLibrary = Literal[
    "paper_vehicle", "coach", "train", "articulated_train", "tractor_semitrailer", "hslm"
]
MULTIBODY_LIBRARY = get_args(MultibodyLibrary)


class MultibodyDescription(Strict):
    """Where a multibody vehicle comes from: a library entry with options, a JSON/TOML file, or the
    bodies / stages / axles / joints written out (keys of `vbi_multibody.VehicleDescription`)."""

    library: MultibodyLibrary | None = None
    options: dict[str, Any] = {}
    file: str | None = None
    model: Literal["interaction", "moving_force"] | None = None
    bodies: list[dict[str, Any]] | None = None
    stages: list[dict[str, Any]] | None = None
    axles: list[dict[str, Any]] | None = None
    joints: list[dict[str, Any]] | None = None
    gravity: PositiveFloat = 9.81

    @model_validator(mode="after")
    def _one_source(self) -> MultibodyDescription:
        explicit = self.axles is not None
        if sum((self.library is not None, self.file is not None, explicit)) != 1:
            raise ValueError(
                "give exactly one of 'library' (+ options), 'file', or the tables "
                "(axles, bodies, stages, joints)"
            )
        if self.options and self.library is None:
            raise ValueError("options: only used with library")
        self.build()  # a description that does not build is a scenario error, named here
        return self

    def build(self):
        """The `VehicleDescription` (raises ValueError with a message naming the problem)."""
        from vbi_fmus.multibody_vehicle.vbi_multibody import VehicleDescription

        if self.library is not None:
            return build_library(self.library, dict(self.options), self.gravity)
        if self.file is not None:
            import json as _json
            from pathlib import Path as _Path

            import tomllib as _tomllib

            path = _Path(self.file)
            try:
                text = path.read_text(encoding="utf-8")
                data = _tomllib.loads(text) if path.suffix == ".toml" else _json.loads(text)
            except (OSError, ValueError) as exc:
                raise ValueError(f"file: cannot read the vehicle description {path}: {exc}") from None
            return VehicleDescription.from_dict(data)
        data = {
            k: getattr(self, k)
            for k in ("bodies", "stages", "axles", "joints")
            if getattr(self, k) is not None
        }
        data["gravity"] = self.gravity
        if self.model is not None:
            data["model"] = self.model
        return VehicleDescription.from_dict(data)


def build_library(name: str, options: dict[str, Any], gravity: float = 9.81):
    """A library vehicle by name; `options` are the builder's keyword arguments."""
    from vbi_fmus.multibody_vehicle.vbi_multibody.hslm import hslm_description
    from vbi_fmus.multibody_vehicle.vbi_multibody.library import LIBRARY, paper_vehicle

    try:
        if name == "hslm":
            unknown = set(options) - {"train"}
            if unknown or "train" not in options:
                raise ValueError('options: hslm takes exactly one option, train = "A1" … "A10"')
            return hslm_description(str(options["train"]), gravity)
        if name == "paper_vehicle":
            offsets = options.get("axle_offsets")
            for key in ("suspension_stiffness", "suspension_damping", "wheel_mass"):
                if isinstance(offsets, list) and isinstance(options.get(key), list):
                    options[key] = broadcast(
                        options[key], len(offsets), f"options.{key}", "axle", "axle_offsets"
                    )
            return paper_vehicle(gravity=gravity, **options)
        return LIBRARY[name](**options)
    except TypeError as exc:
        raise ValueError(f"options: {exc}") from None


SpeedSegment = Annotated[list[float], Field(min_length=2, max_length=2)]


class MultibodyVehicle(VehicleBase):
    """Our multibody vehicle FMU; its axle offsets come from the description."""

    fmu: Literal["builtin:multibody_vehicle"] = BUILTIN_MULTIBODY
    description: MultibodyDescription
    speed_profile: Annotated[list[SpeedSegment], Field(min_length=1)] | None = None
    road_rate_source: Literal["backward", "newmark", "input"] = "backward"
    # None: as the builtin vehicle, unilateral where every wheel rests on a tyre, else bilateral
    contact: Literal["unilateral", "bilateral"] | None = None

    @model_validator(mode="before")
    @classmethod
    def _offsets_from_description(cls, data: Any) -> Any:
        if (
            isinstance(data, dict)
            and "axle_offsets" not in data
            and isinstance(data.get("description"), dict)
        ):
            try:
                built = MultibodyDescription.model_validate(data["description"]).build()
            except Exception:
                return data  # the description's own error is reported by its validation
            data = dict(data, axle_offsets=list(built.axle_offsets))
        return data

    @model_validator(mode="after")
    def _consistent_offsets(self) -> MultibodyVehicle:
        if list(self.description.build().axle_offsets) != list(self.axle_offsets):
            raise ValueError("axle_offsets: given, but they differ from the description's axles; omit them")
        return self

    @property
    def builtin(self) -> bool:
        return True

    builtin_kind: ClassVar[str | None] = "multibody_vehicle"

    @property
    def parameters(self) -> MultibodyVehicle:
        return self  # the planner and the contact summary read builtin-vehicle parameter names

    @property
    def model(self) -> str:
        """As the builtin vehicle's `model`: moving force, or a suspended vehicle (interaction)."""
        return "moving_force" if self.vehicle_description().model == "moving_force" else "moving_vehicle"

    contact_law: ClassVar[str] = "linear"

    def per_axle(self, key: str, n_axles: int) -> list[float] | None:
        """Per-axle values of the description's axles (tyre_stiffness, tyre_damping, mass, ...)."""
        names = {"wheel_mass": "mass", "suspension_stiffness": "stiffness", "suspension_damping": "damping"}
        return [float(getattr(a, names.get(key, key))) for a in self.vehicle_description().axles]

    def vehicle_description(self):
        return self.description.build()

    def rigid_contact(self) -> list[bool]:
        return [a.rigid for a in self.vehicle_description().axles]

    def static_axle_loads(self):
        from vbi_fmus.multibody_vehicle.vbi_multibody import build_model

        return build_model(self.vehicle_description()).static_load

    def kinematics(self, start_time: float) -> AxleKinematics:
        """Axle positions as the multibody FMU computes them: its speed profile, or without one
        constant `acceleration` from the start (the FMU's `MultibodyFmuParameters.profile`)."""
        segments = self.speed_profile if self.speed_profile else [[0.0, self.acceleration]]
        return profile_kinematics(self.centroid_start, self.axle_offsets, self.speed, segments, start_time)

    def fmu_parameters(self) -> dict[str, Any]:
        import json as _json

        return {
            "description": self.vehicle_description().to_json(),
            "start_position": self.centroid_start,
            "speed": self.speed,
            "acceleration": self.acceleration,
            "speed_profile": _json.dumps(self.speed_profile) if self.speed_profile else "",
            "road_rate_source": self.road_rate_source,
            "contact": self.contact_mode,
        }

    @property
    def contact_mode(self) -> str:
        """`contact` with its default filled in (unilateral where every wheel has a tyre)."""
        if self.contact is not None:
            return self.contact
        return "bilateral" if any(self.rigid_contact()) else "unilateral"


# the tagged-union shape of `Bridge` again (`duplicates` pairs them): pydantic and the type checker
# need one literal alias per table, and the members differ; the tagging itself is `_fmu_tag`
Vehicle = Annotated[
    Annotated[BuiltinVehicle, Tag("builtin")]
    | Annotated[FileVehicle, Tag("file")]
    | Annotated[MultibodyVehicle, Tag("multibody")],
    Discriminator(_fmu_tagger(BUILTIN_VEHICLE, {BUILTIN_MULTIBODY: "multibody"})),
]


# ---------------------------------------------------------------------------------------------
# coupling and output


class Tolerance(Strict):
    atol: NonNegativeFloat = 0.0
    rtol: NonNegativeFloat = 0.0

    @model_validator(mode="after")
    def _some(self) -> Tolerance:
        if self.atol == 0.0 and self.rtol == 0.0:
            raise ValueError("atol: atol and rtol are both 0; no iterate could ever converge")
        return self


class Tolerances(Strict):
    """Fixed-point tolerances per coupled quantity.

    Defaults: displacements of a 20 m bridge under a 50 t vehicle are ~1e-3 m, so 1e-10 m is
    seven digits; forces are ~1e5 N, so 1e-4 N absolute plus 1e-10 relative is comparable.
    """

    displacement: Tolerance = Tolerance(atol=1e-10)
    force: Tolerance = Tolerance(atol=1e-4, rtol=1e-10)
    position: Tolerance = Tolerance(atol=1e-9)
    rate: Tolerance = Tolerance(atol=1e-8)


class Coupling(Strict):
    scheme: Literal["gauss_seidel", "jacobi"] = "gauss_seidel"
    iterative: bool = True
    order: list[Identifier] | None = None
    acceleration: Literal["constant", "aitken", "iqn_ils"] = "iqn_ils"
    relaxation: Annotated[float, Field(gt=0.0, le=1.0)] = 0.5
    iqn_reuse: Annotated[int, Field(ge=0)] = 8
    iqn_filter: PositiveFloat = 1e-8
    tolerances: Tolerances = Tolerances()
    compatibility: bool = True
    compatibility_tol: PositiveFloat = 1e-8
    min_iterations: Annotated[int, Field(ge=1)] = 1
    max_iterations: Annotated[int, Field(ge=1)] = 50
    on_nonconvergence: Literal["error", "warn"] = "error"
    extrapolation: Literal["constant", "linear"] = "linear"

    @model_validator(mode="after")
    def _iterations(self) -> Coupling:
        if self.min_iterations > self.max_iterations:
            raise ValueError(
                f"min_iterations: {self.min_iterations} exceeds max_iterations = {self.max_iterations}"
            )
        return self


VariableName = Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*\..+$")]


class Output(Strict):
    folder: str | None = None
    defaults: bool = True
    variables: list[VariableName] = []
    decimation: Annotated[int, Field(ge=1)] = 1
    plots: bool = True
    error_estimate: bool = False  # also run at dt/2, dt/4: error and observed order per summary quantity


# ---------------------------------------------------------------------------------------------
# design checks (cosim/design, docs/design-checks.md)


class Design(Strict):
    """`[design]`: the code checks evaluated after the run, and the code's damping lower bound."""

    kind: Literal["railway", "road"] = "railway"
    track: Literal["ballasted", "direct_fastened"] = "ballasted"
    comfort_level: Literal["very_good", "good", "acceptable"] = "very_good"
    deflection_ratio: PositiveFloat = 600.0
    end_rotation_limit: PositiveFloat = 6.5e-3
    # EN 1991-2 Table 6.6 lower bound by bridge type and span, replacing bridge.parameters.damping_ratio
    structural_damping: (
        Literal["steel", "composite", "prestressed_concrete", "reinforced_concrete", "filler_beam"] | None
    ) = None
    damping_modes: Annotated[list[Annotated[int, Field(ge=1)]], Field(min_length=2, max_length=2)] = [1, 3]
    # static checks under LM71 x alpha x Phi (EN 1991-2 6.3.2, 6.4.5): Phi2 for "careful", Phi3 for "standard"
    track_maintenance: Literal["careful", "standard"] = "careful"
    classification_factor: PositiveFloat = 1.0  # alpha of EN 1991-2 6.3.2(3)


# ---------------------------------------------------------------------------------------------
# scenario


class Scenario(Strict):
    schema_version: Literal[1] = SCHEMA_VERSION
    title: str = ""
    description: str = ""
    simulation: Simulation
    bridge: Bridge
    track: Track | None = None
    vehicles: Annotated[list[Vehicle], Field(alias="vehicle", min_length=1)]
    coupling: Coupling = Coupling()
    output: Output = Output()
    design: Design | None = None

    @model_validator(mode="before")
    @classmethod
    def _default_names(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("vehicle"), list):
            vehicles = [
                dict(v, name=v.get("name", f"car{k + 1}")) if isinstance(v, dict) else v
                for k, v in enumerate(data["vehicle"])
            ]
            data = dict(data, vehicle=vehicles)
        return data

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        names = [v.name for v in self.vehicles]
        for k, name in enumerate(names):
            if name == "bridge":
                raise ValueError(f"vehicle[{k}].name: 'bridge' is the bridge's instance name")
            if name in names[:k]:
                raise ValueError(f"vehicle[{k}].name: {name!r} is used by another vehicle")
        if self.track is not None and not self.bridge.builtin:
            raise ValueError(
                "track: the track is modelled inside our bridge FMU; with a third-party "
                "bridge it must be part of that FMU (remove [track])"
            )
        axles = sum(v.n_axles for v in self.vehicles)
        if self.bridge.builtin and axles > MAX_CONTACTS:
            raise ValueError(
                f"vehicle: {axles} axles in total, the builtin bridge has {MAX_CONTACTS} contacts"
            )
        self._check_reaching()
        if self.design is not None and self.design.structural_damping is not None:
            if not isinstance(self.bridge, BuiltinBridge):
                raise ValueError(
                    "design.structural_damping: the code damping is set on our builtin FE bridge only "
                    "(fmu = 'builtin:bridge')"
                )
            if "damping_ratio" in self.bridge.parameters.model_fields_set:
                raise ValueError(
                    "design.structural_damping: bridge.parameters.damping_ratio is given too; "
                    "remove one of them"
                )
        if self.simulation.end is not None:
            sim = self.simulation
            check_steps(
                (float(self.off_bridge_time) + sim.free_vibration - sim.start_time) / sim.dt, "simulation.dt"
            )
        instances = {"bridge", *names}
        if self.coupling.order is not None and sorted(self.coupling.order) != sorted(instances):
            raise ValueError(
                f"coupling.order: expected each of {sorted(instances)} once, got {self.coupling.order}"
            )
        for j, variable in enumerate(self.output.variables):
            if variable.split(".", 1)[0] not in instances:
                raise ValueError(
                    f"output.variables[{j}]: {variable!r} names no instance; expected "
                    f"'<instance>.<variable>' with instance one of {sorted(instances)}"
                )
        return self

    def _check_reaching(self) -> None:
        sim, length = self.simulation, self.bridge.total_length
        approach = self.track.approach_length if self.track else (50.0 if self.bridge.builtin else None)
        exit_side = self.track.exit_length if self.track else approach
        stop = self.stop_time if sim.end_time is not None else math.inf
        for k, v in enumerate(self.vehicles):
            kin = v.kinematics(sim.start_time)
            rear = v.n_axles - 1
            side = exit_side if v.direction == "reverse" else approach  # the track the vehicle starts on
            if side is not None and v.front_axle_start - (v.axle_offsets[0] - v.axle_offsets[-1]) < -side:
                raise ValueError(
                    f"vehicle[{k}].front_axle_start: the rear axle starts at x = "
                    f"{v.front_axle_start - v.axle_offsets[0] + v.axle_offsets[-1]} m, before "
                    f"the track begins at x = {-side} m "
                    f"(track.{'exit_length' if v.direction == 'reverse' else 'approach_length'})"
                )
            if kin.positions(sim.start_time)[rear] >= length:
                raise ValueError(
                    f"vehicle[{k}].front_axle_start: the vehicle starts beyond the bridge "
                    f"(rear axle at x >= L = {length} m)"
                )
            arrival = kin.time_axle_at(0, 0.0)
            if math.isinf(arrival):
                raise ValueError(
                    f"vehicle[{k}]: the vehicle never reaches the bridge (it stops after "
                    f"{kin.max_distance:.6g} m, {-v.front_axle_start:.6g} m short of x = 0)"
                )
            if arrival > stop:
                raise ValueError(
                    f"vehicle[{k}]: the front axle reaches the bridge at t = {arrival:.6g} s, "
                    f"after simulation.end_time = {stop} s"
                )
            if sim.end is not None and math.isinf(kin.time_axle_at(rear, length)):
                raise ValueError(
                    f"vehicle[{k}]: the vehicle stops on the bridge, so "
                    f'end = "last_axle_off_bridge" is never reached; give end_time'
                )

    @property
    def off_bridge_time(self) -> float:
        """Time at which the rear axle of the last vehicle leaves the bridge."""
        length = self.bridge.total_length
        return max(
            v.kinematics(self.simulation.start_time).time_axle_at(v.n_axles - 1, length)
            for v in self.vehicles
        )

    @property
    def n_steps(self) -> int:
        sim = self.simulation
        if sim.end_time is not None:
            return int(round((sim.end_time - sim.start_time) / sim.dt))
        span = self.off_bridge_time + sim.free_vibration - sim.start_time
        return int(math.ceil(span / sim.dt - STEP_TOLERANCE * max(span / sim.dt, 1.0)))

    @property
    def stop_time(self) -> float:
        return self.simulation.start_time + self.n_steps * self.simulation.dt


class Case(Strict):
    """One `[[case]]` entry: a name, a legend label and raw overrides merged into the base."""

    name: Identifier
    label: str | None = None
    simulation: dict[str, Any] | None = None
    bridge: dict[str, Any] | None = None
    track: dict[str, Any] | None = None
    vehicle: dict[str, Any] | list[dict[str, Any]] | None = None
    coupling: dict[str, Any] | None = None
    output: dict[str, Any] | None = None

    def overrides(self) -> dict[str, Any]:
        return {k: v for k, v in self.model_dump(exclude={"name", "label"}).items() if v is not None}
