"""Newmark average-acceleration (β = 1/4, γ = 1/2) time stepping of M ü + C u̇ + K u = p, and the
dissipative generalised-α scheme (`GeneralizedAlpha`) as an option.

The effective matrix K + 4/h² M + 2/h C is Cholesky-factorised in band storage once per step size
and reused for every step and every coupling iteration, whatever the loads do; only a change of h
factorises again (a few recent step sizes stay cached). Cost per step is O(n).
"""

from __future__ import annotations

import numpy as np

from .beam import BandedMatrix

CACHED_STEP_SIZES = 4
_LAPACK: list = []  # [dpbtrf, dpbtrs], fetched by the first factorisation (`_band_cholesky`)


def _band_cholesky():
    """LAPACK's dpbtrf and dpbtrs (scipy.linalg, imported by the first factorisation rather than with
    the package: the scenario checks import the package for its limits and never factorise)."""
    if not _LAPACK:
        import scipy.linalg

        _LAPACK.extend(scipy.linalg.lapack.get_lapack_funcs(("pbtrf", "pbtrs"), dtype=np.float64))
    return _LAPACK


class BandedCholesky:
    """Factor of a symmetric positive definite band matrix, solved by LAPACK dpbtrs."""

    def __init__(self, matrix: BandedMatrix):
        pbtrf, self._pbtrs = _band_cholesky()
        factor, info = pbtrf(matrix.ab, lower=0)
        if info != 0:
            raise np.linalg.LinAlgError(f"matrix is not positive definite (dpbtrf info {info})")
        self._factor = factor

    @property
    def factor(self) -> np.ndarray:
        """The upper band factor U (A = Uᵀ U) in LAPACK band storage, (4, n)."""
        return self._factor

    def solve(self, b: np.ndarray, overwrite: bool = False) -> np.ndarray:
        """x with A x = b; `overwrite` lets LAPACK solve in b's memory (b is then lost)."""
        x, info = self._pbtrs(self._factor, b, lower=0, overwrite_b=overwrite)
        if info != 0:
            raise np.linalg.LinAlgError(f"dpbtrs failed (info {info})")
        return x


class NewmarkAverageAcceleration:
    """One-step integrator; the state (u, v, a) is owned by the caller and updated in place."""

    def __init__(self, mass: BandedMatrix, stiffness: BandedMatrix, alpha: float = 0.0, beta: float = 0.0):
        """Rayleigh damping C = alpha·M + beta·K (both 0: undamped)."""
        self.mass, self.stiffness = mass, stiffness
        self.alpha, self.beta = float(alpha), float(beta)
        self.damped = self.alpha != 0.0 or self.beta != 0.0
        self._factors: dict[float, BandedCholesky] = {}
        self.factorizations = 0  # counts effective-matrix factorisations (never per load change)
        self._stiffness_factor: BandedCholesky | None = None
        self._mass_factor: BandedCholesky | None = None
        self._work_arrays: np.ndarray | None = None
        self.previous_load: np.ndarray | None = None  # a one-step scheme keeps none (GeneralizedAlpha does)

    def effective_factor(self, h: float) -> BandedCholesky:
        factor = self._factors.get(h)
        if factor is None:
            _check_step(h)
            # K + 4/h² M + 2/h (αM + βK)
            a_m = 4.0 / h**2 + 2.0 * self.alpha / h
            a_k = 1.0 + 2.0 * self.beta / h
            factor = _cache_factor(self, h, a_k, a_m)
        return factor

    def begin(self, load: np.ndarray) -> None:
        """Nothing to remember of the initial load (a one-step scheme in u, u̇, ü)."""

    def static(self, load: np.ndarray) -> np.ndarray:
        """u with K u = load."""
        if self._stiffness_factor is None:
            self._stiffness_factor = BandedCholesky(self.stiffness)
        return self._stiffness_factor.solve(load)

    def acceleration(self, u: np.ndarray, v: np.ndarray, load: np.ndarray) -> np.ndarray:
        """ü from the equation of motion at one instant: M ü = p − C u̇ − K u."""
        if self._mass_factor is None:
            self._mass_factor = BandedCholesky(self.mass)
        return self._mass_factor.solve(load - self.damping_force(v) - self.stiffness.matvec(u))

    def damping_force(self, v: np.ndarray) -> np.ndarray:
        if not self.damped:
            return np.zeros_like(v)
        return self.alpha * self.mass.matvec(v) + self.beta * self.stiffness.matvec(v)

    def step(self, u: np.ndarray, v: np.ndarray, a: np.ndarray, load: np.ndarray, h: float) -> None:
        """Advance (u, v, a) from t to t + h in place; `load` is p(t + h).

        Work arrays are kept between steps (this runs in every coupling iteration); the operations
        and their order are those of the formulas in the comments, so results do not depend on it.
        """
        factor = self.effective_factor(h)
        c0, c1 = 4.0 / h**2, 4.0 / h
        inertia, c1v, rhs = self._work(len(u))
        # inertia = c0 u + c1 v + a
        np.multiply(u, c0, out=inertia)
        np.multiply(v, c1, out=c1v)
        inertia += c1v
        inertia += a
        if self.damped:
            # C (2/h u + v) = α M (2/h u + v) + β K (2/h u + v)
            damping_arg = (2.0 / h) * u + v
            np.add(load, self.mass.matvec(inertia + self.alpha * damping_arg), out=rhs)
            rhs += self.stiffness.matvec(self.beta * damping_arg)
        else:
            np.add(load, self.mass.matvec(inertia), out=rhs)  # load + M inertia
        u_new = factor.solve(rhs, overwrite=True)  # in the rhs work array
        # a_new = c0 (u_new − u) − c1 v − a, into the inertia array (no longer needed)
        a_new = np.subtract(u_new, u, out=inertia)
        a_new *= c0
        a_new -= c1v
        a_new -= a
        # v += h/2 (a + a_new)
        half_step = np.add(a, a_new, out=c1v)
        half_step *= 0.5 * h
        v += half_step
        u[:] = u_new
        a[:] = a_new

    def _work(self, n: int) -> np.ndarray:
        """Three work vectors of length n, allocated once."""
        work = self._work_arrays
        if work is None or work.shape[1] != n:
            work = self._work_arrays = np.empty((3, n))
        return work


class GeneralizedAlpha:
    """Generalised-α (Chung & Hulbert 1993) time stepping of M ü + C u̇ + K u = p, dissipative.

    With ρ∞ ∈ [0, 1], α_m = (2ρ∞ − 1)/(ρ∞ + 1), α_f = ρ∞/(ρ∞ + 1), γ = ½ − α_m + α_f and
    β = ¼(1 − α_m + α_f)², the equation of motion holds at the generalised midpoints,
    M ü_{n+1−α_m} + C u̇_{n+1−α_f} + K u_{n+1−α_f} = p_{n+1−α_f}; the scheme is second order,
    unconditionally stable, and its spectral radius falls from 1 (ωh → 0) to ρ∞ (ωh → ∞), so it
    damps the spurious high modes of a mesh and keeps the low ones (ρ∞ = 1: no dissipation).
    The load of the previous step is part of the state (`previous_load`).
    """

    def __init__(
        self,
        mass: BandedMatrix,
        stiffness: BandedMatrix,
        alpha: float = 0.0,
        beta: float = 0.0,
        rho_infinity: float = 0.8,
    ):
        rho = float(rho_infinity)
        if not 0.0 <= rho <= 1.0:
            raise ValueError(f"rho_infinity must be in [0, 1], got {rho_infinity}")
        self.rho_infinity = rho
        self.alpha_m = (2.0 * rho - 1.0) / (rho + 1.0)
        self.alpha_f = rho / (rho + 1.0)
        self.gamma = 0.5 - self.alpha_m + self.alpha_f
        self.newmark_beta = 0.25 * (1.0 - self.alpha_m + self.alpha_f) ** 2
        self._base = NewmarkAverageAcceleration(mass, stiffness, alpha, beta)  # static, acceleration, damping
        self.mass, self.stiffness = mass, stiffness
        self.alpha, self.beta = float(alpha), float(beta)
        self._factors: dict[float, BandedCholesky] = {}
        self.factorizations = 0
        self.previous_load: np.ndarray | None = None

    def effective_factor(self, h: float) -> BandedCholesky:
        """Factor of S = (1 − α_m) M + (1 − α_f)(γ h C + β h² K), the matrix of ü_{n+1}."""
        factor = self._factors.get(h)
        if factor is None:
            _check_step(h)
            af, g, b = 1.0 - self.alpha_f, self.gamma * h, self.newmark_beta * h * h
            a_m = (1.0 - self.alpha_m) + af * g * self.alpha
            a_k = af * (g * self.beta + b)
            factor = _cache_factor(self, h, a_k, a_m)
        return factor

    def begin(self, load: np.ndarray) -> None:
        """Remember the load of the initial state (the scheme uses p_n as well as p_{n+1})."""
        self.previous_load = np.array(load, dtype=float)

    def static(self, load: np.ndarray) -> np.ndarray:
        return self._base.static(load)

    def acceleration(self, u: np.ndarray, v: np.ndarray, load: np.ndarray) -> np.ndarray:
        return self._base.acceleration(u, v, load)

    def damping_force(self, v: np.ndarray) -> np.ndarray:
        return self._base.damping_force(v)

    def step(self, u: np.ndarray, v: np.ndarray, a: np.ndarray, load: np.ndarray, h: float) -> None:
        """Advance (u, v, a) from t to t + h in place; `load` is p(t + h)."""
        if self.previous_load is None:  # not begun: start from equilibrium under this load
            self.previous_load = np.array(load, dtype=float)
        am, af, g, b = self.alpha_m, self.alpha_f, self.gamma, self.newmark_beta
        # predictors: u, v at n+1 without the a_{n+1} terms
        u_pred = u + h * v + (h * h * (0.5 - b)) * a
        v_pred = v + (h * (1.0 - g)) * a
        u_mid = (1.0 - af) * u_pred + af * u
        v_mid = (1.0 - af) * v_pred + af * v
        rhs = (1.0 - af) * load + af * self.previous_load
        rhs -= self.mass.matvec(am * a) + self.stiffness.matvec(u_mid) + self.damping_force(v_mid)
        a_new = self.effective_factor(h).solve(rhs, overwrite=True)
        u[:] = u_pred + (b * h * h) * a_new
        v[:] = v_pred + (g * h) * a_new
        a[:] = a_new
        np.copyto(self.previous_load, load)


def _check_step(h: float) -> None:
    if not h > 0:
        raise ValueError(f"step size must be positive, got {h}")


def _cache_factor(integrator, h: float, a_k: float, a_m: float) -> BandedCholesky:
    """Factor a_k K + a_m M, kept for step size h among the CACHED_STEP_SIZES newest."""
    factor = BandedCholesky(integrator.stiffness.combine(integrator.mass, a_k, a_m))
    if len(integrator._factors) >= CACHED_STEP_SIZES:
        integrator._factors.pop(next(iter(integrator._factors)))
    integrator._factors[h] = factor
    integrator.factorizations += 1
    return factor
