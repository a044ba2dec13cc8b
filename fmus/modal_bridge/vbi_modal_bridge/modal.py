"""The modal bridge model: modal coordinates q_n stepped by Newmark average acceleration, and the
FE bridge's track, contact and output code on the sampled shapes.

M_n q̈_n + 2 ζ_n ω_n M_n q̇_n + ω_n² M_n q_n = f_n,  f_n = −Σ_i F_i φ_n(x_i)  (F compressive).

Each mode is stepped exactly as the FE bridge's Newmark (β = 1/4, γ = 1/2) steps its DOFs, so a
modal model built from all modes of an FE beam reproduces that beam to round-off, and one built
from its lowest N modes differs only by the truncation. The physical motion at the sample points
(values and slopes, `Φ q`) is what the inherited `BridgeModel` code probes: contact outputs
`w = φ(x)·q + r − F/k_b`, mid-span outputs, sensors and envelope.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ._fe import beam as fe_beam
from ._fe import bridge as fe_bridge
from ._fe import mesh as fe_mesh
from .modes import ModeSet


class ModalNewmark:
    """Newmark average acceleration on uncoupled modal equations, vectorised over the modes."""

    def __init__(self, omega: np.ndarray, modal_mass: np.ndarray, damping_ratio: np.ndarray):
        self.mass = np.asarray(modal_mass, dtype=float)
        self.stiffness = np.asarray(omega, dtype=float) ** 2 * self.mass
        self.damping = (
            2.0 * np.asarray(damping_ratio, dtype=float) * np.asarray(omega, dtype=float) * self.mass
        )
        self._h: float | None = None  # step size of `_inverse`

    def _coefficients(self, h: float) -> None:
        if h != self._h:
            if not h > 0:
                raise ValueError(f"step size must be positive, got {h}")
            self._inverse = 1.0 / (self.stiffness + 2.0 / h * self.damping + 4.0 / h**2 * self.mass)
            self._h = h

    def static(self, force: np.ndarray) -> np.ndarray:
        return force / self.stiffness

    def acceleration(self, q: np.ndarray, qdot: np.ndarray, force: np.ndarray) -> np.ndarray:
        return (force - self.damping * qdot - self.stiffness * q) / self.mass

    def step(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray, force: np.ndarray, h: float) -> None:
        """Advance (q, q̇, q̈) in place; `force` is f(t + h). Same formulas as the FE Newmark."""
        self._coefficients(h)
        c0, c1 = 4.0 / h**2, 4.0 / h
        rhs = force + self.mass * (c0 * q + c1 * qdot + qddot) + self.damping * ((2.0 / h) * q + qdot)
        q_new = rhs * self._inverse
        a_new = c0 * (q_new - q) - c1 * qdot - qddot
        qdot += 0.5 * h * (qddot + a_new)
        q[:] = q_new
        qddot[:] = a_new


def sample_beam(modes: ModeSet) -> fe_beam.Beam:
    """A Hermite 'beam' over the sample points with every DOF free: its probes interpolate the
    shapes (its own stiffness and mass are never used); EI per element for moments (1 if not given)."""
    spans = modes.span_length if modes.span_length is not None else np.array([modes.length])
    mesh = fe_mesh.mesh_from_nodes(modes.x, spans)
    mesh = replace(mesh, support_nodes=np.zeros(0, dtype=np.intp), support_kinds=())
    EI = 0.5 * (modes.EI[:-1] + modes.EI[1:]) if modes.EI is not None else np.ones(mesh.n_elements)
    return fe_beam.Beam(mesh, EI, np.ones(mesh.n_elements))


class ModalBridgeModel(fe_bridge.BridgeModel):
    """`BridgeModel` whose motion is Φ q of the modal coordinates; same inputs, outputs and state."""

    def __init__(self, modes: ModeSet, track=None, damping_ratio=None, static_correction: bool = False):
        """`damping_ratio`: one value for every mode, or None for the file's (0 where absent)."""
        beam = sample_beam(modes)
        super().__init__(beam, track)
        self.modes = modes
        if damping_ratio is not None:
            zeta = np.full(modes.n_modes, float(damping_ratio))
        elif modes.damping_ratio is not None:
            zeta = modes.damping_ratio
        else:
            zeta = np.zeros(modes.n_modes)
        self.damping_ratio = zeta
        self.modal = ModalNewmark(modes.omega, modes.modal_mass, zeta)
        self.phi = modes.nodal()  # (n_free, n_modes): the sample beam's DOFs are all free
        self.phi_t = np.ascontiguousarray(self.phi.T)
        self.coordinates = np.zeros((3, modes.n_modes))  # q, q̇, q̈
        self.moments = modes.EI is not None
        if not self.moments:  # no EI: moment rows give 0 (docs/bridge-models.md)
            rows = len(self._mid_rows.dofs)
            self._midspan_rows[1].reshape(4, rows, -1)[2] = 0.0
        self.residual = self._residual_flexibility() if static_correction else None

    def attach_response(self, sensor_x=(), reactions: bool = False, envelope_x=()):
        """Sensors and envelope as for the FE bridge; no reactions (the modes do not carry them)."""
        response = super().attach_response(sensor_x, False, envelope_x)
        if response is not None and not self.moments:
            n = response.n_sensors
            response.weights[3 * n : 5 * n] = 0.0  # moment and shear rows
            env = len(response.envelope_x)
            if env:
                response.weights[response._envelope_start + env :] = 0.0
        return response

    def _check_step_size(self, h: float) -> None:
        """No round-off self-check: the modal equations are uncoupled scalars (the FE bridge's
        check is of its ill-conditioned effective matrix; the sample beam here has no supports)."""

    def _start(self, load: np.ndarray, initial_state: str) -> None:
        q, qdot, qddot = self.coordinates
        force = self.phi_t @ load
        qdot[:] = 0.0
        if initial_state == "static":
            q[:] = self.modal.static(force)
            qddot[:] = 0.0
        else:
            q[:] = 0.0
            qddot[:] = self.modal.acceleration(q, qdot, force)
        np.dot(self.coordinates, self.phi_t, out=self.motion)

    def _advance(self, load: np.ndarray, h: float) -> None:
        q, qdot, qddot = self.coordinates
        self.modal.step(q, qdot, qddot, self.phi_t @ load, h)
        np.dot(self.coordinates, self.phi_t, out=self.motion)

    # static correction of the truncated modes: the residual flexibility R = G − Σ φφᵀ/K_n of the
    # points, interpolated linearly to the contacts, adds −R F to the contact displacements

    def _residual_flexibility(self) -> np.ndarray:
        G = self.modes.flexibility
        if G is None:
            raise ValueError("static_correction needs the flexibility matrix in the modes file")
        shapes = self.modes.shape
        return G - (shapes.T / self.modal.stiffness) @ shapes

    def _interpolation(self, x: np.ndarray) -> np.ndarray:
        """Linear interpolation rows (n, n_points) at x; 0 off the bridge."""
        nodes = self.modes.x
        rows = np.zeros((len(x), len(nodes)))
        on = (x >= nodes[0]) & (x <= nodes[-1])
        k = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, len(nodes) - 2)
        t = (x - nodes[k]) / (nodes[k + 1] - nodes[k])
        index = np.arange(len(x))
        rows[index, k] = (1 - t) * on
        rows[index, k + 1] += t * on
        return rows

    def _outputs(self, force, x_rate, force_rate):
        outputs = super()._outputs(force, x_rate, force_rate)
        if self.residual is not None:
            rows = self._interpolation(self._contact_x)
            mid = self._interpolation(self.beam.mesh.midspans)
            self._contact[0] -= rows @ self.residual @ rows.T @ force
            self._contact[2] -= rows @ self.residual @ rows.T @ force_rate
            self.midspan[0] -= mid @ self.residual @ rows.T @ force
        return outputs

    def _sample(self, x: np.ndarray) -> None:
        super()._sample(x)
        self._contact_x = x  # for the static correction in _outputs, called next

    def _extra_state(self) -> list[np.ndarray | None]:
        """The FE bridge's extra state arrays and the modal coordinates (q, q̇, q̈)."""
        return [*super()._extra_state(), self.coordinates]
