"""One communication step of a coupling scheme: the template behind every scheme.

`CouplingScheme.step()` does the bookkeeping (predictor, state save/restore, convergence,
acceleration, statistics); a scheme only says which connection values it iterates on and whether
an instance's inputs come from values updated earlier in the same sweep (Gauss–Seidel) or from
the iterate (Jacobi). Explicit variants are the same classes with `iterative = False`.

Acceptance rule: a step is accepted in the FMU state reached by evaluating an iterate whose
residual (and compatibility, if declared) met the tolerance; no acceleration is applied after
that evaluation. If `max_iterations` evaluations do not get there, the step raises
ConvergenceError, or with on_nonconvergence="warn" is accepted, flagged and logged.
"""

from __future__ import annotations

import logging
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from cosim.acceleration import make_acceleration
from cosim.convergence import SMALL, CompatibilityNorm, ResidualNorm, max_or_nan
from cosim.coupling import CouplingGraph, Sweep
from cosim.coupling_options import CouplingOptions
from cosim.errors import ConfigurationError, ConvergenceError, FmuError, NonFiniteOutputError
from cosim.extrapolation import Extrapolation
from cosim.schemes.compiled_step import CompiledStep
from cosim.schemes.input_timing import input_timing
from cosim.statistics import StepStats

log = logging.getLogger("cosim.master")


class CompatibilityPairs:
    """Eq. 21 pairs resolved to positions in the vector of all instances' outputs (`Sweep.read`)."""

    def __init__(self, sweep: Sweep, pairs: Sequence[tuple[str, str, str, str]], norm: CompatibilityNorm):
        self.norm = norm
        self._sweep = sweep
        self.first = np.asarray([sweep.position(a, var_a) for a, var_a, _, _ in pairs], dtype=np.intp)
        self.second = np.asarray([sweep.position(b, var_b) for _, _, b, var_b in pairs], dtype=np.intp)
        self._pairs = list(zip(self.first.tolist(), self.second.tolist()))
        self._small = type(norm) is CompatibilityNorm and len(self._pairs) <= SMALL

    def measure(self, read: np.ndarray) -> float:
        """Norm over all pairs of the output vector `read` (NaN without pairs)."""
        if not self._pairs:
            return math.nan
        if self._small:  # CompatibilityNorm.norm over Python floats: the same max |a − b|
            sweep = self._sweep  # the sweep listed its outputs already when they are few
            values = sweep.read_list if (read is sweep.read and sweep._small_read) else read.tolist()
            return max_or_nan([abs(values[i] - values[j]) for i, j in self._pairs])
        return self.norm.norm(read[self.first], read[self.second])


class CouplingScheme(ABC):
    """Template of a communication step; subclasses choose the iterated connections and the sweep."""

    name: ClassVar[str]
    iterative: ClassVar[bool] = True
    reads_latest: ClassVar[bool]  # True: inputs see values produced earlier in the same sweep

    def __init__(self, graph: CouplingGraph, options: CouplingOptions):
        self.graph = graph
        self.options = options
        self.order = list(options.order) if options.order is not None else list(graph.instances)
        self.instances = [graph.instances[name] for name in self.order]
        self.acceleration = make_acceleration(
            options.acceleration, options.relaxation, options.iqn_reuse, options.iqn_filter
        )
        self.min_iterations = options.min_iterations
        self.max_iterations = options.max_iterations
        self.on_nonconvergence = options.on_nonconvergence
        self.extrapolation = Extrapolation(options.extrapolation)
        self.iterated = self._iterated_connections()
        quantities = [graph.quantities[k] for k in self.iterated]
        self.residual_norm = ResidualNorm(quantities, options.tolerances, options.default_tolerance)
        self.acceleration.setup(quantities)
        self.sweep = graph.sweep(
            self.order,
            self.iterated,
            reads_latest=self.reads_latest,
            rollback=self.iterative,
            timing=input_timing,
        )
        self.compatibility = CompatibilityPairs(
            self.sweep, options.compatibility, CompatibilityNorm(options.compatibility_tol)
        )
        self.read = self.sweep.read  # every instance's outputs of the last sweep, side by side
        self._take = self.sweep.iterated  # `iterated` as a slice where it steps evenly
        self._compiled = CompiledStep.build(self)  # None: the plain loop below
        self._timed = bool(self.sweep._timed)  # instances whose inputs start the next step

    @property
    def outputs(self) -> dict[str, np.ndarray]:
        """Each instance's outputs of the last sweep (views into `read`)."""
        return self.sweep.outputs

    @abstractmethod
    def _iterated_connections(self) -> np.ndarray:
        """Indices of the connection values the fixed point is formulated on."""

    @property
    def values(self) -> np.ndarray:
        """Every connection's value after the last sweep."""
        return self.sweep.values_now()

    def _sweep(self, x: np.ndarray, signals: np.ndarray, t: float, h: float, advance: bool) -> np.ndarray:
        """Evaluate the fixed-point map once (`CouplingGraph.sweep`): G(x), the iterated values."""
        return self.sweep.run(x, signals, t, h, advance)

    def _accept_inputs(self) -> None:
        """The step is accepted: its end-of-step inputs start the next step of timed instances."""
        self.sweep.accept_inputs()

    def read_outputs(self) -> np.ndarray:
        """Read every instance's outputs (no inputs set) into the connection values."""
        return self.sweep.read_outputs()

    def _measure(self, x: np.ndarray, g: np.ndarray) -> tuple[np.ndarray, float, float, bool]:
        r = g - x  # g is the sweep's buffer: read here only, before the next sweep
        residual = self.residual_norm(r, g)
        compat = self.compatibility.measure(self.read)
        ok = residual <= 1.0 and self.compatibility.norm.satisfied(compat)
        return r, residual, compat, ok

    # ---------------------------------------------------------------- initialisation

    def initialize(self, t0: float) -> StepStats:
        """Iterate the initial algebraic loop in initialisation mode: plain fixed point, no doStep."""
        try:
            return self._initialize(t0)
        except NonFiniteOutputError as exc:
            raise exc.at(0, f"initialisation at t={t0:.9g} s") from exc
        except FmuError as exc:
            raise FmuError(f"initialisation at t={t0:.9g} s: {exc}") from exc

    def _initialize(self, t0: float) -> StepStats:
        signals = self.graph.signal_values(t0)
        x = self.read_outputs()[self._take]  # of a fresh copy: never changed behind the iterate
        iterations = 0
        while True:
            iterations += 1
            g = self._sweep(x, signals, t0, 0.0, advance=False)
            r, residual, compat, ok = self._measure(x, g)
            if ok or iterations >= self.max_iterations:
                break
            x = x + r
        return self._outcome(0, t0, iterations, residual, compat, ok, "the initial algebraic loop")

    def accept_initial(self, t0: float) -> None:
        """After exitInitializationMode: the values at t0 start the predictor's history."""
        values = self.read_outputs()[self._take]
        self.extrapolation.push(t0, values)
        if self._compiled is not None:
            self._compiled.push(t0, values)
        self._accept_inputs()

    def _outcome(
        self,
        step: int,
        time: float,
        iterations: int,
        residual: float,
        compat: float,
        ok: bool,
        what: str | None,
    ) -> StepStats:
        """The statistics of a finished step (or of the initial loop, step 0); unless `what` is None
        (an explicit step, accepted as it is), an unconverged one raises or warns (`_not_converged`)."""
        rollbacks = iterations - 1 if self.iterative and step else 0
        stats = StepStats(step, time, iterations, residual, compat, rollbacks, ok, not ok)
        if not ok and what is not None:
            self._not_converged(stats, what)
        return stats

    # ---------------------------------------------------------------- one step

    def step(self, t: float, h: float, step_index: int) -> StepStats:
        """Advance every instance from t to t + h; returns the step's statistics."""
        try:
            return self._step(t, h, step_index)
        except NonFiniteOutputError as exc:
            raise exc.at(step_index, f"step {step_index} (t={t:.9g} s -> {t + h:.9g} s)") from exc
        except FmuError as exc:
            raise FmuError(f"step {step_index} (t={t:.9g} s -> {t + h:.9g} s): {exc}") from exc

    def _step(self, t: float, h: float, step_index: int) -> StepStats:
        if self._compiled is not None:
            return self._step_compiled(t, h, step_index)
        t_end = t + h
        signals = self.graph.signal_values(t_end)
        x = self.extrapolation.predict(t_end)  # the iterated entries only, a new array
        if not self.iterative:
            g = self._sweep(x, signals, t, h, advance=True)
            _, residual, compat, ok = self._measure(x, g)
            stats = self._outcome(step_index, t_end, 1, residual, compat, ok, None)  # accepted as it is
            self.extrapolation.push(t_end, self.sweep.accepted_iterate())
            self._accept_inputs()
            return stats
        instances = self.instances
        for inst in instances:
            inst.save_state()
        run, read = self.sweep.run, self.read
        norm, measure = self.residual_norm.of_difference, self.compatibility.measure
        satisfied, next_iterate = self.compatibility.norm.satisfied, self.acceleration.next_iterate
        least, most = self.min_iterations, self.max_iterations
        iterations = 0
        while True:  # _measure inlined: this loop is the master's own work per iteration
            iterations += 1
            if iterations > 1:
                for inst in instances:
                    inst.restore_state()
            g = run(x, signals, t, h, True)  # the sweep's buffer: read here only, before the next sweep
            residual = norm(g, x)  # of r = g − x, formed below only if the iteration goes on
            compat = measure(read)
            ok = residual <= 1.0 and satisfied(compat)
            if (ok and iterations >= least) or iterations >= most:
                break
            x = next_iterate(x, g - x)
        what = "" if ok else f"step {step_index}"  # named only where a message needs it
        stats = self._outcome(step_index, t_end, iterations, residual, compat, ok, what)
        self.acceleration.step_converged()
        self.extrapolation.push(t_end, self.sweep.accepted_iterate())
        self._accept_inputs()
        return stats

    def _step_compiled(self, t: float, h: float, step_index: int) -> StepStats:
        """`_step`'s iterative loop with the work between sweeps in one compiled call (CompiledStep):
        the same iterates, norms, stop test and acceptance, bit for bit."""
        c = self._compiled
        assert c is not None
        k = c.k
        t_end = t + h
        signals = self.graph.signal_values(t_end)
        work, fs, ints, x = c.work, c.fs, c.ints, c.x
        predicted = k.predict(x, fs, ints, t_end)  # the iterated entries, into the sweep's x buffer
        if predicted != 1:
            if predicted == 0:
                raise ConfigurationError(
                    "no accepted values to extrapolate from; initialize the master first"
                )
            raise ZeroDivisionError("float division by zero")  # as Extrapolation.predict: t1 == t0
        instances = self.instances
        for inst in instances:
            inst.save_state()
        run, advance, iteration = self.sweep.run, self.sweep.advance, k.iteration
        vw, kept = c.vw, c.kept
        iterations = 0
        while True:
            if iterations:
                for inst in instances:
                    inst.restore_state()
            iterations += 1
            if not advance(t, h):  # the sweep at x (the direct plan) ...
                run(x, signals, t, h, True, False)  # ... or the general one; outputs checked by `iteration`
            status = iteration(work, fs, ints, vw, kept)  # 0 (CONTINUE): x is the next iterate
            if status:
                while status == k.NEED_ROOM:
                    c.grow()
                    vw, kept = c.vw, c.kept
                    status = iteration(work, fs, ints, vw, kept)
                if status != k.CONTINUE:
                    break
        if status == k.NON_FINITE:
            self.sweep._non_finite(t_end)
        if status == k.LINALG:
            raise np.linalg.LinAlgError(f"IQN-ILS least squares failed (LAPACK info {-int(ints[k.I_K])})")
        residual, compat = c.residual()
        if status == k.CONVERGED:  # `_outcome` of a converged step, made here
            stats = StepStats(step_index, t_end, iterations, residual, compat, iterations - 1, True, False)
        else:
            stats = self._outcome(
                step_index, t_end, iterations, residual, compat, False, f"step {step_index}"
            )
            k.accept(work, fs, ints)  # accepted unconverged (on_nonconvergence="warn"), else raised
        if self._timed:
            self._accept_inputs()
        return stats

    def _not_converged(self, stats: StepStats, what: str) -> None:
        message = (
            f"{what} at t={stats.time:.9g} s did not converge in {stats.iterations} iterations "
            f"({self.name}): residual {stats.residual:.3g} (scaled max norm, 1 = tolerance)"
        )
        if not math.isnan(stats.compatibility):
            message += f", compatibility {stats.compatibility:.3g} m (tolerance {self.compatibility.norm.tolerance:.3g} m)"
        if self.on_nonconvergence == "warn":
            log.warning("%s; accepted unconverged as requested (on_nonconvergence='warn')", message)
            return
        raise ConvergenceError(
            message, time=stats.time, step=stats.step, iterations=stats.iterations, residual=stats.residual
        )
