"""Scenario case -> the coupled system: FMU instances with parameters, connections, signals,
coupling options, contact slots and the result columns.

`plan_system` does everything that needs only the model descriptions (so `cosim check` can report
every mapping problem without instantiating anything); `Plan.instantiate` loads the FMUs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cosim.bridge_response import response_channels, response_columns
from cosim.errors import ScenarioError
from cosim.scenario.cores import bridge_parameters, builtin_bridge_parameters
from cosim.scenario.loader import ScenarioCase
from cosim.scenario.ports import (
    BRIDGE_ROLES,
    BUILTIN_BRIDGE_PORTS,
    BUILTIN_VEHICLE_PORTS,
    VEHICLE_ROLES,
    FmuInterface,
    RoleMap,
    count_indices,
    declared_length,
    map_roles,
    offered_defaults,
    parameter_values,
)
from cosim.scenario.schema import BuiltinBridge, BuiltinModalBridge, FileBridge, FileVehicle, Scenario, Track

SUMMARY_BRIDGE = ("midspan_displacement", "midspan_acceleration")
SUMMARY_VEHICLE = ("body_z", "body_zddot", "body_pitch")


@dataclass(frozen=True)
class Column:
    """One recorded series: `scale · instance.variable + offset`, in `unit`."""

    name: str
    instance: str
    variable: str
    scale: float = 1.0
    offset: float = 0.0
    unit: str = ""
    write: bool = True  # False: read for the summary only


@dataclass
class InstancePlan:
    name: str
    path: Path
    parameters: dict[str, Any]
    interface: FmuInterface
    roles: dict[str, RoleMap]
    builtin: bool


@dataclass
class Plan:
    """Everything needed to run one case, resolved and checked, before any FMU is instantiated."""

    case: ScenarioCase
    where: str
    bridge: InstancePlan
    vehicles: list[InstancePlan]
    slots: dict[str, list[int]]
    connections: list = field(default_factory=list)
    signals: list = field(default_factory=list)
    compatibility: list[tuple[str, str, str, str]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    columns: list[Column] = field(default_factory=list)
    span_count: int = 0

    @property
    def scenario(self) -> Scenario:
        return self.case.scenario

    @property
    def instances(self) -> list[InstancePlan]:
        return [*self.vehicles, self.bridge]

    def instantiate(self) -> list:
        """Load every FMU with its parameters (vehicles first, then the bridge)."""
        from cosim.fmu import FmuInstance
        from cosim.probe import probe_plan

        probe_plan(self)  # FMUs declared iterable are tried on throwaway instances first (cosim/probe.py)
        loaded = []
        try:
            for plan in self.instances:
                loaded.append(FmuInstance.load(plan.path, name=plan.name, parameters=plan.parameters))
        except BaseException:
            for inst in loaded:
                inst.terminate()
            raise
        return loaded

    def coupling_options(self) -> dict[str, Any]:
        """Keyword arguments of `cosim.master.CouplingOptions` for this case."""
        from cosim.master import Tolerance

        c = self.scenario.coupling
        tolerances = {
            q: Tolerance(atol=getattr(c.tolerances, q).atol, rtol=getattr(c.tolerances, q).rtol)
            for q in type(c.tolerances).model_fields
        }
        return dict(
            scheme=c.scheme,
            iterative=c.iterative,
            order=list(c.order) if c.order else [p.name for p in self.instances],
            acceleration=c.acceleration,
            relaxation=c.relaxation,
            iqn_reuse=c.iqn_reuse,
            iqn_filter=c.iqn_filter,
            tolerances=tolerances,
            compatibility=list(self.compatibility) if c.compatibility else [],
            compatibility_tol=c.compatibility_tol,
            min_iterations=c.min_iterations,
            max_iterations=c.max_iterations,
            on_nonconvergence=c.on_nonconvergence,
            extrapolation=c.extrapolation,
            guarded_outputs={
                p.name: [col.variable for col in self.columns if col.instance == p.name]
                for p in self.instances
            },  # recorded outputs are checked finite every sweep
        )

    def summary_channels(self) -> dict[str, Any]:
        """Column names of the quantities the summary reports (the paper's Tables 1–4)."""
        names = {col.name for col in self.columns}
        spans = []
        for s in range(self.span_count):
            spans.append({q: f"bridge.{q}[{s}]" for q in SUMMARY_BRIDGE if f"bridge.{q}[{s}]" in names})
        vehicles = {
            v.name: {q: f"{v.name}.{q}" for q in SUMMARY_VEHICLE if f"{v.name}.{q}" in names}
            for v in self.vehicles
        }
        return {"spans": spans, "vehicles": vehicles, **response_channels(self)}

    def resolved(self) -> dict[str, Any]:
        """The scenario with defaults filled in, plus what the planner derived from it."""
        s = self.scenario
        doc = s.model_dump(mode="json", by_alias=True, exclude_none=True)
        doc["resolved"] = {
            "case": self.case.name,
            "stop_time": s.stop_time,
            "n_steps": s.n_steps,
            "fmus": {p.name: str(p.path) for p in self.instances},
            "fmi_versions": {p.name: p.interface.fmi_version for p in self.instances},
            "parameters": {p.name: p.parameters for p in self.instances},
            "contact_slots": self.slots,
            "ports": {
                p.name: {
                    r: {"variables": list(m.variables), "scale": m.scale, "offset": m.offset, "unit": m.unit}
                    for r, m in p.roles.items()
                }
                for p in self.instances
            },
            "connections": [str(c) for c in self.connections],
            "compatibility": [list(pair) for pair in self.compatibility],
            "columns": [col.name for col in self.columns if col.write],
            "notes": list(self.notes),
        }
        return doc


def fmu_path(entry: Any) -> Path:
    """The FMU file of a scenario's bridge or vehicle: ours built from source, else the file given."""
    from cosim.build import build_fmu

    return build_fmu(entry.builtin_kind) if entry.builtin_kind is not None else Path(entry.fmu)


def plan_system(case: ScenarioCase, source: str) -> Plan:
    """Resolve a case: FMU files, parameters, role mappings, contact slots, connections, columns."""
    from cosim.coupling import Connection, SignalSource

    s = case.scenario
    where = f"{source}: case[{case.name}]:" if case.name else f"{source}:"
    total_axles = sum(v.n_axles for v in s.vehicles)

    # bridge
    b = s.bridge
    path = fmu_path(b)
    iface = FmuInterface(path, f"{where} bridge.fmu")
    # a third-party bridge that uses our variable names gets our default mapping for those roles
    defaults = BUILTIN_BRIDGE_PORTS if b.builtin else offered_defaults(iface, BUILTIN_BRIDGE_PORTS)
    position = (
        b.ports.position.variable
        if (b.ports.position and b.ports.position.variable)
        else (defaults.get("position"))
    )
    if position is None:
        raise ScenarioError(
            f"{where} bridge.ports.position: required role not mapped; give the FMU variable (input, m)"
        )
    n_slots = count_indices(iface, position)
    if total_axles > n_slots:
        raise ScenarioError(
            f"{where} vehicle: {total_axles} axles in total, but the bridge FMU "
            f"{path.name} has {n_slots} contacts (bridge.ports.position = {position!r})"
        )
    plan_note = None
    if isinstance(b, BuiltinBridge):
        params = builtin_bridge_parameters(s)
        check_bridge_mesh(bridge_parameters(s, params), s.simulation.dt, where)
        if s.design is not None and s.design.structural_damping is not None:
            plan_note = (
                f"bridge damping: EN 1991-2 Table 6.6 lower bound for {s.design.structural_damping}, "
                f"zeta = {params['damping_ratio[0]']:.4%} on modes "
                f"{[params['damping_mode[0]'], params['damping_mode[1]']]}"
            )
        spans: int | None = b.n_spans
    elif isinstance(b, BuiltinModalBridge):  # the modal bridge has no mesh to check
        params = b.parameters.fmu_parameters()
        params.update(b.response_parameters())
        params.update((s.track or Track()).fmu_parameters())
        params["n_contacts"] = total_axles
        spans = b.n_spans
    else:
        assert isinstance(b, FileBridge)
        params = parameter_values(iface, dict(b.parameters), "bridge", where)
        spans = b.spans
        _check_declared_length(iface, params, b.length, where)
    roles = map_roles(
        iface, b.ports, BRIDGE_ROLES, defaults, "bridge", {"contact": total_axles, "span": spans}, where
    )
    bridge = InstancePlan("bridge", path, params, iface, roles, b.builtin)
    defaulted = sorted(r for r in roles if not b.builtin and getattr(b.ports, r) is None)
    span_count = max((len(m.variables) for r, m in roles.items() if r.startswith("midspan_")), default=0)

    # vehicles
    vehicles, slots = [], {}
    next_slot = 0
    for k, v in enumerate(s.vehicles):
        key = f"vehicle[{k}]"
        path = fmu_path(v)
        iface = FmuInterface(path, f"{where} {key}.fmu")
        if isinstance(v, FileVehicle):
            params = parameter_values(iface, dict(v.parameters), key, where)
        else:
            params = v.fmu_parameters()
        vroles = map_roles(
            iface,
            v.ports,
            VEHICLE_ROLES,
            BUILTIN_VEHICLE_PORTS if v.builtin else None,
            key,
            {"contact": v.n_axles},
            where,
        )
        if not isinstance(v, FileVehicle) and v.parameters.road_rate_source != "input":
            vroles.pop("road_rate", None)  # our vehicle derives the rate itself unless told otherwise
        vehicles.append(InstancePlan(v.name, path, params, iface, vroles, v.builtin))
        slots[v.name] = list(range(next_slot, next_slot + v.n_axles))
        next_slot += v.n_axles

    plan = Plan(case, where, bridge, vehicles, slots, span_count=span_count)
    if plan_note:
        plan.notes.append(plan_note)
    if defaulted:
        plan.notes.append(
            f"bridge: roles {', '.join(defaulted)} mapped by our variable names (default ports)"
        )
    _connect(plan, Connection, SignalSource)
    plan.columns = _columns(plan) + response_columns(plan, Column)
    return plan


def _check_declared_length(iface: FmuInterface, params: dict[str, Any], length: float, where: str) -> None:
    """`bridge.length` against the length a third-party bridge FMU declares (if it declares one)."""
    import math

    declared = declared_length(iface, params)
    if declared is not None and not math.isclose(declared[0], length, rel_tol=1e-9):
        raise ScenarioError(
            f"{where} bridge.length: {length:g} m, but FMU {iface.path.name} declares a length of "
            f"{declared[0]:g} m ({declared[1]}); give bridge.length = {declared[0]:g} or set the "
            f"FMU's length in bridge.parameters"
        )


def check_bridge_mesh(p: Any, dt: float, where: str) -> None:
    """Refuse, before anything runs, a builtin-bridge mesh that round-off makes unsound at dt
    (the bridge core's self-check, `vbi_bridge.conditioning`, on the FMU's own beam given its
    `BridgeParameters` `p`). A pass is remembered by the core (`check_model_once`, keyed by the
    model itself): neither the next run nor the FMU's first step checks the same model at dt again."""
    from vbi_fmus.bridge.vbi_bridge import BridgeModel
    from vbi_fmus.bridge.vbi_bridge.beam import MatrixOverflowError
    from vbi_fmus.bridge.vbi_bridge.conditioning import MeshRoundoffError, check_model_once

    try:
        try:
            model = BridgeModel(p.beam(), None, p.damping_ratio, p.damping_mode)
        except MatrixOverflowError:
            raise
        except (OSError, ValueError):
            return  # a bad mesh file or damping is the FMU's to report, with its own message
        check_model_once(model, dt)
    except MatrixOverflowError as exc:
        raise ScenarioError(f"{where} bridge.parameters.{exc.key}: {exc}") from None
    except MeshRoundoffError as exc:
        key = "mesh_file" if p.mesh_file else "n_elements"
        raise ScenarioError(f"{where} bridge.parameters.{key}: {exc}") from None


def _link(source: RoleMap, i: int, target: RoleMap, j: int) -> tuple[str, str, float, float]:
    """FMU-to-FMU link of element i of `source` to element j of `target` through the convention."""
    scale = source.scale / target.scale
    offset = (source.offset - target.offset) / target.scale
    return source.variables[i], target.variables[j], scale, offset


def _connect(plan: Plan, Connection, SignalSource) -> None:
    b = plan.bridge.roles
    s = plan.scenario
    for v_plan, v in zip(plan.vehicles, s.vehicles):
        r = v_plan.roles
        name, slots = v.name, plan.slots[v.name]
        if "road_rate" in r and "surface_rate" not in b:
            raise ScenarioError(
                f"{plan.where} bridge.ports.surface_rate: vehicle {name!r} maps road_rate, "
                f"so the bridge must map surface_rate"
            )
        length = s.bridge.total_length
        for i, slot in enumerate(slots):
            if "position" in r:
                sv, tv, sc, off = _link(r["position"], i, b["position"], slot)
                if v.direction == "reverse":  # bridge x = L − (vehicle's own path coordinate)
                    sc, off = -sc, length - off
                plan.connections.append(Connection(name, sv, "bridge", tv, "position", sc, off))
            sv, tv, sc, off = _link(r["force"], i, b["force"], slot)
            plan.connections.append(Connection(name, sv, "bridge", tv, "force", sc, off))
            sv, tv, sc, off = _link(b["surface_displacement"], slot, r["road_displacement"], i)
            plan.connections.append(Connection("bridge", sv, name, tv, "displacement", sc, off))
            if "road_rate" in r:
                sv, tv, sc, off = _link(b["surface_rate"], slot, r["road_rate"], i)
                plan.connections.append(Connection("bridge", sv, name, tv, "rate", sc, off))
        if "position" not in r:
            signal = f"{name}_kinematics"
            positions = v.kinematics(s.simulation.start_time).positions
            if v.direction == "reverse":
                positions = (lambda f, L: lambda t: L - f(t))(positions, s.bridge.total_length)
            plan.signals.append(SignalSource(signal, positions, v.n_axles, "position"))
            target = b["position"]
            for i, slot in enumerate(slots):
                plan.connections.append(
                    Connection(signal, str(i), "bridge", target.variables[slot], "position", *target.to_fmu())
                )
            plan.notes.append(
                f"{name}: contact positions from the scenario (front_axle_start, speed, "
                f"acceleration, axle_offsets)"
            )
        if "wheel_displacement" in r:
            wheel, surface = r["wheel_displacement"], b["surface_displacement"]
            rigid = _rigid_contact_axles(v)
            if (wheel.scale, wheel.offset, surface.scale, surface.offset) == (1.0, 0.0, 1.0, 0.0):
                # our vehicle's contact_z is wheel_z in contact and the road it was given when airborne:
                # Eq. 21 holds only for a wheel that touches the road (unilateral contact)
                wheel_vars = (
                    [f"contact_z[{i}]" for i in range(v.n_axles)] if v.builtin else list(wheel.variables)
                )
                plan.compatibility += [
                    (name, wheel_vars[i], "bridge", surface.variables[slot])
                    for i, slot in enumerate(slots)
                    if rigid[i]
                ]
                if not all(rigid):
                    plan.notes.append(
                        f"{name}: Eq. 21 compatibility not checked on tyred axles (a tyre "
                        f"deflects, so the wheel does not follow the road)"
                    )
            else:
                plan.notes.append(
                    f"{name}: Eq. 21 compatibility not checked (scaled wheel or surface displacement ports)"
                )


def _rigid_contact_axles(v) -> list[bool]:
    """Per axle: does the wheel follow the road (Eq. 20 holds)? Only our vehicle's tyres say otherwise."""
    if not v.builtin:
        return [True] * v.n_axles
    if hasattr(v, "rigid_contact"):  # a multibody vehicle: from its description
        return v.rigid_contact()
    if v.parameters.contact_law == "hertz":
        return [False] * v.n_axles
    return [k == 0.0 for k in v.parameters.per_axle("tyre_stiffness", v.n_axles)]


def _columns(plan: Plan) -> list[Column]:
    out = plan.scenario.output
    columns: list[Column] = []
    seen: set[str] = set()

    def role_columns(inst: InstancePlan, role: str, write: bool) -> None:
        m = inst.roles[role]
        indexed = m.role.indexed is not None
        for i, var in enumerate(m.variables):
            name = f"{inst.name}.{role}[{i}]" if indexed else f"{inst.name}.{role}"
            add(Column(name, inst.name, var, m.scale, m.offset, m.unit, write))

    def add(col: Column) -> None:
        if col.name in seen:
            if col.write:  # promote a summary-only column to a written one
                columns[:] = [col if c.name == col.name else c for c in columns]
            return
        seen.add(col.name)
        columns.append(col)

    # the default set; without it, the summary's quantities are still read (not written)
    bridge_roles = ("midspan_displacement", "midspan_velocity", "midspan_acceleration", "midspan_moment")
    vehicle_roles = (
        "body_z",
        "body_zdot",
        "body_zddot",
        "body_pitch",
        "body_pitch_rate",
        "body_pitch_acc",
        "force",
    )
    for role in bridge_roles if out.defaults else SUMMARY_BRIDGE:
        if role in plan.bridge.roles:
            role_columns(plan.bridge, role, out.defaults)
    for p in plan.vehicles:
        for role in vehicle_roles if out.defaults else SUMMARY_VEHICLE:
            if role in p.roles:
                role_columns(p, role, out.defaults)
    for p in plan.vehicles:  # multibody vehicles: the running max of car-body acceleration (comfort check)
        if p.builtin and p.interface.lookup("max_carbody_acceleration") is not None:
            add(Column(f"{p.name}.max_carbody_acceleration", p.name, "max_carbody_acceleration", unit="m/s2"))
    by_name = {p.name: p for p in plan.instances}
    for j, text in enumerate(out.variables):
        inst_name, var = text.split(".", 1)
        inst = by_name[inst_name]
        role, _, rest = var.partition("[")
        if role in inst.roles:
            m = inst.roles[role]
            if rest:
                index = rest.rstrip("]")
                if not index.isdigit() or int(index) >= len(m.variables) or m.role.indexed is None:
                    raise ScenarioError(
                        f"{plan.where} output.variables[{j}]: {text!r}: role {role!r} of "
                        f"{inst_name!r} has indices 0 … {len(m.variables) - 1}"
                    )
                i = int(index)
                add(Column(text, inst_name, m.variables[i], m.scale, m.offset, m.unit))
            elif m.role.indexed is None:
                add(Column(text, inst_name, m.variables[0], m.scale, m.offset, m.unit))
            else:
                for i, fmu_var in enumerate(m.variables):
                    add(Column(f"{text}[{i}]", inst_name, fmu_var, m.scale, m.offset, m.unit))
            continue
        found = inst.interface.lookup(var)
        if found is None:
            raise ScenarioError(
                f"{plan.where} output.variables[{j}]: FMU of {inst_name!r} "
                f"({inst.path.name}) has no variable {var!r}"
            )
        fmu_var = found[0]
        if fmu_var.type not in ("Real", "Float64"):
            raise ScenarioError(
                f"{plan.where} output.variables[{j}]: {text!r} is of type {fmu_var.type}; "
                f"only Real variables can be recorded"
            )
        add(Column(text, inst_name, var, 1.0, 0.0, inst.interface.unit(fmu_var) or ""))
    for v_plan, v in zip(plan.vehicles, plan.scenario.vehicles):  # per-wheel contact summary
        if "force" in v_plan.roles:
            role_columns(v_plan, "force", False)  # read only, unless written above
        if v.builtin:
            for i in range(v.n_axles):
                add(Column(f"{v.name}.in_contact[{i}]", v.name, f"in_contact[{i}]", unit="1", write=False))
                add(Column(f"{v.name}.static_load[{i}]", v.name, f"static_load[{i}]", unit="N", write=False))
    return columns
