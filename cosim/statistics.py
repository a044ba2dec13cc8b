"""Counters of the coupling: per-FMU call counts and times, per-step iteration records, run summary."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

CALL_KINDS = ("do_step", "get", "set", "get_state", "set_state", "free_state", "setup")


class CallCounter:
    """Calls and seconds of one kind of FMI call: the hot paths add to it without a method call."""

    __slots__ = ("calls", "seconds")

    def __init__(self) -> None:
        self.calls = 0
        self.seconds = 0.0


class CallStats:
    """Number of calls and seconds spent in each kind of FMI call of one FMU instance.

    Every call is counted and timed (perf_counter around the raw call: the seconds include the
    ctypes call itself, not the Python that prepares it). `counter(kind)` is the running
    `CallCounter` of a kind, which the FMU wrapper keeps to `tally` its calls without a look-up.
    """

    __slots__ = ("_counters", "total_seconds", "runtime")

    def __init__(self, runtime: str | None = None) -> None:
        self._counters = {kind: CallCounter() for kind in CALL_KINDS}
        self.total_seconds = 0.0  # sum of the seconds, kept running (read twice per step by the master)
        self.runtime = runtime  # how the calls were made: "in-process" or "binary" (cosim.fmu)

    def counter(self, kind: str) -> CallCounter:
        return self._counters[kind]

    def add(self, kind: str, seconds: float) -> None:
        self.tally(self._counters[kind], seconds)

    def tally(self, counter: CallCounter, seconds: float) -> None:
        """Count one call of `seconds` on a counter of these statistics (the hot paths hold theirs)."""
        counter.calls += 1
        counter.seconds += seconds
        self.total_seconds += seconds

    @property
    def calls(self) -> dict[str, int]:
        """Calls per kind (a new dict)."""
        return {kind: c.calls for kind, c in self._counters.items()}

    @property
    def seconds(self) -> dict[str, float]:
        """Seconds per kind (a new dict)."""
        return {kind: c.seconds for kind, c in self._counters.items()}

    def as_dict(self) -> dict:
        out = {"calls": dict(self.calls), "seconds": dict(self.seconds)}
        if self.runtime is not None:
            out["runtime"] = self.runtime
        return out


@dataclass(slots=True)
class StepStats:
    """What one accepted communication step cost and how well it converged.

    `residual` is the scaled max norm of the last fixed-point residual (1 = at the tolerance);
    `compatibility` the Eq. 21 norm in metres (NaN without pairs). `wall_seconds` is the whole
    step, `fmu_seconds` the part spent inside FMU calls; the rest is the master's overhead.
    """

    step: int
    time: float
    iterations: int
    residual: float
    compatibility: float = math.nan
    rollbacks: int = 0
    converged: bool = False
    accepted_unconverged: bool = False
    wall_seconds: float = 0.0
    fmu_seconds: float = 0.0

    @property
    def overhead_seconds(self) -> float:
        return max(self.wall_seconds - self.fmu_seconds, 0.0)

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass
class RunStatistics:
    """Accumulates StepStats into the numbers of the run summary (without keeping every step)."""

    steps: int = 0
    iterations: int = 0
    max_iterations: int = 0
    max_residual: float = 0.0
    max_compatibility: float = math.nan
    rollbacks: int = 0
    unconverged_steps: int = 0
    wall_seconds: float = 0.0
    fmu_seconds: float = 0.0
    unconverged_times: list[float] = field(default_factory=list)

    def record(self, stats: StepStats) -> None:
        """Add one step (comparisons where max() was: max(a, b) is b only if b > a, NaN never wins)."""
        self.steps += 1
        iterations, residual, compatibility = stats.iterations, stats.residual, stats.compatibility
        self.iterations += iterations
        if iterations > self.max_iterations:
            self.max_iterations = iterations
        if residual > self.max_residual:
            self.max_residual = residual
        if compatibility == compatibility:  # not NaN
            largest = self.max_compatibility
            if largest != largest or compatibility > largest:
                self.max_compatibility = compatibility
        self.rollbacks += stats.rollbacks
        if not stats.converged:
            self.unconverged_steps += 1
            if len(self.unconverged_times) < 100:
                self.unconverged_times.append(stats.time)
        self.wall_seconds += stats.wall_seconds
        self.fmu_seconds += stats.fmu_seconds

    def summary(self, call_stats: dict[str, CallStats]) -> dict:
        overhead = max(self.wall_seconds - self.fmu_seconds, 0.0)
        return {
            "steps": self.steps,
            "mean_iterations": self.iterations / self.steps if self.steps else 0.0,
            "max_iterations": self.max_iterations,
            "max_residual": self.max_residual,
            "max_compatibility": self.max_compatibility,
            "rollbacks": self.rollbacks,
            "unconverged_steps": self.unconverged_steps,
            "unconverged_times": list(self.unconverged_times),
            "wall_seconds": self.wall_seconds,
            "fmu_seconds": self.fmu_seconds,
            "master_overhead_seconds": overhead,
            "master_overhead_per_iteration_us": 1e6 * overhead / self.iterations if self.iterations else 0.0,
            "master_overhead_ratio": overhead / self.fmu_seconds if self.fmu_seconds > 0 else math.nan,
            "instances": {name: stats.as_dict() for name, stats in call_stats.items()},
        }
