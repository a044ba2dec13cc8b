"""The contact monitor and the recorder work a chunk of samples at a time; what they give must be,
to the bit, what the step-by-step definition gives. The reference here is that definition written
out (the per-step code the chunked one replaced): fed the same synthetic samples (lift-offs,
landings, re-contact, support crossings, NaN, signed zeros, a static load read late), over chunk
boundaries that fall anywhere (chunks of 1, 5, 16, 512 samples, time-driven flushes every 16
samples), for 0, 1, 37 and 600 steps and for a run stopped mid-chunk. Equal means the JSON text of
the summaries is equal and the arrays are equal bit for bit (-0.0 is not 0.0, NaN is NaN)."""

from __future__ import annotations

import json
import math
from collections import deque

import numpy as np
import pytest

from cosim import result_store
from cosim.contact_summary import IMPULSE_WINDOW, STENCIL_STEPS, ContactMonitor, repeated_sum
from cosim.results import ConvergenceTally, Extrema, Recorder, json_safe
from cosim.scenario.loader import load_scenario
from cosim.scenario.system import plan_system
from cosim.statistics import StepStats

DT = 1e-3
DOC = {
    "schema_version": 1,
    "simulation": {"dt": DT, "end_time": 0.6},
    "bridge": {
        "parameters": {
            "span_length": [10.0, 10.0],
            "EI": [8.323e9, 8.323e9],
            "mass_per_length": [2303.0, 2303.0],
            "n_elements": 8,
        }
    },
    "track": {"approach_length": 8.0, "exit_length": 30.0},
    "vehicle": [
        {  # rigid axles: landings and support crossings are impulses
            "name": "mass",
            "front_axle_start": -1.0,
            "speed": 40.0,
            "axle_offsets": [0.0, -3.0],
            "parameters": {"model": "moving_mass", "body_mass": 4000.0, "body_pitch_inertia": 4000.0},
        },
        {  # tyres: lift-offs, no impulses
            "name": "car",
            "front_axle_start": -2.0,
            "speed": 30.0,
            "axle_offsets": [2.0, -2.0],
            "parameters": {
                "model": "moving_vehicle",
                "body_mass": 3000.0,
                "body_pitch_inertia": 1.5e4,
                "suspension_stiffness": [5e5],
                "suspension_damping": [1e4],
                "wheel_mass": [500.0],
                "tyre_stiffness": [2e6],
                "tyre_damping": [2e3],
            },
        },
    ],
    "output": {"plots": False},
}


@pytest.fixture(scope="module")
def plan():
    doc = load_scenario(DOC)
    return plan_system(doc.cases[0], doc.source)


# ---------------------------------------------------------------- the step-by-step definition


class RefWheel:
    """One wheel, step by step: a ring buffer of (t, F), events, impulses when their window has passed."""

    def __init__(self, vehicle, axle, force, contact, static, rigid, kinematics, supports, h):
        self.vehicle, self.axle = vehicle, axle
        self.force, self.contact, self.static = force, contact, static
        self.rigid, self.kinematics, self.supports = rigid, kinematics, supports
        self.q = np.nan
        self.f_min, self.f_max = np.inf, -np.inf
        self.t_min = self.t_max = np.nan
        self.tau = max(STENCIL_STEPS * h, IMPULSE_WINDOW)
        self.h = h
        self.buffer = deque(maxlen=int(np.ceil(4 * self.tau / h)) + 8)
        self.out_time = 0.0
        self.lift_offs = 0
        self.touch_prev = True
        self.x_prev = None
        self.events, self.pending, self.impulses = [], [], []
        self.max_outside = self.min_outside = None

    def add(self, k, t, h, values, x):
        f = values[self.force]
        if len(self.buffer) == self.buffer.maxlen:
            self.settle(*self.buffer[0])
        self.buffer.append((t, f))
        if f < self.f_min:
            self.f_min, self.t_min = f, t
        if f > self.f_max:
            self.f_max, self.t_max = f, t
        if self.static is not None and self.q != self.q:
            self.q = values[self.static]
        touch = True if self.contact is None else values[self.contact] > 0.5
        if not touch and k > 0:
            self.out_time += h
        if self.touch_prev and not touch:
            self.lift_offs += 1
        if self.rigid and k > 0:
            if touch and not self.touch_prev:
                self.event("landing", t - 0.5 * h, x if x is not None else float("nan"))
            if x is not None and self.x_prev is not None:
                for s in self.supports:
                    if self.x_prev < s <= x:
                        self.event("support_crossing", self.kinematics.time_axle_at(self.axle, s), s)
        self.touch_prev, self.x_prev = touch, x
        while self.pending and t > self.pending[0][1] + 2 * self.tau:
            self.impulse(*self.pending.pop(0))

    def event(self, kind, te, x):
        self.events.append((kind, te, x))
        self.pending.append((kind, te, x))
        self.pending.sort(key=lambda e: e[1])

    def in_window(self, t):
        return any(te - self.tau < t <= te + self.tau for _, te, _ in self.events)

    def settle(self, t, f):
        if not (self.events and self.in_window(t)):
            self.max_outside = f if self.max_outside is None else max(self.max_outside, f)
            self.min_outside = f if self.min_outside is None else min(self.min_outside, f)

    def impulse(self, kind, te, x):
        times, forces = (np.asarray(c) for c in zip(*self.buffer))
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

    def finish(self):
        if self.buffer:
            while self.pending:
                self.impulse(*self.pending.pop(0))
            for t, f in self.buffer:
                self.settle(t, f)
            self.buffer.clear()
        self.impulses.sort(key=lambda i: i["time"])

    def summary(self):
        q = self.q
        ratio = (q - self.f_min) / q if np.isfinite(q) and q > 0 else None
        dependent = bool(self.events) and (self.in_window(self.t_max) or self.in_window(self.t_min))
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


def reference_wheels(monitor: ContactMonitor, samples):
    """The step-by-step figures of the monitor's wheels over `samples` [(k, t, {column: value})]."""
    wheels = [
        RefWheel(w.vehicle, w.axle, w.force, w.contact, w.static, w.rigid, w.kinematics, w.supports, w.h)
        for w in monitor.wheels
    ]
    for k, t, values in samples:
        positions = {}
        for w in wheels:
            at = positions.get(id(w.kinematics))
            if at is None:
                at = positions[id(w.kinematics)] = w.kinematics.positions(t).tolist()
            w.add(k, t, DT, values, at[w.axle])
    for w in wheels:
        w.finish()
    return [w.summary() for w in wheels]


# ---------------------------------------------------------------- synthetic samples


def synthetic(plan, n_steps: int, seed: int = 3) -> np.ndarray:
    """Raw values (steps + 1, columns): forces with spikes, NaN, signed zeros and repeats; contact
    flags that drop and come back (so rigid wheels land); static loads NaN for the first steps."""
    rng = np.random.default_rng(seed)
    rows = n_steps + 1
    table = rng.normal(size=(rows, len(plan.columns)))
    for j, c in enumerate(plan.columns):
        name = c.name
        if ".force[" in name:
            f = 2.0e4 + 3.0e3 * rng.normal(size=rows)
            f[rng.random(rows) < 0.05] = np.nan
            zeros = rng.random(rows) < 0.1
            f[zeros] = np.where(rng.random(zeros.sum()) < 0.5, 0.0, -0.0)
            f[rng.random(rows) < 0.05] = np.nanmax(f) if rows else 0.0  # equal maxima, first one counts
            if name == "mass.force[0]" and rows > 26:
                f[26] = 1e6  # the peak, inside the window of the front axle's crossing of x = 0 at 0.025 s
            table[:, j] = f
        elif ".in_contact[" in name:
            touch = np.ones(rows)
            for start in rng.integers(0, max(rows, 1), size=max(rows // 40, 1)):
                touch[start : start + rng.integers(1, 12)] = 0.0  # flights, landing again
            touch[rng.random(rows) < 0.01] = np.nan  # NaN reads as not in contact
            table[:, j] = touch
        elif ".static_load[" in name:
            table[:, j] = 1.96e4
            table[: min(3, rows), j] = np.nan
    return table


class TableGroup:
    def __init__(self, source, columns):
        self.source, self.columns = source, columns

    def get(self):
        return self.source.table[self.source.k, self.columns].copy()


class TableInstance:
    """Stand-in FMU instance: its variables' values at the current row of a shared table."""

    def __init__(self, name, plan, source):
        self.source = source
        self.column_of = {c.variable: j for j, c in enumerate(plan.columns) if c.instance == name}

    def group(self, names):
        return TableGroup(self.source, [self.column_of[v] for v in names])


class Source:
    def __init__(self, table):
        self.table, self.k = table, 0


def record(plan, table, n_steps, stop_after=None, chunk=512, folder=None):
    """Feed a Recorder (and a monitor following it) the table's rows, as `cosim.run` does."""
    source = Source(table)
    names = {c.instance for c in plan.columns}
    instances = {name: TableInstance(name, plan, source) for name in names}
    recorder = Recorder(plan.columns, instances, n_steps, 3, folder, chunk=chunk)
    monitor = ContactMonitor(plan)
    monitor.follow(recorder)
    last = n_steps if stop_after is None else stop_after
    recorder.sample(0, 0.0)
    for k in range(1, last + 1):
        source.k = k
        recorder.log_step(step_stats(k))
        recorder.sample(k, k * DT)
    recorder.close()
    return recorder, monitor


def step_stats(k: int) -> StepStats:
    residual = [0.5, np.nan, 0.0, -0.0, 2.0, np.inf][k % 6]
    compatibility = [1e-12, np.nan, np.inf, 0.0][k % 4]
    return StepStats(k, k * DT, 2 + k % 3, residual, compatibility, k % 2, k % 7 != 0)


def scaled_samples(plan, table, last):
    """(k, t, {column: value}) as the step-by-step monitor was fed: x * scale + offset per column."""
    scale = np.array([c.scale for c in plan.columns])
    offset = np.array([c.offset for c in plan.columns])
    out = []
    for k in range(last + 1):
        row = table[k] * scale + offset
        out.append((k, 0.0 if k == 0 else k * DT, dict(zip([c.name for c in plan.columns], row.tolist()))))
    return out


def text(summary):
    return json.dumps(json_safe(summary), indent=1)


# ---------------------------------------------------------------- the tests


@pytest.mark.parametrize("chunk", [1, 5, 16, 512])
@pytest.mark.parametrize("n_steps", [0, 1, 37, 600])
def test_chunked_monitor_equals_the_step_by_step_definition(plan, chunk, n_steps):
    table = synthetic(plan, n_steps)
    _, monitor = record(plan, table, n_steps, chunk=chunk)
    got = monitor.summary()["wheels"]
    want = reference_wheels(monitor, scaled_samples(plan, table, n_steps))
    assert text(got) == text(want)


def test_the_synthetic_run_has_what_the_monitor_must_handle(plan):
    table = synthetic(plan, 600)
    _, monitor = record(plan, table, 600, chunk=16)
    wheels = monitor.summary()["wheels"]
    kinds = {i["kind"] for w in wheels for i in w["impulses"]}
    assert kinds == {"landing", "support_crossing"}
    assert all(w["lift_offs"] > 3 for w in wheels)  # lift-off and re-contact on every wheel
    assert any(not w["impulses"] for w in wheels)  # the tyred wheels have none
    assert any(w["peaks_dt_dependent"] for w in wheels)
    assert all(w["static_load"] == 1.96e4 for w in wheels)  # read after three NaN steps


def test_time_driven_flushes_and_a_run_stopped_mid_chunk(plan, tmp_path, monkeypatch):
    # FLUSH_SECONDS = 0: the recorder processes its chunk every 16 samples; stopped after 250 of
    # 600 planned steps (not a multiple of 16 or 512): the last partial chunk is processed at close()
    monkeypatch.setattr(result_store, "FLUSH_SECONDS", 0.0)
    table = synthetic(plan, 600, seed=5)
    recorder, monitor = record(plan, table, 600, stop_after=250, folder=tmp_path)
    assert recorder.steps == 250
    got = monitor.summary()["wheels"]
    want = reference_wheels(monitor, scaled_samples(plan, table, 250))
    assert text(got) == text(want)
    rows = result_store.read_rows(tmp_path / "results.f64", 1 + len(recorder.names))
    assert rows.shape[0] == len([k for k in range(251) if k % 3 == 0])  # decimation 3, not the end yet


def bits(a):
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


@pytest.mark.parametrize("chunk", [1, 7, 512])
@pytest.mark.parametrize("n_steps", [0, 1, 100])
def test_recorder_rows_extrema_and_tally_equal_step_by_step(plan, chunk, n_steps):
    table = synthetic(plan, n_steps, seed=11)
    table[:, 0] = np.nan if n_steps == 1 else table[:, 0]
    recorder, _ = record(plan, table, n_steps, chunk=chunk)
    scale = np.array([c.scale for c in plan.columns])
    offset = np.array([c.offset for c in plan.columns])
    written = [j for j, c in enumerate(plan.columns) if c.write]
    extrema, tally, rows, records = Extrema(len(plan.columns)), ConvergenceTally(), [], []
    for k in range(n_steps + 1):
        current = table[k].copy()
        current *= scale
        current += offset
        extrema.add(current)
        if k:
            s = step_stats(k)
            tally.add(s.iterations, s.residual, s.compatibility, s.rollbacks, s.converged)
            records.append(
                [k, s.time, s.iterations, s.residual, s.compatibility, s.rollbacks, float(s.converged)]
            )
        if k % 3 == 0 or k == n_steps:
            rows.append([0.0 if k == 0 else k * DT, *current[written]])
    assert np.array_equal(bits(recorder._table()), bits(np.array(rows).reshape(-1, 1 + len(written))))
    got = recorder.stats()
    want = np.array(records).reshape(-1, 7)
    for i, field in enumerate(("step", "time", "iterations", "residual", "compatibility", "rollbacks")):
        assert np.array_equal(bits(got[field]), bits(want[:, i])), field
    assert np.array_equal(got["converged"], want[:, 6] == 1.0)
    assert np.array_equal(bits(recorder.extrema.max_abs), bits(extrema.max_abs))
    assert np.array_equal(bits(recorder.extrema.rms), bits(extrema.rms))
    assert json.dumps(json_safe(recorder.convergence.summary())) == json.dumps(json_safe(tally.summary()))


def test_rms_sums_squares_in_step_order_not_pairwise():
    # values whose pairwise sum of squares differs from the running one: the chunked extrema must
    # give the running sum (what the summary has always had), bit for bit
    rng = np.random.default_rng(1)
    x = rng.normal(size=(1000, 1)) * 10.0 ** rng.integers(-8, 8, size=(1000, 1))
    running = Extrema(1)
    for row in x:
        running.add(row)
    chunked = Extrema(1)
    for start in range(0, 1000, 300):
        chunked.add_rows(x[start : start + 300])
    assert chunked.rms[0] == running.rms[0]
    assert math.sqrt(np.sum(x[:, 0] ** 2) / 1000) != running.rms[0]  # numpy's pairwise sum would differ


@pytest.mark.parametrize("count", [0, 1, 3, 1000, 70_001])
def test_time_out_of_contact_is_the_running_sum_of_steps(count):
    total = 0.0
    for _ in range(count):
        total += DT
    assert repeated_sum(DT, count) == total
    assert repeated_sum(DT, count, block=7) == total


def test_current_values_mid_chunk_are_the_last_sample(plan):
    # value()/values() read the last sample, whether its chunk has been processed or not
    table = synthetic(plan, 40, seed=2)
    source = Source(table)
    instances = {name: TableInstance(name, plan, source) for name in {c.instance for c in plan.columns}}
    recorder = Recorder(plan.columns, instances, 40, 1, None, chunk=16)
    scale = np.array([c.scale for c in plan.columns])
    offset = np.array([c.offset for c in plan.columns])
    names = [c.name for c in plan.columns]
    for k in range(41):
        source.k = k
        recorder.sample(k, k * DT)
        want = table[k] * scale + offset
        assert np.array_equal(bits(recorder.values(names)), bits(want)), k
        assert bits([recorder.value(names[3])]) == bits([want[3]])
