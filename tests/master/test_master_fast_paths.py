"""The master's cheaper hot paths give the iterates and values of the plain formulations, bit for bit.

Checked: IQN-ILS (cached -W, the first k stacked columns as views) against the textbook
formulation written out here, over steps with column reuse and filter drops; `Sweep.accepted_iterate`
(G(x) handed to the predictor) against `values_now()[iterated]`, including the -0.0 that a scaled
stage turns into +0.0; the predictor on the iterated entries against the full-vector one; the
call counters against the calls made.
"""

from __future__ import annotations

import importlib
import math
from collections import deque

import numpy as np
import pytest

from cosim.acceleration import IQNILS
from cosim.acceleration.qr_filter import qr_filter
from cosim.connections import Connection
from cosim.coupling import CouplingGraph
from cosim.statistics import CallStats


class TextbookIQNILS(IQNILS):
    """IQN-ILS as first written: column lists, V and W stacked, weighted and sliced anew at every call."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._v_cols: list[np.ndarray] = []  # current step, newest first
        self._w_cols: list[np.ndarray] = []
        self._reused: deque = deque(maxlen=self.reuse if self.reuse else 1)
        self._last_r = self._last_xt = None

    def next_iterate(self, x, residual):
        self._observe(x)
        x_tilde = x + residual
        if self._last_r is not None:
            self._v_cols.insert(0, residual - self._last_r)
            self._w_cols.insert(0, x_tilde - self._last_xt)
        self._last_r, self._last_xt = residual.copy(), x_tilde
        v_cols, w_cols = list(self._v_cols), list(self._w_cols)
        if self.reuse:
            for past_v, past_w in reversed(self._reused):
                v_cols += past_v
                w_cols += past_w
        if not v_cols:
            return x + self.initial_relaxation * residual
        weights = self.scaling.weights
        qr = qr_filter(np.array(v_cols).T * weights[:, None], self.filter_threshold)
        self._last_kept, self._last_prefix = qr.kept, qr.prefix
        if qr.kept.size == 0:
            return x + self.initial_relaxation * residual
        alpha = qr.solve(-weights * residual)
        return x_tilde + np.array([w_cols[j] for j in qr.kept]).T @ alpha

    def step_converged(self):
        if self._v_cols and self.reuse:
            self._reused.append((self._v_cols, self._w_cols))
        self._v_cols, self._w_cols = [], []
        self._last_r = self._last_xt = None
        super().step_converged()


def _fixed_point_runs(m: int, filter_threshold: float, steps: int = 12, reuse: int = 3, kernel=None):
    """Iterates of both implementations on a nonlinear contraction whose data drift from step to step
    (`kernel`: the fast one's least-squares update, the compiled module or None for the plain path)."""
    rng = np.random.default_rng(m)
    a = 0.6 * rng.standard_normal((m, m)) / math.sqrt(m)
    quantities = ["force" if i % 2 else "displacement" for i in range(m)]
    scale = np.where(np.arange(m) % 2 == 1, 1e5, 1e-3)  # mixed units: the weights matter
    runs = []
    for make in (IQNILS, TextbookIQNILS):
        acc = make(initial_relaxation=0.5, reuse=reuse, filter_threshold=filter_threshold)
        if make is IQNILS:
            acc._kernel = kernel
        acc.setup(quantities)
        x = scale * 0.1
        seen, prefixes = [], set()
        for step in range(steps):
            b = scale * np.sin(0.3 * step + np.arange(m))

            def g(x, b=b):
                return scale * (a @ (x / scale) + 0.05 * np.tanh(x / scale)) + b

            for _ in range(1 if step % 5 == 4 else 3 + step % 4):  # some steps leave no column
                x = acc.next_iterate(x, g(x) - x)
                seen.append(x.copy())
                if acc.last_kept is not None:
                    prefixes.add(acc.last_prefix)
            acc.step_converged()
        runs.append((seen, prefixes))
    return runs


def _compiled():
    """The compiled acceleration updates (skips where numba is missing)."""
    pytest.importorskip("numba")
    return importlib.import_module("cosim.acceleration.kernels")


@pytest.mark.parametrize("path", ["plain", "compiled"])
@pytest.mark.parametrize("reuse", [0, 1, 3, 8])
@pytest.mark.parametrize("m, threshold", [(1, 1e-8), (2, 1e-8), (6, 1e-8), (12, 0.3), (40, 0.5)])
def test_iqn_ils_gives_the_textbook_iterates_bit_for_bit(m, threshold, reuse, path):
    kernel = _compiled() if path == "compiled" else None
    (fast, prefixes), (reference, _) = _fixed_point_runs(m, threshold, steps=40, reuse=reuse, kernel=kernel)
    assert len(fast) == len(reference)
    for k, (a, b) in enumerate(zip(fast, reference)):
        assert np.array_equal(a, b), f"iterate {k} differs by {np.max(np.abs(a - b))}"
    assert True in prefixes  # the view of the first k columns was taken
    if threshold > 0.1 and reuse >= 3:
        assert False in prefixes  # and a column inside the stack was dropped (the copied W)


def _least_squares_cases(seed: int = 14):
    """Random V, W (rows of buffers, newest first) of m = 1..40 rows, with zero, repeated and
    near-dependent columns, and thresholds from 0 (keep all independent) to 0.5 (drop many)."""
    rng = np.random.default_rng(seed)
    for m in range(1, 41):
        for trial in range(12):
            n = int(rng.integers(1, 2 * m + 3))  # more columns than rows too
            start = int(rng.integers(0, 3))
            v = rng.standard_normal((start + n + 2, m)) * np.exp(rng.standard_normal(m))
            w = rng.standard_normal((start + n + 2, m))
            if trial % 4 == 1 and n > 1:
                v[start + 1] = 1.5 * v[start] + 1e-12 * rng.standard_normal(m)  # near-dependent
            if trial % 4 == 2:
                v[start + n - 1] = 0.0  # a zero column: never a candidate
            if trial % 4 == 3 and n > 2:
                v[start + 2] = v[start]  # a repeated column
            weights = np.exp(3.0 * rng.standard_normal(m))
            threshold = (0.0, 1e-8, 0.3, 0.5)[trial % 4]
            yield m, n, start, v, w, weights, rng.standard_normal(m), rng.standard_normal(m), threshold


def test_the_compiled_least_squares_update_is_the_plain_one_bit_for_bit():
    kernel = _compiled()
    kept_counts, drops, views = set(), 0, {True: 0, False: 0}
    for m, n, start, v, w, weights, residual, x_tilde, threshold in _least_squares_cases():
        qr = qr_filter(v[start : start + n].T * weights[:, None], threshold)
        kept = np.full(n, -1, dtype=np.intp)
        k, prefix, got = kernel.update(v, w, start, start + n, weights, residual, x_tilde, threshold, kept)
        assert k == qr.kept.size and list(kept[:k]) == qr.kept.tolist(), (m, n, threshold)
        kept_counts.add(k)
        drops += k < min(m, int(np.count_nonzero(np.any(v[start : start + n], axis=1))))
        if k == 0:
            continue
        assert prefix == qr.prefix
        views[prefix] += 1
        alpha = qr.solve(-weights * residual)
        columns = w[start : start + n].T[:, :k] if qr.prefix else w[start + qr.kept].T
        expected = x_tilde + columns.dot(alpha)
        assert np.array_equal(got, expected), (m, n, k, np.max(np.abs(got - expected)))
    # the cases cover one kept column, many, filter drops and gathered (non-prefix) W columns
    assert {1, 2, 40} <= kept_counts and drops > 50 and min(views.values()) > 20


def test_iqn_ils_takes_the_new_weights_of_every_step():
    # a -W cached over two steps would leave the first iterate of the second step on old weights
    acc, ref = IQNILS(reuse=2), TextbookIQNILS(reuse=2)
    for s in (acc, ref):
        s.setup(["d", "d"])
    for step, level in enumerate((1.0, 1e3)):
        x = np.array([level, -2.0 * level])
        for _ in range(3):
            r = np.array([0.5, 0.25]) * level - 0.3 * x
            xa, xb = acc.next_iterate(x, r), ref.next_iterate(x, r)
            assert np.array_equal(xa, xb), step
            x = xa
        acc.step_converged()
        ref.step_converged()


class _Group:
    def __init__(self, inst, names):
        self.inst, self.names = inst, tuple(names)
        self.index = np.array([inst.names.index(n) for n in names], dtype=np.intp)
        self.view = None

    def __len__(self):
        return len(self.names)

    def set(self, values):
        self.inst.values[self.index] = values

    def read_into(self, out):
        out[:] = self.inst.values[self.index]


class _Var:
    def __init__(self, causality):
        self.causality, self.variability = causality, "continuous"


class _Stub:
    input_timing = "end_of_step"

    def __init__(self, name, inputs, outputs, step):
        self.name, self.inputs, self.names = name, list(inputs), list(inputs) + list(outputs)
        self.values = np.zeros(len(self.names))
        self._step = step

    def variable(self, name):
        return _Var("input" if name in self.inputs else "output")

    def group(self, names):
        return _Group(self, names)

    def do_step(self, t, h, rollback):
        self._step(self.values)


def _graph(offset: float, self_loop: bool):
    def a_step(v):  # inputs u0, u1; outputs y0, y1 (y1 = -0.0 for u1 >= 0)
        v[2], v[3] = 2.0 * v[0] + 1.0, -0.0 * v[1] if v[1] >= 0 else v[1]

    def b_step(v):  # inputs p, q; outputs z0, z1 (z1 = -0.0 for q >= 0)
        v[2], v[3] = 0.5 * v[0] - 1.0, -0.0 if v[1] >= 0 else v[1]

    a = _Stub("a", ["u0", "u1"], ["y0", "y1"], a_step)
    b = _Stub("b", ["p", "q"], ["z0", "z1"], b_step)
    conns = [Connection("a", "y0", "b", "p", scale=-2.0, offset=offset)]  # stage a is not plain
    if self_loop:  # a plain connection of stage a that goes back in the order [a, b]: iterated
        conns += [Connection("a", "y1", "a", "u1"), Connection("b", "z0", "a", "u0")]
        backward = [1, 2]
    else:
        conns += [
            Connection("a", "y1", "b", "q"),
            Connection("b", "z0", "a", "u0"),
            Connection("b", "z1", "a", "u1"),
        ]
        backward = [2, 3]
    return CouplingGraph([a, b], conns), backward


@pytest.mark.parametrize("offset", [0.0, 3.0])
@pytest.mark.parametrize("self_loop", [False, True])
@pytest.mark.parametrize("jacobi", [False, True])
def test_the_accepted_iterate_is_values_now_of_the_iterated_connections(offset, self_loop, jacobi):
    graph, backward = _graph(offset, self_loop)
    iterated = np.arange(graph.size) if jacobi else np.array(backward)
    sweep = graph.sweep(["a", "b"], iterated, reads_latest=not jacobi, rollback=True)
    x = np.zeros(iterated.size)
    signs_differ = False
    for t in range(4):
        sweep.run(x, np.empty(0), 0.1 * t, 0.1, True)
        fast = sweep.accepted_iterate().copy()
        reference = sweep.values_now()[sweep.iterated]
        assert np.array_equal(fast.view(np.int64), reference.view(np.int64))  # the sign of zero too
        signs_differ |= not np.array_equal(sweep.g.view(np.int64), reference.view(np.int64))
        x = x * 0.5 + 0.125 * (t % 2)
    # G(x) is handed over as it is unless a scaled stage feeds the iterate through a plain connection:
    # there g keeps a -0.0 that values_now makes +0.0 (1.0 * -0.0 + 0.0), and the copy goes through values_now
    mixed = self_loop and not jacobi
    assert sweep._g_is_values == (not mixed)
    assert signs_differ == mixed


def test_call_counters_count_every_call_and_sum_their_seconds():
    stats = CallStats()
    count = stats.counter("get")
    for k in range(5):
        count.calls += 1
        count.seconds += 0.5 * k
        stats.total_seconds += 0.5 * k
    stats.add("do_step", 1.0)
    assert stats.calls["get"] == 5 and stats.calls["do_step"] == 1 and stats.calls["set"] == 0
    assert stats.seconds["get"] == 5.0 and stats.total_seconds == 6.0
    assert stats.as_dict()["calls"]["get"] == 5


@pytest.mark.parametrize("size", [0, 1, 2, 16, 17, 80])
def test_the_linear_predictor_over_floats_is_the_array_formula(size):
    from cosim.extrapolation import Extrapolation

    rng = np.random.default_rng(size)
    e = Extrapolation("linear")
    times = [0.0, 1e-4, 2e-4, 3.5e-4]
    history = [rng.standard_normal(size) * 10.0 ** rng.integers(-12, 6, size) for _ in times]
    history[1][: size // 2] = -0.0
    for k, (t, v) in enumerate(zip(times, history)):
        e.push(t, v)
        t_next = t + 1.5e-4
        if k == 0:  # one value: itself (a copy)
            expected = v.copy()
        else:
            (t0, v0), (t1, v1) = (times[k - 1], history[k - 1]), (t, v)
            expected = v1 + (v1 - v0) * ((t_next - t1) / (t1 - t0))  # the formula on arrays
        got = e.predict(t_next)
        assert got.dtype == np.float64 and got.shape == (size,) and got is not v
        assert np.array_equal(got.view(np.int64), expected.view(np.int64))
        saved = v.copy()
        v[:] = 7.0  # the history holds its own copy of the pushed values
        assert np.array_equal(e.predict(t_next).view(np.int64), expected.view(np.int64))
        v[:] = saved


@pytest.mark.parametrize("path", ["plain", "compiled"])
def test_aitken_dot_products_are_those_of_matmul(path):
    from cosim.acceleration import AitkenRelaxation

    kernel = _compiled() if path == "compiled" else None
    rng = np.random.default_rng(3)
    for n in (1, 2, 3, 8, 16, 33):
        a = AitkenRelaxation(0.5)
        a._kernel = kernel
        a.setup(["d"] * n)
        x = rng.standard_normal(n)
        omegas = []
        for _ in range(5):
            r = rng.standard_normal(n) * 1e-3
            prev, omega = a.previous, a.omega
            x_next = a.next_iterate(x, r)
            assert np.array_equal(x_next, x + a.omega * r)
            x = x_next
            if prev is not None:
                delta = a.previous - prev
                expected = -omega * float(prev @ delta) / float(delta @ delta)
                assert a.omega == expected
                omegas.append(a.omega)
        assert len(omegas) == 4


def _gathering_graph():
    def a_step(v):  # input u; outputs a0, a1, a2
        v[1], v[2], v[3] = v[0] + 1.0, -2.0 * v[0], 0.25 * v[0] - 3.0

    def b_step(v):  # input w; outputs b0, b1
        v[1], v[2] = v[0] * v[0], 1.0 - v[0]

    def d_step(v):  # no input; output e
        v[0] = -0.0 if v[0] == 0.0 else 0.5 * v[0] + 1.0

    def c_step(v):  # inputs p0, p1, p2, p3 (from a, b, a, d scaled); outputs y0, y1
        v[4], v[5] = 0.1 * (v[0] + v[1]) - 0.05 * v[2], 0.2 * v[3] + 0.01 * v[1]

    stubs = [
        _Stub("a", ["u"], ["a0", "a1", "a2"], a_step),
        _Stub("b", ["w"], ["b0", "b1"], b_step),
        _Stub("d", [], ["e"], d_step),
        _Stub("c", ["p0", "p1", "p2", "p3"], ["y0", "y1"], c_step),
    ]
    conns = [
        Connection("a", "a2", "c", "p0"),  # a and b: plain, gathered in one copy
        Connection("b", "b1", "c", "p1"),
        Connection("a", "a0", "c", "p2"),
        Connection("d", "e", "c", "p3", scale=0.5, offset=-1.0),  # scaled: copied on its own
        Connection("c", "y0", "a", "u"),
        Connection("c", "y1", "b", "w"),
    ]
    return CouplingGraph(stubs, conns)


def test_plain_forward_copies_from_several_sources_gather_the_same_inputs():
    from cosim.coupling import Sweep

    outcomes = []
    for merge in (True, False):
        graph = _gathering_graph()
        sweep = graph.sweep(["a", "b", "d", "c"], np.array([4, 5]), reads_latest=True, rollback=True)
        if not merge:  # the reference: one copy per source, as the stage lists them
            sweep._merged = lambda buffer, forward: forward
            Sweep._plan(sweep)
        x, seen = np.array([0.3, -0.2]), []
        for k in range(6):
            g = sweep.run(x, np.empty(0), 0.1 * k, 0.1, True)
            seen.append((g.copy(), sweep.read.copy(), graph.instances["c"].values[:4].copy()))
            x = 0.5 * (x + g)
        outcomes.append(seen)
        stage_c = sweep._steps[3]
        forward = stage_c[2]
        assert len(forward) == (2 if merge else 3)  # merged: one gather and the scaled copy
    for fast, reference in zip(*outcomes):
        for a, b in zip(fast, reference):
            assert np.array_equal(a, b)


@pytest.mark.parametrize("size", [0, 1, 2, 7, 16, 17, 40])
@pytest.mark.parametrize("kind", ["absolute", "relative", "zero_atol"])
def test_the_residual_norm_of_a_difference_is_that_of_the_formed_residual(size, kind):
    from cosim.convergence import ResidualNorm, Tolerance

    tolerance = {
        "absolute": Tolerance(atol=1e-9),
        "relative": Tolerance(atol=1e-10, rtol=1e-6),
        "zero_atol": Tolerance(rtol=1e-6),
    }[kind]
    norm = ResidualNorm(["q"] * size, {"q": tolerance}, None)
    rng = np.random.default_rng(size)
    for trial in range(50):
        x = rng.standard_normal(size) * 10.0 ** rng.integers(-6, 6)
        g = x + rng.standard_normal(size) * 10.0 ** rng.integers(-14, -4)
        if size and trial % 10 == 3:
            g[trial % size] = np.nan  # a NaN residual is never below the tolerance
        if size and trial % 10 == 5:
            g[:] = x  # exact convergence (0/0 where atol = 0)
        expected, got = norm(g - x, g), norm.of_difference(g, x)
        assert got == expected or (math.isnan(got) and math.isnan(expected)), (trial, got, expected)


def test_cosim_master_kernel_chooses_the_path(monkeypatch):
    from cosim.acceleration import AitkenRelaxation, compiled
    from cosim.errors import ConfigurationError

    monkeypatch.setattr(compiled, "_kernels", {})
    monkeypatch.setenv(compiled.ENV, "numpy")
    assert compiled.kernels() is None and IQNILS()._kernel is None and AitkenRelaxation()._kernel is None
    monkeypatch.setenv(compiled.ENV, "fast")
    with pytest.raises(ConfigurationError, match="COSIM_MASTER_KERNEL"):
        IQNILS()
    pytest.importorskip("numba")
    monkeypatch.setenv(compiled.ENV, "numba")
    assert compiled.kernels() is _compiled() and IQNILS()._kernel is _compiled()
