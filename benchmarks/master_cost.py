"""The master's own work per iteration, measured with instances that cost nothing.

Two stand-in instances with the interface the master uses (`FmuInstance`/`VariableGroup`: value
buffers, get/set, doStep, state save/restore) and the shape of Example 2: a "car" with 2 road
inputs and 16 outputs (wheel positions, contact forces, contact displacements, 10 more), a
"bridge" with 4 inputs (positions and forces) and 6 outputs (2 contact displacements, 4 more),
coupled Gauss–Seidel with the linear predictor, the Eq. 21 pairs and the acceleration of
`--acceleration` (aitken, the reference figure; iqn_ils is the default coupling; constant). Their
"physics" is a linear contraction (the bridge displacement is a flexibility times the force, the
force a stiffness times the penetration): a step takes 2 (IQN-ILS), 3 (Aitken) or 4–5 (constant)
iterations, so per-step work weighs most in the IQN-ILS figure. Every FMI-like call is a few
Python operations; their own cost (the same calls without the master) is measured after the run
and subtracted, so the time per iteration is the master's. Measured is the
process's CPU time (`time.process_time`), which a machine shared with other jobs inflates less
than the wall time.

    python benchmarks/master_cost.py [TREE ...]   # a cosim source tree per argument (default: this one)

Each tree runs in a subprocess of its own, alternately, `--rounds` times; medians are printed.
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = r"""
import json, math, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
import cosim
from cosim.coupling import Connection
from cosim.master import CouplingOptions, Master, Tolerance
from cosim.statistics import CallStats

class Var:
    def __init__(self, causality):
        self.causality, self.variability = causality, "continuous" if causality != "parameter" else "tunable"

class Group:
    def __init__(self, inst, names):
        self.inst, self.names = inst, tuple(names)
        index = [inst.names.index(n) for n in names]
        contiguous = index == list(range(index[0], index[0] + len(index)))
        self.index = slice(index[0], index[-1] + 1) if contiguous else np.array(index, dtype=np.intp)
        self.view = np.zeros(len(names)) if inst.inputs_of(names) else None
    def __len__(self):
        return len(self.names)
    def flush(self):
        self.inst.values[self.index] = self.view
    def set(self, values):
        self.inst.values[self.index] = values
    def get(self):
        return self.inst.values[self.index]
    def read_into(self, out):
        out[:] = self.inst.values[self.index]

class Stub:
    input_timing = "end_of_step"
    can_iterate = True
    def __init__(self, name, inputs, outputs, step):
        self.name, self.inputs, self.names = name, list(inputs), list(inputs) + list(outputs)
        self.values = np.zeros(len(self.names))
        self.stats = CallStats()
        self._step, self._saved = step, None
        self.path = type("P", (), {"name": name + ".fmu"})()
    def inputs_of(self, names):
        return all(n in self.inputs for n in names)
    def variable(self, name):
        return Var("input" if name in self.inputs else "output")
    def group(self, names):
        return Group(self, names)
    def do_step(self, t, h, rollback):
        self._step(self.values, t + h)
    def save_state(self):
        self._saved = self.values.copy()
    def restore_state(self):
        self.values[:] = self._saved
    def enter_initialization(self, *a):
        pass
    def exit_initialization(self, *a):
        pass
    def terminate(self):
        pass

def car_step(v, t):  # inputs road_w[0..1]; outputs wheel_x, force, contact_z, 10 body values
    x, r = 83.3 * t, 1e-3 * math.sin(t)
    w0, w1 = v[0], v[1]
    v[2:8] = (x, 2.6e5 + 1.2e7 * (w0 - r), x - 15.48, 2.6e5 + 1.2e7 * (w1 - r), w0, w1)  # rigid contact

def bridge_step(v, t):  # inputs x[0], F[0], x[1], F[1]; outputs w[0], w[1], 4 more
    f0, f1 = v[1], v[3]
    v[4:6] = (-2.0e-8 * f0 - 1.0e-8 * f1, -1.0e-8 * f0 - 2.0e-8 * f1)

car_out = ["wheel_x[0]", "contact_force[0]", "wheel_x[1]", "contact_force[1]", "contact_z[0]", "contact_z[1]"] + [f"b{i}" for i in range(10)]
car = Stub("car", ["road_w[0]", "road_w[1]"], car_out, car_step)
bridge = Stub("bridge", ["contact_x[0]", "contact_force[0]", "contact_x[1]", "contact_force[1]"], ["contact_w[0]", "contact_w[1]", "m0", "m1", "m2", "m3"], bridge_step)
conns = []
for k in range(2):
    conns += [Connection("car", f"wheel_x[{k}]", "bridge", f"contact_x[{k}]", "position"),
              Connection("car", f"contact_force[{k}]", "bridge", f"contact_force[{k}]", "force"),
              Connection("bridge", f"contact_w[{k}]", "car", f"road_w[{k}]", "displacement")]
options = CouplingOptions(
    order=["car", "bridge"], acceleration=sys.argv[3],
    tolerances={"displacement": Tolerance(atol=1e-14), "force": Tolerance(atol=1e-4, rtol=1e-10), "position": Tolerance(atol=1e-9)},
    compatibility=[("car", "contact_z[0]", "bridge", "contact_w[0]"), ("car", "contact_z[1]", "bridge", "contact_w[1]")],
    compatibility_tol=1e-12,
    guarded_outputs={"car": [f"b{i}" for i in range(10)], "bridge": ["m0", "m1", "m2", "m3"]},
)
master = Master([car, bridge], conns, [], options)
master.initialize(0.0, 1e-4)
n = int(sys.argv[2])
start, cpu = time.perf_counter(), time.process_time()
for _ in range(n):
    master.step()
wall, cpu = time.perf_counter() - start, time.process_time() - cpu
s = master.summary()
iterations = int(round(s["mean_iterations"] * n))
# the stand-ins' own cost: the calls one iteration makes of them, without the master
g_car_in, g_car_out = car.group(["road_w[0]", "road_w[1]"]), car.group(car_out)
g_br_in = bridge.group(bridge.inputs)
g_br_out = bridge.group(["contact_w[0]", "contact_w[1]", "m0", "m1", "m2", "m3"])
o_car, o_br = np.zeros(16), np.zeros(6)
car.save_state(); bridge.save_state()
stub = time.process_time()
for _ in range(iterations):
    car.restore_state(); bridge.restore_state()
    g_car_in.flush(); car.do_step(0.0, 1e-4, True); g_car_out.read_into(o_car)
    g_br_in.flush(); bridge.do_step(0.0, 1e-4, True); g_br_out.read_into(o_br)
stub = time.process_time() - stub
print(json.dumps({"tree": sys.argv[1], "us_per_iteration": 1e6 * (cpu - stub) / iterations,
                  "stub_us_per_iteration": 1e6 * stub / iterations,
                  "wall_us_per_iteration": 1e6 * wall / (s["mean_iterations"] * n),
                  "us_per_step": 1e6 * wall / n, "mean_iterations": s["mean_iterations"],
                  "max_residual": s["max_residual"]}))
"""


def measure(tree: str, steps: int, acceleration: str = "aitken") -> dict:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, tree, str(steps), acceleration],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*", default=[str(HERE.parent)])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument(
        "--acceleration", default="aitken", help="aitken (the reference figure), iqn_ils (the default), ..."
    )
    args = parser.parse_args(argv)
    runs: dict[str, list[dict]] = {t: [] for t in args.trees}
    for _ in range(args.rounds):
        for tree in args.trees:
            runs[tree].append(measure(tree, args.steps, args.acceleration))
    medians = {t: statistics.median(r["us_per_iteration"] for r in rs) for t, rs in runs.items()}
    least = {t: min(r["us_per_iteration"] for r in rs) for t, rs in runs.items()}
    for tree, rs in runs.items():
        each = ", ".join(format(r["us_per_iteration"], ".1f") for r in rs)
        print(
            f"{tree}: {medians[tree]:.2f} µs per iteration (median of {len(rs)}, least {least[tree]:.2f}; "
            f"{rs[0]['mean_iterations']:.3f} iterations per step; all: {each})"
        )
    if len(args.trees) == 2:
        a, b = args.trees
        print(
            f"ratio {b} / {a}: {medians[b] / medians[a]:.3f} (medians), {least[b] / least[a]:.3f} (least: "
            "the figure a machine shared with other jobs inflates least)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
