"""The compiled coupling step (cosim/schemes/compiled_step.py) iterates exactly like the plain numpy loop.

Two stand-in instances shaped like Example 2 (a car with two wheels on a bridge; mixed units:
positions in m, forces in N, displacements in m) with a nonlinear contact, coupled with every
bundled acceleration, both predictors, Gauss–Seidel and Jacobi (all three quantities iterated:
three weight groups), absolute, relative and zero-atol tolerances. Compared bit for bit with the
plain path (COSIM_MASTER_KERNEL=numpy): every step's iterations, residual and compatibility norms,
every output after every step, and the acceleration's state. Also: the failure paths (max
iterations with "warn" and with an error, a non-finite output, min_iterations), the IQN-ILS column
buffers growing during a step, and that the compiled step is taken where it should be.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim.acceleration import compiled
from cosim.connections import Connection
from cosim.errors import ConvergenceError, NonFiniteOutputError
from cosim.master import CouplingOptions, Master, Tolerance
from cosim.statistics import CallStats


class _Var:
    def __init__(self, causality):
        self.causality, self.variability = causality, "continuous"


class _Group:
    def __init__(self, inst, names):
        self.inst, self.names = inst, tuple(names)
        self.index = np.array([inst.names.index(n) for n in names], dtype=np.intp)
        self.view = None

    def __len__(self):
        return len(self.names)

    def set(self, values):
        self.inst.values[self.index] = values

    def get(self):
        return self.inst.values[self.index]

    def read_into(self, out):
        out[:] = self.inst.values[self.index]


class _Stub:
    input_timing = "end_of_step"
    can_iterate = True

    def __init__(self, name, inputs, outputs, step):
        self.name, self.inputs, self.names = name, list(inputs), list(inputs) + list(outputs)
        self.values = np.zeros(len(self.names))
        self.stats = CallStats()
        self._step, self._saved = step, None
        self.path = type("P", (), {"name": name + ".fmu"})()

    def variable(self, name):
        return _Var("input" if name in self.inputs else "output")

    def group(self, names):
        return _Group(self, names)

    def do_step(self, t, h, rollback):
        self._step(self.values, t + h)

    def save_state(self):
        self._saved = self.values.copy()

    def restore_state(self):
        self.values[:] = self._saved

    def enter_initialization(self, *args):
        pass

    def exit_initialization(self, *args):
        pass

    def terminate(self):
        pass


def _system(stiffness=1.2e7, poison_at=None):
    """Car (inputs road_w[k]; outputs wheel_x, contact_force, contact_z, b) on a bridge (inputs
    contact_x, contact_force; outputs contact_w, m): a nonlinear contraction of ratio ~0.4–0.8."""

    def car_step(v, t):
        x, road = 20.0 * t, 1e-3 * math.sin(40.0 * t)
        w0, w1 = v[0], v[1]
        f0 = 2.6e5 + stiffness * (w0 - road) * (1.0 + 30.0 * (w0 - road))
        f1 = 2.6e5 + stiffness * (w1 - road) * (1.0 + 30.0 * (w1 - road))
        if poison_at is not None and t > poison_at:
            f1 = math.nan
        v[2:9] = (x, f0, x - 15.0, f1, w0, w1, math.sin(t))

    def bridge_step(v, t):
        x0, f0, x1, f1 = v[0], v[1], v[2], v[3]
        shape0, shape1 = math.sin(0.02 * x0) ** 2 + 0.5, math.sin(0.02 * x1) ** 2 + 0.5
        v[4:7] = (
            -2.0e-8 * shape0 * f0 - 1.0e-8 * f1 + 1e-4 * math.tanh(1e-6 * f0),
            -1.0e-8 * f0 - 2.0e-8 * shape1 * f1,
            f0 + f1,
        )

    car = _Stub(
        "car",
        ["road_w[0]", "road_w[1]"],
        [
            "wheel_x[0]",
            "contact_force[0]",
            "wheel_x[1]",
            "contact_force[1]",
            "contact_z[0]",
            "contact_z[1]",
            "b",
        ],
        car_step,
    )
    bridge = _Stub(
        "bridge",
        ["contact_x[0]", "contact_force[0]", "contact_x[1]", "contact_force[1]"],
        ["contact_w[0]", "contact_w[1]", "m"],
        bridge_step,
    )
    connections = []
    for k in range(2):
        connections += [
            Connection("car", f"wheel_x[{k}]", "bridge", f"contact_x[{k}]", "position"),
            Connection("car", f"contact_force[{k}]", "bridge", f"contact_force[{k}]", "force"),
            Connection("bridge", f"contact_w[{k}]", "car", f"road_w[{k}]", "displacement"),
        ]
    return [car, bridge], connections


TOLERANCES = {
    "absolute": {
        "displacement": Tolerance(atol=1e-13),
        "force": Tolerance(atol=1e-4),
        "position": Tolerance(atol=1e-9),
    },
    "relative": {
        "displacement": Tolerance(atol=1e-14, rtol=1e-9),
        "force": Tolerance(atol=1e-5, rtol=1e-10),
        "position": Tolerance(atol=1e-9, rtol=1e-12),
    },
    "zero_atol": {
        "displacement": Tolerance(rtol=1e-10),
        "force": Tolerance(rtol=1e-10),
        "position": Tolerance(rtol=1e-12),
    },
}


def _run(monkeypatch, path, steps=120, system=None, **options):
    """Every step's (iterations, residual, compatibility, outputs) and the master, on `path`."""
    monkeypatch.setattr(compiled, "_kernels", {})
    monkeypatch.setenv(compiled.ENV, "numba" if path == "compiled" else "numpy")
    instances, connections = system() if system else _system()
    options.setdefault("tolerances", TOLERANCES["absolute"])
    opts = CouplingOptions(
        order=["car", "bridge"],
        compatibility=[
            ("car", "contact_z[0]", "bridge", "contact_w[0]"),
            ("car", "contact_z[1]", "bridge", "contact_w[1]"),
        ],
        compatibility_tol=1e-12,
        guarded_outputs={"car": ["b"], "bridge": ["m"]},
        **options,
    )
    master = Master(instances, connections, [], opts)
    assert (master.scheme._compiled is not None) == (path == "compiled")
    master.initialize(0.0, 2e-3)
    records = []
    for _ in range(steps):
        s = master.step()
        records.append((s.iterations, s.residual, s.compatibility, s.converged, master.scheme.read.copy()))
    return records, master


def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def _assert_identical(fast, plain):
    assert len(fast) == len(plain)
    for step, (f, p) in enumerate(zip(fast, plain)):
        assert f[0] == p[0], f"step {step + 1}: {f[0]} iterations, plain {p[0]}"
        assert _same(f[1], p[1]) and _same(f[2], p[2]), f"step {step + 1}: norms {f[1:3]} vs {p[1:3]}"
        assert type(f[1]) is float and type(f[2]) is float  # Python floats, as the plain path gives
        assert f[3] == p[3]
        if f[3]:  # Eq. 21 and the residual test hold for every step reported converged
            assert f[1] <= 1.0 and (math.isnan(f[2]) or f[2] <= 1e-12), f"step {step + 1}: {f[1:3]}"
        assert np.array_equal(f[4].view(np.int64), p[4].view(np.int64)), f"step {step + 1}: outputs differ"


@pytest.fixture(autouse=True)
def _numba():
    pytest.importorskip("numba")


@pytest.mark.parametrize(
    "acceleration, extra",
    [
        ("none", {}),
        ("constant", {"relaxation": 0.7}),
        ("aitken", {}),
        ("iqn_ils", {}),
        ("iqn_ils", {"iqn_reuse": 0}),
        ("iqn_ils", {"iqn_reuse": 2, "iqn_filter": 0.2}),  # columns dropped by the filter
    ],
)
@pytest.mark.parametrize("scheme", ["gauss_seidel", "jacobi"])
@pytest.mark.parametrize("extrapolation", ["linear", "constant"])
def test_the_compiled_step_iterates_like_the_plain_loop(
    monkeypatch, acceleration, extra, scheme, extrapolation
):
    # "warn": Jacobi with Aitken stalls at the first step (max iterations), accepted unconverged
    options = dict(
        acceleration=acceleration, scheme=scheme, extrapolation=extrapolation, on_nonconvergence="warn"
    )
    fast, master = _run(monkeypatch, "compiled", **options, **extra)
    plain, reference = _run(monkeypatch, "plain", **options, **extra)
    _assert_identical(fast, plain)
    assert master.summary()["mean_iterations"] > 2.5  # the steps do iterate
    # Gauss–Seidel sweeps through the direct plan (view copies), Jacobi (x gathered) through `run`
    assert (master.scheme.sweep._direct is not None) == (scheme == "gauss_seidel")
    a, b = master.acceleration, reference.acceleration
    assert np.array_equal(a.scaling.weights, b.scaling.weights)  # taken from the same iterates
    if scheme == "jacobi":
        assert len(set(a.scaling.weights.tolist())) == 3  # positions, forces, displacements
    if acceleration == "aitken":
        assert a.omega == b.omega and a.previous is None and b.previous is None
    if acceleration == "iqn_ils":
        assert a.columns == b.columns
        assert np.array_equal(a.last_kept, b.last_kept) and a.last_prefix == b.last_prefix
        # the kernel's bookkeeping of the columns, read back: that of DifferenceColumns
        assert list(a._columns._past) == list(b._columns._past) and a._columns._current == 0
        live = a._columns._end - a._columns._start
        assert np.array_equal(a._columns.v(), b._columns.v()) and np.array_equal(
            a._columns.w(), b._columns.w()
        )
        assert live == len(b._columns)


@pytest.mark.parametrize("kind", ["relative", "zero_atol"])
def test_relative_tolerances_give_the_same_steps(monkeypatch, kind):
    options = dict(acceleration="iqn_ils", tolerances=TOLERANCES[kind])
    fast, _ = _run(monkeypatch, "compiled", **options)
    plain, _ = _run(monkeypatch, "plain", **options)
    _assert_identical(fast, plain)


def test_min_iterations_and_unconverged_steps_accepted_with_warn(monkeypatch):
    options = dict(acceleration="iqn_ils", min_iterations=3, max_iterations=5, on_nonconvergence="warn")
    fast, master = _run(monkeypatch, "compiled", **options)
    plain, _ = _run(monkeypatch, "plain", **options)
    _assert_identical(fast, plain)
    iterations = [r[0] for r in fast]
    assert min(iterations) == 3 and max(iterations) == 5
    unconverged = [r for r in fast if not r[3]]
    assert unconverged and all(r[1] > 1.0 or r[2] > 1e-12 for r in unconverged)  # never flagged converged
    assert master.summary()["unconverged_steps"] == len(unconverged)


def test_an_unconverged_step_raises_as_on_the_plain_path(monkeypatch):
    errors = []
    for path in ("compiled", "plain"):
        with pytest.raises(ConvergenceError) as info:
            _run(monkeypatch, path, acceleration="constant", relaxation=0.2, max_iterations=3)
        errors.append((str(info.value), info.value.step, info.value.residual))
    assert errors[0] == errors[1]


def test_a_non_finite_output_stops_the_step_as_on_the_plain_path(monkeypatch):
    errors = []
    for path in ("compiled", "plain"):
        with pytest.raises(NonFiniteOutputError) as info:
            _run(monkeypatch, path, system=lambda: _system(poison_at=0.05), acceleration="iqn_ils")
        errors.append((str(info.value), info.value.instance, info.value.variable))
    assert errors[0] == errors[1] and errors[0][1:] == ("car", "contact_force[1]")


def test_iqn_ils_columns_grow_in_the_middle_of_a_step(monkeypatch):
    # a stiffer contact: ~10 iterations a step, 8 reused steps: far more than the 16 rows at first
    system = lambda: _system(stiffness=4.0e7)
    options = dict(acceleration="iqn_ils", iqn_reuse=8, iqn_filter=0.0, system=system)
    fast, master = _run(monkeypatch, "compiled", steps=60, **options)
    plain, reference = _run(monkeypatch, "plain", steps=60, **options)
    _assert_identical(fast, plain)
    columns = master.acceleration._columns
    assert columns._vw.shape[1] > 16  # grown from 16 rows: only the kernel's NEED_ROOM does that
    assert master.acceleration.columns == reference.acceleration.columns
    assert max(r[0] for r in fast) > 5


def test_the_compiled_step_is_not_taken_for_a_user_strategy_or_a_scaled_feedback(monkeypatch):
    from cosim.acceleration import ConstantRelaxation

    class Halving(ConstantRelaxation):
        pass

    monkeypatch.setattr(compiled, "_kernels", {})
    monkeypatch.setenv(compiled.ENV, "numba")
    instances, connections = _system()
    opts = CouplingOptions(acceleration=Halving(0.5), tolerances=TOLERANCES["absolute"])
    assert Master(instances, connections, [], opts).scheme._compiled is None
    instances, connections = _system()
    opts = CouplingOptions(tolerances=TOLERANCES["absolute"], iterative=False)
    assert Master(instances, connections, [], opts).scheme._compiled is None


def test_a_second_initialisation_fails_as_on_the_plain_path(monkeypatch):
    # two accepted values at one time: the linear predictor divides by t1 - t0 = 0 on both paths
    for path in ("compiled", "plain"):
        monkeypatch.setattr(compiled, "_kernels", {})
        monkeypatch.setenv(compiled.ENV, "numba" if path == "compiled" else "numpy")
        instances, connections = _system()
        master = Master(instances, connections, [], CouplingOptions(tolerances=TOLERANCES["absolute"]))
        assert (master.scheme._compiled is not None) == (path == "compiled")
        master.initialize(0.0, 1e-3)
        master.initialize(0.0, 1e-3)
        with pytest.raises(ZeroDivisionError):
            master.step()
