"""The iterative step's own work as compiled calls on preallocated state (one per iteration).

`CompiledStep.build(scheme)` lays out, once per system, everything `CouplingScheme._step` computes
between sweeps: the tolerances, the Eq. 21 pairs as positions in the sweep's `read`, the
acceleration's state (Aitken's ω and last scaled residual, IQN-ILS's last r and x̃, its column
buffers), the scaling weights and the predictor's history. A step is then `predict` (one call),
per iteration the sweep and `iteration` (one call: finiteness, norms, stop test, next iterate in
place), and at acceptance nothing more (`iteration` pushed G(x) and set the new weights).
The kernels (cosim/acceleration/iteration_kernel.py) do the plain path's operations in its order:
the same iterates, bit for bit. None where the plain path must run: COSIM_MASTER_KERNEL=numpy,
numba missing, an acceleration or norm other than the bundled ones, a scaled feedback connection.
"""

from __future__ import annotations

from collections import deque
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from cosim.acceleration import IQNILS, AitkenRelaxation, ConstantRelaxation
from cosim.acceleration.compiled import kernels
from cosim.acceleration.iqn_ils import DifferenceColumns
from cosim.convergence import CompatibilityNorm, ResidualNorm
from cosim.extrapolation import ORDERS

if TYPE_CHECKING:
    from cosim.schemes.base import CouplingScheme


class CompiledStep:
    """The float and int state of `iteration_kernel` for one scheme, and the Python around its calls."""

    def __init__(self, scheme: CouplingScheme, k: ModuleType):
        self.k = k  # the kernel module (cosim.acceleration.iteration_kernel)
        sweep = scheme.sweep
        acceleration = scheme.acceleration
        m = int(scheme.iterated.size)
        nread = int(sweep.read.size)
        self.m = m
        self.work = sweep.work  # read | g | x
        self.x = sweep.x  # = work[nread + m : nread + 2 * m]
        pairs = scheme.compatibility
        npairs = len(pairs.first)
        scaling = acceleration.scaling
        groups = np.zeros(m, dtype=np.int64)
        for q, group in enumerate(scaling._groups):
            groups[group] = q
        self.fs = fs = np.zeros(k.F_BLOCKS + k.N_BLOCKS * m)
        reuse = acceleration.reuse if isinstance(acceleration, IQNILS) else 0
        self._ring = k.I_HEADER + 2 * npairs + m
        self.ints = ints = np.zeros(self._ring + reuse + 1, dtype=np.int64)
        ints[k.I_M], ints[k.I_NREAD] = m, nread
        ints[k.I_NPAIRS], ints[k.I_NGROUPS] = npairs, len(scaling._groups)
        ints[k.I_LEAST], ints[k.I_MOST] = scheme.min_iterations, scheme.max_iterations
        ints[k.I_ORDER] = ORDERS[scheme.extrapolation.kind]
        ints[k.I_HEADER : k.I_HEADER + npairs] = pairs.first
        ints[k.I_HEADER + npairs : k.I_HEADER + 2 * npairs] = pairs.second
        ints[k.I_HEADER + 2 * npairs : self._ring] = groups
        fs[k.F_CTOL] = pairs.norm.tolerance
        norm = scheme.residual_norm
        self._block(k.B_ATOL)[:] = norm.atol
        self._block(k.B_RTOL)[:] = norm.rtol
        ints[k.I_NORM] = (
            k.NORM_ABSOLUTE
            if norm._absolute
            else (k.NORM_RELATIVE if norm._positive else k.NORM_RELATIVE_ZERO_ATOL)
        )
        # the acceleration's own arrays become views of this state: its properties stay true
        weights = self._block(k.B_WEIGHTS)
        weights[:] = scaling.weights
        scaling.weights = weights
        ints[k.I_READY] = 1 if scaling._ready else 0
        self.iqn: IQNILS | None = None
        self.columns: DifferenceColumns | None = None
        if isinstance(acceleration, ConstantRelaxation):
            ints[k.I_KIND] = k.KIND_CONSTANT
            fs[k.F_OMEGA] = acceleration.relaxation
        elif isinstance(acceleration, AitkenRelaxation):
            ints[k.I_KIND] = k.KIND_AITKEN
            fs[k.F_OMEGA] = acceleration.initial
            fs[k.F_AITKEN : k.F_AITKEN + 3] = acceleration._state
            acceleration._state = fs[k.F_AITKEN : k.F_AITKEN + 3]
            acceleration._last = self._block(k.B_LAST)
        else:
            assert isinstance(acceleration, IQNILS)
            ints[k.I_KIND] = k.KIND_IQN
            fs[k.F_OMEGA], fs[k.F_THRESHOLD] = acceleration.initial_relaxation, acceleration.filter_threshold
            acceleration._relaxation = fs[k.F_OMEGA : k.F_OMEGA + 2]
            acceleration._last = self._block(k.B_LAST, 2).reshape(2, m)
            self.iqn = acceleration
            self.columns = acceleration._columns
            ints[k.I_REUSE] = acceleration.reuse
            self._grow()
            acceleration._sync = self.sync  # its bookkeeping lives in `ints` from now on
        self.vw = self.columns._vw if self.columns is not None else np.empty((2, 1, 1))
        self.kept = self.iqn._kept if self.iqn is not None else np.empty(1, dtype=np.intp)

    @classmethod
    def build(cls, scheme: CouplingScheme) -> CompiledStep | None:
        """The compiled step of `scheme`, or None where its plain loop must run."""
        acceleration = scheme.acceleration
        if not scheme.iterative or scheme.iterated.size == 0:
            return None
        if type(acceleration) not in (ConstantRelaxation, AitkenRelaxation, IQNILS):
            return None  # a user's strategy (or a subclass): its own next_iterate
        if type(acceleration) is not ConstantRelaxation and getattr(acceleration, "_kernel", None) is None:
            return None
        if (
            type(scheme.residual_norm) is not ResidualNorm
            or type(scheme.compatibility.norm) is not CompatibilityNorm
        ):
            return None
        if not scheme.sweep._g_is_values:  # the accepted iterate is not G(x) itself
            return None
        if kernels() is None:
            return None
        from cosim.acceleration import iteration_kernel

        return cls(scheme, iteration_kernel)

    def _block(self, b: int, count: int = 1) -> np.ndarray:
        start = self.k.F_BLOCKS + b * self.m
        return self.fs[start : start + count * self.m]

    def push(self, time: float, values: np.ndarray) -> None:
        """Extrapolation.push: the accepted values at `time` (the initial ones, after initialisation)."""
        k, m, fs, ints = self.k, self.m, self.fs, self.ints
        history = self._block(k.B_HISTORY, 2)
        if ints[k.I_ORDER] == 1:
            history[:m] = history[m:]
            fs[k.F_T0] = fs[k.F_T1]
        history[m:] = values
        fs[k.F_T1] = time
        ints[k.I_NHIST] = min(int(ints[k.I_NHIST]) + 1, int(ints[k.I_ORDER]) + 1)

    def grow(self) -> None:
        """Room in front of the IQN-ILS columns (the kernel asked: NEED_ROOM)."""
        k, ints, columns, iqn = self.k, self.ints, self.columns, self.iqn
        assert columns is not None and iqn is not None
        columns._start, columns._end = int(ints[k.I_START]), int(ints[k.I_END])
        self._grow()
        self.vw, self.kept = columns._vw, iqn._kept

    def _grow(self) -> None:
        k, columns, iqn, m = self.k, self.columns, self.iqn, self.m
        assert columns is not None and iqn is not None
        if columns._start == 0 or columns._vw.shape[2] != m:
            columns._make_room(m)
        kept = np.zeros(columns._vw.shape[1], dtype=np.intp)  # room for every live column
        kept[: min(kept.size, iqn._kept.size)] = iqn._kept[: kept.size]  # the last filter's, still read
        iqn._kept = kept
        self.ints[k.I_START], self.ints[k.I_END] = columns._start, columns._end

    def sync(self) -> None:
        """IQN-ILS: its Python bookkeeping (DifferenceColumns' bounds, the last filter's columns) from
        `ints`, where the kernel keeps it (IQNILS calls this before answering `columns`, `last_kept`)."""
        k, ints, columns, iqn = self.k, self.ints.tolist(), self.columns, self.iqn
        assert columns is not None and iqn is not None
        columns._start, columns._end, columns._current = ints[k.I_START], ints[k.I_END], ints[k.I_CURRENT]
        head, count, size = ints[k.I_PAST_HEAD], ints[k.I_PAST_COUNT], ints[k.I_REUSE] + 1
        ring = ints[self._ring :]
        columns._past = deque(ring[(head + i) % size] for i in range(count))
        iqn._has_last = bool(ints[k.I_HAS_LAST])
        if ints[k.I_UPDATES]:
            iqn._last_kept, iqn._last_k, iqn._last_prefix = self.kept, ints[k.I_K], bool(ints[k.I_PREFIX])

    def residual(self) -> tuple[float, float]:
        """The residual and compatibility norms of the last iteration."""
        return self.fs.item(self.k.F_RES), self.fs.item(self.k.F_COMPAT)


__all__ = ["CompiledStep"]
