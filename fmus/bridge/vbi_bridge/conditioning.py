"""Is the mesh sound for this step size? A round-off self-check of the Newmark effective matrix.

With many elements the effective matrix K + 4/h² M + 2/h C is so ill-conditioned that round-off
alone moves the solution (25 m span, dt = 1 ms: 5000 elements 0.4 %, 20000 elements 3× off).
Condition-number bounds (cond · eps) do not predict it within orders of magnitude across h, so
the check *measures* it: the beam is put in static equilibrium under a unit load at every
mid-span and stepped by the model's own integrator (same factor, same h) for one period of
its first mode. In exact arithmetic a static equilibrium is a fixed point of Newmark average
acceleration, so every change of the mid-span displacements is round-off, excited as a
constant spurious load would be (it peaks within half a period, hence one period). Measured on
the 25 m quickstart span (h = 1e-4 … 1e-2, 1000 … 20000 elements) this drift is 2–5× the
error round-off causes in a moving-load crossing, so it is a conservative measure.

The check steps one period (thousands of steps at a fine dt: ~70 ms for a 40-element span at
1e-4 s), and every process ran it for each bridge instance it made. `check_model_once` remembers a
pass, in the process and as a marker file in the kernel cache (`compiled.py`), under a hash of
everything the check computes with: the band matrices, the probe's geometry, the integrator's
coefficients, h, the sources of the code that computes and the numpy/scipy builds that run it.
A failure is never remembered.
"""

from __future__ import annotations

import hashlib
import math
import platform
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .beam import MatrixOverflowError

# Largest accepted drift, relative to the static mid-span deflection: an order below the 1 %
# that makes a result wrong, and the drift over-estimates the crossing's error.
ROUNDOFF_TOLERANCE = 1e-3
MIN_STEPS, MAX_STEPS = 10, 5000  # probe length bounds (steps), whatever the period


class MeshRoundoffError(ValueError):
    """The mesh loses the accuracy the output needs at this step size."""


@dataclass(frozen=True)
class RoundoffCheck:
    """Outcome of one self-check: the largest relative drift over `steps` steps of size `h`."""

    drift: float
    steps: int
    h: float
    n_elements: int

    @property
    def sound(self) -> bool:
        return self.drift <= ROUNDOFF_TOLERANCE


def roundoff_drift(integrator, probe, midspans: np.ndarray, n_free: int, h: float) -> RoundoffCheck:
    """Step a unit-load static equilibrium for one first-mode period; return the largest drift.

    `integrator` is a `NewmarkAverageAcceleration` (its factor for h is computed and cached, as
    the run would), `probe` a `BeamProbe`. The period comes from the Rayleigh quotient of the
    static shape (within a few per cent of the first mode's).
    """
    rows = probe.rows(np.asarray(midspans, dtype=float))
    load = -rows.spread(np.ones(len(midspans)), n_free)
    u = integrator.static(load)
    reference = rows.apply(u)
    kinetic = float(u @ integrator.mass.matvec(u))
    omega = math.sqrt(max(float(u @ load), 0.0) / kinetic) if kinetic > 0 else 0.0
    period = 2.0 * math.pi / omega if omega > 0 else MAX_STEPS * h
    steps = int(min(MAX_STEPS, max(MIN_STEPS, math.ceil(period / h))))
    v, a = np.zeros_like(u), np.zeros_like(u)  # at rest in equilibrium: Newmark keeps it there
    scale = np.abs(reference)
    drift = 0.0
    for _ in range(steps):
        integrator.step(u, v, a, load, h)
        change = np.abs(rows.apply(u) - reference) / scale
        value = float(change.max())
        if not math.isfinite(value):
            drift = math.inf
            break
        drift = max(drift, value)
    return RoundoffCheck(drift, steps, h, 0)


def check_model(model, h: float) -> RoundoffCheck:
    """Self-check a `BridgeModel` at step size h; raise `MeshRoundoffError` if it is unsound."""
    beam = model.beam
    check_effective_matrix(model.integrator, beam, h)
    try:
        result = roundoff_drift(model.integrator, model.probe, beam.mesh.midspans, beam.n_free, h)
    except np.linalg.LinAlgError:  # round-off made the effective matrix indefinite
        result = RoundoffCheck(math.inf, 0, h, 0)
    result = RoundoffCheck(result.drift, result.steps, h, beam.mesh.n_elements)
    if not result.sound:
        raise MeshRoundoffError(describe(result, safe_elements(beam, h, model.rayleigh, result.drift)))
    return result


_PASSED: set[str] = set()  # keys (`_check_key`) of the checks passed in this process
# the modules whose arithmetic the check runs: a change of any of them changes every key
_CHECK_SOURCES = ("conditioning.py", "newmark.py", "contact.py", "beam.py")


def check_model_once(model, h: float) -> None:
    """`check_model`, unless the same model at the same h passed it before in this process or in an
    earlier one (see the module docstring); a pass is remembered, a failure raises every time."""
    key = _check_key(model, h)
    if key in _PASSED:
        return
    marker = _marker(key)
    if marker.is_file():
        _PASSED.add(key)
        return
    check_model(model, h)
    _PASSED.add(key)
    try:
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.touch()
    except OSError:
        pass  # a read-only cache: the next process checks again


def _check_key(model, h: float) -> str:
    """Hash of the inputs of `check_model(model, h)` and of the code and builds that compute it."""
    beam, integrator = model.beam, model.integrator
    digest = hashlib.sha256(_code_key().encode())
    digest.update(
        repr(
            (
                type(integrator).__qualname__,
                integrator.alpha,
                integrator.beta,
                getattr(integrator, "rho_infinity", None),
                beam.n_free,
                float(h),
            )
        ).encode()
    )
    arrays = (
        integrator.mass.ab,
        integrator.stiffness.ab,
        beam.mesh.nodes,
        beam.mesh.midspans,
        beam.dof_index,
        beam.element_dofs,
    )
    for array in arrays:
        array = np.ascontiguousarray(array)
        digest.update(f"{array.dtype.str}{array.shape}".encode())
        digest.update(array.tobytes())
    return digest.hexdigest()[:32]


_code: list[str] = []


def _code_key() -> str:
    """The check's sources and the numpy/scipy builds and machine they run on (computed once)."""
    if not _code:
        import scipy

        digest = hashlib.sha256(f"{np.__version__} {scipy.__version__} {platform.machine()}".encode())
        folder = Path(__file__).parent
        for name in _CHECK_SOURCES:
            digest.update((folder / name).read_bytes())
        _code.append(digest.hexdigest())
    return _code[0]


def _marker(key: str) -> Path:
    """The marker file of a passed check, beside the compiled kernels."""
    from .compiled import _cache_root

    return _cache_root() / "roundoff-checks" / f"sound-{key}"


def check_effective_matrix(integrator, beam, h: float) -> None:
    """Raise `MatrixOverflowError` if K + 4/h² M is not finite in float64 (no mesh can help then)."""
    with np.errstate(over="ignore", invalid="ignore"):
        inertia = (4.0 / (h * h)) * integrator.mass.ab
        effective = integrator.stiffness.ab + inertia
    if np.isfinite(effective).all():
        return
    key = "EI" if np.isfinite(inertia).all() else "mass_per_length"
    raise MatrixOverflowError(
        f"the Newmark effective matrix K + 4/h^2 M overflows float64 at dt = {h:g} s (EI up to "
        f"{beam.EI.max():g} N m^2, mass_per_length up to {beam.mass_per_length.max():g} kg/m): "
        f"beyond any physical section",
        key,
    )


def describe(result: RoundoffCheck, safe: int | None) -> str:
    advice = (
        f"{safe} elements pass the check at dt = {result.h:g} s"
        if safe
        else f"no uniform mesh is sound for dt = {result.h:g} s"
    )
    return (
        f"mesh of {result.n_elements} elements is not sound for dt = {result.h:g} s: round-off in the "
        f"Newmark effective matrix K + 4/h² M + 2/h C moves a static equilibrium by "
        f"{result.drift:.3g} of the mid-span deflection within one period (limit "
        f"{ROUNDOFF_TOLERANCE:g}); {advice}: use fewer elements or a larger dt"
    )


def safe_elements(beam, h: float, rayleigh=(0.0, 0.0), drift: float = math.inf) -> int | None:
    """A uniform element count (even per span) below the beam's that passes the self-check at h.

    The search steps down from the beam's count (whose drift was `drift`) by the drift's
    measured growth with the element count (about n⁶ at fixed h), checking each guess.
    """
    from .beam import Beam
    from .contact import BeamProbe
    from .mesh import uniform_mesh
    from .newmark import NewmarkAverageAcceleration

    spans = list(beam.mesh.span_lengths)
    EI = [float(beam.EI[beam.mesh.element_span == s][0]) for s in range(len(spans))]
    mass = [float(beam.mass_per_length[beam.mesh.element_span == s][0]) for s in range(len(spans))]
    minimum = 2 * len(spans)
    n = _next_guess(beam.mesh.n_elements, drift)
    for _ in range(12):
        n = max(minimum, n - n % 2)
        trial = Beam(uniform_mesh(spans, n), EI, mass)
        integrator = NewmarkAverageAcceleration(trial.mass_banded(), trial.stiffness_banded(), *rayleigh)
        try:
            result = roundoff_drift(integrator, BeamProbe(trial), trial.mesh.midspans, trial.n_free, h)
        except np.linalg.LinAlgError:
            result = RoundoffCheck(math.inf, 0, h, n)
        if result.drift <= ROUNDOFF_TOLERANCE:
            return n
        if n == minimum:
            return None
        n = _next_guess(n, result.drift)
    return None


def _next_guess(n: int, drift: float) -> int:
    ratio = ROUNDOFF_TOLERANCE / drift if math.isfinite(drift) and drift > 0 else 1e-6
    return int(n * min(0.8, 0.9 * ratio ** (1.0 / 6.0)))
