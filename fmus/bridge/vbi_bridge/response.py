"""Responses anywhere on the beam: sensors (w, ẇ, ẅ, M, V at named x), support reactions and the
envelope of deflection and moment along the deck.

All are linear in the motion [u, u̇, ü] (plus, for reactions, the contact forces), so each is one
row of a padded (dofs, weights) table over the flat motion, evaluated by one gather and product per
step, as the contact and mid-span rows of `BridgeModel` are. Conventions (docs/interface.md):
w upward positive; M = EI w'' sagging positive; V = dM/dx = EI w''' (on a simple span, left of a
downward load V equals the left reaction); a reaction is the upward force of a support on the deck.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .beam import Beam, element_mass, element_stiffness
from .contact import _VALUE, BeamProbe

SENSOR_QUANTITIES = ("displacement", "velocity", "acceleration", "moment", "shear")
_THIRD = 6.0 * _VALUE[3]  # d³/dξ³ of the Hermite cubics (constant in ξ)

if TYPE_CHECKING:
    import scipy.sparse


class ResponseProbes:
    """Rows of the sensor, reaction and envelope outputs of one beam, and their running envelope."""

    def __init__(
        self,
        beam: Beam,
        probe: BeamProbe,
        sensor_x=(),
        reactions: bool = False,
        envelope_x=(),
        rayleigh: tuple[float, float] = (0.0, 0.0),
    ):
        self.beam, self.probe = beam, probe
        n = beam.n_free
        self.sensor_x = np.asarray(sensor_x, dtype=float).ravel()
        self.envelope_x = np.asarray(envelope_x, dtype=float).ravel()
        length = beam.mesh.length
        for what, xs in (("sensor", self.sensor_x), ("envelope point", self.envelope_x)):
            if np.any(xs < 0.0) | np.any(xs > length):
                raise ValueError(f"{what} x must lie on the bridge, 0 … {length} m; got {xs.tolist()}")
        rows: list[tuple[np.ndarray, np.ndarray]] = []
        if len(self.sensor_x):
            value = probe.rows(self.sensor_x)
            moment = probe.moment_rows(self.sensor_x)
            shear = self._shear_rows(self.sensor_x)
            for offset in (0, n, 2 * n):  # w, ẇ, ẅ
                rows += [(d + offset, w) for d, w in zip(value.dofs, value.weights)]
            rows += list(zip(moment.dofs, moment.weights))
            rows += shear
        self.n_sensors = len(self.sensor_x)
        self.reaction_dofs = beam.mesh.constrained_dofs if reactions else np.zeros(0, dtype=np.intp)
        self._reaction_rows_start = len(rows)
        if reactions:
            rows += self._reaction_rows(rayleigh)
        self.n_supports = len(beam.mesh.support_nodes) if reactions else 0
        self._envelope_start = len(rows)
        if len(self.envelope_x):
            value = probe.rows(self.envelope_x)
            moment = probe.moment_rows(self.envelope_x)
            rows += list(zip(value.dofs, value.weights)) + list(zip(moment.dofs, moment.weights))
        width = max((len(d) for d, _ in rows), default=1)
        self.dofs = np.zeros((len(rows), width), dtype=np.intp)
        self.weights = np.zeros((len(rows), width))
        for i, (d, w) in enumerate(rows):
            self.dofs[i, : len(d)], self.weights[i, : len(d)] = d, w
        self._load_part = self._reaction_load_table() if reactions else None
        # current values, views of one vector (`state`, saved and restored as one copy): sensors
        # (5, n_sensors), reactions (n_supports,), envelope max w, min w, max M, min M (4, n_env)
        sizes = (len(SENSOR_QUANTITIES) * self.n_sensors, self.n_supports, 4 * len(self.envelope_x))
        self.state = np.zeros(sum(sizes))
        sensors, self.reactions, envelope = np.split(self.state, np.cumsum(sizes)[:-1])
        self.sensors = sensors.reshape(len(SENSOR_QUANTITIES), self.n_sensors)
        self.envelope = envelope.reshape(4, len(self.envelope_x))

    @property
    def empty(self) -> bool:
        return len(self.dofs) == 0

    def _shear_rows(self, x: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """V = EI w''' rows; w''' is constant in a Hermite element; at a node the mean of the two
        adjacent elements (one at the deck ends)."""
        probe, beam = self.probe, self.beam
        nodes, n_el = probe.nodes, beam.mesh.n_elements
        l = probe.lengths
        scale = np.stack([l**-3, l**-2, l**-3, l**-2], axis=1) * (probe.scale[0] != 0)
        per_element = beam.EI[:, None] * _THIRD[None, :] * scale  # (n_el, 4)
        rows = []
        for xs in x:
            k = int(np.argmin(np.abs(nodes - xs)))
            if abs(nodes[k] - xs) <= 1e-9 * beam.mesh.length:
                elements = [e for e in (k - 1, k) if 0 <= e < n_el]
            else:
                elements = [int(np.searchsorted(nodes, xs)) - 1]
            dofs = np.concatenate([probe.dofs[e] for e in elements])
            weights = np.concatenate([per_element[e] / len(elements) for e in elements])
            rows.append((dofs, weights))
        return rows

    def _full_matrix(self, element: np.ndarray) -> scipy.sparse.csr_matrix:
        import scipy.sparse  # here, not with the module (see beam.py)

        beam = self.beam
        n_dof = 2 * len(beam.mesh.nodes)
        rows = np.repeat(beam.element_dofs, 4, axis=1).ravel()
        cols = np.tile(beam.element_dofs, (1, 4)).ravel()
        return scipy.sparse.coo_matrix((element.reshape(-1), (rows, cols)), shape=(n_dof, n_dof)).tocsr()

    def _reaction_rows(self, rayleigh) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per support: pinned/fixed R = K_c u + C_c u̇ + M_c ü + (load on the held w DOF);
        elastic R = −kv w (its vertical spring force on the deck); free R = 0."""
        beam, n = self.beam, self.beam.n_free
        lengths = beam.mesh.element_lengths
        K = self._full_matrix(element_stiffness(lengths, beam.EI))
        M = self._full_matrix(element_mass(lengths, beam.mass_per_length))
        alpha, beta = rayleigh
        kinds = beam.mesh.support_kinds
        rows = []
        for j, node in enumerate(beam.mesh.support_nodes):
            support = None if kinds is None else kinds[j]
            kind = "pinned" if support is None else support.kind
            dof = 2 * node
            if kind in ("pinned", "fixed"):
                parts = []
                for matrix, offset in ((K, 0), (alpha * M + beta * K, n), (M, 2 * n)):
                    row = matrix.getrow(dof).tocoo()
                    free = beam.dof_index[row.col]
                    keep = (free >= 0) & (row.data != 0.0)
                    parts.append((free[keep] + offset, row.data[keep]))
                rows.append((np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])))
            elif support is not None and kind == "elastic" and support.kv > 0:
                rows.append((np.array([beam.dof_index[dof]]), np.array([-support.kv])))
            else:
                rows.append((np.zeros(1, dtype=np.intp), np.zeros(1)))
        return rows

    def _reaction_load_table(self) -> np.ndarray:
        """Full DOF → reaction index (−1 if none) for the load term of pinned and fixed supports."""
        beam = self.beam
        kinds = beam.mesh.support_kinds
        index = np.full(2 * len(beam.mesh.nodes), -1, dtype=np.intp)
        for j, node in enumerate(beam.mesh.support_nodes):
            if kinds is None or kinds[j].kind in ("pinned", "fixed"):
                index[2 * node] = j
        return index

    def reset(self) -> None:
        self.envelope[0::2] = -np.inf
        self.envelope[1::2] = np.inf

    def update(self, motion: np.ndarray, x: np.ndarray, force: np.ndarray) -> None:
        """Evaluate every row for the motion (3, n_free) and the contact forces; extend the envelope."""
        values = np.einsum("rk,rk->r", self.weights, motion.ravel().take(self.dofs))
        ns = self.n_sensors
        self.sensors[:] = values[: 5 * ns].reshape(5, ns)
        if self.n_supports:
            self.reactions[:] = values[self._reaction_rows_start : self._envelope_start]
            self.reactions += self._reaction_loads(x, force)
        if len(self.envelope_x):
            w, m = values[self._envelope_start :].reshape(2, -1)
            np.maximum(self.envelope[0], w, out=self.envelope[0])
            np.minimum(self.envelope[1], w, out=self.envelope[1])
            np.maximum(self.envelope[2], m, out=self.envelope[2])
            np.minimum(self.envelope[3], m, out=self.envelope[3])

    def _reaction_loads(self, x: np.ndarray, force: np.ndarray) -> np.ndarray:
        """Σ_i F_i N_c(x_i): the part of the (downward) contact forces carried straight into the held
        w DOF c of each pinned or fixed support (nonzero only for contacts in its elements)."""
        out = np.zeros(self.n_supports)
        if len(x) == 0 or self._load_part is None:
            return out
        element, xi, on = self.probe.locate(x)
        powers = xi[:, None] ** np.arange(4)[None, :]
        l = self.probe.lengths[element]
        shapes = (powers @ _VALUE) * np.stack([np.ones_like(l), l, np.ones_like(l), l], axis=1) * on[:, None]
        target = self._load_part[self.beam.element_dofs[element]]  # (n_c, 4) reaction index or −1
        hit = target >= 0
        np.add.at(out, target[hit], (shapes * force[:, None])[hit])
        return out

    def get_state(self) -> np.ndarray:
        return self.state.copy()

    def set_state(self, state: np.ndarray) -> None:
        np.copyto(self.state, state)
