"""Per-step cost of result recording and the contact monitor, alone, old tree against new.

    python benchmarks/recording_cost.py [TREE ...]   # a cosim source tree per argument (default: this one)

What `cosim run` does after each step besides the master: `Recorder.log_step` and `.sample`
(and, in trees before the chunked monitor, `ContactMonitor.sample`), then once at the end
`Recorder.close` (the store flushed, results.csv and steps.csv written) and `ContactMonitor.summary`.
The columns and the monitor's wheels are those the scenario layer plans for two systems: Example 2
on ballast (`scenarios/paper_example2.toml`, case `moving_vehicle_ballast`: 13 columns, 2 wheels,
two support crossings per wheel) and a 20-coach train as one multibody FMU on a 3-span bridge
(`train_cost.coach_train`: 80 contacts). The FMUs are stand-ins that serve each step's values from a
table (forces around the static loads, in contact), so only the recording is measured; their own
cost (the same reads without a recorder) is measured and subtracted. CPU time
(`time.process_time`), each tree in a subprocess of its own, alternately, `--rounds` times; medians.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, sys, tempfile, time
sys.path.insert(0, sys.argv[1])
sys.path.insert(1, sys.argv[2])
import numpy as np
import cosim
from cosim.contact_summary import ContactMonitor
from cosim.results import Recorder
from cosim.scenario.loader import load_scenario
from cosim.scenario.system import plan_system
from cosim.statistics import StepStats

system, steps = sys.argv[3], int(sys.argv[4])
if system == "example2":
    doc = load_scenario(sys.argv[2] + "/../scenarios/paper_example2.toml")
    case = doc.case("moving_vehicle_ballast")
else:
    from train_cost import coach_train
    doc = load_scenario(coach_train(20, steps))
    case = doc.cases[0]
plan = plan_system(case, doc.source)
h, t0 = plan.scenario.simulation.dt, plan.scenario.simulation.start_time
rng = np.random.default_rng(0)
table = rng.normal(size=(steps + 1, len(plan.columns)))
for j, c in enumerate(plan.columns):
    if ".force[" in c.name or ".static_load[" in c.name:
        table[:, j] = 1.0e5 * (1.0 + 0.1 * table[:, j]) if ".force[" in c.name else 1.0e5
    elif ".in_contact[" in c.name:
        table[:, j] = 1.0

class Group:
    def __init__(self, columns):
        self.columns = np.array(columns, dtype=np.intp)
    def read_into(self, out):
        np.take(table[clock[0]], self.columns, out=out)

class Instance:
    def __init__(self, name):
        self.column_of = {c.variable: j for j, c in enumerate(plan.columns) if c.instance == name}
    def group(self, names):
        return Group([self.column_of[v] for v in names])

clock = [0]
instances = {name: Instance(name) for name in dict.fromkeys(c.instance for c in plan.columns)}
stats = [StepStats(k, t0 + k * h, 3, 0.4, 1e-13, 2, True) for k in range(steps + 1)]
chunked = hasattr(ContactMonitor, "follow")
folder = tempfile.mkdtemp(prefix="recording-cost-")
cpu = time.process_time()
monitor = ContactMonitor(plan)
recorder = Recorder(plan.columns, instances, steps, plan.scenario.output.decimation, folder)
if chunked:
    monitor.follow(recorder)
recorder.sample(0, t0)
if not chunked:
    monitor.sample(0, t0, recorder.values)
for k in range(1, steps + 1):
    clock[0] = k
    t = t0 + k * h
    recorder.log_step(stats[k])
    recorder.sample(k, t)
    if not chunked:
        monitor.sample(k, t, recorder.values)
loop = time.process_time() - cpu
end = time.process_time()
recorder.close()
summary = monitor.summary()
end = time.process_time() - end
# the stand-ins' own cost: the same reads, no recorder
groups = [inst.group(list(inst.column_of)) for inst in instances.values()]
buffers = [np.zeros(len(g.columns)) for g in groups]
own = time.process_time()
for k in range(1, steps + 1):
    clock[0] = k
    for g, b in zip(groups, buffers):
        g.read_into(b)
own = time.process_time() - own
print(json.dumps({"us_per_step": 1e6 * (loop - own) / steps, "end_us_per_step": 1e6 * end / steps,
                  "total_us_per_step": 1e6 * (loop - own + end) / steps,
                  "columns": len(plan.columns), "wheels": len(monitor.wheels),
                  "impulses": sum(len(w["impulses"]) for w in summary["wheels"])}))
"""

STEPS = {"example2": 8000, "train": 2000}


def measure(tree: str, system: str, steps: int) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, tree, str(HERE), system, str(steps)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", default=[str(HERE.parent)])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--systems", nargs="*", default=list(STEPS))
    parser.add_argument("--scale", type=float, default=1.0, help="multiplies the steps of each system")
    args = parser.parse_args(argv)
    for system in args.systems:
        steps = max(int(STEPS[system] * args.scale), 1)
        runs: dict[str, list[dict]] = {t: [] for t in args.trees}
        for _ in range(args.rounds):
            for tree in args.trees:
                runs[tree].append(measure(tree, system, steps))
        med = {
            t: {
                k: statistics.median(r[k] for r in rs)
                for k in ("us_per_step", "end_us_per_step", "total_us_per_step")
            }
            for t, rs in runs.items()
        }
        first = runs[args.trees[0]][0]
        print(
            f"{system}: {steps} steps, {first['columns']} columns, {first['wheels']} wheels, {first['impulses']} impulses"
        )
        for tree, m in med.items():
            print(
                f"  {tree}: {m['us_per_step']:.2f} µs per step in the loop + {m['end_us_per_step']:.2f} at the end "
                f"= {m['total_us_per_step']:.2f} (medians of {len(runs[tree])})"
            )
        if len(args.trees) == 2:
            a, b = args.trees
            for key in ("us_per_step", "end_us_per_step", "total_us_per_step"):
                print(f"  ratio {a} / {b}, {key}: {med[a][key] / med[b][key]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
