"""Interface quasi-Newton with inverse Jacobian from a least-squares model (IQN-ILS).

Degroote, Bathe & Vierendeels (2009). With x̃ = G(x) and r = x̃ − x, the columns
V = [Δr ...] and W = [Δx̃ ...] are differences between consecutive iterates, newest first.
The next iterate is x̃_k + W α with α = argmin |V α + r_k|, solved through the filtered QR of
the preconditioned V (see scaling.py: each quantity weighed by its norm in the previous step).
Columns of the last `reuse` accepted steps are appended after the current step's columns, which
lets a step start with a quasi-Newton update. The columns live as rows of two buffers
(`DifferenceColumns`): V and W are views, so a call stacks nothing. Without any column (the very first iteration), the
update is a constant relaxation by `initial_relaxation`. The least-squares update runs in one
compiled call where numba is available (`kernels.py`, the same LAPACK/BLAS routines on the same
data: the same bits), else through `qr_filter` (`compiled.py` chooses).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

import numpy as np

from cosim.acceleration.base import Acceleration
from cosim.acceleration.compiled import kernels
from cosim.acceleration.qr_filter import qr_filter
from cosim.errors import ConfigurationError


class DifferenceColumns:
    """V and W columns newest first, kept as the rows of two buffers: V and W are views, never stacked.

    A new column goes in front (the row before the first live one); a step's columns stay in
    place when the step ends and leave from the back when older than `reuse` steps with columns.
    `v` and `w` are (m × k) Fortran-ordered views, laid out as `np.array(columns).T` would be.
    """

    def __init__(self, reuse: int):
        self.reuse = reuse
        self._vw = np.empty((2, 0, 0))  # V's columns as the rows of _vw[0], W's of _vw[1]
        self._v, self._w = self._vw
        self._start = self._end = 0
        self._current = 0  # columns of the current step
        self._past: deque[int] = deque()  # columns of each reused step, oldest first

    def __len__(self) -> int:
        return self._end - self._start

    def claim(self, m: int) -> int:
        """The row in front for a new column of m entries (the caller fills it in both buffers)."""
        if self._start == 0:
            self._make_room(m)
        self._start -= 1
        self._current += 1
        return self._start

    def step_converged(self) -> None:
        """This step's columns become reused ones (if any); the oldest step beyond `reuse` leaves."""
        if not self._current:
            return
        if self.reuse:
            self._past.append(self._current)
            if len(self._past) > self.reuse:
                self._end -= self._past.popleft()
        else:
            self._start = self._end
        self._current = 0

    def v(self, k: int | None = None) -> np.ndarray:
        return self._v[self._start : self._end if k is None else self._start + k].T

    def w(self, k: int | None = None) -> np.ndarray:
        return self._w[self._start : self._end if k is None else self._start + k].T

    def w_of(self, kept: np.ndarray) -> np.ndarray:
        """The W columns `kept` (positions among the live ones), as np.array(columns).T lays them out."""
        return self._w[self._start + kept].T

    def _make_room(self, m: int) -> None:
        live = self._end - self._start
        capacity = max(2 * (live + 1), 16)
        vw = np.empty((2, capacity, m))
        if live:
            vw[:, capacity - live :] = self._vw[:, self._start : self._end]
        self._vw = vw
        self._v, self._w = vw
        self._start, self._end = capacity - live, capacity


class IQNILS(Acceleration):
    """IQN-ILS with column reuse over `reuse` past steps and a QR filter of `filter_threshold`."""

    def __init__(self, initial_relaxation: float = 0.5, reuse: int = 8, filter_threshold: float = 1e-8):
        super().__init__()
        if not 0.0 < initial_relaxation <= 1.0:
            raise ConfigurationError(
                f"IQN-ILS initial relaxation must be in (0, 1], got {initial_relaxation}"
            )
        if reuse < 0:
            raise ConfigurationError(f"iqn_reuse must be >= 0, got {reuse}")
        if not 0.0 <= filter_threshold < 1.0:
            raise ConfigurationError(f"iqn_filter must be in [0, 1), got {filter_threshold}")
        self.initial_relaxation = initial_relaxation
        self.reuse = reuse
        self.filter_threshold = filter_threshold
        self._columns = DifferenceColumns(reuse)
        self._last = np.empty((2, 0))  # r and x̃ = x + r of the step's last iteration, while _has_last
        self._has_last = False
        self._last_prefix = False  # the last filter kept the first k columns, 0..k-1
        self._last_kept: np.ndarray | None = None  # ... or these, the first _last_k entries
        self._last_k = 0
        self._neg_weights: np.ndarray | None = None  # -weights, while the weights stay (one step)
        self._kernel = kernels()  # None: the plain path
        self._kept = np.empty(0, dtype=np.intp)  # the kernel's list of kept columns
        self._relaxation = np.array([initial_relaxation, filter_threshold])  # the kernel's parameters
        self._sync: Callable[[], None] | None = None  # a compiled step driving this: its bookkeeping

    def next_iterate(self, x: np.ndarray, residual: np.ndarray) -> np.ndarray:
        self._observe(x)
        columns = self._columns
        new = self._has_last  # a new column Δr, Δx̃ from the step's previous iteration, in front
        row = columns.claim(x.size) if new else -1
        self._has_last = True
        if self._last.shape[1] != x.size:
            self._last = np.empty((2, x.size))
        kernel = self._kernel
        if kernel is not None:
            if self._kept.size < len(columns):
                self._kept = np.empty(2 * len(columns), dtype=np.intp)
            k, prefix, iterate = kernel.next_iterate(
                x, residual, self._last, columns._vw, columns._start, columns._end, new,
                self.scaling.weights, self._relaxation, self._kept,
            )  # fmt: skip
            if k < 0:
                raise np.linalg.LinAlgError(f"IQN-ILS least squares failed (LAPACK info {-k})")
            self._last_kept, self._last_k, self._last_prefix = self._kept, k, prefix
            return iterate
        last_r, last_xt = self._last
        x_tilde = x + residual
        if new:
            np.subtract(residual, last_r, out=columns._v[row])
            np.subtract(x_tilde, last_xt, out=columns._w[row])
        last_r[:], last_xt[:] = residual, x_tilde
        if not len(columns):
            return x + self.initial_relaxation * residual
        weights = self.scaling.weights
        v = columns.v() * weights[:, None]  # (m × columns)
        qr = qr_filter(v, self.filter_threshold)
        self._last_kept, self._last_k, self._last_prefix = qr.kept, qr.kept.size, qr.prefix
        k = qr.kept.size
        if k == 0:
            return x + self.initial_relaxation * residual
        if self._neg_weights is None:
            self._neg_weights = -weights  # (-w) * r is -(w * r) exactly: the sign does not round
        alpha = qr.solve(self._neg_weights * residual)
        # the first k columns (the usual case): a view of W; else the kept ones gathered
        w = columns.w(k) if qr.prefix else columns.w_of(qr.kept)
        return x_tilde + w.dot(alpha)  # ndarray.dot: the same BLAS dgemv as @, without matmul's dispatch

    def setup(self, quantities) -> None:
        super().setup(quantities)
        self._neg_weights = None  # a new scaling

    def step_converged(self) -> None:
        super().step_converged()
        self._columns.step_converged()  # this step's columns become reused ones
        self._has_last = False
        self._neg_weights = None  # the scaling has new weights

    @property
    def last_kept(self) -> np.ndarray | None:
        """The columns the last least-squares update kept (positions among the live ones, newest 0)."""
        if self._sync is not None:
            self._sync()
        return None if self._last_kept is None else self._last_kept[: self._last_k].copy()

    @property
    def last_prefix(self) -> bool:
        """The last filter kept the first k columns, 0..k−1 (W's columns as a view)."""
        if self._sync is not None:
            self._sync()
        return self._last_prefix

    @property
    def columns(self) -> int:
        """Number of difference columns currently held (this step plus reused)."""
        if self._sync is not None:
            self._sync()
        return len(self._columns)
