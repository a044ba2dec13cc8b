"""Point probes of the beam: rows that evaluate the deflection (or slope, curvature) at given x.

A probe row N(x) gives the deflection N(x)·u at a contact; its transpose spreads a point force onto
the nodal loads. Rows hold 4 free-DOF indices and weights per point; weights of supported DOFs and
of points off the bridge are 0 (off the bridge the ground is rigid), pointing at DOF 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .beam import Beam

# Hermite cubics in ξ ∈ [0, 1] as [1, ξ, ξ², ξ³] @ coefficients; columns (w_a, θ_a/l, w_b, θ_b/l).
_VALUE = np.array([[1, 0, 0, 0], [0, 1, 0, 0], [-3, -2, 3, -1], [2, 1, -2, 1]], dtype=float)
_SLOPE = np.array([[0, 1, 0, 0], [-6, -4, 6, -2], [6, 3, -6, 3]], dtype=float)  # d/dξ, rows [1, ξ, ξ²]
_CURVATURE = np.array([[-6, -4, 6, -2], [12, 6, -12, 6]], dtype=float)  # d²/dξ², rows [1, ξ]
_COEFFICIENTS = (_VALUE, _SLOPE, _CURVATURE)
# value and slope weights of a contact from one product [1, ξ, ξ², ξ³] @ (4, 8); the ξ³ row of the slope is 0
_VALUE_AND_SLOPE = np.hstack((_VALUE, np.vstack((_SLOPE, np.zeros(4)))))


@dataclass(frozen=True)
class ProbeRows:
    """Sparse rows: value_i = Σ_k weights[i, k] · u[dofs[i, k]]."""

    dofs: np.ndarray  # (n, k) free DOF indices
    weights: np.ndarray  # (n, k)

    def apply(self, u: np.ndarray) -> np.ndarray:
        """Row values for a vector (n_free,) or for stacked vectors (m, n_free) → (m, n)."""
        return np.einsum("ik,...ik->...i", self.weights, np.take(u, self.dofs, axis=-1))

    def spread(self, values: np.ndarray, n_free: int) -> np.ndarray:
        """Transpose: Σ_i values_i · row_iᵀ, a vector of length n_free."""
        spread = np.bincount(self.dofs.ravel(), weights=(self.weights * values[:, None]).ravel(), minlength=n_free)
        return spread.astype(float, copy=False)  # bincount of no points is an int array


class BeamProbe:
    """Builds probe rows on one beam; per-element DOF and scale tables are made once."""

    def __init__(self, beam: Beam):
        self.beam = beam
        self.nodes = beam.mesh.nodes
        self._inner_nodes = self.nodes[1:-1]
        lengths = beam.mesh.element_lengths
        self.lengths = lengths
        dofs = beam.dof_index[beam.element_dofs]
        free = (dofs >= 0).astype(float)
        self.dofs = np.where(dofs >= 0, dofs, 0)
        # x-derivative d^k/dx^k = l^-k d^k/dξ^k; rotation columns carry one factor l; fixed DOFs 0
        self.scale = [np.stack([lengths**-k, lengths ** (1 - k), lengths**-k, lengths ** (1 - k)], axis=1) * free
                      for k in range(3)]
        self._value_and_slope_scale = np.hstack((self.scale[0], self.scale[1]))  # (n_el, 8), taken per step
        self._first_node, self._last_node = float(self.nodes[0]), float(self.nodes[-1])

    def locate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Element index, local coordinate ξ (0 off the bridge) and on-bridge factor (1.0 or 0.0) of every x."""
        element = np.searchsorted(self._inner_nodes, x, side="right")
        on_bridge = ((x >= self._first_node) & (x <= self._last_node)).astype(float)
        xi = np.subtract(x, self.nodes.take(element))
        xi /= self.lengths.take(element)
        xi *= on_bridge
        return element, xi, on_bridge

    def rows(self, x: np.ndarray, derivative: int = 0) -> ProbeRows:
        """Rows evaluating the `derivative`-th x-derivative (0, 1, 2) of the deflection at x."""
        return self._rows(*self.locate(np.asarray(x, dtype=float)), (derivative,))[0]

    def value_and_slope(self, x: np.ndarray) -> tuple[ProbeRows, ProbeRows]:
        """Deflection and slope rows at the same points (the contacts), located once.

        Called every time the contacts move, so both sets of weights come from one product and
        one scale lookup (same values as `rows(x, 0)` and `rows(x, 1)`).
        """
        element, xi, on_bridge = self.locate(x)
        powers = np.empty((len(xi), 4))
        powers[:, 0] = 1.0
        powers[:, 1:] = xi[:, None]
        np.cumprod(powers, axis=1, out=powers)  # 1, ξ, ξ·ξ, ξ·ξ·ξ as in _rows
        weights = np.dot(powers, _VALUE_AND_SLOPE)
        weights *= self._value_and_slope_scale.take(element, axis=0)
        weights *= on_bridge[:, None]
        dofs = self.dofs.take(element, axis=0)
        return ProbeRows(dofs, weights[:, :4]), ProbeRows(dofs, weights[:, 4:])

    def _rows(self, element, xi, on_bridge, derivatives) -> list[ProbeRows]:
        powers = np.empty((len(xi), 4))
        powers[:, 0] = 1.0
        for k in range(1, 4):
            np.multiply(powers[:, k - 1], xi, out=powers[:, k])
        dofs = self.dofs.take(element, axis=0)
        rows = []
        for derivative in derivatives:
            coefficients = _COEFFICIENTS[derivative]
            weights = np.dot(powers[:, : len(coefficients)], coefficients)
            weights *= self.scale[derivative].take(element, axis=0)
            weights *= on_bridge[:, None]
            rows.append(ProbeRows(dofs, weights))
        return rows

    def moment_rows(self, x: np.ndarray) -> ProbeRows:
        """Rows giving the sagging-positive bending moment M = +EI w'' at points x on the bridge.

        With w upward positive a sagging beam has w'' > 0, so sagging positive means M = EI w''
        (docs/interface.md writes −EI u'', the formula for a downward deflection; its stated
        sign, M > 0 at mid-span under a downward load, is what this follows). Hermite elements
        have a curvature jump at nodes: at a node M is the mean of the two adjacent elements' end
        values (at the ends of the bridge, the one element's); inside an element, that element's.
        """
        nodes = self.nodes
        x = np.asarray(x, dtype=float)
        if np.any((x < nodes[0]) | (x > nodes[-1])):
            raise ValueError("moment probes must lie on the bridge")
        n_el = len(nodes) - 1
        above = np.clip(np.searchsorted(nodes, x), 1, n_el)
        nearest = np.where(x - nodes[above - 1] <= nodes[above] - x, above - 1, above)
        at_node = np.abs(x - nodes[nearest]) <= 1e-9 * self.beam.mesh.length
        element, xi, on = self.locate(x)
        left = np.where(at_node, np.maximum(nearest - 1, 0), element)
        xi_left = np.where(at_node, np.where(nearest > 0, 1.0, 0.0), xi)
        right = np.where(at_node, np.minimum(nearest, n_el - 1), element)
        xi_right = np.where(at_node, np.where(nearest < n_el, 0.0, 1.0), xi)
        parts = []
        for element, xi in ((left, xi_left), (right, xi_right)):
            rows = self._rows(element, xi, on, (2,))[0]
            parts.append(ProbeRows(rows.dofs, 0.5 * self.beam.EI[element][:, None] * rows.weights))
        return ProbeRows(np.hstack([p.dofs for p in parts]), np.hstack([p.weights for p in parts]))
