"""The interface every acceleration strategy implements (after preCICE's acceleration/).

The scheme evaluates the fixed-point map x -> G(x), measures convergence itself and, while not
converged, asks the strategy for the next iterate from the current iterate x and its residual
r = G(x) − x. The strategy keeps its own history; the scheme never looks inside it. At the end
of every accepted step the scheme calls `step_converged()`; strategies reset per-step history
there (and may keep what they reuse across steps).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from cosim.acceleration.scaling import QuantityScaling


class Acceleration(ABC):
    """next iterate = f(current iterate, its residual, the strategy's own history)."""

    def __init__(self) -> None:
        self.scaling = QuantityScaling([])

    def setup(self, quantities: Sequence[str]) -> None:
        """Called once before the first step with the quantity of every iterated entry."""
        self.scaling = QuantityScaling(quantities)
        self._observe = self.scaling.observe  # type: ignore[method-assign,assignment]  # one call less per iteration

    @abstractmethod
    def next_iterate(self, x: np.ndarray, residual: np.ndarray) -> np.ndarray:
        """The next iterate from the current one and r = G(x) − x (a new array)."""

    def step_converged(self) -> None:
        """The scheme accepted the step: per-step history ends here."""
        self.scaling.update()

    def _observe(self, x: np.ndarray) -> None:
        self.scaling.observe(x)
