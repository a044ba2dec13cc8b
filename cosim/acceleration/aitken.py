"""Aitken dynamic relaxation (Irons–Tuck form), restarted from the initial factor at each step."""

from __future__ import annotations

import numpy as np

from cosim.acceleration.base import Acceleration
from cosim.acceleration.compiled import kernels
from cosim.errors import ConfigurationError


class AitkenRelaxation(Acceleration):
    """x+ = x + ω_k r_k with ω_k = −ω_{k−1} r_{k−1}·(r_k − r_{k−1}) / |r_k − r_{k−1}|² (scaled r).

    ω_0 = `initial` at the first iteration of every step (no memory across steps). Where numba is
    available the update is one compiled call (`kernels.aitken`, the same operations and ddot).
    """

    def __init__(self, initial: float = 0.5):
        super().__init__()
        if not 0.0 < initial <= 1.0:
            raise ConfigurationError(f"Aitken initial relaxation must be in (0, 1], got {initial}")
        self.initial = initial
        self._previous: np.ndarray | None = None
        self._kernel = kernels()  # None: the plain path
        self._state = np.array([initial, initial, 0.0])  # the kernel's ω, ω_0 and "has previous"
        self._last = np.empty(0)  # the kernel's previous scaled residual

    @property
    def omega(self) -> float:
        return float(self._state[0])

    @omega.setter
    def omega(self, value: float) -> None:
        self._state[0] = value

    @property
    def previous(self) -> np.ndarray | None:
        """The last scaled residual w ∘ r of the step (None at its start)."""
        if self._kernel is not None:
            return self._last.copy() if self._state[2] else None
        return self._previous

    def next_iterate(self, x: np.ndarray, residual: np.ndarray) -> np.ndarray:
        self._observe(x)
        kernel = self._kernel
        if kernel is not None:
            if self._last.size != x.size:
                self._last = np.empty(x.size)
            return kernel.aitken(x, residual, self.scaling.weights, self._last, self._state)
        scaled = self.scaling.weights * residual
        if self._previous is None:
            self.omega = self.initial
        else:
            delta = scaled - self._previous
            denom = float(delta.dot(delta))  # ndarray.dot: the same ddot as @, without matmul's dispatch
            if denom > 0.0:
                self.omega = -self.omega * float(self._previous.dot(delta)) / denom
        self._previous = scaled
        return x + self.omega * residual

    def step_converged(self) -> None:
        super().step_converged()
        self._previous = None
        self._state[2] = 0.0
