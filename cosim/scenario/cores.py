"""Scenario -> physics cores: what our FMUs are given, as the cores' own parameter objects.

The planner gives each builtin FMU its parameters by FMU variable name (`EI[0]`, `support_x[1]`,
`axle_offset[0]`). `core_parameters` turns such values into the core's frozen parameter dataclass
the way the FMU does (its defaults for whatever is not given), so that statics, the design checks
and the planner's mesh guard build the very model the FMU steps: supports, section and mesh
included, with no second mapping to keep in step.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any, TypeVar

import numpy as np

from cosim.scenario.schema import BuiltinBridge, Scenario, Track

P = TypeVar("P")


def core_parameters(cls: type[P], values: Mapping[str, Any]) -> P:
    """`cls()` with the FMU parameter `values` applied: a tuple field `f` takes `f[i]`, any other `f`.

    Values are converted to the type of the field's default, as the FMU stores them.
    """
    defaults = cls()
    changed: dict[str, Any] = {}
    for f in fields(defaults):  # type: ignore[arg-type]
        default = getattr(defaults, f.name)
        if isinstance(default, tuple):
            items = [type(item)(values.get(f"{f.name}[{i}]", item)) for i, item in enumerate(default)]
            changed[f.name] = tuple(items)
        elif f.name in values:
            changed[f.name] = type(default)(values[f.name])
    return replace(defaults, **changed)  # type: ignore[type-var]


def builtin_bridge_parameters(scenario: Scenario) -> dict[str, Any]:
    """Every parameter the planner gives our FE bridge FMU, by FMU variable name."""
    b = scenario.bridge
    if not isinstance(b, BuiltinBridge):
        raise ValueError("the FE model is that of our builtin bridge (fmu = 'builtin:bridge')")
    params = b.parameters.fmu_parameters()
    params.update(b.response_parameters())
    params.update((scenario.track or Track()).fmu_parameters())
    params["n_contacts"] = sum(v.n_axles for v in scenario.vehicles)
    if scenario.design is not None and scenario.design.structural_damping is not None:
        from cosim.design.evaluate import (
            effective_damping,  # the design checks only: not imported by a plain run
        )

        ratios, modes = effective_damping(scenario)
        params.update({f"damping_ratio[{j}]": ratios[j] for j in range(2)})
        params.update({f"damping_mode[{j}]": modes[j] for j in range(2)})
    return params


def bridge_parameters(scenario: Scenario, values: Mapping[str, Any] | None = None):
    """The bridge core's `BridgeParameters` of the scenario's builtin FE bridge (its FMU's model);
    `values`: its `builtin_bridge_parameters` if already at hand."""
    from vbi_fmus.bridge.vbi_bridge.parameters import BridgeParameters

    return core_parameters(BridgeParameters, values or builtin_bridge_parameters(scenario))


def vehicle_static_loads(vehicle: Any) -> np.ndarray:
    """F_s,i of a builtin vehicle: the statics of its core, with the parameters its FMU is given."""
    from vbi_fmus.vehicle.vbi_vehicle import static_axle_loads

    if not vehicle.builtin:
        raise ValueError(f"vehicle {vehicle.name!r} is a third-party FMU: its static axle loads are unknown")
    if hasattr(vehicle, "static_axle_loads"):  # a multibody vehicle: statics of its description
        return np.asarray(vehicle.static_axle_loads(), dtype=float)
    return np.asarray(static_axle_loads(vehicle_parameters(vehicle)), dtype=float)


def vehicle_parameters(vehicle: Any):
    """The vehicle core's `VehicleParameters` of a builtin vehicle, as its FMU builds them: the
    values the scenario gives, the FMU's own defaults (`VEHICLE_FMU_DEFAULTS`) for the others."""
    from vbi_fmus.vehicle.vbi_vehicle import AXLE_FIELDS, VEHICLE_FMU_DEFAULTS, VehicleParameters

    given = vehicle.fmu_parameters()
    n = vehicle.n_axles

    def value(name: str, axle: int | None = None) -> Any:
        key = name if axle is None else f"{name}[{axle}]"
        if key in given:
            return given[key]
        default = getattr(VEHICLE_FMU_DEFAULTS, name)
        return default if axle is None else default[axle]

    strings = ("model", "road_rate_source", "contact", "contact_law")
    return VehicleParameters(
        **{name: str(value(name)) for name in strings},
        **{name: float(value(name)) for name in ("body_mass", "body_pitch_inertia", "gravity")},
        **{name: tuple(float(value(name, i)) for i in range(n)) for name in AXLE_FIELDS},
    )
