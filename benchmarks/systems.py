"""The coupled systems the benchmarks time: scenario dicts, and the same systems for the monolithic solver.

Every system is a scenario (docs/scenario-format.md) built in memory and run through the real
scenario layer (`load_scenario` -> `plan_system` -> `Plan.instantiate`), so the benchmark times
exactly what `cosim run` couples; the coupling options are then set per measurement.

- `example2`: the paper's Example 2 (scenarios/paper_example2.toml, case moving_vehicle_ballast).
- `heavy_on_light`: a heavy two-axle vehicle with heavy wheels in rigid contact on a light,
  flexible span, where plain Gauss–Seidel diverges (iteration factor measured in `schemes`).
- `train`: n four-axle cars on a five-span continuous bridge, every axle on the bridge.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import tomllib

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE2 = ROOT / "scenarios" / "paper_example2.toml"
EXAMPLE2_CASE = "moving_vehicle_ballast"


def example2(
    end_time: float | None = None,
    dt: float | None = None,
    n_elements: int | None = None,
    front_axle_start: float | None = None,
) -> dict:
    """Example 2 with k_b = 124,050 kN/m as a scenario dict (optionally shortened or re-meshed)."""
    raw = tomllib.loads(EXAMPLE2.read_text(encoding="utf-8"))
    cases = {c["name"]: c for c in raw.pop("case")}
    doc = _merge(raw, {k: v for k, v in cases[EXAMPLE2_CASE].items() if k not in ("name", "label")})
    doc["output"] = {"plots": False}
    if end_time is not None:
        doc["simulation"]["end_time"] = end_time
    if dt is not None:
        doc["simulation"]["dt"] = dt
    if n_elements is not None:
        doc["bridge"]["parameters"]["n_elements"] = n_elements
    if front_axle_start is not None:
        doc["vehicle"][0]["front_axle_start"] = front_axle_start
    return doc


# Heavy vehicle, light bridge. A wheel mass in rigid contact gives the Gauss–Seidel map on the road
# displacement the slope lambda = -(2 m_w / h^2) * f, with 2/h^2 from the backward-difference wheel
# acceleration and f = N (K + 4/h^2 M)^-1 N^T the bridge's one-step flexibility at the contact.
# Computed with benchmarks/monolithic.py's beam for these numbers (h = 1e-3 s): f = 1.09e-10 m/N at
# x = 2 m and 1.05e-10 m/N at mid-span, so lambda = -2.2 ... -2.1: plain iteration diverges.
HEAVY = {
    "bridge": {"span_length": [20.0], "EI": [2.0e9], "mass_per_length": [1.0e3], "n_elements": 20},
    "vehicle": {
        "body_mass": 4.0e4,
        "body_pitch_inertia": 5.0e5,
        "suspension_stiffness": 2.0e6,
        "suspension_damping": 2.0e4,
        "wheel_mass": 1.0e4,
        "gravity": 9.81,
    },
    "axle_offsets": [3.0, -3.0],
    "speed": 20.0,
}


def heavy_on_light(end_time: float = 1.0, dt: float = 1e-3) -> dict:
    """A 60 t two-axle vehicle (10 t wheels, rigid contact) crossing a light 20 m span from x = 0.5 m."""
    return {
        "title": "heavy vehicle on a light flexible bridge",
        "simulation": {"dt": dt, "end_time": end_time},
        "bridge": {"fmu": "builtin:bridge", "parameters": dict(HEAVY["bridge"], initial_state="rest")},
        "track": {"approach_length": 10.0, "exit_length": 50.0},
        "vehicle": [
            {
                "name": "truck",
                "fmu": "builtin:vehicle",
                "front_axle_start": 0.5,
                "speed": HEAVY["speed"],
                "axle_offsets": HEAVY["axle_offsets"],
                "parameters": dict(HEAVY["vehicle"], model="moving_vehicle"),
            }
        ],
        "output": {"plots": False},
    }


# Train: passenger coaches 25 m long, bogie centres +-8.75 m, bogie wheelbase 2.5 m.
CAR_LENGTH = 25.0
CAR_AXLES = [10.0, 7.5, -7.5, -10.0]
CAR = {
    "body_mass": 4.0e4,
    "body_pitch_inertia": 2.0e6,
    "suspension_stiffness": 1.5e6,
    "suspension_damping": 2.0e4,
    "wheel_mass": 1.5e3,
    "gravity": 9.81,
}
TRAIN_SPANS = 5


def train_bridge(span: float, n_spans: int, n_elements: int) -> dict:
    """The trains' continuous bridge: `n_spans` equal spans, EI = 5e10 N m², m = 1.2e4 kg/m, at rest."""
    return {
        "fmu": "builtin:bridge",
        "parameters": {
            "span_length": [span] * n_spans,
            "EI": [5.0e10] * n_spans,
            "mass_per_length": [1.2e4] * n_spans,
            "n_elements": n_elements,
            "initial_state": "rest",
        },
    }


def train(
    n_cars: int,
    axles: list[float] | None = None,
    n_elements: int = 200,
    dt: float = 1e-3,
    steps: int = 200,
    speed: float = 20.0,
) -> dict:
    """`n_cars` cars with `axles` (default four) coupled at CAR_LENGTH, all axles on the bridge throughout.

    The bridge is TRAIN_SPANS continuous spans long enough for 16 cars plus the distance run.
    """
    axles = list(CAR_AXLES if axles is None else axles)
    run = speed * dt * steps
    span = (16 * CAR_LENGTH + run + 2.0) / TRAIN_SPANS
    total = span * TRAIN_SPANS
    front = total - run - 1.0 - (CAR_LENGTH / 2 - axles[0])
    vehicles = []
    for k in range(n_cars):
        vehicles.append(
            {
                "name": f"car{k}",
                "fmu": "builtin:vehicle",
                "front_axle_start": front - k * CAR_LENGTH,
                "speed": speed,
                "axle_offsets": axles,
                "parameters": dict(CAR, model="moving_vehicle"),
            }
        )
    return {
        "title": f"train of {n_cars} cars",
        "simulation": {"dt": dt, "end_time": dt * steps},
        "bridge": train_bridge(span, TRAIN_SPANS, n_elements),
        "track": {"approach_length": 10.0, "exit_length": 10.0},
        "vehicle": vehicles,
        "output": {"plots": False},
    }


def monolithic_example2(doc: dict):
    """(beam, vehicles, track, dt, end_time) of benchmarks/monolithic.py for an `example2` or
    `heavy_on_light` dict (one builtin vehicle, rigid contact, harmonic or no irregularity)."""
    import monolithic as mo

    b = doc["bridge"]["parameters"]
    beam = mo.Beam(tuple(b["span_length"]), tuple(b["EI"]), tuple(b["mass_per_length"]), b["n_elements"])
    v = doc["vehicle"][0]
    p = v["parameters"]
    offsets = tuple(v["axle_offsets"])
    n = len(offsets)
    vehicle = mo.Vehicle(
        offsets,
        p["body_mass"],
        p["body_pitch_inertia"],
        (p["suspension_stiffness"],) * n,
        (p["suspension_damping"],) * n,
        (p["wheel_mass"],) * n,
        start_position=v["front_axle_start"] - offsets[0],
        speed=v["speed"],
        model=p.get("model", "moving_vehicle"),
        gravity=p["gravity"],
    )
    irr = doc["track"].get("irregularity", {"kind": "none"})
    ballast = doc["track"].get("ballast", {"kind": "rigid"})
    kb = ballast["stiffness"] if ballast["kind"] == "constant" else np.inf
    profile = mo.Harmonic(irr["amplitude"], irr["wavelength"]) if irr["kind"] == "harmonic" else mo.Smooth()
    track = mo.Track(profile, kb)
    return beam, [vehicle], track, doc["simulation"]["dt"], doc["simulation"]["end_time"]


def _merge(base: Any, override: Any) -> Any:
    if isinstance(base, dict) and isinstance(override, dict):
        out = copy.deepcopy(base)
        for key, value in override.items():
            out[key] = _merge(out[key], value) if key in out else copy.deepcopy(value)
        return out
    return copy.deepcopy(override)
