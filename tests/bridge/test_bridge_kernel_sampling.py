"""The compiled step's own sampling (contact rows and track values inside `sample_and_step`) and
the reuse of the samples while the positions do not change (rollback and redo of one step).

Exact equality throughout: the kernel's track rows are the same operations as `sample_into`
(libm's cos and sin, which numpy calls for float64 on this build), and a reused sample is the
same numbers as a fresh one, so any difference is a stale or wrong value, not round-off."""

import numpy as np
import pytest
from vbi_fmus.bridge.vbi_bridge import compiled
from vbi_fmus.bridge.vbi_bridge.parameters import BridgeParameters

pytest.importorskip("numba")

P = 1.0e5
TRACKS = {
    "harmonic+constant": dict(irregularity="harmonic", irregularity_wavelength=1.3, ballast="constant"),
    "flat": dict(),
    "iso8608+constant": dict(irregularity="iso8608", ballast="constant"),
    "table+table (numpy rows)": dict(
        irregularity="table", irregularity_file="ramp", ballast="table", ballast_file="ballast"
    ),
    "table": dict(irregularity="table", irregularity_file="ramp"),
}
# a ramp the contacts run up and over (points at x = 1.5 and 3.0 reached exactly), a ballast table
TABLES = {
    "ramp": "x,r\n-100,0\n-2.0,0\n1.5,0.01\n3.0,0.004\n100,0.004\n",
    "ballast": "x,kb\n-60,1e8\n0,2e8\n60,1e8\n",
}
FILES: dict[str, str] = {}


@pytest.fixture(scope="module", autouse=True)
def _table_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tables")
    for name, text in TABLES.items():
        (folder / f"{name}.csv").write_text(text)
        FILES[name] = str(folder / f"{name}.csv")


def build(monkeypatch, mode, n_contacts, **track):
    monkeypatch.setenv(compiled.ENV, mode)
    track = {key: FILES.get(value, value) if key.endswith("_file") else value for key, value in track.items()}
    model = BridgeParameters(
        n_spans=2, n_elements=30, n_contacts=n_contacts, damping_ratio=(0.02, 0.02), **track
    ).build()
    return model


def inputs(n_c, k, h=1e-3, speed=25.0):
    x = -np.arange(n_c) * 3.0 + speed * h * k
    force = P * (1.0 + 0.2 * np.cos(0.5 * np.arange(n_c) + 30.0 * k * h))
    return x, force


def outputs(model):
    return model._state[3 * model.beam.n_free :].copy()  # last inputs, contact rows, mid-span, maxima


@pytest.mark.parametrize("track", TRACKS, ids=list(TRACKS))
def test_kernel_samples_the_track_as_surface_into(monkeypatch, track):
    model = build(monkeypatch, "numba", 5, **TRACKS[track])
    x, force = inputs(5, 0)
    model.initialize(x, force)
    assert model._kernel is not None
    expected = np.empty_like(model._surface_table)
    for k in range(1, 200, 3):
        x, force = inputs(5, k)
        model.step(1e-3, x, force)
        model.track.surface_into(x, expected)
        assert np.array_equal(model._surface_table, expected)


@pytest.mark.parametrize("track", TRACKS, ids=list(TRACKS))
@pytest.mark.parametrize("n_c", [1, 6])
def test_rollback_and_redo_with_other_positions_equals_an_unsampled_core(monkeypatch, track, n_c):
    """Per step: an iterate at other positions (a predictor), a rollback, the iterate at the true
    positions, a rollback and the same again with other forces. The cached core must give the
    bits of a core that samples afresh at every call (cache cleared) and of the numpy path."""
    h = 1e-3
    cached = build(monkeypatch, "numba", n_c, **TRACKS[track])
    fresh = build(monkeypatch, "numba", n_c, **TRACKS[track])
    plain = build(monkeypatch, "numpy", n_c, **TRACKS[track])
    x, force = inputs(n_c, 0)
    monkeypatch.setenv(compiled.ENV, "numba")
    cached.initialize(x, force)
    fresh.initialize(x, force)
    monkeypatch.setenv(compiled.ENV, "numpy")
    plain.initialize(x, force)
    assert plain._kernel is None
    for k in range(1, 160):
        x, force = inputs(n_c, k)
        predictor = x + 0.37 * h * (1 + np.arange(n_c))  # other positions, some in another element
        for model in (cached, fresh, plain):
            saved = model.get_state()
            for positions, forces in ((predictor, force), (x, 0.9 * force), (x, force)):
                model.set_state(saved)
                if model is fresh:
                    model._sampled_x = None  # no reuse: sample at every call
                model.step(h, positions, forces)
        assert np.array_equal(outputs(cached), outputs(fresh))
        assert np.array_equal(cached.motion, fresh.motion)
        assert np.array_equal(outputs(cached), outputs(plain))  # the two paths agree bit for bit here
        assert np.array_equal(cached._load(force), plain._load(force))


def test_numpy_path_after_kernel_steps_uses_fresh_rows(monkeypatch):
    """`_load` (numpy) after compiled probing at new positions: the kernel rewrote the contact rows,
    so the numpy DOF list must follow them (a stale one would spread onto the old element)."""
    model = build(monkeypatch, "numba", 2)
    reference = build(monkeypatch, "numpy", 2)
    x, force = inputs(2, 0)
    model.initialize(x, force)
    reference.initialize(x, force)
    for k in (1, 40, 41, 400, 900):  # across elements
        x, force = inputs(2, k)
        model.step(1e-3, x, force)
        reference.step(1e-3, x, force)
        assert np.array_equal(model._load(force), reference._load(force))


def test_a_tabulated_profile_is_sampled_by_the_kernel_as_by_numpy(monkeypatch):
    """`_sample_table` against `TabulatedProfile.value` (np.interp) and `.slope`, bit for bit, at
    points, between them, at and beyond both ends, at -0.0 and NaN; a model with only tabulated
    and closed-form profiles then takes the published step (nothing sampled by numpy)."""
    from vbi_fmus.bridge.vbi_bridge.track import TabulatedProfile, Track

    monkeypatch.setenv(compiled.ENV, "numba")
    kernels = compiled.kernels()
    profile = TabulatedProfile(
        np.array([-2.0, 0.0, 1.5, 1.6, 3.0]), np.array([0.0, 1e-3, 0.01, 0.011, 0.004])
    )
    x = np.array(
        [-5.0, -2.0, -1.0, -0.0, 0.0, 0.1, 1.5, 1.55, 1.6, 2.9999999999999996, 3.0, 7.0, np.nan, 1e-300]
    )
    x = np.concatenate([x, np.linspace(-3.0, 4.0, 301)])
    track = Track(irregularity=profile)
    tables = track.kernel_tables()
    out = np.full((2, len(x)), -1.0)
    kernels._sample_table(x, len(profile.x), tables[0], out)
    expected = np.array([profile.value(x), profile.slope(x)])
    assert np.array_equal(out, expected, equal_nan=True)
    assert track.kernel_profiles()[0, 0] == 4.0
    model = build(monkeypatch, "numba", 2, **TRACKS["table"])
    model.initialize(*inputs(2, 0))
    assert not model._track_in_numpy
