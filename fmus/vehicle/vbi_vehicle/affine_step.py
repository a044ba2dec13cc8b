"""The moving-vehicle step as one affine map, identified from `MovingVehicle.reference_step`.

For a given step size (and the two step sizes before it, which the road's backward difference
uses) the step is linear in the state s = [q, v, a of every DOF, the road history rows] and the
inputs u = [road_w, road_wdot] at t+h, and the contact force is affine in the new state:

    s+ = T s + U u,        F+ = F_s + G s+.

T, U and G are found once per step-size key by running the reference step on unit states and unit
inputs (the model is linear: displacements are measured from static equilibrium), then applying the
map costs two small matrix products instead of some fifty numpy calls on 2-element arrays. The
reference step stays the physics; tests/vehicle/test_vehicle_affine_step.py checks the two agree.
"""

from __future__ import annotations

import numpy as np


class AffineStep:
    """Steps a MovingVehicle through its affine one-step map (same state arrays, same outputs)."""

    _CACHE_SIZE = 8

    def __init__(self, model) -> None:
        self.model = model
        self._dofs = model._dofs  # (3, nd): q, v, a, internal DOF order
        self._road = model.road._data  # (5, n): w, w_-1, w_-2, w', w''
        self._n_dofs = self._dofs.size
        self._n = self._road.shape[1]
        # the model keeps [dofs, road] at the start of one buffer: the state vector s is a view
        self._state = model._buffer[: self._n_dofs + self._road.size]
        self._inputs = np.zeros(2 * self._n)
        self._road_w, self._road_wdot = self._inputs[: self._n], self._inputs[self._n :]
        self._new = np.empty(self._state.size)  # T s + U u, before it becomes the state
        self._input_part = np.empty(self._state.size)  # U u
        self._force = np.empty(self._n)  # F_s + G s+, before it becomes the contact force
        self._force_part = np.empty(self._n)  # G s+
        self._static_load, self._contact_force = model.static_load, model.contact_force
        self._rate_input = model.road.source == "input"  # otherwise road_wdot is ignored (may be None)
        self._maps: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def step(self, h: float, road_w, road_wdot) -> None:
        """Advance by h with the road displacement (and rate) under each wheel at t+h."""
        self.try_step(h, road_w, road_wdot, False)

    def try_step(self, h: float, road_w, road_wdot, compressive: bool) -> bool:
        """`step`; with `compressive`, only if no contact force would pull (every F+ >= 0, none
        NaN): otherwise nothing changes and False is returned, so the caller needs no saved state.

        The new state and forces go to buffers first; every product and sum is the one `step`
        always made (T @ s, U @ u, their sum, F_s + G @ s+), without allocating. `ndarray.dot`
        with `out` makes the same BLAS call as `@` (dgemv; the same bits, tested) at a third of
        the cost of `np.matmul` on these small arrays.
        """
        road = self.model.road
        if type(h) is not float:
            h = float(h)
        previous = road._steps
        maps = self._maps.get((h, previous))
        if maps is None:
            maps = self._identify(h)
            if len(self._maps) >= self._CACHE_SIZE:
                self._maps.clear()
            self._maps[(h, previous)] = maps
        T, U, G = maps
        new, force = self._new, self._force
        np.copyto(self._road_w, road_w)
        if self._rate_input:
            np.copyto(self._road_wdot, road_wdot)
        T.dot(self._state, out=new)  # T @ s
        new += U.dot(self._inputs, out=self._input_part)  # + U @ u
        if not compressive:
            np.add(self._static_load, G.dot(new, out=self._force_part), out=self._contact_force)
            np.copyto(self._state, new)
            road._steps = (h, previous[0] if previous is not None else h)
            return True
        np.add(self._static_load, G.dot(new, out=self._force_part), out=force)
        for value in force.tolist():  # as contact_force.min() >= 0.0, NaN included
            if not value >= 0.0:
                return False
        np.copyto(self._state, new)
        np.copyto(self._contact_force, force)
        road._steps = (h, previous[0] if previous is not None else h)
        return True

    def _identify(self, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """T, U, G of the reference step from the current step-size history (state left unchanged)."""
        model, road = self.model, self.model.road
        saved = model.get_state()
        steps = road._steps
        size, n = self._state.size, self._n
        T = np.empty((size, size))
        U = np.empty((size, 2 * n))
        G = np.empty((n, size))
        zeros = np.zeros(n)
        try:
            for j in range(size):
                self._set_state(np.eye(1, size, j)[0], steps)
                model.reference_step(h, zeros, zeros)
                T[:, j] = self._get_state()
            for j in range(2 * n):
                unit = np.eye(1, 2 * n, j)[0]
                self._set_state(np.zeros(size), steps)
                model.reference_step(h, unit[:n], unit[n:])
                U[:, j] = self._get_state()
            for j in range(size):
                self._set_state(np.eye(1, size, j)[0], steps)
                model._update_force()
                G[:, j] = model.contact_force - model.static_load
        finally:
            model.set_state(saved)
        return T, U, G

    def _set_state(self, s: np.ndarray, steps) -> None:
        self._state[:] = s
        self.model.road._steps = steps

    def _get_state(self) -> np.ndarray:
        return self._state.copy()
