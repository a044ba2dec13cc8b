"""Per-quantity preconditioning of mixed interface values (e.g. forces in N with displacements in m).

Each quantity's entries are divided by the 2-norm of that quantity's values in the previous
accepted step (preCICE's "value" preconditioner), so that least-squares problems and dot products
weigh a newton and a metre comparably. In the first step the weights come from its first iterate
(the predictor); a quantity whose values are all zero gets weight 1.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class QuantityScaling:
    """Diagonal weights w, one per entry, from the per-quantity norms of the last observed values."""

    def __init__(self, quantities: Sequence[str]):
        names = sorted(set(quantities))
        n = len(quantities)
        # a quantity's entries as a slice when they are all of them (the values themselves, no copy)
        self._all = slice(0, n)
        self._groups: list[slice | np.ndarray] = [
            self._all
            if len(names) == 1
            else np.array([i for i, q in enumerate(quantities) if q == name], dtype=np.intp)
            for name in names
        ]
        self.weights = np.ones(len(quantities))
        self._last: np.ndarray | None = None
        self._ready = False

    def observe(self, values: np.ndarray) -> None:
        """Remember the latest iterate of the current step (the very first one sets the weights)."""
        self._last = values
        if not self._ready:
            self.update()

    def update(self) -> None:
        """At the end of a step: weights from the norms of the last observed values."""
        if self._last is None:
            return
        self._ready = True
        for group in self._groups:
            values = self._last if group is self._all else self._last[group]
            norm = math.sqrt(float(values.dot(values)))  # what np.linalg.norm computes, without its checks
            self.weights[group] = 1.0 / norm if norm > 0.0 else 1.0
        self._last = None
