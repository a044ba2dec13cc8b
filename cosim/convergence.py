"""Convergence measures of one coupling step: the fixed-point residual and the paper's Eq. 21.

The fixed-point residual r = G(x) − x of the iterated interface values is measured per entry
against `atol + rtol·|G(x)|` of the entry's quantity; the step measure is the maximum of
|r_i| / (atol_i + rtol_i |G_i|), so 1 means "exactly at the tolerance" (max norm, independent of
the number of contacts). The compatibility norm is max |a − b| over declared variable pairs
(for our VBI FMUs: wheel displacement vs. road displacement under the wheel, Eq. 20–21).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from cosim.errors import ConfigurationError

SMALL = 16  # up to this many entries a norm is taken over Python floats (about 1 µs instead of 3)


def max_or_nan(values: list[float]) -> float:
    """max(values) as numpy takes it: NaN if any value is NaN (values are >= 0, so their sum is NaN then)."""
    total = sum(values)
    return max(values) if total == total else math.nan


@dataclass(frozen=True)
class Tolerance:
    """Absolute and relative tolerance of one quantity: |r| <= atol + rtol |value|."""

    atol: float = 0.0
    rtol: float = 0.0

    def __post_init__(self) -> None:
        if self.atol < 0 or self.rtol < 0 or not (self.atol > 0 or self.rtol > 0):
            raise ConfigurationError(
                f"a tolerance needs atol >= 0, rtol >= 0 and one of them > 0, got {self}"
            )


class ResidualNorm:
    """Scaled max norm of a fixed-point residual with per-quantity tolerances (built once)."""

    def __init__(
        self, quantities: Sequence[str], tolerances: Mapping[str, Tolerance], default: Tolerance | None
    ):
        missing = sorted({q for q in quantities if q not in tolerances} if default is None else set())
        if missing:
            raise ConfigurationError(f"no tolerance given for the iterated quantities {missing}")
        fallback = default if default is not None else Tolerance(atol=1.0)  # unused: none is missing
        pick = [tolerances.get(q, fallback) for q in quantities]
        self.atol: np.ndarray = np.array([t.atol for t in pick], dtype=np.float64)
        self.rtol: np.ndarray = np.array([t.rtol for t in pick], dtype=np.float64)
        self._positive = bool(np.all(self.atol > 0))
        self._absolute = self._positive and not np.any(self.rtol)  # bound = atol exactly
        self._small = self._positive and self.atol.size <= SMALL  # plain floats beat numpy calls here
        self._atol_list, self._rtol_list = self.atol.tolist(), self.rtol.tolist()

    def of_difference(self, value: np.ndarray, x: np.ndarray) -> float:
        """The norm of r = value − x (value = G(x)), without forming r when the entries are few: the
        same IEEE subtraction entry by entry, so the same bits as `self(value - x, value)`."""
        if self._small and value.size:
            if self._absolute:
                return max_or_nan(
                    [abs(g - y) / a for g, y, a in zip(value.tolist(), x.tolist(), self._atol_list)]
                )
            return max_or_nan(
                [
                    abs(g - y) / (a + b * abs(g))
                    for g, y, a, b in zip(value.tolist(), x.tolist(), self._atol_list, self._rtol_list)
                ]
            )
        return self(value - x, value)

    def __call__(self, residual: np.ndarray, value: np.ndarray) -> float:
        if residual.size == 0:
            return 0.0
        if self._small:  # the same IEEE operations as below, entry by entry
            if self._absolute:
                scaled = [abs(r) / a for r, a in zip(residual.tolist(), self._atol_list)]
            else:
                scaled = [
                    abs(r) / (a + b * abs(v))
                    for r, v, a, b in zip(residual.tolist(), value.tolist(), self._atol_list, self._rtol_list)
                ]
            return max_or_nan(scaled)
        if self._absolute:
            return float((np.abs(residual) / self.atol).max())
        bound = self.atol + self.rtol * np.abs(value)
        size = np.abs(residual)
        if self._positive:
            return float((size / bound).max())
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios = np.where(size == 0.0, 0.0, size / bound)
        return float(np.max(ratios))


class CompatibilityNorm:
    """max |a_i − b_i| over pairs of read variables (the paper's Norm(z_w − z̄_w), Eq. 21)."""

    def __init__(self, tolerance: float):
        if tolerance <= 0:
            raise ConfigurationError(f"compatibility_tol must be > 0, got {tolerance}")
        self.tolerance = tolerance

    @staticmethod
    def norm(a: np.ndarray, b: np.ndarray) -> float:
        if a.size == 0:
            return math.nan
        return float(np.max(np.abs(a - b)))

    def satisfied(self, value: float) -> bool:
        return math.isnan(value) or value <= self.tolerance
