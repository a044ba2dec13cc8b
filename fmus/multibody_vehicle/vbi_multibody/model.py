"""The multibody vehicle behind `place(w, ẇ)` at t0 and `step(h, w, ẇ)` per time step.

Coordinates y = [r, z_w]: the body DOFs reduced by the joint constraints, q_b = T r (exact
constraints, a null-space basis), then one wheel DOF per axle. Free coordinates (r, tyred wheels)
are integrated by Newmark average acceleration with the effective matrix factorised once per step
size; wheels in rigid contact are prescribed from the road sequence (`vbi_vehicle.road`: the
vehicle FMU's rates, backward difference by default) and enter the right-hand side. Everything is
one dense block over the whole train: one matrix product per term and step, whatever the number
of coaches. Unilateral contact (lift-off, flight, landing) is the vehicle core's `ContactStep`
on the same coordinates; while every wheel is in contact and no force would pull, the linear step
is used unchanged.

Displacements are measured from static equilibrium on a flat rigid road. Contact forces are total
and compressive positive: rigid wheel p, F_p = F_s,p + m_p ẅ_p + (K y + C ẏ)_p (the reaction of
the road on the prescribed wheel); tyred wheel, F = F_s + k_t (w − z_w) + c_t (ẇ − ż_w).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lu_factor, lu_solve
from scipy.sparse import csr_matrix

from ._vehicle import BufferedState, ContactStep, RoadSequence
from .assembly import assemble, constraint_basis
from .description import VehicleDescription
from .products import RowProduct


def _compact(A: np.ndarray):
    """A as a CSR matrix where it is mostly zeros (a train: one block per coach), else as it is:
    the product then costs what the coupled entries cost, not the square of the train's size."""
    if A.size >= 4096 and np.count_nonzero(A) <= 0.2 * A.size:
        return csr_matrix(A)
    return A


def _index(rows: np.ndarray) -> slice | np.ndarray:
    """A slice where the rows are contiguous (cheaper to index with), else the rows."""
    if len(rows) and np.array_equal(rows, np.arange(rows[0], rows[0] + len(rows))):
        return slice(int(rows[0]), int(rows[0]) + len(rows))
    return rows


class MultibodyModel(BufferedState):
    """A linear multibody vehicle (or train) in rigid or tyred contact with the road."""

    def __init__(
        self, d: VehicleDescription, road_rate_source: str = "backward", contact: str = "unilateral"
    ):
        self.description = d
        asm = assemble(d)
        self.assembly = asm
        n = d.n_axles
        rigid = np.array([a.rigid for a in d.axles])
        self.rigid = rigid
        n_body = int(asm.wheel_dof[0]) if n else asm.n_dofs  # physical body DOFs come first
        G = asm.constraints
        if G.shape[0] and np.abs(G[:, n_body:]).max(initial=0.0) > 0:
            raise ValueError("joints may only connect bodies")
        Tb = constraint_basis(G[:, :n_body], n_body)
        nr = Tb.shape[1]
        self._nr = nr
        ny = nr + n
        P = np.zeros((asm.n_dofs, ny))  # physical DOFs from the coordinates y
        P[:n_body, :nr] = Tb
        P[n_body:, nr:] = np.eye(n)
        self.P = P
        m = asm.mass
        M = P.T @ (m[:, None] * P)
        self.M, self.K, self.C = M, P.T @ asm.K @ P, P.T @ asm.C @ P  # suspension only
        kt, ct = asm.kt, asm.ct
        wheel = nr + np.arange(n)
        self._wheel = wheel
        K_lin, C_lin = self.K.copy(), self.C.copy()
        K_lin[wheel, wheel] += kt
        C_lin[wheel, wheel] += ct
        free = np.concatenate([np.arange(nr), wheel[~rigid]])
        prescribed = wheel[rigid]
        self._free, self._prescribed = _index(free), _index(prescribed)
        F, Pr = np.ix_(free, free), np.ix_(free, prescribed)
        self.Mr, self.Kr, self.Cr = M[F], K_lin[F], C_lin[F]
        self.Krp, self.Crp = K_lin[Pr], C_lin[Pr]
        if np.linalg.matrix_rank(self.Kr) < self.Kr.shape[0]:
            raise ValueError(
                "the vehicle is a mechanism: some body (or combination) has no static support; "
                "check the suspension stages, axles and pitch inertias"
            )
        self._tyred = np.flatnonzero(~rigid)
        self._rigid_axles = np.flatnonzero(rigid)
        tyred_rows = np.searchsorted(free, wheel[self._tyred])
        self._tyred_rows = tyred_rows
        E = np.zeros((len(free), len(self._tyred)))
        E[tyred_rows, np.arange(len(self._tyred))] = 1.0
        self._E = E  # load on the free coordinates per unit tyre force
        self._kt, self._ct = kt[self._tyred], ct[self._tyred]
        self.static_load, self._static_y = self._statics(n_body)
        # state: one buffer (rows y, ẏ, ÿ; the road sequence; forces, wheel z, carbody peak; the
        # body motion, rows [bounce of each body; pitch of each body] by columns y, ẏ, ÿ), so that
        # saving and restoring it is one copy and the FMU publishes it by one gather (buffer_rows)
        nb = len(d.bodies)
        self._layout = {
            "dofs": 0,
            "road": 3 * ny,
            "contact_force": 3 * ny + 5 * n,
            "wheel_z": 3 * ny + 6 * n,
            "peak": 3 * ny + 7 * n,
            "bodies": 3 * ny + 7 * n + 1,
        }
        self._buffer = np.zeros(3 * ny + 7 * n + 1 + 6 * nb)
        self._dofs = self._buffer[: 3 * ny].reshape(3, ny)
        road_data = self._buffer[3 * ny : 3 * ny + 5 * n].reshape(5, n)
        self.road = RoadSequence(n, road_rate_source, data=road_data)
        self.contact_force = self._buffer[3 * ny + 5 * n : 3 * ny + 6 * n]
        self.wheel_z = self._buffer[3 * ny + 6 * n : 3 * ny + 7 * n]
        self._peak = self._buffer[3 * ny + 7 * n : 3 * ny + 7 * n + 1]
        self._bodies = self._buffer[3 * ny + 7 * n + 1 :].reshape(2 * nb, 3)
        self.contact_force[:] = self.static_load
        self._set_contact(np.ones(n, dtype=bool))
        self._x = self._buffer[: 3 * ny]  # rows y, ẏ, ÿ as one vector (step_matrices)
        self._all_rigid = bool(rigid.all()) and isinstance(self._prescribed, slice)
        self._wheel_index = _index(wheel)
        self._M_w, self._K_w, self._C_w = M[wheel], self.K[wheel], self.C[wheel]
        self._reaction_rows = _compact(np.hstack([self._K_w, self._C_w, self._M_w]))  # over x = (y, ẏ, ÿ)
        self._reaction = RowProduct(self._reaction_rows)
        self._inverse: dict[float, tuple] = {}
        # buffers of the step: its products, the body product's columns, and the snapshot that a
        # linear step refused for a pulling force is undone from
        self._new = np.empty(3 * len(free))
        self._force_part = np.empty(n)
        self._snapshot = np.empty_like(self._buffer)
        self._columns = np.empty(3 * ny)  # the rows y, ẏ, ÿ by columns, for the body product
        if self._all_rigid:  # views of the prescribed and free rows of (y, ẏ, ÿ)
            self._prescribed_rows = tuple(self._dofs[k, self._prescribed] for k in range(3))
            self._road_rows = (self.road.w, self.road.wdot, self.road.wddot)
        self._free_rows = self._dofs[:, self._free] if isinstance(self._free, slice) else None
        # body outputs: rows of P (over y) giving each body's bounce and pitch
        self.body_names = [b.name for b in d.bodies]
        Z = P[[asm.body_dofs[b.name][0] for b in d.bodies]]
        pitch = np.zeros((len(d.bodies), ny))
        for k, b in enumerate(d.bodies):
            it = asm.body_dofs[b.name][1]
            if it is not None:
                pitch[k] = P[it]
        self._body_rows = _compact(np.vstack([Z, pitch]))  # (2 bodies, ny)
        self._body = RowProduct(self._body_rows)
        self.carbody = np.array([b.carbody for b in d.bodies], dtype=bool)
        self._carbody_rows = Z[self.carbody]
        self._carbody_acc = np.empty(len(self._carbody_rows))
        self._contact: ContactStep | None = None
        if contact == "unilateral":
            no_hertz = np.zeros(n)
            self._contact = ContactStep(
                M,
                self.C,
                self.K,
                nr,
                self.static_load,
                rigid,
                kt,
                ct,
                no_hertz,
                True,
                self.suspension_reaction,
            )
        elif contact != "bilateral":
            raise ValueError(f"contact must be 'unilateral' or 'bilateral', got {contact!r}")

    @property
    def max_carbody_acceleration(self) -> float:
        return float(self._peak[0])

    # ---- statics ------------------------------------------------------------------------------
    def _statics(self, n_body: int) -> tuple[np.ndarray, np.ndarray]:
        """Static axle loads on a flat rigid road and the static displacement of the coordinates."""
        asm, g = self.assembly, self.description.gravity
        weight = self.P.T @ np.where(asm.translational, -asm.mass * g, 0.0)
        free, prescribed = self._free, self._prescribed
        y_s = np.zeros(self.P.shape[1])
        y_s[free] = np.linalg.solve(self.Kr, weight[free])
        loads = np.zeros(self.description.n_axles)
        rigid = self._rigid_axles
        # reaction of the road on each held wheel: its weight plus the suspension's push
        loads[rigid] = -weight[prescribed] + (self.K[prescribed] @ y_s)
        loads[self._tyred] = -self._kt * y_s[self._wheel[self._tyred]]
        return loads, y_s

    def natural_frequencies(self) -> np.ndarray:
        """Undamped natural frequencies (Hz) of the free (reduced) DOFs, rigid wheels held."""
        from scipy.linalg import eigh

        massive = np.diag(self.Mr) > 0
        if not massive.all():
            raise ValueError("natural frequencies need a mass on every reduced DOF")
        w2 = eigh(self.Kr, self.Mr, eigvals_only=True)
        return np.sqrt(np.clip(w2, 0.0, None)) / (2.0 * np.pi)

    # ---- time stepping ------------------------------------------------------------------------
    def _tyre_load(self, with_rate: bool = True) -> np.ndarray:
        if not len(self._tyred):
            return np.zeros(self.Kr.shape[0])
        road = self.road
        f = self._kt * road.w[self._tyred]
        if with_rate:
            f = f + self._ct * road.wdot[self._tyred]
        return self._E @ f

    def place(self, road_w, road_wdot) -> None:
        """Static equilibrium on the road displacements at t0, bodies at rest."""
        road = self.road
        road.start(road_w, road_wdot)
        self._set_contact(np.ones(len(self.in_contact), dtype=bool))
        y, yd, ydd = self._dofs
        self._dofs[:] = 0.0
        free, prescribed = self._free, self._prescribed
        qp = road.w[self._rigid_axles]
        vp = road.wdot[self._rigid_axles]
        y[prescribed], yd[prescribed] = qp, vp
        y[free] = np.linalg.solve(self.Kr, self._tyre_load(False) - self.Krp @ qp)
        residual = self._tyre_load() - self.Kr @ y[free] - self.Krp @ qp - self.Crp @ vp
        ydd[free] = np.linalg.lstsq(self.Mr, residual, rcond=None)[0]
        self._peak[0] = 0.0
        self._update_outputs()

    def _restart(self, h: float, road_w) -> None:
        """Re-place at t0 with the road rate of the first step (road.start_rate): consistent start."""
        w0 = self.road.w.copy()
        self.place(w0, self.road.start_rate(h, road_w))
        self.road.start_pending = False

    def effective_inverse(self, h: float) -> np.ndarray:
        """(K + 2/h C + 4/h² M)⁻¹ over the free coordinates."""
        effective = self.Kr + (2.0 / h) * self.Cr + (4.0 / (h * h)) * self.Mr
        return lu_solve(lu_factor(effective, check_finite=False), np.eye(len(effective)), check_finite=False)

    def step_matrices(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(Φ, Ψ): the Newmark step of the free coordinates as one product, cached per step size.

        With x = the rows (y, ẏ, ÿ) of every coordinate, the prescribed ones already set to the road
        at t+h, the free ones at t+h are Φ x + Ψ f (rows y, ẏ, ÿ of the free coordinates), f the
        road's push on the tyres k_t w + c_t ẇ: the average-acceleration relations, rhs = −K_fp q_p −
        C_fp v_p + M (4/h² r + 4/h ṙ + r̈) + C (2/h r + ṙ) + E f, r⁺ = K_eff⁻¹ rhs, r̈⁺ = 4/h² (r⁺ − r) −
        4/h ṙ − r̈, ṙ⁺ = ṙ + h/2 (r̈ + r̈⁺), written out once.
        """
        found = self._inverse.get(h)
        if found is None:
            if len(self._inverse) >= 4:
                self._inverse.clear()
            ny = self._dofs.shape[1]
            free = np.arange(ny)[self._free]
            prescribed = np.arange(ny)[self._prescribed]

            def select(rows, block):
                S = np.zeros((len(rows), 3 * ny))
                S[np.arange(len(rows)), block * ny + rows] = 1.0
                return S

            Sr, Srd, Srdd, Sqp, Svp = (
                select(free, 0), select(free, 1), select(free, 2), select(prescribed, 0), select(prescribed, 1)
            )  # fmt: skip
            c0, c1, c2 = 4.0 / (h * h), 4.0 / h, 2.0 / h
            inverse = self.effective_inverse(h)
            rhs = (
                -self.Krp @ Sqp
                - self.Crp @ Svp
                + self.Mr @ (c0 * Sr + c1 * Srd + Srdd)
                + self.Cr @ (c2 * Sr + Srd)
            )
            R = inverse @ rhs
            A = c0 * (R - Sr) - c1 * Srd - Srdd
            V = Srd + 0.5 * h * (Srdd + A)
            Phi = np.vstack([R, V, A])
            IE = inverse @ self._E
            Psi = np.vstack([IE, 0.5 * h * c0 * IE, c0 * IE])
            Phi, Psi = _compact(Phi), _compact(Psi)
            found = (Phi, Psi, RowProduct(Phi), RowProduct(Psi))  # the matrices and their products
            self._inverse[h] = found
        return found[0], found[1]

    def step(self, h: float, road_w, road_wdot) -> None:
        """Advance by h with the road displacement (and rate) under each wheel at t+h.

        While every wheel is in contact: the linear step, taken in place after a snapshot of the
        state buffer into a buffer of its own, and undone from it if a force would pull (then the
        contact step). `reference_step` is the same step written with plain products and states.
        """
        road = self.road
        if road.start_pending:
            self._restart(h, road_w)
        contact = self._contact
        if contact is None:
            self._linear_step(h, road_w, road_wdot)
            return
        if self.all_in_contact:
            snapshot, steps = self._snapshot, road._steps
            np.copyto(snapshot, self._buffer)
            self._linear_step(h, road_w, road_wdot)
            if self.contact_force.min() >= 0.0:
                return
            np.copyto(self._buffer, snapshot)  # in_contact and the flags are those of the snapshot
            road._steps = steps
        self._contact_step(h, road_w, road_wdot)

    def _contact_step(self, h: float, road_w, road_wdot) -> None:
        """The vehicle core's contact step (lift-off, flight, landing) from the state at t."""
        road = self.road
        predicted = road.w + h * road.wdot + 0.5 * h * h * road.wddot
        road.advance(h, road_w, road_wdot)
        dofs = self._dofs
        contact = self._contact
        assert contact is not None
        q, v, a, touch, force = contact.step(h, dofs[0], dofs[1], dofs[2], self.in_contact, road, predicted)
        dofs[0], dofs[1], dofs[2] = q, v, a
        self._set_contact(touch)
        self.contact_force[:] = force
        self.wheel_z[:] = q[self._wheel]
        self._track_peak()
        self._update_bodies()

    def _linear_step(self, h: float, road_w, road_wdot) -> None:
        """Every wheel in contact: Newmark on the free coordinates, rigid wheels from the road.

        The products go to buffers (`RowProduct.into`: the bits of `A @ x`) and the rows are
        copied through views laid out once; the values are those of `reference_step`.
        """
        road = self.road
        road.advance(h, road_w, road_wdot)
        dofs = self._dofs
        copyto = np.copyto
        if self._all_rigid:
            for rows, values in zip(self._prescribed_rows, self._road_rows):
                copyto(rows, values)
        else:
            rigid, prescribed = self._rigid_axles, self._prescribed
            dofs[0, prescribed], dofs[1, prescribed], dofs[2, prescribed] = (
                road.w[rigid], road.wdot[rigid], road.wddot[rigid]
            )  # fmt: skip
        found = self._inverse.get(h)
        if found is None:
            self.step_matrices(h)
            found = self._inverse[h]
        new = found[2].into(self._x, self._new)  # Φ x
        if len(self._tyred):
            tyred = self._tyred
            new += found[3](self._kt * road.w[tyred] + self._ct * road.wdot[tyred])
        if self._free_rows is not None:
            copyto(self._free_rows, new.reshape(3, -1))
        else:
            dofs[:, self._free] = new.reshape(3, -1)
        self._update_outputs()

    def suspension_reaction(self, q, v, a) -> np.ndarray:
        """Force of each wheel on the road from its suspension and inertia, F_s + m_w z'' + (K y +
        C ẏ)_wheel: the reaction of a rigid wheel in contact (coordinates y)."""
        return self.static_load + self._M_w @ a + self._K_w @ q + self._C_w @ v

    def _update_outputs(self) -> None:
        force = self.contact_force
        np.add(self.static_load, self._reaction.into(self._x, self._force_part), out=force)
        tyred = self._tyred
        y, yd = self._dofs[0], self._dofs[1]
        if len(tyred):
            road, rows = self.road, self._wheel[tyred]
            force[tyred] = (
                self.static_load[tyred]
                + self._kt * (road.w[tyred] - y[rows])
                + self._ct * (road.wdot[tyred] - yd[rows])
            )
        np.copyto(self.wheel_z, y[self._wheel_index])
        self._track_peak()
        self._update_bodies()

    def _track_peak(self) -> None:
        """The running max of |z''| over the car bodies (the dgemv of `@`, into a buffer)."""
        if len(self._carbody_rows):
            acc = self._carbody_rows.dot(self._dofs[2], out=self._carbody_acc)
            peak = np.abs(acc, out=acc).max()
            if peak > self._peak[0]:
                self._peak[0] = peak

    def _update_bodies(self) -> None:
        """Bounce and pitch of every body by columns y, ẏ, ÿ, into the state buffer."""
        self._body.columns_into(self._dofs.T, self._columns, self._bodies)

    # ---- the step written out (the reference of the step above) -------------------------------
    def reference_step(self, h: float, road_w, road_wdot) -> None:
        """`step` with plain products (`@`) and the model's own get_state/set_state around the
        linear step: the physics the buffered step must reproduce bit for bit (tested)."""
        road = self.road
        if road.start_pending:
            self._restart(h, road_w)
        if self._contact is not None and not self.all_in_contact:
            self._contact_step(h, road_w, road_wdot)
            return
        saved = self.get_state()
        road.advance(h, road_w, road_wdot)
        rigid, free, prescribed = self._rigid_axles, self._free, self._prescribed
        dofs = self._dofs
        dofs[0, prescribed], dofs[1, prescribed], dofs[2, prescribed] = (
            road.w[rigid], road.wdot[rigid], road.wddot[rigid]
        )  # fmt: skip
        Phi, Psi = self.step_matrices(h)
        new = Phi @ self._x
        if len(self._tyred):
            tyred = self._tyred
            new += Psi @ (self._kt * road.w[tyred] + self._ct * road.wdot[tyred])
        dofs[:, free] = new.reshape(3, -1)
        force = self.static_load + self._reaction_rows @ self._x
        y, yd = dofs[0], dofs[1]
        tyred = self._tyred
        if len(tyred):
            rows = self._wheel[tyred]
            force[tyred] = (
                self.static_load[tyred]
                + self._kt * (road.w[tyred] - y[rows])
                + self._ct * (road.wdot[tyred] - yd[rows])
            )
        if self._contact is not None and not force.min() >= 0.0:
            self.set_state(saved)
            self._contact_step(h, road_w, road_wdot)
            return
        self.contact_force[:] = force
        self.wheel_z[:] = y[self._wheel]
        if len(self._carbody_rows):
            peak = float(np.abs(self._carbody_rows @ dofs[2]).max())
            if peak > self._peak[0]:
                self._peak[0] = peak
        self._bodies[:] = np.asarray(self._body_rows @ dofs.T)

    # ---- outputs ------------------------------------------------------------------------------
    def buffer_rows(self) -> dict[str, np.ndarray]:
        """Positions in `_buffer` of the outputs, so that a wrapper publishes them by one gather:
        contact_force, wheel_z, `body` (z, ż, z̈, θ, θ̇, θ̈ of the first car body, else of body 0),
        `bodies_z` and `bodies_zddot` (each body, description order) and the carbody `peak`."""
        layout, n, nb = self._layout, len(self.static_load), len(self.body_names)
        bodies = layout["bodies"] + np.arange(6 * nb).reshape(2 * nb, 3)
        carbodies = np.flatnonzero(self.carbody)
        first = int(carbodies[0]) if len(carbodies) else 0
        return {
            "contact_force": layout["contact_force"] + np.arange(n),
            "wheel_z": layout["wheel_z"] + np.arange(n),
            "body": np.concatenate((bodies[first], bodies[nb + first])) if nb else np.zeros(0, dtype=int),
            "bodies_z": bodies[:nb, 0],
            "bodies_zddot": bodies[:nb, 2],
            "peak": np.array([layout["peak"]]),
        }

    def body_motion(self) -> np.ndarray:
        """Rows z, ż, z̈, θ, θ̇, θ̈; one column per body."""
        nb = len(self.body_names)
        return self._bodies.reshape(2, nb, 3).transpose(0, 2, 1).reshape(6, nb)


class MovingForceTrain:
    """Constant axle loads F_i (the HSLM trains of EN 1991-2 Annex E); wheels follow the road."""

    def __init__(
        self, d: VehicleDescription, road_rate_source: str = "backward", contact: str = "unilateral"
    ):
        self.description = d
        self.in_contact = np.ones(d.n_axles, dtype=bool)
        self.static_load = np.array([a.load for a in d.axles], dtype=float)
        self.contact_force = self.static_load.copy()
        self.wheel_z = np.zeros(d.n_axles)
        self.body_names: list[str] = []
        self.max_carbody_acceleration = 0.0

    def place(self, road_w, road_wdot) -> None:
        self.wheel_z[:] = road_w

    def step(self, h: float, road_w, road_wdot) -> None:
        self.wheel_z[:] = road_w

    def body_motion(self) -> np.ndarray:
        return np.zeros((6, 0))

    def get_state(self) -> tuple:
        return (self.wheel_z.copy(),)

    def set_state(self, state: tuple) -> None:
        np.copyto(self.wheel_z, state[0])


def build_model(d: VehicleDescription, road_rate_source: str = "backward", contact: str = "unilateral"):
    """The model the description asks for."""
    if d.model == "moving_force":
        return MovingForceTrain(d, road_rate_source, contact)
    return MultibodyModel(d, road_rate_source, contact)
