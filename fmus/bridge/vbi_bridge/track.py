"""The track along the whole path: surface irregularity r(x) and ballast compliance 1/k_b(x).

Both act everywhere, on the approach and exit ground as on the bridge ("extended ground
boundaries"). Each profile gives its value and its slope d/dx (for the rate of the surface
displacement under a moving contact). Tabulated data are interpolated linearly and hold their end
values outside the table (zero slope there).
"""

from __future__ import annotations

import numpy as np

from .tables import read_profile

# ISO 8608:2016 road classes: G_d(n0) at n0 = 0.1 cycle/m, geometric mean of each class, m³.
ISO8608_N0 = 0.1
ISO8608_WAVINESS = 2.0
ISO8608_LEVELS = {c: 16e-6 * 4.0**k for k, c in enumerate("ABCDEFGH")}
POINTS_PER_SHORTEST_WAVE = 20  # grid spacing of random profiles: λ_min / 20


class FlatProfile:
    """r = 0 (no irregularity) or k_b = ∞ (rigid ballast, compliance 0)."""

    def value(self, x: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(x))

    def slope(self, x: np.ndarray) -> np.ndarray:
        return np.zeros(np.shape(x))

    def sample_into(self, x: np.ndarray, out: np.ndarray) -> None:
        """Value and slope at x into out[0] and out[1] (the bridge samples every step)."""
        out[0] = self.value(x)
        out[1] = 0.0


class ConstantProfile(FlatProfile):
    """A constant value everywhere (constant ballast compliance)."""

    def __init__(self, level: float):
        self.level = float(level)

    def value(self, x: np.ndarray) -> np.ndarray:
        return np.full(np.shape(x), self.level)

    def sample_into(self, x: np.ndarray, out: np.ndarray) -> None:
        out[0] = self.level
        out[1] = 0.0


class HarmonicProfile:
    """The paper's irregularity r(x) = a (1 − cos 2πx/l1), Eq. (17) of section 4.2."""

    def __init__(self, amplitude: float, wavelength: float):
        if not wavelength > 0:
            raise ValueError(f"irregularity_wavelength must be positive, got {wavelength}")
        self.amplitude, self.wavenumber = float(amplitude), 2.0 * np.pi / float(wavelength)

    def value(self, x: np.ndarray) -> np.ndarray:
        return self.amplitude * (1.0 - np.cos(self.wavenumber * np.asarray(x)))

    def slope(self, x: np.ndarray) -> np.ndarray:
        return self.amplitude * self.wavenumber * np.sin(self.wavenumber * np.asarray(x))

    def sample_into(self, x: np.ndarray, out: np.ndarray) -> None:
        """`value` and `slope` into out[0] and out[1], the same operations with 2π x/l1 formed once."""
        phase = self.wavenumber * np.asarray(x)
        value = np.cos(phase, out=out[0])
        np.subtract(1.0, value, out=value)
        value *= self.amplitude
        slope = np.sin(phase, out=out[1])
        slope *= self.amplitude * self.wavenumber


class TabulatedProfile:
    """Piecewise-linear values on increasing x; end values held outside."""

    def __init__(self, x: np.ndarray, values: np.ndarray):
        self.x = np.asarray(x, dtype=float)
        self.values = np.asarray(values, dtype=float)
        if (
            self.x.ndim != 1
            or self.x.shape != self.values.shape
            or len(self.x) < 2
            or np.any(np.diff(self.x) <= 0)
        ):
            raise ValueError("a tabulated profile needs at least two points with increasing x")
        self._slopes = np.concatenate(([0.0], np.diff(self.values) / np.diff(self.x), [0.0]))

    def value(self, x: np.ndarray) -> np.ndarray:
        return np.interp(x, self.x, self.values)

    def slope(self, x: np.ndarray) -> np.ndarray:
        # interval i+1 of _slopes is [x_i, x_{i+1}); outside the table the slope is 0
        return self._slopes[np.searchsorted(self.x, x, side="right")]


def iso8608_profile(
    road_class: str,
    seed: int,
    start: float,
    end: float,
    wavelength_min: float = 0.5,
    wavelength_max: float = 50.0,
) -> TabulatedProfile:
    """A random profile of ISO 8608 class A–H on [start, end], laid on a grid and interpolated.

    Harmonic superposition with deterministic amplitudes and random phases (ISO 8608 Annex F
    style): r(x) = Σ_k sqrt(2 G_d(n_k) Δn) cos(2π n_k x + φ_k) with G_d(n) = G_d(n0) (n/n0)^-2,
    n_k = k/(end − start) inside the band [1/wavelength_max, 1/wavelength_min], φ_k uniform from
    numpy's default_rng(seed). The sum is evaluated by one inverse real FFT on a grid of spacing
    wavelength_min/20.
    """
    road_class = str(road_class).strip().upper()
    if road_class not in ISO8608_LEVELS:
        raise ValueError(f"iso8608_class must be one of A…H, got {road_class!r}")
    if not 0 < wavelength_min < wavelength_max:
        raise ValueError(
            f"need 0 < iso8608_wavelength_min < iso8608_wavelength_max, got {wavelength_min}, {wavelength_max}"
        )
    length = float(end - start)
    if not length > 0:
        raise ValueError("the track for a random profile must have positive length")
    n_points = int(np.ceil(length * POINTS_PER_SHORTEST_WAVE / wavelength_min)) + 1
    n_points += n_points % 2  # even FFT length
    spacing = length / (n_points - 1)
    period = n_points * spacing  # the grid is one period of the FFT; it covers [start, end]
    k = np.arange(n_points // 2 + 1)
    n = k / period
    in_band = (n >= 1.0 / wavelength_max) & (n <= 1.0 / wavelength_min) & (k > 0) & (k < n_points // 2)
    rng = np.random.default_rng(int(seed))
    phases = rng.uniform(0.0, 2.0 * np.pi, size=len(k))
    level = ISO8608_LEVELS[road_class]
    amplitude = np.zeros(len(k))
    amplitude[in_band] = np.sqrt(2.0 * level * (n[in_band] / ISO8608_N0) ** -ISO8608_WAVINESS / period)
    spectrum = 0.5 * n_points * amplitude * np.exp(1j * phases)
    r = np.fft.irfft(spectrum, n=n_points)
    return TabulatedProfile(start + spacing * np.arange(n_points), r)


def irregularity(
    kind: str,
    *,
    amplitude=0.0,
    wavelength=1.0,
    file="",
    road_class="A",
    seed=0,
    wavelength_min=0.5,
    wavelength_max=50.0,
    start=-50.0,
    end=75.0,
):
    """The surface irregularity named by the FMU parameter `irregularity`."""
    kind = str(kind).strip().lower()
    if kind == "none":
        return FlatProfile()
    if kind == "harmonic":
        return HarmonicProfile(amplitude, wavelength)
    if kind == "table":
        if not file:
            raise ValueError('irregularity = "table" needs irregularity_file')
        return TabulatedProfile(*read_profile(file, "irregularity_file"))
    if kind == "iso8608":
        return iso8608_profile(road_class, seed, start, end, wavelength_min, wavelength_max)
    raise ValueError(f'irregularity must be "none", "harmonic", "table" or "iso8608", got {kind!r}')


def ballast_compliance(kind: str, *, stiffness=0.0, file=""):
    """The compliance 1/k_b(x) named by the FMU parameter `ballast` (rigid: 0)."""
    kind = str(kind).strip().lower()
    if kind == "rigid":
        return FlatProfile()
    if kind == "constant":
        if not stiffness > 0:
            raise ValueError(f'ballast = "constant" needs ballast_stiffness > 0, got {stiffness}')
        return ConstantProfile(1.0 / stiffness)
    if kind == "table":
        if not file:
            raise ValueError('ballast = "table" needs ballast_file')
        x, kb = read_profile(file, "ballast_file")
        if np.any(kb <= 0):
            raise ValueError("ballast_file: stiffness must be positive (use a large value for near-rigid)")
        return _TabulatedCompliance(x, kb)
    raise ValueError(f'ballast must be "rigid", "constant" or "table", got {kind!r}')


class _TabulatedCompliance:
    """1/k_b with k_b interpolated linearly in the table (so the slope is −k_b'/k_b²)."""

    def __init__(self, x: np.ndarray, stiffness: np.ndarray):
        self.stiffness = TabulatedProfile(x, stiffness)

    def value(self, x: np.ndarray) -> np.ndarray:
        return 1.0 / self.stiffness.value(x)

    def slope(self, x: np.ndarray) -> np.ndarray:
        kb = self.stiffness.value(x)
        return -self.stiffness.slope(x) / kb**2


class Track:
    """Irregularity and ballast compliance together; `surface` samples both at contact points."""

    def __init__(self, irregularity=None, compliance=None):
        self.irregularity = irregularity if irregularity is not None else FlatProfile()
        self.compliance = compliance if compliance is not None else FlatProfile()

    def surface(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """r(x), r'(x), 1/k_b(x) and d(1/k_b)/dx at the points x."""
        return (
            self.irregularity.value(x),
            self.irregularity.slope(x),
            self.compliance.value(x),
            self.compliance.slope(x),
        )

    def surface_into(self, x: np.ndarray, out: np.ndarray, numpy_only: bool = False) -> None:
        """The same values written into out (2, 2, n): [[r, r'], [1/k_b, d(1/k_b)/dx]]; with
        `numpy_only`, only the rows of profiles that the compiled step does not sample (kind 3 in
        `kernel_profiles`)."""
        for profile, rows in ((self.irregularity, out[0]), (self.compliance, out[1])):
            if numpy_only and _kernel_profile(profile)[0] != 3.0:
                continue
            sample = getattr(profile, "sample_into", None)
            if sample is not None:
                sample(x, rows)
            else:
                rows[0], rows[1] = profile.value(x), profile.slope(x)

    def kernel_profiles(self) -> np.ndarray:
        """Irregularity and compliance as rows (kind, a, b, c) for the compiled step
        (`step_kernel._sample_track`, the same operations as their `sample_into`): kind 0 flat,
        1 constant (level a), 2 harmonic (amplitude a, wavenumber b, c = a·b), 4 tabulated (a the
        number of points; the table in `kernel_tables`); 3 any other profile, which
        `surface_into(..., numpy_only=True)` samples before the compiled call."""
        return np.array([_kernel_profile(self.irregularity), _kernel_profile(self.compliance)])

    def kernel_tables(self) -> np.ndarray:
        """The tabulated profiles' points, values and slopes for the compiled step, (2, 3, m + 1)
        for the longest table of m points (zeros where a profile is not tabulated, or shorter)."""
        profiles = (self.irregularity, self.compliance)
        tables = [p if type(p) is TabulatedProfile else None for p in profiles]
        width = max([len(t.x) for t in tables if t is not None], default=0) + 1
        out = np.zeros((2, 3, width))
        for row, table in zip(out, tables):
            if table is not None:
                m = len(table.x)
                row[0, :m], row[1, :m], row[2, : m + 1] = table.x, table.values, table._slopes
        return out


def _kernel_profile(profile) -> tuple[float, float, float, float]:
    """One row of `Track.kernel_profiles` (exact classes only: a subclass may sample otherwise)."""
    kind = type(profile)
    if kind is FlatProfile:
        return (0.0, 0.0, 0.0, 0.0)
    if kind is ConstantProfile:
        return (1.0, profile.level, 0.0, 0.0)
    if kind is HarmonicProfile:
        return (2.0, profile.amplitude, profile.wavenumber, profile.amplitude * profile.wavenumber)
    if kind is TabulatedProfile:
        return (4.0, float(len(profile.x)), 0.0, 0.0)
    return (3.0, 0.0, 0.0, 0.0)
