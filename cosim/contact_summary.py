"""Per-wheel contact figures of a run: minimum force, unloading ratio, time out of contact, impulses.

Fed every step (decimation does not apply), like the summary's extrema. A rigid contact takes a
jump of the road slope (an axle crossing a support, a wheel landing) as an impulse: a force spike
over the few steps of the difference stencils whose area, not its peak, converges as dt -> 0
(the peak grows as 1/dt). Such spikes are reported as impulses (N·s): the area of the force
above the straight line through the forces just outside the stencil window; a maximum or minimum
falling in such a window is flagged as dt-dependent, and the extrema outside the windows are
given too. The unloading ratio is dQ/Q = (Q - F_min)/Q with Q the static wheel load.
"""

from __future__ import annotations

import logging
from collections import deque
from typing import Any

import numpy as np

log = logging.getLogger("cosim.contact")

# Half-width of the window around an event, s: at least the 3 steps after a kink over which the
# 4-point acceleration stencil spreads it, and 0.4 ms, over which the force of a rigid contact also
# rings at the unresolved highest beam modes after the kink. Measured on Example 1's moving mass
# (three events): with 0.4 ms the impulses change by <= 0.8 % from dt = 1e-4 to 5e-5 s and <= 0.5 %
# from 5e-5 to 2.5e-5 s; 0.3 ms left 1.2 %, a window of 3-4 steps 2 %, 1 ms 5 % (other ringing
# inside). The baseline is the line through the mean forces over one window width before and after.
IMPULSE_WINDOW = 4.0e-4
STENCIL_STEPS = 3


class _Wheel:
    """One wheel's figures, computed as the run goes: memory is bounded by the impulse window.

    Only the last `4 tau / h + 8` samples are kept (a ring buffer): an event at time te needs the
    samples in (te - 2 tau, te + 2 tau], and an event is known at most one step after te, so its
    impulse is computed as soon as te + 2 tau has passed. A sample leaving the buffer can no
    longer fall into a later event's window and enters the extrema outside the windows.
    """

    def __init__(
        self,
        vehicle: str,
        axle: int,
        force: str,
        contact: str | None,
        static: str | None,
        rigid: bool,
        kinematics: Any,
        supports: list[float],
        h: float,
    ):
        self.vehicle, self.axle = vehicle, axle
        self.force, self.contact, self.static = force, contact, static
        self.rigid, self.kinematics, self.supports = rigid, kinematics, supports
        self.q = np.nan
        self.f_min, self.f_max = np.inf, -np.inf
        self.t_min = self.t_max = np.nan
        self.tau = max(STENCIL_STEPS * h, IMPULSE_WINDOW)
        self.h = h
        self._buffer: deque[tuple[float, float]] = deque(maxlen=int(np.ceil(4 * self.tau / h)) + 8)
        self.out_time = 0.0
        self.lift_offs = 0
        self.touch_prev = True
        self.x_prev: float | None = None
        self.events: list[tuple[str, float, float]] = []  # (kind, time, x)
        self._pending: list[tuple[str, float, float]] = []  # events whose window has not passed yet
        self.impulses: list[dict[str, Any]] = []
        self.max_outside: float | None = None
        self.min_outside: float | None = None

    def add(self, k: int, t: float, h: float, values: dict[str, float], x: float | None) -> None:
        """Step k at time t: the recorded `values` by column name, `x` this axle's path position."""
        f = values[self.force]
        if len(self._buffer) == self._buffer.maxlen:
            self._settle(*self._buffer[0])
        self._buffer.append((t, f))
        if f < self.f_min:
            self.f_min, self.t_min = f, t
        if f > self.f_max:
            self.f_max, self.t_max = f, t
        if self.static is not None and self.q != self.q:  # NaN: not read yet (a float, no numpy call)
            self.q = values[self.static]
        touch = True if self.contact is None else values[self.contact] > 0.5
        if not touch and k > 0:
            self.out_time += h
        if self.touch_prev and not touch:
            self.lift_offs += 1
        if self.rigid and k > 0:
            if touch and not self.touch_prev:
                self._event("landing", t - 0.5 * h, x if x is not None else float("nan"))
            if x is not None and self.x_prev is not None:
                for s in self.supports:
                    if self.x_prev < s <= x:
                        self._event("support_crossing", self.kinematics.time_axle_at(self.axle, s), s)
        self.touch_prev, self.x_prev = touch, x
        while self._pending and t > self._pending[0][1] + 2 * self.tau:
            self._impulse(*self._pending.pop(0))

    def _event(self, kind: str, te: float, x: float) -> None:
        self.events.append((kind, te, x))
        self._pending.append((kind, te, x))
        self._pending.sort(key=lambda e: e[1])

    def _in_window(self, t: float) -> bool:
        return any(te - self.tau < t <= te + self.tau for _, te, _ in self.events)

    def _settle(self, t: float, f: float) -> None:
        """A sample no later event can reach: into the extrema outside the impulse windows."""
        if not (self.events and self._in_window(t)):
            self.max_outside = f if self.max_outside is None else max(self.max_outside, f)
            self.min_outside = f if self.min_outside is None else min(self.min_outside, f)

    def _impulse(self, kind: str, te: float, x: float) -> None:
        """Area of the force above the line through the mean forces just before and after the window."""
        times, forces = (np.asarray(c) for c in zip(*self._buffer))
        tau, n = self.tau, times.size
        inside = (times > te - tau) & (times <= te + tau)
        if not inside.any():
            return
        pre = (times > te - 2 * tau) & (times <= te - tau)
        post = (times > te + tau) & (times <= te + 2 * tau)
        first, last = np.flatnonzero(inside)[[0, -1]]
        if not pre.any():
            pre[max(first - 1, 0)] = True
        if not post.any():
            post[min(last + 1, n - 1)] = True
        base = np.interp(
            times[inside], [times[pre].mean(), times[post].mean()], [forces[pre].mean(), forces[post].mean()]
        )
        self.impulses.append(
            {
                "kind": kind,
                "time": float(te),
                "x": float(x),
                "impulse_Ns": float(self.h * np.sum(forces[inside] - base)),
                "window_s": float(2 * tau),
            }
        )

    def finish(self, h: float) -> None:
        if self._buffer:
            while self._pending:
                self._impulse(*self._pending.pop(0))
            for t, f in self._buffer:
                self._settle(t, f)
            self._buffer.clear()
        self.impulses.sort(key=lambda i: i["time"])

    def summary(self) -> dict[str, Any]:
        q = self.q
        ratio = (q - self.f_min) / q if np.isfinite(q) and q > 0 else None
        dependent = bool(self.events) and (self._in_window(self.t_max) or self._in_window(self.t_min))
        out = {
            "vehicle": self.vehicle,
            "axle": self.axle,
            "static_load": None if np.isnan(q) else float(q),
            "min_contact_force": float(self.f_min),
            "max_contact_force": float(self.f_max),
            "t_min": float(self.t_min),
            "t_max": float(self.t_max),
            "unloading_ratio": None if ratio is None else float(ratio),
            "time_out_of_contact": float(self.out_time),
            "lift_offs": int(self.lift_offs),
            "peaks_dt_dependent": bool(dependent),
            "impulses": self.impulses,
        }
        if self.events:
            out["max_contact_force_outside_impulses"] = self.max_outside
            out["min_contact_force_outside_impulses"] = self.min_outside
            if ratio is not None and self.min_outside is not None:
                out["unloading_ratio_outside_impulses"] = float((q - self.min_outside) / q)
        return out


class ContactMonitor:
    """Collects the per-wheel contact figures of one run from the recorder's values each step."""

    def __init__(self, plan: Any):
        s = plan.scenario
        self.h = s.simulation.dt
        b = s.bridge
        supports: list[float] = []
        spans = getattr(b.parameters, "span_length", None) if b.builtin else None  # the modal bridge: none
        if spans is not None:
            supports = list(np.concatenate([[0.0], np.cumsum(spans)]))
        names = {c.name for c in plan.columns}
        self.wheels: list[_Wheel] = []
        self.modes: dict[str, str | None] = {}  # per vehicle: "unilateral", "bilateral", "fixed" or None
        for v in s.vehicles:
            # "fixed": a builtin model without a contact option; None: a third-party FMU
            self.modes[v.name] = getattr(v.parameters, "contact_mode", "fixed") if v.builtin else None
            kin = v.kinematics(s.simulation.start_time)
            rigid = contact_is_rigid(v)
            for i in range(v.n_axles):
                force = f"{v.name}.force[{i}]"
                if force not in names:
                    continue
                contact = f"{v.name}.in_contact[{i}]" if f"{v.name}.in_contact[{i}]" in names else None
                static = f"{v.name}.static_load[{i}]" if f"{v.name}.static_load[{i}]" in names else None
                self.wheels.append(_Wheel(v.name, i, force, contact, static, rigid[i], kin, supports, self.h))
        self.columns = sorted({c for w in self.wheels for c in (w.force, w.contact, w.static) if c})
        self.plan = plan

    def sample(self, k: int, t: float, values_of) -> None:
        """Step k at time t; `values_of(names)` gives the current values of recorded columns (a list)."""
        if not self.wheels:
            return
        values = dict(zip(self.columns, values_of(self.columns)))
        positions: dict[int, list[float]] = {}  # each vehicle's axle positions, once per step
        for w in self.wheels:
            kin = w.kinematics
            x = None
            if kin is not None:
                at = positions.get(id(kin))
                if at is None:
                    at = positions[id(kin)] = kin.positions(t).tolist()
                x = at[w.axle]
            w.add(k, t, self.h, values, x)

    def summary(self) -> dict[str, Any]:
        for w in self.wheels:
            w.finish(self.h)
        out: dict[str, Any] = {"wheels": [w.summary() for w in self.wheels]}
        loads: dict[str, list[float]] = {}
        for w in self.wheels:
            loads.setdefault(w.vehicle, []).append(w.q)
        notes = ballast_notes(self.plan, loads)
        if notes:
            out["notes"] = notes
        warnings = tension_warnings(out["wheels"], self.modes)
        for text in warnings:
            log.warning(text)
        if warnings:
            out["warnings"] = warnings
        return out


def tension_warnings(wheels: list[dict[str, Any]], modes: dict[str, str | None]) -> list[str]:
    """One warning per wheel whose minimum contact force is negative: the wheel pulls on the track."""
    out = []
    for w in wheels:
        f = w["min_contact_force"]
        if not f < 0.0:
            continue
        mode = modes.get(w["vehicle"])
        text = (
            f"{w['vehicle']} axle {w['axle']} pulls on the track: minimum contact force "
            f"{f / 1e3:.3g} kN at t = {w['t_min']:.6g} s"
        )
        if mode == "bilateral":
            text += " (bilateral contact); with tyres or a Hertz spring use contact = 'unilateral'"
        elif mode == "fixed":
            text += " (this vehicle model has no lift-off: its wheels stay on the track)"
        else:
            text += " (the vehicle FMU's contact model lets it pull)"
        if w.get("peaks_dt_dependent"):
            text += (
                " (the peaks of this wheel fall in slope-jump impulses and depend on dt: see impulses "
                "and min_contact_force_outside_impulses)"
            )
        out.append(text)
    return out


def contact_is_rigid(v) -> list[bool]:
    """Per axle: rigid wheel-road contact (slope jumps are impulses). Third-party: unknown, False."""
    if not v.builtin:
        return [False] * v.n_axles
    p = v.parameters
    if p.model == "moving_mass":
        return [True] * v.n_axles
    if p.model == "moving_force" or p.contact_law == "hertz":
        return [False] * v.n_axles
    return [k == 0.0 for k in p.per_axle("tyre_stiffness", v.n_axles)]


def ballast_notes(plan: Any, static_loads: dict[str, list[float]]) -> list[str]:
    """Say where a body displacement is measured from flat rigid ground while the vehicle sits on ballast."""
    s = plan.scenario
    ballast = s.track.ballast if s.track is not None else None
    if ballast is None or ballast.kind == "rigid":
        return []
    notes = []
    for v in s.vehicles:
        if not v.builtin or v.parameters.model != "moving_vehicle":
            continue
        text = (
            f"{v.name}: body_z is measured from static equilibrium on flat rigid ground, but the vehicle "
            f"rests on ballast, which sinks each axle by F_s/k_b"
        )
        loads = np.asarray(static_loads.get(v.name, []), dtype=float)
        if ballast.kind == "constant" and loads.size and np.all(np.isfinite(loads)):
            sink = 1e3 * loads / ballast.stiffness
            text += (
                f" = {', '.join(f'{d:.3g}' for d in sink)} mm (k_b = {ballast.stiffness:.6g} N/m): "
                f"on flat ballast body_z reads about {-float(sink.mean()):.3g} mm at rest"
            )
        else:
            text += f" (k_b from {ballast.file})"
        notes.append(text)
    return notes
