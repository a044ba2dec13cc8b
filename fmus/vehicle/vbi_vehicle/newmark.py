"""Newmark average acceleration (beta = 1/4, gamma = 1/2) with the effective matrix factorised once per step size."""

from __future__ import annotations

import numpy as np


def newmark_acceleration(h: float, x_new, x, v, a):
    """a(t+h) from the displacement relation a+ = 4/h^2 (x+ - x) - 4/h v - a."""
    return (4.0 / (h * h)) * (x_new - x) - (4.0 / h) * v - a


def newmark_velocity(h: float, v, a, a_new):
    """v(t+h) = v + h/2 (a + a+)."""
    return v + (0.5 * h) * (a + a_new)


class NewmarkSolver:
    """Solves m q'' + C q' + K q = R(t+h) for one step; m is the diagonal mass as a vector (zeros allowed)."""

    _CACHE_SIZE = 4

    def __init__(self, m: np.ndarray, C: np.ndarray, K: np.ndarray):
        self.m = np.asarray(m, dtype=float)
        self.C = np.asarray(C, dtype=float)
        self.K = np.asarray(K, dtype=float)
        self._factors: dict[float, np.ndarray] = {}

    def effective_inverse(self, h: float) -> np.ndarray:
        """(K + 2/h C + 4/h^2 M)^-1, from one LU factorisation per distinct step size.

        The matrices have at most 10 rows, so applying the explicit inverse is the cheapest solve.
        """
        inverse = self._factors.get(h)
        if inverse is None:
            # scipy here, not with the package: the scenario checks import it for its limits only
            from scipy.linalg import lu_factor, lu_solve

            if len(self._factors) >= self._CACHE_SIZE:
                self._factors.clear()
            effective = self.K + (2.0 / h) * self.C + np.diag((4.0 / (h * h)) * self.m)
            lu = lu_factor(effective, check_finite=False)
            inverse = lu_solve(lu, np.eye(len(self.m)), check_finite=False)
            self._factors[h] = inverse
        return inverse

    def step_in_place(self, h: float, q, v, a, load) -> None:
        """Overwrite (q, v, a) at t with their values at t+h (the arithmetic of `step`)."""
        c0, c1 = 4.0 / (h * h), 4.0 / h
        rhs = load + self.m * (c0 * q + c1 * v + a) + self.C @ ((2.0 / h) * q + v)
        q_new = self.effective_inverse(h) @ rhs
        a_new = c0 * (q_new - q) - c1 * v - a
        v += (0.5 * h) * (a + a_new)
        q[:] = q_new
        a[:] = a_new

    def step(self, h: float, q, v, a, load):
        """Return (q, v, a) at t+h given them at t and the load at t+h."""
        rhs = load + self.m * ((4.0 / (h * h)) * q + (4.0 / h) * v + a) + self.C @ ((2.0 / h) * q + v)
        q_new = self.effective_inverse(h) @ rhs
        a_new = newmark_acceleration(h, q_new, q, v, a)
        v_new = newmark_velocity(h, v, a, a_new)
        return q_new, v_new, a_new
