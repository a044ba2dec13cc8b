"""Gauss–Seidel coupling: instances in order, each seeing the outputs of those before it.

The fixed point is on the connections that go backward in the order (source at or after the
target); forward connections are passed directly inside the sweep. For [vehicle, bridge] the
iterate is the road displacement under the wheels and the residual is the paper's z̄ − z.
"""

from __future__ import annotations

import numpy as np

from cosim.schemes.base import CouplingScheme


class GaussSeidel(CouplingScheme):
    """Iterative Gauss–Seidel with rollback."""

    name = "gauss_seidel"
    iterative = True
    reads_latest = True

    def _iterated_connections(self) -> np.ndarray:
        rank = {name: i for i, name in enumerate(self.order)}
        backward = [k for k, c in enumerate(self.graph.connections) if rank[c.source] >= rank[c.target]]
        return np.asarray(backward, dtype=np.intp)


class ExplicitGaussSeidel(GaussSeidel):
    """One sweep per step; backward values from the predictor (first-order splitting error)."""

    name = "explicit_gauss_seidel"
    iterative = False
