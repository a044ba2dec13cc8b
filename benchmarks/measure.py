"""Run one coupled system through the master and measure it: wall time, iterations, where the time went.

A `Measurement` is one run of the stepping loop (FMU loading and initialisation are not timed);
`median_of` repeats a run on fresh instances and keeps the run of median wall time.

Time shares of a run (they add up to the loop's wall time):
- `fmu_calls`: inside doStep/getReal/setReal (FMPy, pythonfmu and the models) during steps;
- `state`: inside get/set/free FMU state (the rollbacks of an iterative scheme);
- `master`: the master's own work in `Master.step` (predictor, sweeps, norms, acceleration);
- `output`: reading and storing the result columns after each step (`cosim.results.Recorder`);
- `loop`: the rest (the benchmark's own loop and timers).
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cosim.errors import ConvergenceError, FmuError
from cosim.master import CouplingOptions, Master, Tolerance
from cosim.results import Recorder
from cosim.scenario.loader import load_scenario
from cosim.scenario.system import plan_system

STATE_KINDS = ("get_state", "set_state", "free_state")


def tolerance_options(tol: float) -> dict[str, Any]:
    """Coupling tolerances of the benchmark at level `tol` (docs: benchmarks/README.md).

    The compatibility ε of Eq. 21 and every iterated displacement: `tol` metres (absolute, max
    norm); iterated forces (Jacobi only): `tol` relative; positions (exact, known): 1e-9 m.
    """
    return {
        "compatibility_tol": tol,
        "tolerances": {
            "displacement": Tolerance(atol=tol),
            "force": Tolerance(rtol=tol),
            "position": Tolerance(atol=1e-9),
            "rate": Tolerance(atol=tol / 1e-3),
        },
    }


@dataclass
class Measurement:
    """One run of the stepping loop."""

    label: str
    steps: int
    wall: float
    mean_iterations: float
    max_iterations: int
    converged: bool = True
    failure: str = ""
    shares: dict[str, float] = field(default_factory=dict)
    calls: dict[str, dict[str, int]] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    series: dict[str, np.ndarray] = field(default_factory=dict)
    time: np.ndarray | None = None
    contacts: int = 0

    @property
    def per_step(self) -> float:
        return self.wall / self.steps if self.steps else math.nan

    def as_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "steps": self.steps,
            "wall_s": self.wall,
            "per_step_us": 1e6 * self.per_step,
            "mean_iterations": self.mean_iterations,
            "max_iterations": self.max_iterations,
            "converged": self.converged,
            "failure": self.failure,
            "shares": self.shares,
            "contacts": self.contacts,
        }


def close_run(master: Master | None, instances: list) -> None:
    """Terminate the master (if it was built) and every instance, after a measured run or its error."""
    if master is not None:
        master.terminate()
    for inst in instances:
        inst.terminate()


class CoupledSystem:
    """A scenario dict prepared for repeated runs with different coupling options."""

    def __init__(self, doc: dict):
        self.doc = doc
        self.case = load_scenario(doc).cases[0]
        self.plan = plan_system(self.case, "<benchmark>")
        self.n_steps = self.case.scenario.n_steps
        self.dt = self.case.scenario.simulation.dt
        self.contacts = sum(len(v.axle_offsets) for v in self.case.scenario.vehicles)

    def options(self, **overrides: Any) -> CouplingOptions:
        opts = self.plan.coupling_options()
        opts.update(overrides)
        return CouplingOptions(**opts)

    def run(self, label: str, record: bool = True, steps: int | None = None, **overrides: Any) -> Measurement:
        """Load fresh instances, initialise, and time `steps` (default: all) steps."""
        instances = self.plan.instantiate()
        master = None
        try:
            master = Master(instances, self.plan.connections, self.plan.signals, self.options(**overrides))
            n = self.n_steps if steps is None else steps
            recorder = (
                Recorder(self.plan.columns, {i.name: i for i in instances}, n, 1, None) if record else None
            )
            master.initialize(self.case.scenario.simulation.start_time, self.dt)
            if recorder is not None:
                recorder.sample(0, master.time)
            before = {i.name: _copy_stats(i.stats) for i in instances}
            output = 0.0
            failure = ""
            done = 0
            start = time.perf_counter()
            try:
                # a diverging (explicit) run overflows inside the FMUs: it is reported, not warned about
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                    for k in range(1, n + 1):
                        stats = master.step()
                        done = k
                        if recorder is not None:
                            t0 = time.perf_counter()
                            recorder.log_step(stats)
                            recorder.sample(k, master.time)
                            output += time.perf_counter() - t0
            except ConvergenceError as exc:
                failure = (
                    f"no convergence at step {exc.step} (t = {exc.time:.4g} s) in {exc.iterations} iterations"
                )
            except FmuError as exc:  # e.g. an unstable explicit coupling feeding non-finite values
                failure = f"FMU refused step {done + 1}: {str(exc).splitlines()[0].split(': ', 1)[-1][:100]}"
            wall = time.perf_counter() - start
            summary = master.summary()
            m = Measurement(
                label,
                done,
                wall,
                summary["mean_iterations"],
                summary["max_iterations"],
                converged=not failure,
                failure=failure,
                summary=summary,
                contacts=self.contacts,
            )
            m.shares = _shares(instances, before, summary, wall, output)
            m.calls = {
                i.name: {k: i.stats.calls[k] - before[i.name][0][k] for k in i.stats.calls} for i in instances
            }
            if recorder is not None:
                m.series = recorder.series()
                m.time = recorder.time[: recorder.rows].copy()
            return m
        finally:
            close_run(master, instances)


def median_of(repeats: int, run: Callable[[], Measurement]) -> Measurement:
    """Run `repeats` times; the run of median wall time, with the spread of all runs in its summary."""
    runs = [run() for _ in range(max(1, repeats))]
    walls = [r.wall for r in runs]
    pick = sorted(runs, key=lambda r: r.wall)[len(runs) // 2]
    pick.summary = dict(pick.summary, repeat_walls=walls, median_wall=statistics.median(walls))
    pick.wall = statistics.median(walls)
    return pick


def timed(repeats: int, function: Callable[[], Any]) -> tuple[float, Any]:
    """(median wall seconds of `repeats` calls, the last call's result)."""
    walls, result = [], None
    for _ in range(max(1, repeats)):
        start = time.perf_counter()
        result = function()
        walls.append(time.perf_counter() - start)
    return statistics.median(walls), result


def _copy_stats(stats) -> tuple[dict, dict]:
    return dict(stats.calls), dict(stats.seconds)


def _shares(instances, before, summary: dict, wall: float, output: float) -> dict[str, float]:
    state = sum(inst.stats.seconds[k] - before[inst.name][1][k] for inst in instances for k in STATE_KINDS)
    fmu = summary["fmu_seconds"]
    parts = {
        "fmu_calls": fmu - state,
        "state": state,
        "master": summary["master_overhead_seconds"],
        "output": output,
    }
    parts["loop"] = max(wall - sum(parts.values()), 0.0)
    return {k: v / wall for k, v in parts.items()} if wall > 0 else parts
