"""The three vehicle models behind one contract: place(w, wdot) at t0, then step(h, w, wdot) per time step.

Inputs are the road displacement and rate under each wheel at the end of the step; afterwards
`contact_force` (total, compressive positive), `wheel_z` and `body` (z, z', z'', theta, theta', theta'')
hold the values at t+h. Displacements are measured from static equilibrium on a flat rigid road.
"""

from __future__ import annotations

import numpy as np

from .affine_step import AffineStep
from .contact import ContactStep
from .matrices import axle_arms, body_dofs, suspension_matrices
from .newmark import NewmarkSolver
from .parameters import VehicleParameters
from .road import RoadSequence
from .state import BufferedState
from .statics import equilibrium, static_axle_loads

BODY_OUTPUTS = ("body_z", "body_zdot", "body_zddot", "body_pitch", "body_pitch_rate", "body_pitch_acc")


class MovingVehicle(BufferedState):
    """Rigid body (bounce, pitch) on n suspended wheels; rigid contact prescribes a wheel, a tyre frees it.

    Free DOFs (body and tyred wheels) are integrated by Newmark average acceleration; rigid-contact
    wheels are prescribed from the road sequence and enter the right-hand side. Internally the DOFs
    are reordered as [body, tyred wheels, rigid wheels] so that free and prescribed parts are slices.
    """

    def __init__(self, params: VehicleParameters):
        self.params = params
        n = params.n_axles
        nb = body_dofs(params)
        m, C, K = suspension_matrices(params)
        self._suspension = (m.copy(), C.copy(), K.copy())  # axle order, without tyres (contact.py)
        kt = np.asarray(params.tyre_stiffness)
        if params.contact_law == "hertz":
            # tangent of C_H delta^1.5 at the static compression: used for the start equilibrium
            # (place) only; the steps use the nonlinear law (contact.py)
            ch = np.asarray(params.hertz_constant)
            kt = 1.5 * ch ** (2.0 / 3.0) * static_axle_loads(params) ** (1.0 / 3.0)
        ct = np.asarray(params.tyre_damping)
        wheels = nb + np.arange(n)
        K[wheels, wheels] += kt
        C[wheels, wheels] += ct
        rigid = np.asarray(params.rigid_contact)
        order = np.concatenate([np.arange(nb), wheels[~rigid], wheels[rigid]])
        self._order = order
        m, C, K = m[order], C[np.ix_(order, order)], K[np.ix_(order, order)]
        nf = nb + int((~rigid).sum())
        self._nb, self._nf = nb, nf
        axle_dof = np.argsort(order)[nb:]  # internal index of each axle's wheel DOF
        contiguous = np.array_equal(axle_dof, np.arange(nb, nb + n))
        self._axle_dof = slice(nb, nb + n) if contiguous else axle_dof
        self._has_rigid, self._has_tyre = bool(rigid.any()), bool((~rigid).any())
        self._tyred_axles = np.flatnonzero(~rigid)
        self._rigid_axles = np.flatnonzero(rigid)
        self._rigid = rigid
        self._arms = axle_arms(params)
        self._m, self._C, self._K = m, C, K
        self._K_fp, self._C_fp = K[:nf, nf:], C[:nf, nf:]
        self._solver = NewmarkSolver(m[:nf], C[:nf, :nf], K[:nf, :nf])
        self._kt_free, self._ct_free = kt[self._tyred_axles], ct[self._tyred_axles]
        self._kt, self._ct = kt, ct
        self._k = np.asarray(params.suspension_stiffness)
        self._c = np.asarray(params.suspension_damping)
        self._mw = np.asarray(params.wheel_mass)
        # m_w z'' of rigid wheels, per axle: wheel mass (0 for tyred axles) times the prescribed
        # acceleration a[nf:] gathered into axle order
        self._rigid_mw = np.where(rigid, self._mw, 0.0)
        self._rigid_order = np.clip(np.cumsum(rigid) - 1, 0, None)
        self.static_load = static_axle_loads(params)
        nd = nb + n
        # the whole state in one buffer (rows q, v, a of the DOFs, internal order; the road
        # sequence; the contact forces): the affine step maps it in place, a saved state is one copy
        self._buffer = np.zeros(3 * nd + 6 * n)
        self._dofs = self._buffer[: 3 * nd].reshape(3, nd)
        road_data = self._buffer[3 * nd : 3 * nd + 5 * n].reshape(5, n)
        self.road = RoadSequence(n, params.road_rate_source, data=road_data)
        self.contact_force = self._buffer[3 * nd + 5 * n :]
        self.contact_force[:] = self.static_load
        # hot-path shortcuts (same arithmetic, fewer numpy calls on these tiny arrays)
        self._free = self._dofs[:, :nf]  # views: rows q, v, a of free and prescribed DOFs
        self._prescribed = self._dofs[:, nf:]
        self._rigid_in_order = bool(rigid.all())  # prescribed DOFs are the axles, in axle order
        self._rigid_mass = bool(np.any(self._rigid_mw != 0.0))
        self._damped = bool(np.any(self._c != 0.0))
        self._affine: AffineStep | None = None  # built at the first step
        # unilateral contact / Hertz: the general step; the affine map stays the fast path while
        # every wheel is in contact and no force would pull (linear laws only)
        self._linear_law = params.contact_law == "linear"
        self._contact = ContactStep.of_vehicle(self) if (params.unilateral or not self._linear_law) else None
        self._set_contact(np.ones(n, dtype=bool))

    def _tyre_load(self, with_rate: bool = True) -> np.ndarray:
        """Load of the tyre springs/dampers on the free DOFs: k_t w + c_t w' on tyred wheel rows."""
        load = np.zeros(self._nf)
        axles = self._tyred_axles
        load[self._nb :] = self._kt_free * self.road.w[axles]
        if with_rate:
            load[self._nb :] += self._ct_free * self.road.wdot[axles]
        return load

    def place(self, road_w, road_wdot) -> None:
        """Static equilibrium on road displacements w at t0; body at rest, wheels moving with the road.

        Rigid wheels take the road rate; massless tyred wheels take the rate their dampers impose
        (c_t w' / (c + c_t)); massive tyred wheels start at rest. Accelerations of massive DOFs
        follow from the equations of motion; massless ones and the road acceleration start at 0.
        """
        self.road.start(road_w, road_wdot)
        self._set_contact(np.ones(self.params.n_axles, dtype=bool))
        nb, nf = self._nb, self._nf
        q, v, a = self._dofs
        self._dofs[:] = 0.0
        q[nf:] = self.road.w[self._rigid_axles]
        v[nf:] = self.road.wdot[self._rigid_axles]
        q[:nf] = equilibrium(self._K, np.arange(nf), np.arange(nf, len(q)), q[nf:], self._tyre_load(False))
        for row, axle in zip(range(nb, nf), self._tyred_axles):
            damping = self._c[axle] + self._ct[axle]
            if self._m[row] == 0.0 and damping > 0.0:
                v[row] = self._ct[axle] * self.road.wdot[axle] / damping
        residual = self._tyre_load() - self._K[:nf] @ q - self._C[:nf] @ v
        massive = np.flatnonzero(self._m[:nf] > 0.0)
        a[massive] = residual[massive] / self._m[massive]
        self._update_force()

    def _restart(self, h: float, road_w) -> None:
        """Re-place at t0 with the road rate of the first step (road.start_rate): consistent start."""
        w0 = self.road.w.copy()
        self.place(w0, self.road.start_rate(h, road_w))
        self.road.start_pending = False

    def step(self, h: float, road_w, road_wdot) -> None:
        """Advance by h with the road displacement (and rate) under each wheel at t+h.

        Applies the affine one-step map of `reference_step` (affine_step.py): the same discrete
        equations, two small matrix products instead of some fifty numpy calls.
        """
        if self.road.start_pending:
            self._restart(h, road_w)
        contact = self._contact
        if contact is None or (self._linear_law and self.all_in_contact):
            affine = self._affine
            if affine is None:
                affine = self._affine = AffineStep(self)
            if affine.try_step(h, road_w, road_wdot, contact is not None):
                return  # bilateral, or every force still compressive
        self._contact_step(h, road_w, road_wdot)

    def _contact_step(self, h: float, road_w, road_wdot) -> None:
        """The step of unilateral or nonlinear contact (contact.py), from the state at t."""
        road = self.road
        predicted = road.w + h * road.wdot + 0.5 * h * h * road.wddot
        road.advance(h, road_w, road_wdot)
        order = self._order
        q, v, a = (np.empty(len(order)) for _ in range(3))
        q[order], v[order], a[order] = self._dofs
        contact = self._contact
        if contact is None:  # a bilateral linear car always takes the affine step
            raise RuntimeError("contact step of a vehicle without a contact law")
        q, v, a, touch, force = contact.step(h, q, v, a, self.in_contact, road, predicted)
        self._dofs[0], self._dofs[1], self._dofs[2] = q[order], v[order], a[order]
        self._set_contact(touch)
        self.contact_force[:] = force

    def reference_step(self, h: float, road_w, road_wdot) -> None:
        """The step written out: road sequence, prescribed wheels, Newmark on the free DOFs, forces."""
        road = self.road
        if road.start_pending:
            self._restart(h, road_w)
        road.advance(h, road_w, road_wdot)
        prescribed = self._prescribed
        if self._rigid_in_order:
            prescribed[0] = road.w
            prescribed[1] = road.wdot
            prescribed[2] = road.wddot
        else:
            rigid = self._rigid_axles
            prescribed[0] = road.w[rigid]
            prescribed[1] = road.wdot[rigid]
            prescribed[2] = road.wddot[rigid]
        if self._has_tyre:
            load = self._tyre_load() - self._K_fp @ prescribed[0] - self._C_fp @ prescribed[1]
        else:  # 0 − K_fp q_p − C_fp v_p, without building the zero tyre load
            load = np.negative(self._K_fp @ prescribed[0]) - self._C_fp @ prescribed[1]
        free = self._free
        self._solver.step_in_place(h, free[0], free[1], free[2], load)
        self._update_force()

    def suspension_reaction(self, q, v, a) -> np.ndarray:
        """Force of each wheel on the road from its suspension and inertia, F_s + m_w z'' - k D - c D'
        (DOFs in axle order [body, wheels]): the reaction of a rigid wheel in contact."""
        nb = self._nb
        wheel = slice(nb, nb + self.params.n_axles)
        z, zd, zdd = q[wheel], v[wheel], a[wheel]
        extension = self._arms @ q[:nb] - z
        rate = self._arms @ v[:nb] - zd
        return self.static_load + self._mw * zdd - self._k * extension - self._c * rate

    def _update_force(self) -> None:
        nb = self._nb
        q, v, a = self._dofs
        body_q, body_v = q[:nb], v[:nb]
        wheel_q, wheel_v = q[self._axle_dof], v[self._axle_dof]
        extension = self._arms @ body_q - wheel_q
        force = self.static_load - self._k * extension
        if self._damped:
            extension_rate = self._arms @ body_v - wheel_v
            force -= self._c * extension_rate
        if self._has_rigid and self._rigid_mass:
            force += self._rigid_mw * a[self._nf :][self._rigid_order]
        if self._has_tyre:
            tyred, road = self._tyred_axles, self.road
            force[tyred] = (
                self.static_load[tyred]
                + self._kt_free * (road.w[tyred] - wheel_q[tyred])
                + self._ct_free * (road.wdot[tyred] - wheel_v[tyred])
            )
        self.contact_force[:] = force

    @property
    def wheel_z(self) -> np.ndarray:
        return self._dofs[0, self._axle_dof]

    def buffer_rows(self) -> dict[str, np.ndarray]:
        """Where `contact_force`, `wheel_z` and `body` sit in `_buffer` (positions; for one axle
        only the bounce rows: its pitch is 0), so that a wrapper publishes them by one gather."""
        nd, n = self._dofs.shape[1], self.params.n_axles
        body = [0, nd, 2 * nd] + ([1, nd + 1, 2 * nd + 1] if self._nb == 2 else [])
        return {
            "contact_force": np.arange(3 * nd + 5 * n, 3 * nd + 6 * n),
            "wheel_z": np.arange(nd)[self._axle_dof],
            "body": np.array(body),
        }

    @property
    def body(self) -> np.ndarray:
        """(z, z', z'', theta, theta', theta'') of the body; pitch 0 for one axle."""
        if self._nb == 1:
            return np.concatenate((self._dofs[:, 0], np.zeros(3)))
        return self._dofs[:, :2].T.ravel()


class MovingMass:
    """Each axle a point mass M_i = F_s,i / g in rigid contact: F_i = M_i (g + z''_i); no suspension.

    In contact z = w (rates from the road sequence). Unilateral contact: a mass whose force would
    pull flies (z'' = -g, Newmark) until it would sink below the road; the step it lands,
    z'' = (w' - z'_before) / h, so the force carries the landing impulse M dv.
    """

    def __init__(self, params: VehicleParameters):
        self.params = params
        self.static_load = static_axle_loads(params)
        self.mass = self.static_load / params.gravity
        n = params.n_axles
        self.road = RoadSequence(n, params.road_rate_source)
        self.contact_force = self.static_load.copy()
        self._z = np.zeros((3, n))  # own q, v, a of every mass
        self.in_contact = np.ones(n, dtype=bool)

    def place(self, road_w, road_wdot) -> None:
        self.road.start(road_w, road_wdot)
        self.in_contact[:] = True
        self._follow_road(np.ones(self.params.n_axles, dtype=bool))
        self._update_force()

    def _follow_road(self, which) -> None:
        road, z = self.road, self._z
        z[0, which], z[1, which], z[2, which] = road.w[which], road.wdot[which], road.wddot[which]

    def step(self, h: float, road_w, road_wdot) -> None:
        road = self.road
        if road.start_pending:  # consistent rate at t0 from the first step (road.start_rate)
            self.place(road.w.copy(), road.start_rate(h, road_w))
            road.start_pending = False
        predicted = road.w + h * road.wdot + 0.5 * h * h * road.wddot
        road.advance(h, road_w, road_wdot)
        if not self.params.unilateral:
            self._follow_road(np.ones(self.params.n_axles, dtype=bool))
            self._update_force()
            return
        q, v, a = self._z.copy()
        g = self.params.gravity
        # airborne at t: ballistic Newmark step (z'' = -g in the coordinates measured from static)
        fly_q = q + h * v + 0.25 * h * h * (a - g)
        fly_v = v + 0.5 * h * (a - g)
        was = self.in_contact
        contact_force_in = self.mass * (g + np.where(was, road.wddot, (road.wdot - v) / h))
        stays = was & (contact_force_in >= 0.0)
        # landing decided from the state at t (flight against the road extrapolated from t), so
        # that it does not flip between the master's iterations of one step (contact.py)
        lands = ~was & (fly_q < predicted) & (contact_force_in >= 0.0)
        touch = stays | lands
        z = self._z
        z[0] = np.where(touch, road.w, fly_q)
        z[1] = np.where(touch, road.wdot, fly_v)
        z[2] = np.where(stays, road.wddot, np.where(lands, (road.wdot - v) / h, -g))
        self.in_contact = touch
        self._update_force()

    def _update_force(self) -> None:
        force = self.mass * (self.params.gravity + self._z[2])
        self.contact_force = np.where(self.in_contact, force, 0.0)

    @property
    def wheel_z(self) -> np.ndarray:
        return self._z[0]

    @property
    def body(self) -> tuple[float, ...]:
        """Mass-weighted mean motion of the axle masses; no pitch."""
        share = self.mass / self.mass.sum()
        z = self._z
        return (share @ z[0], share @ z[1], share @ z[2], 0.0, 0.0, 0.0)

    def get_state(self) -> dict:
        return {
            "road": self.road.get_state(),
            "z": self._z.copy(),
            "touch": self.in_contact.copy(),
            "force": self.contact_force.copy(),
        }

    def set_state(self, state: dict) -> None:
        self.road.set_state(state["road"])
        np.copyto(self._z, state["z"])
        self.in_contact = state["touch"].copy()
        self.contact_force = state["force"].copy()


class MovingForce:
    """Constant axle loads F_i = F_s,i; the wheels follow the road, nothing else moves."""

    def __init__(self, params: VehicleParameters):
        self.params = params
        self.static_load = static_axle_loads(params)
        self.contact_force = self.static_load.copy()
        self._w = np.zeros(params.n_axles)
        self.in_contact = np.ones(params.n_axles, dtype=bool)

    def place(self, road_w, road_wdot) -> None:
        self._w[:] = road_w

    def step(self, h: float, road_w, road_wdot) -> None:
        self._w[:] = road_w

    @property
    def wheel_z(self) -> np.ndarray:
        return self._w

    @property
    def body(self) -> tuple[float, ...]:
        return (0.0,) * 6

    def get_state(self) -> dict:
        return {"w": self._w.copy()}

    def set_state(self, state: dict) -> None:
        np.copyto(self._w, state["w"])


MODEL_CLASSES = {"moving_vehicle": MovingVehicle, "moving_mass": MovingMass, "moving_force": MovingForce}


def build_model(params: VehicleParameters):
    """The model selected by params.model."""
    return MODEL_CLASSES[params.model](params)
