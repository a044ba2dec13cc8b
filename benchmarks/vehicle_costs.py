"""Per-call cost of our vehicle FMUs through FMPy, and a 20-coach train against one car (issue 14).

    python benchmarks/vehicle_costs.py                       # the FMUs built from this tree
    python benchmarks/vehicle_costs.py --vehicle-fmu A.fmu --multibody-fmu B.fmu   # other builds
    python benchmarks/vehicle_costs.py --against /work/main --steps 1000   # paired: that tree's FMUs
                                                                          # and this tree's, alternated

Each FMU is driven as the master drives it, without the master: per step setReal of the road
inputs, doStep, getReal of the outputs the scenario layer reads, and one get/set/free FMU state
(the rollback of an iterating master). The last row is the floor: a pythonfmu slave with the
car's variables whose methods do nothing, timed the same way (what FMPy and pythonfmu's C++
wrapper cost around any Python slave). Times are medians over blocks of steps, in µs per call;
the train-vs-one-car ratio compares two FMUs timed in the same run. The clock is this process's
CPU time (the FMUs run in-process): on a shared, loaded machine wall time mostly measures the
other processes. Read ratios, not absolute µs.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

clock = time.process_time

# Example 2 (scenarios/paper_example2.toml, moving vehicle): rigid contact, bilateral
EXAMPLE2_VEHICLE = {
    "model": "moving_vehicle",
    "n_axles": 2,
    "body_mass": 53444.0,
    "body_pitch_inertia": 3.2017e6,
    "axle_offset[0]": 7.74,
    "axle_offset[1]": -7.74,
    "suspension_stiffness[0]": 1.2125e7,
    "suspension_stiffness[1]": 1.2125e7,
    "suspension_damping[0]": 0.0,
    "suspension_damping[1]": 0.0,
    "wheel_mass[0]": 0.0,
    "wheel_mass[1]": 0.0,
    "speed": 83.3333,
    "contact": "bilateral",
    "road_rate_source": "backward",
}
VEHICLE_OUTPUTS = ("contact_force", "contact_z", "wheel_x")


def _instantiate(path: str, parameters: dict, n: int):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(path)
    vrs = {v.name: v for v in md.modelVariables}
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=extract(path),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bench",
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for name, value in parameters.items():
        var = vrs[name]
        if var.type == "Real":
            fmu.setReal([var.valueReference], [float(value)])
        elif var.type == "Integer":
            fmu.setInteger([var.valueReference], [int(value)])
        else:
            fmu.setString([var.valueReference], [str(value)])
    fmu.exitInitializationMode()
    inputs = [vrs[f"road_w[{i}]"].valueReference for i in range(n)]
    outputs = [vrs[f"{name}[{i}]"].valueReference for name in VEHICLE_OUTPUTS for i in range(n)]
    return fmu, inputs, outputs


def time_calls(path: str, parameters: dict, n: int, steps: int = 3000, blocks: int = 5, h: float = 1e-3):
    """Median µs per call of (setReal + doStep + getReal), doStep alone, and get+set+free state."""
    fmu, inputs, outputs = _instantiate(path, parameters, n)
    x = 0.0
    phase = 0.3 * np.arange(n)
    step_us, do_us, state_us = [], [], []
    t = 0.0
    for _ in range(blocks):
        total = do = state = 0.0
        for _k in range(steps):
            x += 0.08
            w = (1e-3 * (np.sin(x + phase) - np.sin(phase))).tolist()  # 0 at t0: no jump at the first step
            t0 = clock()
            s = fmu.getFMUstate()
            fmu.setFMUstate(s)
            fmu.freeFMUstate(s)
            t1 = clock()
            fmu.setReal(inputs, w)
            t2 = clock()
            fmu.doStep(
                currentCommunicationPoint=t, communicationStepSize=h, noSetFMUStatePriorToCurrentPoint=False
            )
            t3 = clock()
            fmu.getReal(outputs)
            t4 = clock()
            t += h
            state += t1 - t0
            do += t3 - t2
            total += t4 - t1
        step_us.append(1e6 * total / steps)
        do_us.append(1e6 * do / steps)
        state_us.append(1e6 * state / steps)
    fmu.terminate()
    fmu.freeInstance()
    return statistics.median(step_us), statistics.median(do_us), statistics.median(state_us)


# a pythonfmu slave that does nothing, with the car's inputs and outputs: the floor of every call
# (FMPy's ctypes marshalling and pythonfmu's C++ wrapper around a Python method call)
FLOOR_SLAVE = """
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class VbiCallFloor(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._reals = [0.0] * 8
        for i in range(2):
            self.register_variable(Real(f"road_w[{i}]", causality=Fmi2Causality.input))
        for name in ("contact_force", "contact_z", "wheel_x"):
            for i in range(2):
                self.register_variable(Real(f"{name}[{i}]", causality=Fmi2Causality.output))

    def get_real(self, vrs):
        return [self._reals[vr] for vr in vrs]

    def set_real(self, vrs, values):
        pass

    def do_step(self, current_time, step_size):
        return True

    def _get_fmu_state(self):
        return ()

    def _set_fmu_state(self, state):
        pass
"""


def build_floor() -> str:
    """The FMU of FLOOR_SLAVE, built by pythonfmu's command (as cosim.build does) in a temporary folder."""
    folder = Path(tempfile.mkdtemp(prefix="vehicle_costs_floor_"))
    script = folder / "source" / "vbi_call_floor.py"
    script.parent.mkdir()
    script.write_text(FLOOR_SLAVE)
    command = [sys.executable, "-m", "pythonfmu", "build", "-f", str(script), "-d", str(folder)]
    subprocess.run(command, check=True, capture_output=True)
    return str(folder / "VbiCallFloor.fmu")


def multibody_parameters(description) -> dict:
    return {"description": description.to_json(), "speed": 50.0}


def measure(vehicle: str, multibody: str, steps: int, coaches: int) -> list[tuple]:
    """(label, set+doStep+get µs, doStep µs, get/set/free state µs) of the car, one coach and a train."""
    from vbi_fmus.multibody_vehicle.vbi_multibody.library import coach, train

    rows = [("vehicle FMU, Example 2 car (2 axles)", *time_calls(vehicle, EXAMPLE2_VEHICLE, 2, steps))]
    rows.append(
        (
            "multibody FMU, one coach (4 axles)",
            *time_calls(multibody, multibody_parameters(coach()), 4, steps),
        )
    )
    many = train(coaches)
    label = f"multibody FMU, {coaches}-coach train ({many.n_axles} axles)"
    rows.append((label, *time_calls(multibody, multibody_parameters(many), many.n_axles, steps)))
    rows.append(
        ("pythonfmu floor (a slave doing nothing, 2 axles)", *time_calls(build_floor(), {}, 2, steps))
    )
    return rows


def build_fmus(tree: str | None) -> tuple[str, str]:
    """The vehicle and multibody FMUs built from this checkout, or from `tree` (in a subprocess
    with that checkout's code first on the path and its own build cache)."""
    if tree is None:
        from cosim.build import build_fmu

        return str(build_fmu("vehicle")), str(build_fmu("multibody_vehicle"))
    links = Path(tempfile.mkdtemp(prefix="vehicle_costs_tree_"))
    (links / "vbi_fmus").symlink_to(Path(tree).resolve() / "fmus")
    code = (
        f"import sys; sys.path[:0] = [{str(Path(tree).resolve())!r}, {str(links)!r}]; "
        "from cosim.build import build_fmu; print(build_fmu('vehicle')); print(build_fmu('multibody_vehicle'))"
    )
    env = dict(os.environ, COSIM_CACHE=str(links / "cache"))
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env)
    vehicle, multibody = out.stdout.split()[-2:]
    return vehicle, multibody


def paired(against: str, steps: int, coaches: int, repeats: int) -> dict[str, list[tuple]]:
    """Medians of `repeats` alternated subprocess runs with the FMUs of `against` and of this tree
    (one process each: pythonfmu FMUs of two builds cannot share one, their modules collide)."""
    fmus = {"before": build_fmus(against), "after": build_fmus(None)}
    runs: dict[str, list[list]] = {"before": [], "after": []}
    for _ in range(repeats):
        for label, (vehicle, multibody) in fmus.items():
            with tempfile.NamedTemporaryFile(suffix=".json") as out:
                command = [sys.executable, __file__, "--vehicle-fmu", vehicle, "--multibody-fmu", multibody]
                command += ["--steps", str(steps), "--coaches", str(coaches), "--json", out.name]
                subprocess.run(command, check=True, capture_output=True)
                runs[label].append(json.loads(Path(out.name).read_text()))
    return {
        label: [
            (rows[0][k][0], *(statistics.median(r[k][j] for r in rows) for j in (1, 2, 3)))
            for k in range(len(rows[0]))
        ]
        for label, rows in runs.items()
    }


def print_rows(rows: list[tuple], coaches: int) -> None:
    print(f"{'FMU':52s} {'step µs':>9s} {'doStep µs':>10s} {'get/set state µs':>17s}")
    for name, step, do, state in rows:
        print(f"{name:52s} {step:9.1f} {do:10.1f} {state:17.1f}")
    car, one, trained, floor = rows
    print(
        f"Example 2 car above the floor, set+doStep+get: {car[1] - floor[1]:.1f} µs; doStep: "
        f"{car[2] - floor[2]:.1f} µs; state: {car[3] - floor[3]:.1f} µs"
    )
    print(f"train / one coach, set+doStep+get: {trained[1] / one[1]:.2f}; doStep: {trained[2] / one[2]:.2f}")
    print(
        f"train / Example 2 car, set+doStep+get: {trained[1] / car[1]:.2f}; doStep: {trained[2] / car[2]:.2f}"
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicle-fmu")
    parser.add_argument("--multibody-fmu")
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--coaches", type=int, default=20)
    parser.add_argument("--against", help="a checkout of the code before: its FMUs measured in the same run")
    parser.add_argument("--repeats", type=int, default=3, help="alternated runs with --against")
    parser.add_argument("--json", type=Path, help="write the rows as JSON")
    args = parser.parse_args(argv)
    if args.against:
        result = paired(args.against, args.steps, args.coaches, args.repeats)
        for label in ("before", "after"):
            print(
                f"{label} ({args.against if label == 'before' else 'this tree'}), medians of {args.repeats}:"
            )
            print_rows(result[label], args.coaches)
        print("after / before, set+doStep+get and doStep:")
        for b, a in zip(result["before"], result["after"]):
            print(f"  {a[0]:52s} {a[1] / b[1]:.2f} {a[2] / b[2]:.2f}")
        return
    vehicle = args.vehicle_fmu or build_fmus(None)[0]
    multibody = args.multibody_fmu or build_fmus(None)[1]
    rows = measure(vehicle, multibody, args.steps, args.coaches)
    if args.json:
        args.json.write_text(json.dumps(rows))
    print_rows(rows, args.coaches)


if __name__ == "__main__":
    main()
