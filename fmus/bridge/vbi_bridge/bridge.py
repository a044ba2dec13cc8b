"""The bridge model: a supported FE beam under moving point contacts, on a track with
irregularity and ballast, stepped by Newmark average acceleration.

Displacements are measured from the equilibrium under the bridge's own weight (self-weight is not
applied; the model is linear). Contact forces F_i are compressive, downward on the bridge, total.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from types import ModuleType
from typing import NamedTuple

import numpy as np

from . import compiled
from .beam import Beam
from .conditioning import check_model_once
from .contact import _CONTACT, BeamProbe, ProbeRows
from .damping import rayleigh_coefficients
from .newmark import CACHED_STEP_SIZES, GeneralizedAlpha, NewmarkAverageAcceleration
from .response import ResponseProbes
from .track import Track

INITIAL_STATES = ("rest", "static")
TIME_INTEGRATIONS = ("average_acceleration", "generalized_alpha")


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


class BridgeState(NamedTuple):
    """A snapshot of `BridgeModel.get_state`: the flat state vector, whether the model had been
    initialised, and the arrays kept outside the vector (see `BridgeModel._extra_state`)."""

    vector: np.ndarray
    initialized: bool
    extra: tuple[np.ndarray | None, ...]


_NO_EXTRA = (None, None)  # BridgeState.extra of a model with nothing outside its vector


class BridgeModel:
    """State (u, u̇, ü over the free DOFs), the last inputs, outputs and running maxima.

    The effective matrix is factorised when first stepped with a step size and never again for
    moving loads. Everything a step changes (motion, last inputs, contact and mid-span outputs,
    maxima) lives in one flat vector, laid out when `initialize` first sees the number of contacts,
    so `get_state`/`set_state` are one array copy (plus the optional response and the
    generalised-α load) and a restored run continues bit for bit. `outputs` and `midspan` (rows
    displacement, acceleration, moment, velocity) and `maxima` (rows displacement, acceleration,
    moment) are views of that vector, updated in place by every call.
    """

    def __init__(
        self,
        beam: Beam,
        track: Track | None = None,
        damping_ratios=(0.0, 0.0),
        damping_modes=(1, 2),
        time_integration: str = "average_acceleration",
        rho_infinity: float = 0.8,
    ):
        self.beam = beam
        self.track = track if track is not None else Track()
        alpha, beta = self._rayleigh(damping_ratios, damping_modes)
        self.rayleigh = (alpha, beta)
        if time_integration not in TIME_INTEGRATIONS:
            raise ValueError(f"time_integration must be one of {TIME_INTEGRATIONS}, got {time_integration!r}")
        self.integrator: NewmarkAverageAcceleration | GeneralizedAlpha
        if time_integration == "generalized_alpha":
            self.integrator = GeneralizedAlpha(
                beam.mass_banded(), beam.stiffness_banded(), alpha, beta, rho_infinity
            )
        else:
            self.integrator = NewmarkAverageAcceleration(
                beam.mass_banded(), beam.stiffness_banded(), alpha, beta
            )
        self.probe = BeamProbe(beam)
        midspans = beam.mesh.midspans
        self._mid_rows = self.probe.rows(midspans)
        self._moment_rows = self.probe.moment_rows(midspans)
        self.outputs: Outputs | None = None  # None until initialised (and in a state saved before)
        self._layout_state(0)
        self._midspan_rows = self._fixed_probe_table()
        # contact rows + midspan rows over the flat motion, see _contact_probe_table
        self._probe_dofs: np.ndarray = np.zeros((0, 8), dtype=np.intp)
        self._probe_weights: np.ndarray = np.zeros((0, 8))
        self._kernel_sampled = np.zeros(0)  # see _size_probe_table
        self._load_dofs: np.ndarray | None = None  # DOFs of the value rows, flat (None: to flatten)
        self._cells: bytes | None = None  # bytes of the contact cells the DOF lists are for
        self._sampled_x: bytes | None = None  # bytes of the positions sampled last
        self._sound_steps: set[float] = set()  # step sizes that passed the round-off self-check
        self.response: ResponseProbes | None = None  # sensors, reactions, envelope (attach_response)
        self._kernel: ModuleType | None = None  # the compiled kernels (compiled.py), chosen by initialize
        self._kernel_chosen = False
        self._kernel_arrays: dict[float, tuple[np.ndarray, np.ndarray]] = {}  # band matrices per step size
        # whether _extra_state is this class's (then a state without response or α load is one copy)
        self._plain_extra = type(self)._extra_state is BridgeModel._extra_state

    def attach_response(self, sensor_x=(), reactions: bool = False, envelope_x=()) -> ResponseProbes | None:
        """Also evaluate sensors at `sensor_x`, the support reactions and the envelope at
        `envelope_x` after every call (see `response.ResponseProbes`); nothing if all are empty."""
        probes = ResponseProbes(self.beam, self.probe, sensor_x, reactions, envelope_x, self.rayleigh)
        self.response = None if probes.empty else probes
        return self.response

    def _rayleigh(self, ratios, modes) -> tuple[float, float]:
        ratios = tuple(float(z) for z in ratios)
        if ratios == (0.0, 0.0):
            return 0.0, 0.0
        modes = tuple(int(m) for m in modes)
        if min(modes) < 1 or modes[0] == modes[1]:
            raise ValueError(f"damping_mode must be two different mode numbers ≥ 1, got {modes}")
        omegas, _ = self.beam.natural_frequencies(max(modes))
        return rayleigh_coefficients(ratios, (omegas[modes[0] - 1], omegas[modes[1] - 1]))

    def _layout_state(self, n_contacts: int) -> None:
        """Lay out the flat state vector for `n_contacts`: [u, u̇, ü | x, F of the last call |
        w, w', ẇ per contact | mid-span rows | maxima]; every state array is a view of it."""
        n, n_spans = self.beam.n_free, len(self._mid_rows.dofs)
        old = getattr(self, "motion", None)
        sizes = (3 * n, 2 * n_contacts, 3 * n_contacts, 4 * n_spans, 3 * n_spans)
        self._state = np.zeros(sum(sizes))
        motion, previous, contact, midspan, maxima = np.split(self._state, np.cumsum(sizes)[:-1])
        # u, u̇, ü stacked so that probe rows evaluate all three in one call
        self.motion = motion.reshape(3, n)
        if old is not None:
            self.motion[:] = old
        self.u, self.v, self.a = self.motion
        self._previous = previous.reshape(2, n_contacts)  # [x, F] of the last call
        self.x_prev, self.force_prev = self._previous
        self._contact = contact.reshape(3, n_contacts)  # w, its slope and ẇ per contact
        # mid-span displacement, acceleration, moment and velocity per span after the last call
        self.midspan = midspan.reshape(4, n_spans)
        # running maxima of |displacement|, |acceleration|, |moment| per span, updated in one call
        self.maxima = maxima.reshape(3, n_spans)
        self.max_displacement, self.max_acceleration, self.max_moment = self.maxima
        self._views = Outputs(
            contact_w=self._contact[0],
            contact_wdot=self._contact[2],
            midspan_displacement=self.midspan[0],
            midspan_velocity=self.midspan[3],
            midspan_acceleration=self.midspan[1],
            midspan_moment=self.midspan[2],
        )
        self._n_contacts = n_contacts
        # contact, mid-span and maxima rows: one contiguous block, published by one copy
        self.output_block = self._state[sizes[0] + sizes[1] :]

    def initialize(self, x, force, initial_state: str = "rest") -> Outputs:
        """Start at rest and undeformed ("rest") or in static equilibrium under the forces ("static")."""
        if initial_state not in INITIAL_STATES:
            raise ValueError(f"initial_state must be one of {INITIAL_STATES}, got {initial_state!r}")
        x, force = self._inputs(x, force)
        if len(x) != self._n_contacts:
            self._layout_state(len(x))
        np.copyto(self.x_prev, x)
        np.copyto(self.force_prev, force)
        self._choose_kernel()
        self._sampled_x = None
        self._sample(x)  # the numpy tables that `_load` below needs
        load = self._load(force)
        self._start(load, initial_state)
        self.outputs = self._outputs(force, np.zeros_like(x), np.zeros_like(force))
        self.maxima[:] = 0.0
        self._update_maxima()
        if self.response is not None:
            self.response.reset()
            self.response.update(self.motion, x, force)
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
        if h not in self._sound_steps:  # refuse a mesh that round-off makes unsound (conditioning.py)
            self._check_step_size(h)
            self._sound_steps.add(h)
        if self._kernel is not None:  # sampling (if x changed) and the step in one compiled call
            key = x.tobytes()  # equal bytes are equal positions (see _sample)
            resample = key != self._sampled_x
            bands, work = self._kernel_inputs(h)
            alpha, beta = self.integrator.alpha, self.integrator.beta
            if resample:
                self._resample_for_kernel(x)
                self._kernel.sample_and_step(
                    self._state, x, force, self._probe_dofs, self._probe_weights, self._surface_table,
                    *self._kernel_tables, bands, h, alpha, beta, work,
                )  # fmt: skip
                self._sampled_x = key
            else:
                self._kernel.newmark_step(
                    self._state, x, force, self._probe_dofs, self._probe_weights, self._surface_table,
                    bands, h, alpha, beta, work,
                )  # fmt: skip
            self.outputs = self._views
        else:
            self._sample(x)
            self._advance(self._load(force), h)
            x_rate = (x - self.x_prev) / h
            force_rate = (force - self.force_prev) / h
            self.outputs = self._outputs(force, x_rate, force_rate)
            np.copyto(self.x_prev, x)  # views of self._previous
            np.copyto(self.force_prev, force)
            self._update_maxima()
        if self.response is not None:
            self.response.update(self.motion, x, force)
        return self.outputs

    def get_state(self) -> BridgeState:
        """A copy of the flat state vector, and of the few arrays kept elsewhere (`_extra_state`);
        without those (no response, no generalised-α load, no subclass extras) just the copy."""
        if self._plain_extra and self.response is None and self.integrator.previous_load is None:
            # tuple.__new__: the namedtuple without its Python-level constructor
            return tuple.__new__(BridgeState, (self._state.copy(), self.outputs is not None, _NO_EXTRA))
        return BridgeState(
            self._state.copy(),
            self.outputs is not None,
            tuple(None if a is None else a.copy() for a in self._extra_state()),
        )

    def set_state(self, state: BridgeState) -> None:
        """Restore a `get_state()` snapshot by copying it in (the snapshot stays valid for reuse)."""
        if len(state.vector) != len(self._state):  # saved with another number of contacts
            self._layout_state((len(state.vector) - len(self._state)) // 5 + self._n_contacts)
        np.copyto(self._state, state.vector)  # in place: every state array is a view of it
        if self._kernel_chosen is False:  # restored into a model never initialised
            self._choose_kernel()
        self.outputs = self._views if state.initialized else None
        if state.extra is _NO_EXTRA:  # nothing was kept outside the vector
            return
        for target, saved in zip(self._extra_state(), state.extra):
            if saved is not None and target is not None:
                np.copyto(target, saved)
        load = state.extra[1]  # generalised-α's p_n (None before `initialize`)
        if load is not None and self.integrator.previous_load is None:
            self.integrator.previous_load = load.copy()

    def _extra_state(self) -> list[np.ndarray | None]:
        """State arrays outside the flat vector, restored in place: the response's values and the
        generalised-α load of the last step (None where absent); a subclass appends its own."""
        return [
            None if self.response is None else self.response.state,
            self.integrator.previous_load,
        ]

    def _choose_kernel(self) -> None:
        self._kernel = compiled.kernels() if self._kernel_applies() else None
        self._kernel_chosen = True
        if self._kernel is not None:
            edges, origin, length, scale, cell_dofs = self.probe._contact_cells
            geometry = np.stack((np.append(edges, np.inf), origin, length))  # edges padded to n_cells
            track = self.track.kernel_profiles()
            tables = self.track.kernel_tables()
            self._kernel_tables = (track, tables, geometry, scale, cell_dofs, _CONTACT)  # of sample_and_step
            self._track_in_numpy = bool((track[:, 0] == 3.0).any())

    def _kernel_applies(self) -> bool:
        """The compiled step is this class's own load, Newmark average acceleration and outputs; a
        subclass that changes them (the modal bridge) or generalised-α steps with numpy."""
        own = type(self)._advance is BridgeModel._advance and type(self)._outputs is BridgeModel._outputs
        return own and type(self.integrator) is NewmarkAverageAcceleration

    def _kernel_inputs(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Mass, stiffness and the effective factor for h stacked (3, 4, n) in C order, and the
        work arrays (cached)."""
        found = self._kernel_arrays.get(h)
        if found is None:
            factor = self.integrator.effective_factor(h)
            bands = (self.integrator.mass.ab, self.integrator.stiffness.ab, factor.factor)
            found = (np.ascontiguousarray(np.stack(bands)), np.empty((6, self.beam.n_free)))
            if len(self._kernel_arrays) >= CACHED_STEP_SIZES:
                self._kernel_arrays.clear()
            self._kernel_arrays[h] = found
        return found

    def _check_step_size(self, h: float) -> None:
        """The round-off self-check of conditioning.py (skipped where this model passed it before); a
        generalised-α integrator's previous load (its state) is set aside, so that the check starts
        from its own equilibrium."""
        saved = self.integrator.previous_load
        if saved is not None:
            self.integrator.previous_load = None
        try:
            check_model_once(self, h)
        finally:
            if saved is not None:
                self.integrator.previous_load = saved

    def _start(self, load: np.ndarray, initial_state: str) -> None:
        """Initial motion: at rest, undeformed or in static equilibrium under `load`."""
        self.v[:] = 0.0
        if initial_state == "static":
            self.u[:] = self.integrator.static(load)
            self.a[:] = 0.0
        else:
            self.u[:] = 0.0
            self.a[:] = self.integrator.acceleration(self.u, self.v, load)
        self.integrator.begin(load)

    def _advance(self, load: np.ndarray, h: float) -> None:
        """Advance the motion by h under the end-of-step `load` (a modal model overrides this)."""
        self.integrator.step(self.u, self.v, self.a, load, h)

    # internals

    @staticmethod
    def _inputs(x, force) -> tuple[np.ndarray, np.ndarray]:
        if type(x) is not np.ndarray or x.dtype != np.float64:
            x = np.asarray(x, dtype=float)
        if type(force) is not np.ndarray or force.dtype != np.float64:
            force = np.asarray(force, dtype=float)
        if x.ndim != 1 or x.shape != force.shape:
            raise ValueError("contact positions and forces must be 1D arrays of the same length")
        return x, force

    def _sample(self, x: np.ndarray) -> None:
        """Probe rows and track values at the contacts by numpy (the compiled step samples its own),
        reused while the positions do not change."""
        key = x.tobytes()  # cheaper than comparing arrays; equal bytes are equal positions
        if key != self._sampled_x:
            self._contact_probe_table(x)
            self.track.surface_into(x, self._surface_table)
            self._sampled_x = key
            self._kernel_sampled.fill(np.nan)  # the published step's record is stale

    def _resample_for_kernel(self, x: np.ndarray) -> None:
        """Before a compiled step at new positions: size the row tables for len(x) contacts and
        let numpy sample the track profiles the kernel does not (a tabulated ballast stiffness); the numpy
        path's DOF lists become stale (the kernel rewrites the contact rows)."""
        if len(self._probe_dofs) != 3 * len(x) + len(self._midspan_rows[0]):
            self._size_probe_table(len(x))
        if self._track_in_numpy:
            self.track.surface_into(x, self._surface_table, numpy_only=True)
        self._cells = self._load_dofs = None
        self._kernel_sampled.fill(np.nan)  # the published step's record is stale

    def _load(self, force: np.ndarray) -> np.ndarray:
        """Nodal loads −Σ F_i N(x_i)ᵀ at the sampled positions (a compressive force pushes down)."""
        rows = self._value_rows  # ProbeRows.spread with the DOF list flattened once per element change
        dofs = self._load_dofs
        if dofs is None:  # sampled by the compiled probe
            dofs = self._load_dofs = self._contact_dofs[:, 0, :4].ravel()
        spread = np.bincount(
            dofs, weights=(rows.weights * force[:, None]).ravel(), minlength=self.beam.n_free
        )
        return -spread.astype(float, copy=False)  # bincount of no points is an int array

    def _fixed_probe_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows of the mid-span outputs over the flat motion [u, u̇, ü], padded to 8 entries.

        Order: displacement, acceleration, moment, velocity (the first three are the maxima).
        Padding entries have weight 0 and point at DOF 0.
        """
        n, mid, moment = self.beam.n_free, self._mid_rows, self._moment_rows
        n_spans = len(mid.dofs)
        dofs = np.zeros((4, n_spans, 8), dtype=np.intp)
        weights = np.zeros((4, n_spans, 8))
        for row, offset in ((0, 0), (1, 2 * n), (3, n)):
            dofs[row, :, :4] = mid.dofs + offset
            weights[row, :, :4] = mid.weights
        dofs[2], weights[2] = moment.dofs, moment.weights
        return dofs.reshape(-1, 8), weights.reshape(-1, 8)

    def _contact_probe_table(self, x: np.ndarray) -> None:
        """Write the contact rows (deflection and slope over u, deflection over u̇, per contact)
        before the mid-span rows, so that one gather and one product evaluate every output row
        (the compiled step writes the same numbers itself, `step_kernel.sample_and_step`)."""
        if len(self._probe_dofs) != 3 * len(x) + len(self._midspan_rows[0]):
            self._size_probe_table(len(x))
        cells = self.probe.contact_cells(x)
        self.probe.contact_weights(x, cells, self._contact_weights)
        key = cells.tobytes()
        if key != self._cells:
            self.probe.contact_dofs(cells, self._contact_dofs)
            self._load_dofs = self._contact_dofs[:, 0, :4].ravel()  # contiguous copy for bincount
            self._cells = key

    def _size_probe_table(self, n_c: int) -> None:
        """The output row tables (contact rows, then the mid-span rows) and the track table for
        n_c contacts."""
        fixed_dofs, fixed_weights = self._midspan_rows
        self._probe_dofs = np.vstack((np.zeros((3 * n_c, 8), dtype=np.intp), fixed_dofs))
        self._probe_weights = np.vstack((np.zeros((3 * n_c, 8)), fixed_weights))
        self._surface_table = np.empty((2, 2, n_c))
        # positions the compiled published step last sampled (published_step.py); NaN: none
        self._kernel_sampled = np.full(n_c, np.nan)
        self._contact_dofs = self._probe_dofs[: 3 * n_c].reshape(n_c, 3, 8)  # contiguous views
        self._contact_weights = self._probe_weights[: 3 * n_c].reshape(n_c, 3, 8)
        self._value_rows = ProbeRows(self._contact_dofs[:, 0, :4], self._contact_weights[:, 0, :4])
        self._cells = None

    def _outputs(self, force, x_rate, force_rate) -> Outputs:
        """Outputs of the current motion at the sampled contact positions.

        w = N u + r − F c and its slope N' u + r' − F c' (c = 1/k_b), ẇ = N u̇ + ẋ w' − Ḟ c.
        """
        n_c = len(force)
        rows = np.einsum("rk,rk->r", self._probe_weights, self.motion.ravel().take(self._probe_dofs))
        probed = rows[: 3 * n_c].reshape(n_c, 3).T  # N u, N' u, N u̇
        surface = self._surface_table  # [[r, r'], [c, c']]
        contact = self._contact  # w, w', ẇ
        np.add(probed[:2], surface[0], out=contact[:2])
        contact[:2] -= force * surface[1]
        wdot = np.multiply(x_rate, contact[1], out=contact[2])
        wdot += probed[2]
        wdot -= force_rate * surface[1, 0]
        self.midspan[:] = rows[3 * n_c :].reshape(4, -1)
        return self._views

    def _update_maxima(self) -> None:
        np.maximum(self.maxima, np.abs(self.midspan[:3]), out=self.maxima)
