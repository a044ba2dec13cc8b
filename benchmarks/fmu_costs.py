"""What one call of the bridge FMU costs, per kind of call, and how it grows with contacts.

    python benchmarks/fmu_costs.py              # Example 2, trains, whole process vs monolithic
    python benchmarks/fmu_costs.py --quick      # short runs (under a minute)
    python benchmarks/fmu_costs.py --only calls --json out.json
    python benchmarks/fmu_costs.py --against /tmp/before   # and the code of another checkout,
                                                            # alternated in the same run

Not a test. Four figures, each a ratio of runs made in this one process (the machine is shared):

1. `calls`: per-call cost (µs) of the bridge FMU's doStep, getReal, setReal, get/set/free FMU state
   through the master (`cosim.master.Master`, FMPy, pythonfmu) on Example 2 on ballast, and the
   same inside the physics core alone (`BridgeModel.step`, `get_state`/`set_state`), against the
   banded solve of the step (LAPACK dpbtrs, the physics floor) measured in the same run.
2. `contacts`: bridge doStep per call for one car (4 contacts) and a 20-coach train (80 contacts)
   on a 3-span bridge, and the cost per contact per iteration (difference / 76 / iterations).
3. `process`: Example 2 on ballast as a whole process (`python -m cosim run`) against
   `benchmarks/monolithic.py` as a whole process (interpreter start, imports, solve), medians of
   paired runs: wall seconds and CPU seconds (user + system of the child, steadier when the
   machine is loaded).
4. `transfers`: CPU µs per call of the car's and the bridge's get/set of the coupled Reals and
   save/restore of their states on Example 2 (the groups the master lays out), and per step.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _use_tree(tree: str) -> None:
    """Import `cosim` and `vbi_fmus` from another checkout (`--tree`, the "before" of `--against`)."""
    links = Path(tempfile.mkdtemp(prefix="fmu_costs_tree_"))
    (links / "vbi_fmus").symlink_to(Path(tree).resolve() / "fmus")
    sys.path[:0] = [str(Path(tree).resolve()), str(links)]


if "--tree" in sys.argv:
    _use_tree(sys.argv[sys.argv.index("--tree") + 1])
sys.path.insert(0, str(Path(__file__).resolve().parent))

import systems  # noqa: E402
from measure import CoupledSystem, close_run, tolerance_options  # noqa: E402

from cosim.master import Master  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
WARM_UP = 20  # steps before timing
KINDS = ("do_step", "get", "set", "get_state", "set_state", "free_state")
COACH_LENGTH = 25.0  # m, a 20-coach train is 500 m
COACH_AXLES = [2.5, 0.0, -17.5, -20.0]  # four axles per coach (two bogies), front axle first


def bridge_calls(doc: dict, steps: int, bridge: str = "bridge", **overrides) -> dict:
    """Per-call µs of every FMI call kind of the bridge instance over `steps` coupled steps (after
    WARM_UP steps: the one-time factorisation and round-off self-check are not per-step costs)."""
    system = CoupledSystem(doc)
    instances = system.plan.instantiate()
    master = None
    try:
        master = Master(instances, system.plan.connections, system.plan.signals, system.options(**overrides))
        master.initialize(system.case.scenario.simulation.start_time, system.dt)
        inst = {i.name: i for i in instances}[bridge]
        for _ in range(WARM_UP):  # the first step size's factorisation and round-off self-check
            master.step()
        calls0, seconds0 = dict(inst.stats.calls), dict(inst.stats.seconds)
        iterations = 0
        start = time.perf_counter()
        for _ in range(steps):
            iterations += master.step().iterations
        wall = time.perf_counter() - start
        out = {
            "steps": steps,
            "iterations_per_step": iterations / steps,
            "wall_per_step_us": 1e6 * wall / steps,
        }
        for kind in KINDS:
            n = inst.stats.calls[kind] - calls0[kind]
            s = inst.stats.seconds[kind] - seconds0[kind]
            out[f"{kind}_calls_per_step"] = n / steps
            out[f"{kind}_us"] = 1e6 * s / n if n else float("nan")
        out["bridge_per_step_us"] = sum(1e6 * (inst.stats.seconds[k] - seconds0[k]) for k in KINDS) / steps
        return out
    finally:
        close_run(master, instances)


def core_costs(repeats: int = 2000, n_contacts: int = 2) -> dict:
    """µs per call of the physics core alone on Example 2's bridge: step, get/set state, and the solve."""
    from vbi_fmus.bridge.vbi_bridge.parameters import BridgeParameters

    params = BridgeParameters(
        n_spans=1,
        span_length=(20.0,) * 5,
        EI=(7.025e10,) * 5,
        mass_per_length=(1.0e4,) * 5,
        n_elements=20,
        n_contacts=n_contacts,
        ballast="constant",
        ballast_stiffness=124.05e6,
        irregularity="harmonic",
        irregularity_amplitude=5e-3,
        irregularity_wavelength=1.0,
    )
    model = params.build()
    h = 1e-4
    x = np.linspace(-1.0, 19.0, n_contacts)  # one off the bridge
    force = np.full(n_contacts, 1e5)
    model.initialize(x, force)
    model.step(h, x + 1e-3, force)
    state = model.get_state()
    factor = model.integrator.effective_factor(h)
    rhs = np.ones(model.beam.n_free)

    def per_call(function) -> float:
        best = []
        for _ in range(5):
            t0 = time.perf_counter()
            for _ in range(repeats):
                function()
            best.append((time.perf_counter() - t0) / repeats)
        return 1e6 * min(best)

    k = [0]

    def step():
        k[0] += 1
        model.step(h, x + 1e-3 * k[0], force)

    return {
        "n_contacts": n_contacts,
        "step_us": per_call(step),
        "get_state_us": per_call(model.get_state),
        "set_state_us": per_call(lambda: model.set_state(state)),
        "banded_solve_us": per_call(lambda: factor.solve(rhs)),
    }


def transfer_costs(repeats: int = 20000, steps: int = 500) -> dict:
    """CPU µs per call of the transfers and state calls of Example 2's car and bridge, through the
    groups the master lays out (its outputs read, its inputs sent) and `FmuInstance.save_state` /
    `restore_state`, in the runtime of this process ($COSIM_FMI_RUNTIME); and per step, with the
    calls per step of `steps` coupled steps (after WARM_UP). CPU time, minimum of 5 repeats: the
    machine is shared."""
    system = CoupledSystem(systems.example2())
    instances = system.plan.instantiate()
    master = None
    try:
        master = Master(instances, system.plan.connections, system.plan.signals, system.options())
        master.initialize(system.case.scenario.simulation.start_time, system.dt)
        for _ in range(WARM_UP):
            master.step()
        before = {i.name: dict(i.stats.calls) for i in instances}
        for _ in range(steps):
            master.step()
        per_step_calls = {
            i.name: {k: (n - before[i.name][k]) / steps for k, n in i.stats.calls.items()} for i in instances
        }
        out: dict = {}
        for inst in instances:
            ports = master.scheme.graph.ports[inst.name]
            outputs, inputs, values = ports.outputs, ports.inputs, np.zeros(len(ports.outputs))
            calls = {
                "get": lambda: outputs.read_into(values),
                "set": inputs.flush if inputs.view is not None else lambda: inputs.set(ports.input_buffer),
                "get_state": inst.save_state,
                "set_state": inst.restore_state,
            }
            inst.save_state()
            row: dict = {"runtime": inst.runtime}
            per_step = 0.0
            for kind, call in calls.items():
                best = math.inf
                for _ in range(5):
                    t0 = time.process_time()
                    for _ in range(repeats):
                        call()
                    best = min(best, time.process_time() - t0)
                row[f"{kind}_us"] = 1e6 * best / repeats
                row[f"{kind}_calls_per_step"] = per_step_calls[inst.name][kind]
                per_step += row[f"{kind}_us"] * row[f"{kind}_calls_per_step"]
            row["per_step_us"] = per_step
            out[inst.name] = row
        out["per_step_us"] = sum(row["per_step_us"] for row in out.values())
        return out
    finally:
        close_run(master, instances)


def coach_train(n_coaches: int, steps: int = 100, dt: float = 1e-3, speed: float = 20.0) -> dict:
    """`n_coaches` four-axle coaches (one vehicle FMU each) on a 3-span bridge, every axle on it."""
    run = speed * dt * steps
    span = (20 * COACH_LENGTH + run + 4.0) / 3
    doc = systems.train(n_coaches, axles=COACH_AXLES, n_elements=60, dt=dt, steps=steps, speed=speed)
    bridge = doc["bridge"]["parameters"]
    bridge.update(span_length=[span] * 3, EI=[5.0e10] * 3, mass_per_length=[1.2e4] * 3)
    front = 3 * span - run - 2.0
    for k, vehicle in enumerate(doc["vehicle"]):
        vehicle["front_axle_start"] = front - k * COACH_LENGTH
    return doc


def contacts_study(steps: int) -> dict:
    """Bridge cost per step and per contact, one coach vs 20 coaches, GS + IQN-ILS τ = 1e-10."""
    options = tolerance_options(1e-10)
    one = bridge_calls(coach_train(1, steps + WARM_UP), steps, **options)
    twenty = bridge_calls(coach_train(20, steps + WARM_UP), steps, **options)
    it = twenty["iterations_per_step"]
    per_contact = (twenty["do_step_us"] - one["do_step_us"]) / 76
    return {
        "one_coach": one,
        "twenty_coaches": twenty,
        "bridge_step_ratio": twenty["bridge_per_step_us"] / one["bridge_per_step_us"],
        "do_step_ratio": twenty["do_step_us"] / one["do_step_us"],
        "whole_step_ratio": twenty["wall_per_step_us"] / one["wall_per_step_us"],
        "do_step_us_per_contact": per_contact,
        "do_step_us_per_contact_per_iteration": per_contact * twenty["do_step_calls_per_step"] / it,
    }


def _cosim_command(tree: str | None) -> list[str]:
    """`python -m cosim` with this checkout's code, or another checkout's (`tree`)."""
    if tree is None:
        return [sys.executable, "-m", "cosim"]
    boot = (
        "import sys, runpy; sys.argv[0] = 'cosim'; "
        f"sys.path[:0] = [{str(Path(tree).resolve())!r}, {_tree_links(tree)!r}]; "
        "runpy.run_module('cosim', run_name='__main__', alter_sys=True)"
    )
    return [sys.executable, "-c", boot]


def _tree_links(tree: str) -> str:
    links = Path(tempfile.mkdtemp(prefix="fmu_costs_tree_"))
    (links / "vbi_fmus").symlink_to(Path(tree).resolve() / "fmus")
    return str(links)


def _children_cpu() -> float:
    """User + system CPU seconds of the waited-for child processes so far."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def process_study(repeats: int, against: str | None = None) -> dict:
    """Whole processes, paired: `python -m cosim run` of Example 2 on ballast vs the monolithic solve
    (and vs the same run with the code of `against`, if given)."""
    scenario = ROOT / "scenarios" / "paper_example2.toml"
    mono = (
        f"import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import systems, monolithic as mo; "
        "mo.solve(*systems.monolithic_example2(systems.example2()))"
    )
    runs: dict[str, list[float]] = {"cosim": [], "monolithic": [], "before": []}
    cpu: dict[str, list[float]] = {"cosim": [], "monolithic": [], "before": []}  # user + system
    with tempfile.TemporaryDirectory() as out:
        arguments = ["run", str(scenario), "--case", systems.EXAMPLE2_CASE, "--no-plots", "-q", "-o", out]
        commands = {"cosim": _cosim_command(None) + arguments, "monolithic": [sys.executable, "-c", mono]}
        if against is not None:
            commands["before"] = _cosim_command(against) + arguments
        for _ in range(repeats):
            for label, command in commands.items():
                cpu0 = _children_cpu()
                t0 = time.perf_counter()
                subprocess.run(command, cwd=ROOT, check=True, capture_output=True, env=os.environ.copy())
                runs[label].append(time.perf_counter() - t0)
                cpu[label].append(_children_cpu() - cpu0)
    result = {f"{k}_s": statistics.median(v) for k, v in runs.items() if v}
    result.update({f"{k}_cpu_s": statistics.median(v) for k, v in cpu.items() if v})
    result["ratio_to_monolithic"] = result["cosim_s"] / result["monolithic_s"]
    result["cpu_ratio_to_monolithic"] = result["cosim_cpu_s"] / result["monolithic_cpu_s"]
    if against is not None:
        result["before_to_monolithic"] = result["before_s"] / result["monolithic_s"]
        result["before_cpu_to_monolithic"] = result["before_cpu_s"] / result["monolithic_cpu_s"]
    result["runs"] = repeats
    return result


def _measure(only: list[str], quick: bool) -> dict:
    steps = 300 if quick else 2000
    result: dict = {}
    if "calls" in only:
        result["core"] = core_costs(300 if quick else 2000)
        result["core_80"] = core_costs(300 if quick else 1000, n_contacts=80)
        result["example2"] = bridge_calls(systems.example2(), steps)
    if "contacts" in only:
        result["contacts"] = contacts_study(50 if quick else 200)
    if "transfers" in only:
        result["transfers"] = transfer_costs(2000 if quick else 20000, 100 if quick else 500)
    return result


def _paired(only: list[str], quick: bool, against: str, repeats: int) -> dict:
    """The measurements of this checkout and of `against`, alternated in subprocesses; medians."""
    runs: dict[str, list[dict]] = {"after": [], "before": []}
    for _ in range(repeats):
        for label, tree in (("before", against), ("after", None)):
            with tempfile.NamedTemporaryFile(suffix=".json") as out:
                command = [sys.executable, __file__, "--only", *only, "--json", out.name]
                command += (["--quick"] if quick else []) + (["--tree", tree] if tree else [])
                subprocess.run(command, check=True, capture_output=True, env=os.environ.copy())
                runs[label].append(json.loads(Path(out.name).read_text()))
    return {label: _median_dicts(values) for label, values in runs.items()}


def _median_dicts(values: list):
    if isinstance(values[0], dict):
        return {k: _median_dicts([v[k] for v in values]) for k in values[0]}
    if isinstance(values[0], (int, float)):
        return statistics.median(values)
    return values[0]


def table(before: dict, after: dict) -> str:
    """The per-call table of the closing note: µs per call before/after and the ratio."""
    calls = {
        "doStep (Example 2)": "do_step",
        "getReal": "get",
        "setReal": "set",
        "getFMUstate": "get_state",
        "setFMUstate": "set_state",
        "freeFMUstate": "free_state",
    }
    rows = [(f"bridge {label}", ("example2", f"{kind}_us")) for label, kind in calls.items()]
    rows += [
        ("bridge, all calls per step (Example 2)", ("example2", "bridge_per_step_us")),
        ("core step, 2 contacts", ("core", "step_us")),
        ("core get_state", ("core", "get_state_us")),
        ("core set_state", ("core", "set_state_us")),
        ("core step, 80 contacts", ("core_80", "step_us")),
        ("banded solve (reference)", ("core", "banded_solve_us")),
        ("bridge doStep, 1 coach (4 contacts)", ("contacts", "one_coach", "do_step_us")),
        ("bridge doStep, 20 coaches (80 contacts)", ("contacts", "twenty_coaches", "do_step_us")),
        ("bridge per step, 1 coach", ("contacts", "one_coach", "bridge_per_step_us")),
        ("bridge per step, 20 coaches", ("contacts", "twenty_coaches", "bridge_per_step_us")),
        ("doStep per contact per iteration", ("contacts", "do_step_us_per_contact_per_iteration")),
    ]
    for name in ("car", "bridge"):
        for label, kind in (("getReal", "get"), ("setReal", "set"), ("getFMUstate", "get_state")):
            rows.append((f"{name} {label} (CPU)", ("transfers", name, f"{kind}_us")))
        rows.append((f"{name} setFMUstate (CPU)", ("transfers", name, "set_state_us")))
    rows.append(("car + bridge transfers and states per step (CPU)", ("transfers", "per_step_us")))
    lines = ["| µs per call | before | after | after/before |", "|---|---|---|---|"]
    for label, path in rows:
        try:
            a, b = before, after
            for key in path:
                a, b = a[key], b[key]
        except (KeyError, TypeError):
            continue
        lines.append(f"| {label} | {a:.1f} | {b:.1f} | {b / a:.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--only", nargs="*", default=["calls", "contacts", "transfers", "process"])
    parser.add_argument("--json", type=Path)
    parser.add_argument("--tree", help="measure another checkout's code (used by --against)")
    parser.add_argument("--against", help="a checkout of the code before: measured in the same run")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    measured = [k for k in args.only if k != "process"]
    if args.against:
        result = _paired(measured, args.quick, args.against, args.repeats) if measured else {}
    else:
        result = _measure(measured, args.quick)
    if "process" in args.only:
        result["process"] = process_study(1 if args.quick else args.repeats, args.against)
    print(json.dumps(result, indent=1))
    if args.against and measured:
        print(table(result["before"], result["after"]))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
