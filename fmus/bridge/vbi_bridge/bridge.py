"""The bridge model: a supported FE beam under moving point contacts, on a track with
irregularity and ballast, stepped by Newmark average acceleration.

Displacements are measured from the equilibrium under the bridge's own weight (self-weight is not
applied; the model is linear). Contact forces F_i are compressive, downward on the bridge, total.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .beam import Beam
from .contact import BeamProbe
from .damping import rayleigh_coefficients
from .newmark import NewmarkAverageAcceleration
from .track import Track

INITIAL_STATES = ("rest", "static")


@dataclass
class Outputs:
    """What the bridge reports after initialisation and after every step (end-of-step values)."""

    contact_w: np.ndarray  # surface displacement under each contact: N u + r − F/k_b
    contact_wdot: np.ndarray  # its total time rate along the moving contact
    midspan_displacement: np.ndarray  # per span
    midspan_velocity: np.ndarray
    midspan_acceleration: np.ndarray
    midspan_moment: np.ndarray  # sagging positive

    def as_dict(self) -> dict[str, np.ndarray]:
        """Copies of the arrays by name (plain data, for snapshots)."""
        return {name: getattr(self, name).copy() for name in OUTPUT_NAMES}



OUTPUT_NAMES = tuple(f.name for f in fields(Outputs))


class BridgeModel:
    """State (u, u̇, ü over the free DOFs), the last inputs, outputs and running maxima.

    The effective matrix is factorised when first stepped with a step size and never again for
    moving loads; `get_state`/`set_state` copy arrays (bit-identical continuation). After each
    call `outputs` holds new arrays; the maxima are updated in place.
    """

    def __init__(self, beam: Beam, track: Track | None = None,
                 damping_ratios=(0.0, 0.0), damping_modes=(1, 2)):
        self.beam = beam
        self.track = track if track is not None else Track()
        alpha, beta = self._rayleigh(damping_ratios, damping_modes)
        self.rayleigh = (alpha, beta)
        self.integrator = NewmarkAverageAcceleration(beam.mass_banded(), beam.stiffness_banded(), alpha, beta)
        self.probe = BeamProbe(beam)
        midspans = beam.mesh.midspans
        self._mid_rows = self.probe.rows(midspans)
        self._moment_rows = self.probe.moment_rows(midspans)
        # u, u̇, ü stacked so that probe rows evaluate all three in one call
        self.motion = np.zeros((3, beam.n_free))
        self.u, self.v, self.a = self.motion
        self.x_prev = self.force_prev = None
        self.outputs: Outputs | None = None
        n_spans = len(midspans)
        self.max_displacement = np.zeros(n_spans)
        self.max_acceleration = np.zeros(n_spans)
        self.max_moment = np.zeros(n_spans)
        self._sampled_x: np.ndarray | None = None

    def _rayleigh(self, ratios, modes) -> tuple[float, float]:
        ratios = tuple(float(z) for z in ratios)
        if ratios == (0.0, 0.0):
            return 0.0, 0.0
        modes = tuple(int(m) for m in modes)
        if min(modes) < 1 or modes[0] == modes[1]:
            raise ValueError(f"damping_mode must be two different mode numbers ≥ 1, got {modes}")
        omegas, _ = self.beam.natural_frequencies(max(modes))
        return rayleigh_coefficients(ratios, (omegas[modes[0] - 1], omegas[modes[1] - 1]))

    def initialize(self, x, force, initial_state: str = "rest") -> Outputs:
        """Start at rest and undeformed ("rest") or in static equilibrium under the forces ("static")."""
        if initial_state not in INITIAL_STATES:
            raise ValueError(f"initial_state must be one of {INITIAL_STATES}, got {initial_state!r}")
        x, force = self._inputs(x, force)
        self.x_prev, self.force_prev = x.copy(), force.copy()
        self._sample(x)
        load = self._load(force)
        self.v[:] = 0.0
        if initial_state == "static":
            self.u[:] = self.integrator.static(load)
            self.a[:] = 0.0
        else:
            self.u[:] = 0.0
            self.a[:] = self.integrator.acceleration(self.u, self.v, load)
        self.outputs = self._outputs(force, np.zeros_like(x), np.zeros_like(force))
        self.max_displacement[:] = 0.0
        self.max_acceleration[:] = 0.0
        self.max_moment[:] = 0.0
        self._update_maxima()
        return self.outputs

    def step(self, h: float, x, force) -> Outputs:
        """Advance by h; x and force are the contact positions and forces at the end of the step.

        The rate outputs use ẋ and Ḟ from backward differences of the inputs over the step.
        """
        if self.outputs is None:
            raise RuntimeError("initialize() the bridge before stepping it")
        x, force = self._inputs(x, force)
        if x.shape != self.x_prev.shape:
            raise ValueError(f"the number of contacts changed from {len(self.x_prev)} to {len(x)}")
        self._sample(x)
        self.integrator.step(self.u, self.v, self.a, self._load(force), h)
        x_rate = (x - self.x_prev) / h
        force_rate = (force - self.force_prev) / h
        self.outputs = self._outputs(force, x_rate, force_rate)
        np.copyto(self.x_prev, x)
        np.copyto(self.force_prev, force)
        self._update_maxima()
        return self.outputs

    def get_state(self) -> dict:
        return {
            "motion": self.motion.copy(),
            "x_prev": None if self.x_prev is None else self.x_prev.copy(),
            "force_prev": None if self.force_prev is None else self.force_prev.copy(),
            "outputs": None if self.outputs is None else self.outputs.as_dict(),
            "max": np.concatenate((self.max_displacement, self.max_acceleration, self.max_moment)),
        }

    def set_state(self, state: dict) -> None:
        """Restore a `get_state()` snapshot by copying it in (the snapshot stays valid for reuse)."""
        np.copyto(self.motion, state["motion"])  # in place: u, v, a are views of it
        copy = lambda array: None if array is None else array.copy()
        self.x_prev, self.force_prev = copy(state["x_prev"]), copy(state["force_prev"])
        outputs = state["outputs"]
        self.outputs = None if outputs is None else Outputs(**{k: v.copy() for k, v in outputs.items()})
        n = len(self.max_displacement)
        maxima = state["max"]
        np.copyto(self.max_displacement, maxima[:n])
        np.copyto(self.max_acceleration, maxima[n:2 * n])
        np.copyto(self.max_moment, maxima[2 * n:])

    # internals

    @staticmethod
    def _inputs(x, force) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        force = np.asarray(force, dtype=float)
        if x.ndim != 1 or x.shape != force.shape:
            raise ValueError("contact positions and forces must be 1D arrays of the same length")
        return x, force

    def _sample(self, x: np.ndarray) -> None:
        """Probe rows and track values at the contacts, reused while the positions do not change."""
        if self._sampled_x is None or not np.array_equal(self._sampled_x, x):
            self._value_rows, self._slope_rows = self.probe.value_and_slope(x)
            self._surface = self.track.surface(x)
            self._sampled_x = x.copy()

    def _load(self, force: np.ndarray) -> np.ndarray:
        """Nodal loads −Σ F_i N(x_i)ᵀ at the sampled positions (a compressive force pushes down)."""
        return -self._value_rows.spread(force, self.beam.n_free)

    def _outputs(self, force, x_rate, force_rate) -> Outputs:
        """Outputs of the current motion at the sampled contact positions."""
        r, r_slope, compliance, compliance_slope = self._surface
        deflection, deflection_rate = self._value_rows.apply(self.motion[:2])
        w = deflection + r - force * compliance
        slope = self._slope_rows.apply(self.u) + r_slope - force * compliance_slope
        wdot = deflection_rate + x_rate * slope - force_rate * compliance
        midspan = self._mid_rows.apply(self.motion)
        return Outputs(
            contact_w=w,
            contact_wdot=wdot,
            midspan_displacement=midspan[0],
            midspan_velocity=midspan[1],
            midspan_acceleration=midspan[2],
            midspan_moment=self._moment_rows.apply(self.u),
        )

    def _update_maxima(self) -> None:
        out = self.outputs
        np.maximum(self.max_displacement, np.abs(out.midspan_displacement), out=self.max_displacement)
        np.maximum(self.max_acceleration, np.abs(out.midspan_acceleration), out=self.max_acceleration)
        np.maximum(self.max_moment, np.abs(out.midspan_moment), out=self.max_moment)
