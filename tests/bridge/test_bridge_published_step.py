"""The FMU's one-call doStep (`vbi_bridge/published_step.py`, kernel `published_step`) against
`BridgeModel.step` on the compiled path, bit for bit: same sampling, same step, so any
difference is a wrong argument, a stale table or a missed copy. The pattern is a master's: each
step iterated at new and at repeated positions, rolled back between iterations, the outputs read
from the host's value vector."""

import numpy as np
import pytest
from vbi_fmus.bridge.vbi_bridge import compiled
from vbi_fmus.bridge.vbi_bridge.parameters import BridgeParameters
from vbi_fmus.bridge.vbi_bridge.published_step import NOT_FINITE, SAMPLED, STEPPED, PublishedStep

pytest.importorskip("numba")

P = 1.0e5
H = 1e-3
EXAMPLE2 = dict(  # scenarios/paper_example2.toml on ballast, harmonic irregularity
    n_elements=20,
    ballast="constant",
    ballast_stiffness=124.05e6,
    irregularity="harmonic",
    irregularity_amplitude=5e-3,
    irregularity_wavelength=1.0,
)
ISO8608 = dict(n_elements=20, irregularity="iso8608", iso8608_class="C")  # a tabulated road profile
THREE_SPANS = dict(
    n_spans=3,
    span_length=(20.0, 25.0, 20.0, 25.0, 25.0),
    n_elements=40,
    damping_ratio=(0.02, 0.03),
    irregularity="harmonic",
    irregularity_wavelength=3.0,
    ballast="constant",
)


class Host:
    """A value vector as the FMU keeps it: inputs x, F first, then the output block scattered."""

    def __init__(self, model, n_c: int):
        size = len(model.output_block)
        self.reals = np.zeros(2 * n_c + 2 * size + 7)
        self.x, self.force = self.reals[:n_c], self.reals[n_c : 2 * n_c]
        # every other slot after the inputs: a scattered layout, as the FMU's
        self.block = 2 * n_c + 3 + 2 * np.arange(size)

    def published(self) -> np.ndarray:
        return self.reals[self.block]


def inputs(n_c, k, speed, iteration=0):
    """Contacts 1 m apart crossing the bridge; the forces of iteration j differ slightly."""
    x = -np.arange(n_c) * 1.0 + speed * H * k
    force = P * (1.0 + 0.3 * np.sin(0.7 * np.arange(n_c) + 40.0 * k * H)) * (1.0 + 1e-3 * iteration)
    return x, force


def pair(monkeypatch, n_c, parameters):
    monkeypatch.setenv(compiled.ENV, "numba")
    models = [BridgeParameters(n_contacts=n_c, **parameters).build() for _ in range(2)]
    x, force = inputs(n_c, 0, 0.0)
    for model in models:
        model.initialize(x, force)
    return models


@pytest.mark.parametrize(
    "parameters", [EXAMPLE2, THREE_SPANS, ISO8608], ids=["example2", "three_spans", "iso8608"]
)
@pytest.mark.parametrize("n_c", [1, 2, 40])
def test_published_step_is_the_compiled_step_over_a_crossing(monkeypatch, parameters, n_c):
    plain, fast = pair(monkeypatch, n_c, parameters)
    host = Host(fast, n_c)
    step = PublishedStep.of(fast, host.x, host.force, host.reals, host.block)
    assert step is not None and fast._kernel is not None
    steps = 800 if n_c < 40 else 300
    speed = (fast.beam.mesh.length + n_c + 1.0) / ((steps - 1) * H)
    codes = set()
    for k in range(1, steps):
        saved_plain, saved_fast = plain.get_state(), fast.get_state()
        for iteration in range(3):  # as a master iterates: rollback, then the same or new inputs
            plain.set_state(saved_plain)
            fast.set_state(saved_fast)
            x, force = inputs(n_c, k, speed, iteration)
            plain.step(H, x, force)
            host.x[:], host.force[:] = x, force
            codes.add(step(H))
            assert np.array_equal(host.published(), plain.output_block)
            assert np.array_equal(fast._state, plain._state)
    assert codes == {SAMPLED, STEPPED}  # new positions sampled, repeated ones not
    assert x[-1] > fast.beam.mesh.length  # every contact crossed the whole bridge


def test_mixing_with_the_model_step_keeps_the_sampled_tables_right(monkeypatch):
    """Positions sampled by one path and stepped by the other: each sees the other's sampling."""
    plain, fast = pair(monkeypatch, 2, EXAMPLE2)
    host = Host(fast, 2)
    step = PublishedStep.of(fast, host.x, host.force, host.reals, host.block)
    speed = 20.0
    for k in range(1, 300):
        x, force = inputs(2, k // 2, speed, k % 3)  # positions repeat, forces change
        plain.step(H, x, force)
        if k % 5 in (1, 2):
            fast.step(H, x, force)
        else:
            host.x[:], host.force[:] = x, force
            step(H)
        assert np.array_equal(fast._state, plain._state)
    # positions alternating between the paths: each must resample what the other sampled last
    for k in range(300, 340):
        x, force = inputs(2, 300 + k % 2, speed)
        plain.step(H, x, force)
        if k % 2:
            fast.step(H, x, force)
        else:
            host.x[:], host.force[:] = x, force
            step(H)
        assert np.array_equal(fast._state, plain._state)


def test_non_finite_inputs_change_nothing(monkeypatch):
    model = pair(monkeypatch, 2, EXAMPLE2)[0]
    host = Host(model, 2)
    step = PublishedStep.of(model, host.x, host.force, host.reals, host.block)
    host.x[:], host.force[:] = inputs(2, 1, 20.0)
    assert step(H) == SAMPLED
    state, reals = model._state.copy(), host.reals.copy()
    for bad in (np.nan, np.inf, -np.inf):
        for target in (host.x, host.force):
            kept = target[1]
            target[1] = bad
            assert step(H) == NOT_FINITE
            assert np.array_equal(model._state, state)
            target[1] = kept
            assert np.array_equal(host.reals, reals)


def test_another_layout_is_refused_not_stepped(monkeypatch):
    """The kernel does not check bounds: a model laid out anew for more contacts raises."""
    model = pair(monkeypatch, 2, EXAMPLE2)[0]
    host = Host(model, 2)
    step = PublishedStep.of(model, host.x, host.force, host.reals, host.block)
    host.x[:], host.force[:] = inputs(2, 1, 20.0)
    step(H)
    model.initialize(*inputs(3, 1, 20.0))  # three contacts now: a new state vector
    with pytest.raises(ValueError, match="number of contacts"):
        step(H)


def test_where_it_does_not_apply(monkeypatch, tmp_path):
    (tmp_path / "kb.csv").write_text("x,kb\n-60,1e8\n60,2e8\n")
    cases = {
        "numpy path": ("numpy", {}),
        "generalised alpha": ("numba", dict(time_integration="generalized_alpha")),
        "response probes": ("numba", dict(n_sensors=1, sensor_x=(5.0,) + (0.0,) * 15)),
        # sampled by numpy (a tabulated irregularity is the kernel's own since it samples tables)
        "tabulated ballast": ("numba", dict(ballast="table", ballast_file=str(tmp_path / "kb.csv"))),
    }
    for name, (mode, extra) in cases.items():
        monkeypatch.setenv(compiled.ENV, mode)
        model = BridgeParameters(n_contacts=1, **extra).build()
        model.initialize([1.0], [P])
        host = Host(model, 1)
        assert PublishedStep.of(model, host.x, host.force, host.reals, host.block) is None, name
