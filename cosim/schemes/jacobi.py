"""Jacobi coupling: every instance steps with inputs from the same iterate of all connection values."""

from __future__ import annotations

import numpy as np

from cosim.schemes.base import CouplingScheme


class Jacobi(CouplingScheme):
    """Iterative Jacobi with rollback: the fixed point is on all instance-to-instance connections."""

    name = "jacobi"
    iterative = True
    reads_latest = False

    def _iterated_connections(self) -> np.ndarray:
        return np.arange(self.graph.size, dtype=np.intp)


class ExplicitJacobi(Jacobi):
    """One pass per step with the predicted (by default: latest) values of all connections."""

    name = "explicit_jacobi"
    iterative = False
