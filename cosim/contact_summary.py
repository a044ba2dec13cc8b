"""Per-wheel contact figures of a run: minimum force, unloading ratio, time out of contact, impulses.

Fed every step (decimation does not apply), like the summary's extrema. A rigid contact takes a
jump of the road slope (an axle crossing a support, a wheel landing) as an impulse: a force spike
over the few steps of the difference stencils whose area, not its peak, converges as dt -> 0
(the peak grows as 1/dt). Such spikes are reported as impulses (N·s): the area of the force
above the straight line through the forces just outside the stencil window; a maximum or minimum
falling in such a window is flagged as dt-dependent, and the extrema outside the windows are
given too. The unloading ratio is dQ/Q = (Q - F_min)/Q with Q the static wheel load.

The monitor gets the recorder's samples a chunk at a time (`ContactMonitor.follow`) and works on
every wheel at once with numpy; what it gives is, to the bit, what the step-by-step definition in
`_Wheel`'s docstring gives (tests/contact/test_contact_summary_chunks.py holds that definition).
"""

from __future__ import annotations

import logging
import math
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
    """One wheel's figures; memory is bounded by the impulse window.

    Defined step by step (the monitor computes the same a chunk at a time): a ring buffer keeps the
    last `4 tau / h + 8` samples (t, F). An event at time te needs the samples in (te - 2 tau,
    te + 2 tau] and is known at most one step after te, so its impulse is computed from the buffer
    at the first step with t > te + 2 tau (at the end of the run for the rest). A sample leaving
    the buffer can no longer fall into a later event's window and enters the extrema outside the
    windows if no event known by then has it in its window (at the end: every buffered sample).
    Events: a landing (rigid wheel back in contact) at t - h/2, a support crossing at the time the
    axle reaches the support; both from the second sample on.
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
        self.q = math.nan
        self.f_min, self.f_max = math.inf, -math.inf
        self.t_min = self.t_max = math.nan
        self.tau = max(STENCIL_STEPS * h, IMPULSE_WINDOW)
        self.h = h
        self.keep = int(np.ceil(4 * self.tau / h)) + 8  # the ring buffer's length
        self.out_time = 0.0
        self.lift_offs = 0
        self.events: list[tuple[str, float, float]] = []  # (kind, time, x)
        # events whose impulse is not computed yet: (te, order, kind, x, sample that found it)
        self.pending: list[tuple[float, int, str, float, int]] = []
        self.impulses: list[dict[str, Any]] = []
        self.max_outside: float | None = None
        self.min_outside: float | None = None
        self.found: list[int] = []  # per event: the sample at which it was found

    def event(self, kind: str, te: float, x: float, sample: int) -> None:
        self.pending.append((te, len(self.events), kind, x, sample))
        self.pending.sort(key=lambda e: (e[0], e[1]))
        self.events.append((kind, te, x))
        self.found.append(sample)

    def _in_window(self, t: float) -> bool:
        return any(te - self.tau < t <= te + self.tau for _, te, _ in self.events)

    def outside(self, times: np.ndarray, samples: np.ndarray) -> np.ndarray:
        """Which of these samples (times and sample numbers) no event known when they left the
        buffer (`keep` samples later) has in its window: the `_in_window` test, vectorised."""
        out = np.ones(times.size, dtype=bool)
        if not self.events or not times.size:
            return out
        first, last = times[0], times[-1]
        for (_, te, _), found in zip(self.events, self.found):
            lo, hi = te - self.tau, te + self.tau
            if lo < last and hi >= first:  # the window reaches these samples
                out &= ~((times > lo) & (times <= hi) & (samples + self.keep > found))
        return out

    def impulse(self, kind: str, te: float, x: float, times: np.ndarray, forces: np.ndarray) -> None:
        """Area of the force above the line through the mean forces just before and after the window
        (`times`, `forces`: the ring buffer at the step the impulse is computed)."""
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
    """Collects the per-wheel contact figures of one run from the recorder's samples, a chunk at a time."""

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
        self.supports = supports
        self.tau = max(STENCIL_STEPS * self.h, IMPULSE_WINDOW)
        self.keep = int(np.ceil(4 * self.tau / self.h)) + 8  # the ring buffer's length, as each wheel's
        n = len(self.wheels)
        self._f_min, self._f_max = np.full(n, np.inf), np.full(n, -np.inf)
        self._t_min, self._t_max = np.full(n, np.nan), np.full(n, np.nan)
        self._q = np.full(n, np.nan)
        self._out_steps = np.zeros(n, dtype=np.int64)
        self._lift_offs = np.zeros(n, dtype=np.int64)
        self._touch_prev = np.ones(n, dtype=bool)
        self._x_prev = np.full(n, np.nan)
        self._has_x_prev = np.zeros(n, dtype=bool)
        self._rigid = np.array([w.rigid for w in self.wheels], dtype=bool)
        self._moving = np.array([w.kinematics is not None for w in self.wheels], dtype=bool)
        self._max_out, self._min_out = np.full(n, np.nan), np.full(n, np.nan)
        self._out_set = np.zeros(n, dtype=bool)  # max/min outside the impulses have a value
        self._tail_t = np.empty(0)  # the last `keep` samples: the ring buffer of every wheel
        self._tail_f = np.empty((0, n))
        self._samples = 0  # samples received
        self._settled = 0  # samples that have left the ring buffer
        self._finished = False
        self._at: dict[str, Any] = {}

    def follow(self, recorder: Any) -> None:
        """Get every chunk of `recorder`'s samples (`Recorder.watch`)."""
        if not self.wheels:
            return
        wheels = self.wheels
        self._at = {
            "force": recorder.column_positions([w.force for w in wheels]),
            "contact_wheels": np.array([j for j, w in enumerate(wheels) if w.contact], dtype=np.intp),
            "contact": recorder.column_positions([w.contact for w in wheels if w.contact]),
            "static_wheels": np.array([j for j, w in enumerate(wheels) if w.static], dtype=np.intp),
            "static": recorder.column_positions([w.static for w in wheels if w.static]),
        }
        recorder.watch(self.add)

    def add(self, steps: np.ndarray, times: np.ndarray, values: np.ndarray) -> None:
        """Samples in order: the step numbers, their times, and the recorder's values (one row each)."""
        n = len(times)
        if not n or not self.wheels:
            return
        at, g0, after = self._at, self._samples, steps > 0
        forces = values[:, at["force"]]
        self._extremes(forces, times)
        self._static_loads(values)
        landings = self._contacts(values, after)
        self._events(times, after, landings, g0)
        self._samples = g0 + n
        # the ring buffer of every wheel over this chunk: the last `keep` samples before it, then it
        buffer_t = np.concatenate([self._tail_t, times])
        buffer_f = np.concatenate([self._tail_f, forces])
        start = g0 - len(self._tail_t)  # sample number of buffer row 0
        self._impulses(buffer_t, buffer_f, start, g0)
        self._settle(buffer_t, buffer_f, start, self._samples - self.keep)
        self._tail_t = buffer_t[-self.keep :].copy()
        self._tail_f = buffer_f[-self.keep :].copy()

    def _extremes(self, forces: np.ndarray, times: np.ndarray) -> None:
        """Running min and max of each force and their times (NaN skipped, the first of equals kept)."""
        nan = np.isnan(forces)
        cols = np.arange(forces.shape[1])
        for sign, best, when in ((1.0, self._f_min, self._t_min), (-1.0, self._f_max, self._t_max)):
            ranked = np.where(nan, np.inf, sign * forces)  # max as min of -F: -x is exact
            low = ranked.min(axis=0)
            better = np.flatnonzero(low < sign * best)
            if better.size:
                row = np.argmax(ranked[:, better] == low[better], axis=0)
                best[better] = forces[row, cols[better]]
                when[better] = times[row]

    def _static_loads(self, values: np.ndarray) -> None:
        """The static load of each wheel: its first value that is not NaN."""
        wheels = self._at["static_wheels"]
        if not wheels.size:
            return
        unread = np.isnan(self._q[wheels])
        if not unread.any():
            return
        loads = values[:, self._at["static"][unread]]
        read = ~np.isnan(loads)
        has = read.any(axis=0)
        row = np.argmax(read, axis=0)
        self._q[wheels[unread][has]] = loads[row[has], np.flatnonzero(has)]

    def _contacts(self, values: np.ndarray, after: np.ndarray) -> np.ndarray | None:
        """Time out of contact and lift-offs; the landings of rigid wheels (rows x wheels), if any."""
        wheels = self._at["contact_wheels"]
        if not wheels.size:
            return None  # every wheel always touches
        n = len(values)
        touch = np.ones((n, len(self.wheels)), dtype=bool)
        touch[:, wheels] = values[:, self._at["contact"]] > 0.5
        before = np.empty_like(touch)
        before[0] = self._touch_prev
        before[1:] = touch[:-1]
        self._out_steps += (~touch & after[:, None]).sum(axis=0)
        self._lift_offs += (before & ~touch).sum(axis=0)
        self._touch_prev = touch[-1].copy()
        landings = touch & ~before & after[:, None] & self._rigid
        return landings if landings.any() else None

    def _events(self, times: np.ndarray, after: np.ndarray, landings: np.ndarray | None, g0: int) -> None:
        """Landings and support crossings of rigid wheels, registered in the order of the steps."""
        rigid = np.flatnonzero(self._rigid & self._moving)
        found: list[tuple[int, int, int, str, float, float]] = []  # (wheel, row, order, kind, te, x)
        x = None
        if rigid.size:
            x = np.full((len(times), len(self.wheels)), np.nan)
            positions: dict[int, np.ndarray] = {}  # each vehicle's axle positions, once per chunk
            for j in rigid:
                w = self.wheels[j]
                at = positions.get(id(w.kinematics))
                if at is None:
                    at = positions[id(w.kinematics)] = w.kinematics.positions_at(times)
                x[:, j] = at[:, w.axle]
            if self.supports:
                x_before = np.empty((len(times), rigid.size))
                x_before[0] = self._x_prev[rigid]
                x_before[1:] = x[:-1, rigid]
                valid = np.empty(x_before.shape, dtype=bool)  # a previous position, from the second step on
                valid[0] = self._has_x_prev[rigid]
                valid[1:] = True
                valid &= after[:, None]
                for order, s in enumerate(self.supports, start=1):
                    rows, cols = np.nonzero(valid & (x_before < s) & (s <= x[:, rigid]))
                    for r, c in zip(rows.tolist(), cols.tolist()):
                        wheel = int(rigid[c])
                        w = self.wheels[wheel]
                        found.append(
                            (wheel, r, order, "support_crossing", w.kinematics.time_axle_at(w.axle, s), s)
                        )
            self._x_prev[rigid] = x[-1, rigid]
            self._has_x_prev[rigid] = True
        if landings is not None:
            rows, cols = np.nonzero(landings)
            for r, wheel in zip(rows.tolist(), cols.tolist()):
                xr = float(x[r, wheel]) if x is not None and self._moving[wheel] else float("nan")
                found.append((wheel, r, 0, "landing", float(times[r]) - 0.5 * self.h, xr))
        for wheel, r, _, kind, te, xe in sorted(found, key=lambda e: e[:3]):
            self.wheels[wheel].event(kind, te, xe, g0 + r)

    def _impulses(self, buffer_t: np.ndarray, buffer_f: np.ndarray, start: int, g0: int) -> None:
        """Impulses whose window has passed: each from the ring buffer at the first sample after te + 2 tau."""
        for j, w in enumerate(self.wheels):
            if not w.pending:
                continue
            due = []
            for e in w.pending:
                te, order, _, _, found = e
                first = max(found, g0) - start
                later = np.flatnonzero(buffer_t[first:] > te + 2 * w.tau)
                if later.size:
                    due.append((start + first + int(later[0]), te, order, e))
            for at, _, _, e in sorted(due, key=lambda d: d[:3]):
                w.pending.remove(e)
                lo = max(at - self.keep + 1, 0) - start
                w.impulse(e[2], e[0], e[3], buffer_t[lo : at - start + 1], buffer_f[lo : at - start + 1, j])

    def _settle(self, buffer_t: np.ndarray, buffer_f: np.ndarray, start: int, upto: int) -> None:
        """Samples up to (excluding) `upto` leave the ring buffer: into the extrema outside the windows."""
        if upto <= self._settled:
            return
        rows = slice(self._settled - start, upto - start)
        times, forces = buffer_t[rows], buffer_f[rows]
        samples = np.arange(self._settled, upto)
        self._settled = upto
        outside = np.ones(forces.shape, dtype=bool)
        for j, w in enumerate(self.wheels):
            if w.events:
                outside[:, j] = w.outside(times, samples)
        # Python's max(m, f) and min(m, f) in order: the first sample sets m (a NaN stays for good);
        # then a sample replaces m only if strictly beyond it, the first of equal ones
        new = ~self._out_set & outside.any(axis=0)
        if new.any():
            cols = np.flatnonzero(new)
            first = forces[np.argmax(outside[:, cols], axis=0), cols]
            self._max_out[cols] = self._min_out[cols] = first
            self._out_set[cols] = True
        live = outside & ~np.isnan(forces) & (self._out_set & ~np.isnan(self._max_out))
        if not live.any():
            return
        cols = np.arange(forces.shape[1])
        for sign, best in ((1.0, self._max_out), (-1.0, self._min_out)):
            ranked = np.where(live, sign * forces, -np.inf)
            top = ranked.max(axis=0)
            better = np.flatnonzero(top > sign * best)
            if better.size:
                row = np.argmax(ranked[:, better] == top[better], axis=0)
                best[better] = forces[row, cols[better]]

    def finish(self) -> None:
        """The end of the run: the impulses still pending and the samples still buffered (once)."""
        if self._finished:
            return
        self._finished = True
        if self._samples:
            start = self._samples - len(self._tail_t)
            for j, w in enumerate(self.wheels):
                while w.pending:
                    te, _, kind, x, _ = w.pending.pop(0)
                    w.impulse(kind, te, x, self._tail_t, self._tail_f[:, j])
            self._settle(self._tail_t, self._tail_f, start, self._samples)
        for j, w in enumerate(self.wheels):
            w.f_min, w.f_max = float(self._f_min[j]), float(self._f_max[j])
            w.t_min, w.t_max = float(self._t_min[j]), float(self._t_max[j])
            w.q = float(self._q[j])
            w.out_time = repeated_sum(self.h, int(self._out_steps[j]))
            w.lift_offs = int(self._lift_offs[j])
            if self._out_set[j]:
                w.max_outside, w.min_outside = float(self._max_out[j]), float(self._min_out[j])
            w.impulses.sort(key=lambda i: i["time"])

    def summary(self) -> dict[str, Any]:
        self.finish()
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


def repeated_sum(h: float, count: int, block: int = 1 << 16) -> float:
    """0.0 + h + h + ... (`count` times) in that order, as a running `+= h` gives it (not count * h)."""
    total = 0.0
    while count > 0:
        take = min(count, block)
        terms = np.full(take, h)
        terms[0] = total + h
        total = float(np.add.accumulate(terms)[-1])
        count -= take
    return total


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
