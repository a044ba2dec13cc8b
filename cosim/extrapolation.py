"""Predictor of the first iterate of a step from the accepted values of past steps.

The scheme gives it the iterated entries only (the predictor of the others is never used).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from cosim.errors import ConfigurationError

ORDERS = {"constant": 0, "linear": 1}


SMALL = 16  # up to this many values the linear predictor runs over Python floats (fewer numpy calls)


class Extrapolation:
    """Constant (last value) or linear (through the last two, in time) extrapolation."""

    def __init__(self, kind: str = "linear"):
        if kind not in ORDERS:
            raise ConfigurationError(f"extrapolation must be one of {sorted(ORDERS)}, got {kind!r}")
        self.kind = kind
        # (time, values): a few values as Python floats (fewer numpy calls), more as an array
        self._history: deque[tuple[float, np.ndarray | list[float]]] = deque(maxlen=ORDERS[kind] + 1)

    def push(self, time: float, values: np.ndarray) -> None:
        """Record the accepted values at `time` (end of an accepted step)."""
        values = np.asarray(values, dtype=float)
        self._history.append((time, values.tolist() if values.size <= SMALL else values.copy()))

    def predict(self, time: float) -> np.ndarray:
        """Predicted values at `time` (a new array)."""
        if not self._history:
            raise ConfigurationError("no accepted values to extrapolate from; initialize the master first")
        t1, v1 = self._history[-1]
        if len(self._history) < 2:
            return np.array(v1, dtype=float)
        t0, v0 = self._history[-2]
        factor = (time - t1) / (t1 - t0)
        if isinstance(v1, list):  # the same IEEE operations, entry by entry: a + (a - b) * factor
            return np.array([a + (a - b) * factor for a, b in zip(v1, v0)])
        return v1 + (v1 - v0) * factor
