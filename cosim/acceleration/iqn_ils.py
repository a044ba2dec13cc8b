"""Interface quasi-Newton with inverse Jacobian from a least-squares model (IQN-ILS).

Degroote, Bathe & Vierendeels (2009). With x̃ = G(x) and r = x̃ − x, the columns
V = [Δr ...] and W = [Δx̃ ...] are differences between consecutive iterates, newest first.
The next iterate is x̃_k + W α with α = argmin |V α + r_k|, solved through the filtered QR of
the preconditioned V (see scaling.py: each quantity weighed by its norm in the previous step).
Columns of the last `reuse` accepted steps are appended after the current step's columns, which
lets a step start with a quasi-Newton update. Without any column (the very first iteration), the
update is a constant relaxation by `initial_relaxation`.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from cosim.acceleration.base import Acceleration
from cosim.acceleration.qr_filter import FilteredQR, qr_filter
from cosim.errors import ConfigurationError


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
        self._v: list[np.ndarray] = []  # current step, newest first
        self._w: list[np.ndarray] = []
        self._past: deque[tuple[list[np.ndarray], list[np.ndarray]]] = deque(maxlen=reuse if reuse else 1)
        self._last_r: np.ndarray | None = None
        self._last_xt: np.ndarray | None = None
        self.last_qr: FilteredQR | None = None
        self._stacked: tuple[np.ndarray, np.ndarray, list[np.ndarray]] | None = None  # see _stack
        self._neg_weights: np.ndarray | None = None  # -weights, while the weights stay (one step)

    def next_iterate(self, x: np.ndarray, residual: np.ndarray) -> np.ndarray:
        self._observe(x)
        x_tilde = x + residual  # a new array, never handed out: kept without a copy
        if self._last_r is not None:
            self._v.insert(0, residual - self._last_r)
            self._w.insert(0, x_tilde - self._last_xt)
            self._stacked = None
        self._last_r, self._last_xt = residual.copy(), x_tilde
        if self._stacked is None:
            self._stacked = self._stack()
        if self._stacked is None:
            return x + self.initial_relaxation * residual
        v_all, w_all, w_cols = self._stacked
        weights = self.scaling.weights
        v = v_all * weights[:, None]  # (m × columns)
        qr = qr_filter(v, self.filter_threshold)
        self.last_qr = qr
        k = qr.kept.size
        if k == 0:
            return x + self.initial_relaxation * residual
        if self._neg_weights is None:
            self._neg_weights = -weights  # (-w) * r is -(w * r) exactly: the sign does not round
        alpha = qr.solve(self._neg_weights * residual)
        # the first k columns (the usual case): a view of the stacked W, laid out as a copy would be
        w = (
            (w_all if k == len(w_cols) else w_all[:, :k])
            if qr.prefix
            else np.array([w_cols[j] for j in qr.kept]).T
        )
        return x_tilde + w.dot(alpha)  # ndarray.dot: the same BLAS dgemv as @, without matmul's dispatch

    def setup(self, quantities) -> None:
        super().setup(quantities)
        self._neg_weights = None  # a new scaling

    def _stack(self) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]] | None:
        """V and W of this step's and the reused columns, stacked once until the columns change."""
        v_cols, w_cols = list(self._v), list(self._w)
        if self.reuse:
            for past_v, past_w in reversed(self._past):
                v_cols += past_v
                w_cols += past_w
        if not v_cols:
            return None
        return np.array(v_cols).T, np.array(w_cols).T, w_cols  # np.array beats column_stack here

    def step_converged(self) -> None:
        super().step_converged()
        if self._v:
            if self.reuse:
                self._past.append((self._v, self._w))
            self._stacked = None  # this step's columns leave (and may come back as reused ones)
        self._v, self._w = [], []
        self._last_r = self._last_xt = None
        self._neg_weights = None  # the scaling has new weights

    @property
    def columns(self) -> int:
        """Number of difference columns currently held (this step plus reused)."""
        return len(self._v) + sum(len(v) for v, _ in self._past)
