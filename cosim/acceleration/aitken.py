"""Aitken dynamic relaxation (Irons–Tuck form), restarted from the initial factor at each step."""

from __future__ import annotations

import numpy as np

from cosim.acceleration.base import Acceleration
from cosim.errors import ConfigurationError


class AitkenRelaxation(Acceleration):
    """x+ = x + ω_k r_k with ω_k = −ω_{k−1} r_{k−1}·(r_k − r_{k−1}) / |r_k − r_{k−1}|² (scaled r).

    ω_0 = `initial` at the first iteration of every step (no memory across steps).
    """

    def __init__(self, initial: float = 0.5):
        super().__init__()
        if not 0.0 < initial <= 1.0:
            raise ConfigurationError(f"Aitken initial relaxation must be in (0, 1], got {initial}")
        self.initial = initial
        self.omega = initial
        self._previous: np.ndarray | None = None

    def next_iterate(self, x: np.ndarray, residual: np.ndarray) -> np.ndarray:
        self._observe(x)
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
