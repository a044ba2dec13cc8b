"""One-way coupling: a crossing of moving forces costs one bridge evaluation per step.

A moving force does not feel the bridge: its position follows its speed profile and its force is
its static load, whatever the deck does. The master's fixed point is then reached at the first
iteration (the second one only confirms it), and the vehicle FMU, the state saves and the
rollbacks buy nothing. This path steps the bridge FMU once per step with the forces' end-of-step
positions and loads computed here from the vehicle's own description and speed profile
(`vbi_fmus.multibody_vehicle.vbi_multibody`, the classes its FMU runs), and records the same
result columns, summary and design checks as `cosim.run.run_case`. It is exact, not an
approximation: the bridge sees the inputs the converged co-simulation step gives it.

It applies when every vehicle is our multibody vehicle with the `moving_force` model (the HSLM
trains of EN 1991-2 Annex E) and nothing else feeds the bridge (`applies`). Kept apart from
`cosim.master` (which stays the general iterative master) and chosen by the sweep runner per case.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cosim.results import Results


def applies(plan: Any) -> bool:
    """Whether `plan` (a `cosim.scenario.system.Plan`) is a crossing of moving forces only."""
    if plan.signals or not plan.vehicles or not plan.bridge:
        return False
    for v in plan.scenario.vehicles:
        if getattr(v, "builtin_kind", None) != "multibody_vehicle":
            return False
        if v.vehicle_description().model != "moving_force":
            return False
    return True


@dataclass
class _Stats:
    """What `Recorder.log_step` reads from a step: one evaluation, nothing to converge."""

    step: int
    time: float
    iterations: int = 1
    residual: float = 0.0
    compatibility: float = 0.0
    rollbacks: int = 0
    converged: bool = True


class MovingForces:
    """The outputs of moving-force multibody vehicle FMUs, computed without them.

    Same classes and the same arithmetic as `vbi_multibody_fmu.py` (`MovingForceTrain`,
    `SpeedProfile`, `np.add(axle offsets, start + distance travelled)`), so the values are the
    FMU's to the last bit. The outputs of every vehicle live in one array (`values`), so that the
    bridge's inputs are one gather per step; the wheels follow the road (`wheel_z = contact_z =
    road_w`, refreshed only if recorded).
    """

    BODY = ("body_z", "body_zdot", "body_zddot", "body_pitch", "body_pitch_rate", "body_pitch_acc")
    PER_AXLE = ("wheel_x", "contact_force", "static_load", "in_contact", "wheel_z", "contact_z")

    def __init__(self, plans, t0: float):
        from vbi_fmus.multibody_vehicle.vbi_multibody.description import VehicleDescription
        from vbi_fmus.multibody_vehicle.vbi_multibody.model import MovingForceTrain
        from vbi_fmus.multibody_vehicle.vbi_multibody.motion import ProfileMotion, SpeedProfile

        self.index: dict[tuple[str, str], int] = {}
        chunks, self._vehicles = [], []
        size = 0
        for p in plans:
            d = VehicleDescription.from_json(p.parameters["description"])
            model = MovingForceTrain(d)
            text = p.parameters.get("speed_profile") or ""
            segments = (
                tuple(tuple(seg) for seg in json.loads(text))
                if text
                else ((0.0, float(p.parameters.get("acceleration", 0.0))),)
            )
            profile = SpeedProfile(float(p.parameters.get("speed", 0.0)), segments)
            n = d.n_axles
            block = np.zeros(len(self.PER_AXLE) * n + len(self.BODY) + 1)
            for j, q in enumerate(self.PER_AXLE):
                for i in range(n):
                    self.index[(p.name, f"{q}[{i}]")] = size + j * n + i
            for j, q in enumerate(self.BODY):
                self.index[(p.name, q)] = size + len(self.PER_AXLE) * n + j
            self.index[(p.name, "max_carbody_acceleration")] = size + len(block) - 1
            block[n : 2 * n] = model.contact_force
            block[2 * n : 3 * n] = model.static_load
            block[3 * n : 4 * n] = 1.0
            block[-1] = model.max_carbody_acceleration
            axle_x = np.asarray(d.axle_offsets, dtype=float)
            travel = ProfileMotion(float(p.parameters.get("start_position", 0.0)), profile, t0)
            self._vehicles.append((p.name, size, n, axle_x, travel))
            chunks.append(block)
            size += len(block)
        self.values = np.concatenate(chunks)

    def publish(self, t: float) -> None:
        """The wheel positions at time t (the FMU's `_publish`; the other outputs are constant)."""
        for _, at, n, axle_x, travel in self._vehicles:
            np.add(axle_x, travel.centroid(t), out=self.values[at : at + n])

    def follow(self, names: list[tuple[str, str]], road_w: np.ndarray) -> None:
        """wheel_z = contact_z = road_w of the named (vehicle, road_w[i]) inputs."""
        for (vehicle, var), w in zip(names, road_w):
            i = var[len("road_w") :]
            self.values[self.index[(vehicle, f"wheel_z{i}")]] = w
            self.values[self.index[(vehicle, f"contact_z{i}")]] = w

    def instance(self, name: str) -> _Vehicle:
        """What `Recorder` reads one vehicle's columns through."""
        return _Vehicle(self, name)


class _Vehicle:
    def __init__(self, source: MovingForces, name: str):
        self.source, self.name = source, name

    def group(self, names):
        return _Group(
            self.source, np.array([self.source.index[(self.name, n)] for n in names], dtype=np.intp)
        )

    def terminate(self) -> None:
        pass


class _Group:
    def __init__(self, source: MovingForces, index: np.ndarray):
        self.source, self.index = source, index

    def get(self) -> np.ndarray:
        return self.source.values[self.index]


def run_case(doc: Any, case: Any, folder: Path | None, plan: Any = None, batch: bool | None = None) -> Any:
    """Run one moving-force case one way; returns a `cosim.results.Results` like `cosim.run.run_case`.

    `batch` (default: whenever `batch_applies`) computes the whole crossing with our bridge's core
    in one pass (`_run_batch`); otherwise the bridge FMU is stepped once per step (`_run_stepwise`).
    """
    from cosim.scenario.system import plan_system

    plan = plan if plan is not None else plan_system(case, doc.source)
    if not applies(plan):
        raise ValueError("the one-way path needs moving-force vehicles only (cosim.one_way.applies)")
    if batch is None:
        batch = batch_applies(plan, folder)
    return (_run_batch if batch else _run_stepwise)(doc, case, folder, plan)


def _run_stepwise(doc: Any, case: Any, folder: Path | None, plan: Any) -> Any:
    """The bridge FMU stepped once per step with the forces' inputs (any bridge FMU)."""
    from cosim import bridge_response
    from cosim.coupling_report import coupling_accuracy
    from cosim.fmu import FmuInstance
    from cosim.results import SUMMARY_JSON, Recorder, close_summary, summary_header, write_json

    s = plan.scenario
    t0, h = s.simulation.start_time, s.simulation.dt
    summary: dict[str, Any] = summary_header(doc, case, s)
    summary.update(coupling_path="one_way", one_way="bridge FMU stepped once per step")
    forces = MovingForces(plan.vehicles, t0)
    vehicles = {p.name: forces.instance(p.name) for p in plan.vehicles}
    into_bridge = [c for c in plan.connections if c.target == plan.bridge.name]
    road = [
        c for c in plan.connections if c.source == plan.bridge.name and c.target_var.startswith("road_w[")
    ]
    recorded = {(c.instance, c.variable.split("[")[0]) for c in plan.columns}
    follow_road = any((v, q) in recorded for v in vehicles for q in ("wheel_z", "contact_z"))
    source_index = np.array([forces.index[(c.source, c.source_var)] for c in into_bridge], dtype=np.intp)
    scale = np.array([c.scale for c in into_bridge])
    offset = np.array([c.offset for c in into_bridge])
    plain = bool(np.all(scale == 1.0) and np.all(offset == 0.0))
    start = time.perf_counter()
    bridge = FmuInstance.load(plan.bridge.path, name=plan.bridge.name, parameters=plan.bridge.parameters)
    recorder = None
    try:
        inputs = bridge.group([c.target_var for c in into_bridge])
        road_out = bridge.group([c.source_var for c in road]) if follow_road and road else None
        road_names = [(c.target, c.target_var) for c in road]
        road_scale = np.array([c.scale for c in road])
        road_offset = np.array([c.offset for c in road])

        def feed(t: float) -> None:
            forces.publish(t)
            x = forces.values[source_index]
            inputs.set(x if plain else scale * x + offset)

        def follow() -> None:
            if road_out is not None:
                forces.follow(road_names, road_scale * road_out.get() + road_offset)

        recorder = Recorder(
            plan.columns, {**vehicles, bridge.name: bridge}, s.n_steps, s.output.decimation, folder
        )
        bridge.enter_initialization(t0, s.stop_time)
        feed(t0)
        bridge.exit_initialization(t0)
        follow()
        recorder.sample(0, t0)
        for k in range(1, s.n_steps + 1):
            current = t0 + (k - 1) * h  # the master's clock (no drift from summing h)
            feed(current + h)
            bridge.do_step(current, h, rollback=False)
            follow()
            t = t0 + k * h
            recorder.log_step(_Stats(k, t))
            recorder.sample(k, t)
        summary["status"] = "completed"
    except BaseException as exc:
        summary["status"] = "failed"
        summary["error"] = f"{type(exc).__name__}: {exc}"
        raise
    finally:
        summary["wall_time_s"] = time.perf_counter() - start
        if recorder is not None:
            close_summary(summary, recorder, plan)
            envelope: Any
            try:
                envelope = bridge_response.read_envelope(plan, bridge)
            except Exception as exc:  # a summary must not hide the run's own error
                envelope = {"error": f"envelope unavailable: {exc}"}
            if envelope is not None:
                summary["bridge"]["envelope"] = envelope
            summary["convergence"] = recorder.convergence.summary()
            summary["convergence"].update(coupling_accuracy(recorder.stats(), s.coupling.compatibility_tol))
            summary["contact"] = {"note": "moving forces: every contact force is its static load"}
        bridge.terminate()
        if folder is not None:
            write_json(folder / SUMMARY_JSON, summary)
    results = recorder.results(summary, case.name, case.label)
    if s.design is not None:
        _design_checks(s, results, folder)
    return results


def _design_checks(scenario: Any, results: Any, folder: Path | None) -> None:
    """The `design_checks` section, as `cosim.run` adds it (a failing check never fails the run)."""
    from cosim.design.evaluate import design_checks
    from cosim.results import SUMMARY_JSON, write_json

    try:
        results.summary["design_checks"] = design_checks(scenario, results)
    except Exception as exc:
        results.summary["design_checks"] = {"error": f"{type(exc).__name__}: {exc}", "checks": []}
    if folder is not None:
        write_json(folder / SUMMARY_JSON, results.summary)


# --------------------------------------------------------------------------- batch: the core, one pass

BATCH_BRIDGE_OUTPUTS = ("midspan_displacement", "midspan_velocity", "midspan_acceleration", "midspan_moment")
BATCH_MAXIMA = {
    "max_midspan_displacement": "midspan_displacement",
    "max_midspan_acceleration": "midspan_acceleration",
    "max_midspan_moment": "midspan_moment",
}


def batch_applies(plan: Any, folder: Path | None) -> bool:
    """Our FE bridge (`builtin:bridge`) recording only mid-span quantities, results kept in memory.

    Then the whole crossing is one pass of the bridge core: loads of every step assembled at once,
    the Newmark recursion, outputs as matrix products. Sensors, reactions, envelopes, contact
    outputs and output files take the stepwise path.
    """
    from cosim.scenario.schema import BUILTIN_BRIDGE

    if folder is not None or not plan.bridge.builtin or plan.scenario.bridge.fmu != BUILTIN_BRIDGE:
        return False
    params = plan.bridge.parameters
    if params.get("n_sensors", 0) or params.get("support_reactions", 0) or params.get("n_envelope", 0):
        return False
    names = (*BATCH_BRIDGE_OUTPUTS, *BATCH_MAXIMA)
    bridge = plan.bridge.name
    if any(c.instance == bridge and c.variable.split("[")[0] not in names for c in plan.columns):
        return False
    vehicle_ok = {
        *MovingForces.BODY,
        "max_carbody_acceleration",
        "contact_force",
        "static_load",
        "in_contact",
    }
    return all(c.instance == bridge or c.variable.split("[")[0] in vehicle_ok for c in plan.columns)


def bridge_parameters(values: dict[str, Any]):
    """`BridgeParameters` from an FMU parameter dict (`name` or `name[i]` keys), the FMU's defaults
    for the rest: what the bridge FMU builds from its variables."""
    import dataclasses

    from vbi_fmus.bridge.vbi_bridge.parameters import BridgeParameters

    defaults = BridgeParameters()
    fields = {f.name: getattr(defaults, f.name) for f in dataclasses.fields(defaults)}
    arrays: dict[str, list] = {}
    for key, value in values.items():
        name, _, index = key.partition("[")
        if name not in fields:
            raise ValueError(f"bridge parameter {key!r} is not one of the bridge's")
        default = fields[name]
        if index:
            items = arrays.setdefault(name, list(default))
            kind = type(default[0])
            items[int(index[:-1])] = kind(value)
        else:
            fields[name] = type(default)(value)
    fields.update({name: tuple(items) for name, items in arrays.items()})
    return BridgeParameters(**fields)


class _Table:
    """What `response_summary` reads (max |.| and r.m.s. of a column), from the whole series."""

    def __init__(self, names: list[str], table: np.ndarray):
        self._index = {n: j for j, n in enumerate(names)}
        self.max_abs = np.abs(table).max(axis=0)
        self.rms = np.sqrt((table * table).mean(axis=0))

    def extremum(self, name: str) -> dict[str, float]:
        j = self._index[name]
        return {"max_abs": float(self.max_abs[j]), "rms": float(self.rms[j])}


def _recur(model: Any, loads: np.ndarray, motion: np.ndarray, h: float) -> None:
    """motion[k] for k ≥ 2 from motion[1] under loads[k].

    Newmark average acceleration is linear and time-invariant in (u, u̇, ü, p): one step is
    z_k = A z_(k−1) + B p_k, with A and B read off the integrator's own step applied to unit
    vectors; B p_k for every step is one matrix product. Other integrators (generalised-α, which
    keeps the previous load) are stepped as they are.
    """
    from vbi_fmus.bridge.vbi_bridge.newmark import NewmarkAverageAcceleration

    integrator, n_free = model.integrator, model.beam.n_free
    if not isinstance(integrator, NewmarkAverageAcceleration):
        u, v, a = model.motion
        for k in range(2, len(loads)):
            integrator.step(u, v, a, loads[k], h)
            motion[k] = model.motion
        return
    size = 3 * n_free
    A = np.empty((size, size))
    B = np.empty((size, n_free))
    zero = np.zeros(n_free)
    for j in range(size + n_free):
        z = np.zeros((3, n_free))
        load = zero
        if j < size:
            z.ravel()[j] = 1.0
        else:
            load = np.zeros(n_free)
            load[j - size] = 1.0
        u, v, a = z
        integrator.step(u, v, a, load, h)
        (A[:, j] if j < size else B[:, j - size])[:] = z.ravel()
    forced = loads[2:] @ B.T
    flat = motion.reshape(len(loads), size)
    for k in range(2, len(loads)):
        np.dot(A, flat[k - 1], out=flat[k])
        flat[k] += forced[k - 2]


class OneWayResults(Results):
    """`Results` of the batch path, with the bridge's support rotations kept (`replay`, a
    `cosim.design.replay.Replay`: the end-rotation check reads it instead of replaying)."""

    replay: Any = None


def _run_batch(doc: Any, case: Any, folder: Path | None, plan: Any) -> Any:
    """The crossing through our bridge's core in one pass; mid-span series and support rotations."""
    from cosim.coupling_report import coupling_accuracy
    from cosim.design.replay import Replay
    from cosim.results import convergence_summary, response_summary, summary_header

    s = plan.scenario
    t0, h, n = s.simulation.start_time, s.simulation.dt, s.n_steps
    started = time.perf_counter()
    forces = MovingForces(plan.vehicles, t0)
    into_bridge = [c for c in plan.connections if c.target == plan.bridge.name]
    source_index = np.array([forces.index[(c.source, c.source_var)] for c in into_bridge], dtype=np.intp)
    scale = np.array([c.scale for c in into_bridge])
    offset = np.array([c.offset for c in into_bridge])
    params = bridge_parameters(plan.bridge.parameters)
    model = params.build()
    n_c = params.n_contacts
    # the bridge's inputs at every step: t_k as the master's clock gives them to the vehicles
    x = np.zeros((n + 1, n_c))
    f = np.zeros((n + 1, n_c))
    slot = [
        (x if c.target_var.startswith("contact_x[") else f, int(c.target_var.split("[")[1][:-1]))
        for c in into_bridge
    ]
    if any(not c.target_var.startswith(("contact_x[", "contact_force[")) for c in into_bridge):
        raise ValueError("the batch path feeds contact_x and contact_force only")
    columns_x = [j for (arr, j) in slot if arr is x]
    columns_f = [j for (arr, j) in slot if arr is f]
    is_x = np.array([arr is x for arr, _ in slot])
    for k in range(n + 1):
        forces.publish(t0 if k == 0 else (t0 + (k - 1) * h) + h)
        value = scale * forces.values[source_index] + offset
        x[k, columns_x] = value[is_x]
        f[k, columns_f] = value[~is_x]
    # loads of every step at once: p_k = −Σ_i F_ik N(x_ik)ᵀ
    beam = model.beam
    rows = model.probe.rows(x.ravel())
    flat = (np.arange(n + 1).repeat(n_c)[:, None] * beam.n_free + rows.dofs).ravel()
    loads = -np.bincount(
        flat, weights=(rows.weights * f.ravel()[:, None]).ravel(), minlength=(n + 1) * beam.n_free
    )
    loads = loads.reshape(n + 1, beam.n_free)
    motion = np.empty((n + 1, 3, beam.n_free))
    model.initialize(x[0], f[0], params.initial_state)
    motion[0] = model.motion
    if n:
        model.step(h, x[1], f[1])  # the core's own first step: its round-off self-check included
        motion[1] = model.motion
    _recur(model, loads, motion, h)
    # outputs as products over all steps
    midspans = beam.mesh.midspans
    mid, moment = model.probe.rows(midspans), model.probe.moment_rows(midspans)
    series = {
        "midspan_displacement": mid.apply(motion[:, 0]),
        "midspan_velocity": mid.apply(motion[:, 1]),
        "midspan_acceleration": mid.apply(motion[:, 2]),
        "midspan_moment": moment.apply(motion[:, 0]),
    }
    for name, of in BATCH_MAXIMA.items():
        series[name] = np.maximum.accumulate(np.abs(series[of]), axis=0)
    times = t0 + h * np.arange(n + 1)  # the master's clock: t0 + k h
    table = np.empty((n + 1, len(plan.columns)))
    for j, c in enumerate(plan.columns):
        if c.instance == plan.bridge.name:
            name, _, index = c.variable.partition("[")
            raw = series[name][:, int(index[:-1]) if index else 0]
        else:
            raw = np.full(n + 1, forces.values[forces.index[(c.instance, c.variable)]])
        table[:, j] = c.scale * raw + c.offset
    names = [c.name for c in plan.columns]
    summary: dict[str, Any] = summary_header(doc, case, s, status="completed", steps_done=n)
    summary.update(coupling_path="one_way", one_way="bridge core in one pass (loads known in advance)")
    extrema: Any = _Table(names, table)  # what response_summary reads of a Recorder
    summary.update(response_summary(extrema, plan.summary_channels()))
    stats = {
        "step": np.arange(1, n + 1),
        "time": times[1:],
        "iterations": np.ones(n, dtype=int),
        "residual": np.zeros(n),
        "compatibility": np.zeros(n),
        "rollbacks": np.zeros(n, dtype=int),
        "converged": np.ones(n, dtype=bool),
    }
    summary["convergence"] = convergence_summary(stats)
    summary["convergence"].update(coupling_accuracy(stats, s.coupling.compatibility_tol))
    summary["contact"] = {"note": "moving forces: every contact force is its static load"}
    keep = np.unique(np.r_[np.arange(0, n + 1, s.output.decimation), n])
    written = [j for j, c in enumerate(plan.columns) if c.write]
    units = {"time": "s", **{plan.columns[j].name: plan.columns[j].unit for j in written}}
    recorded = {names[j]: table[keep, j].copy() for j in written}
    summary["wall_time_s"] = time.perf_counter() - started
    results = OneWayResults(times[keep].copy(), recorded, units, stats, summary, None, case.name, case.label)
    nodes = beam.mesh.support_nodes
    rotation = beam.dof_index[2 * nodes + 1]
    rotations = np.where(rotation >= 0, motion[:, 0, np.maximum(rotation, 0)], 0.0)
    results.replay = Replay(times, beam.mesh.nodes[nodes], rotations, series["midspan_displacement"], 0.0)
    if s.design is not None:
        _design_checks(s, results, folder)
    return results
