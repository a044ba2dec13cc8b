"""The co-simulation master: couples FMU instances step by step with a chosen scheme.

    master = Master(instances, connections, signals, options)
    master.initialize(start_time, step_size)   # init mode, initial algebraic loop, exit init
    master.run(stop_time, on_step=callback)    # or master.step() repeatedly
    master.summary(); master.terminate()

See docs/master-api.md for the contract and cosim/schemes/base.py for the acceptance rule.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from time import perf_counter

from cosim.acceleration import Acceleration
from cosim.connections import Connection, SignalSource
from cosim.convergence import Tolerance
from cosim.coupling import CouplingGraph
from cosim.coupling_options import CouplingOptions
from cosim.errors import ConfigurationError, FmuError
from cosim.fmu import FmuInstance, VariableGroup
from cosim.schemes import SCHEMES, CouplingScheme
from cosim.statistics import RunStatistics, StepStats

__all__ = ["Master", "CouplingOptions", "Tolerance", "StepStats"]

log = logging.getLogger("cosim.master")


class Master:
    """Couples FMU instances through connections and signals with the scheme of `options`."""

    def __init__(
        self,
        instances: Sequence[FmuInstance],
        connections: Sequence[Connection],
        signals: Sequence[SignalSource] = (),
        options: CouplingOptions | None = None,
    ):
        self.options = options or CouplingOptions()
        opts = self.options
        self.instances = {inst.name: inst for inst in instances}
        self._instance_list = list(self.instances.values())
        order = list(opts.order) if opts.order is not None else [inst.name for inst in instances]
        if sorted(order) != sorted(self.instances):
            raise ConfigurationError(f"order {order} must list every instance once: {sorted(self.instances)}")
        if opts.iterative:
            for inst in instances:
                if not inst.can_iterate:
                    raise FmuError(
                        f"instance {inst.name!r} ({inst.path.name}) does not declare canGetAndSetFMUstate; "
                        f"an iterative {opts.scheme} scheme needs to roll it back. Use iterative=False or "
                        "an FMU that can save and restore its state."
                    )
        for a, _, b, _ in opts.compatibility:
            for name in (a, b):
                if name not in self.instances:
                    raise ConfigurationError(f"compatibility pair names unknown instance {name!r}")
        extra: dict[str, list[str]] = {}
        for a, var_a, b, var_b in opts.compatibility:
            extra.setdefault(a, []).append(var_a)
            extra.setdefault(b, []).append(var_b)
        for name, variables in opts.guarded_outputs.items():
            if name not in self.instances:
                raise ConfigurationError(f"guarded_outputs names unknown instance {name!r}")
            extra.setdefault(name, []).extend(variables)
        self.graph = CouplingGraph(instances, connections, signals, extra)
        self.scheme: CouplingScheme = SCHEMES[(opts.scheme, opts.iterative)](self.graph, opts)
        self.statistics = RunStatistics()
        self.initial_stats: StepStats | None = None
        self.time = math.nan
        self.step_size = math.nan
        self.steps = 0
        self._start_time = math.nan
        self._anchor = (math.nan, 0)  # (time, step count) from which uniform steps are counted

    # ---------------------------------------------------------------- running

    def initialize(
        self, start_time: float = 0.0, step_size: float = 1e-3, stop_time: float | None = None
    ) -> StepStats:
        """setupExperiment/enterInitializationMode, the initial algebraic loop, exitInitializationMode."""
        if not step_size > 0:
            raise ConfigurationError(f"step_size must be > 0, got {step_size}")
        for inst in self.scheme.instances:
            inst.enter_initialization(start_time, stop_time)
        self.initial_stats = self.scheme.initialize(start_time)
        for inst in self.scheme.instances:
            inst.exit_initialization(start_time)
        self.scheme.accept_initial(start_time)
        self.time = self._start_time = start_time
        self.step_size = step_size
        self._anchor = (start_time, 0)
        return self.initial_stats

    def step(self, step_size: float | None = None) -> StepStats:
        """One communication step (of `step_size`, default the initialized one)."""
        if math.isnan(self.time):
            raise ConfigurationError("call Master.initialize() before step()")
        h = self.step_size if step_size is None else step_size
        instances = self._instance_list
        fmu_before = 0.0  # _fmu_seconds(), inlined here and below: the master's own work per step
        for inst in instances:
            fmu_before += inst.stats.total_seconds
        wall = perf_counter()
        stats = self.scheme.step(self.time, h, self.steps + 1)
        stats.wall_seconds = perf_counter() - wall
        fmu_after = 0.0
        for inst in instances:
            fmu_after += inst.stats.total_seconds
        stats.fmu_seconds = fmu_after - fmu_before
        self.steps += 1
        if h == self.step_size:
            anchor_time, anchor_steps = self._anchor
            self.time = anchor_time + (self.steps - anchor_steps) * h  # no drift from summing h
        else:
            self.time = self.time + h
            self._anchor = (self.time, self.steps)
        stats.time = self.time
        self.statistics.record(stats)
        return stats

    def run(self, stop_time: float, on_step: Callable[[float, StepStats], None] | None = None) -> dict:
        """Step until `stop_time` (the last step shortened if needed); returns summary()."""
        h = self.step_size
        while stop_time - self.time > 1e-9 * h:
            remaining = stop_time - self.time
            stats = self.step(None if remaining >= h * (1 - 1e-9) else remaining)
            if on_step is not None:
                on_step(self.time, stats)
        return self.summary()

    def read(self, outputs: VariableGroup | Sequence[VariableGroup]):
        """Current values of one group (an array) or of several (a list of arrays)."""
        if isinstance(outputs, VariableGroup):
            return outputs.get()
        return [group.get() for group in outputs]

    def terminate(self) -> None:
        """Terminate and free every instance (safe to call after an error, and twice)."""
        for inst in self.instances.values():
            inst.terminate()

    # ---------------------------------------------------------------- results

    def summary(self) -> dict:
        """Steps, iterations, residuals, rollbacks, unconverged steps, FMU call statistics, overhead."""
        out = self.statistics.summary({name: inst.stats for name, inst in self.instances.items()})
        out["scheme"] = self.scheme.name
        out["acceleration"] = type(self.scheme.acceleration).__name__
        out["initialization"] = self.initial_stats.as_dict() if self.initial_stats else None
        return out

    @property
    def acceleration(self) -> Acceleration:
        return self.scheme.acceleration

    def __enter__(self) -> Master:
        return self

    def __exit__(self, *exc) -> None:
        self.terminate()
